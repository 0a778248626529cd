"""Datasets, the scene encoding and the CVAE sampler."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import scenes
from envs import Robot, World
from learning.cvae import LearnedSampler, MixedSampler, SamplerFileError, train
from learning.dataset import DatasetConfig, DatasetError, dataset_hash, load_dataset, make_dataset
from learning.encoding import DEFAULT_GRID, GridSpec, occupancy
from learning.problems import BLOCKED_RESOLUTION, make_problem, scene_seed

ROOT = Path(__file__).resolve().parents[1]


def test_occupancy_marks_objects_and_ignores_the_floor():
    empty = occupancy(scenes.Scene("floor only", (scenes.floor(),)))
    assert empty.shape == (DEFAULT_GRID.size,) and empty.sum() == 0
    pillar = scenes.SceneObject(name="p", type="cylinder", size=(0.1, 1.5), position=(0.6, 0.0, 0.75))
    grid = occupancy(scenes.Scene("pillar", (scenes.floor(), pillar))).reshape(DEFAULT_GRID.shape)
    centres = DEFAULT_GRID.centres().reshape(*DEFAULT_GRID.shape, 3)
    # Every cell whose centre is inside the pillar is occupied; cells far away are not.
    inside = (np.hypot(centres[..., 0] - 0.6, centres[..., 1]) < 0.1) & (centres[..., 2] < 1.5)
    assert grid[inside].all()
    far = np.hypot(centres[..., 0] - 0.6, centres[..., 1]) > 0.5
    assert not grid[far].any()


def test_occupancy_sees_thin_shelf_boards():
    scene = scenes.random_scene("shelf", 3)
    occ = occupancy(scene)
    assert occ.sum() > 0
    assert occupancy(scene).tolist() == occ.tolist()  # deterministic


def test_training_and_evaluation_scene_seeds_are_disjoint():
    train_seeds = {scene_seed(0, "train", i) for i in range(100_000)}
    eval_seeds = {scene_seed(0, "eval", i) for i in range(100_000)}
    assert not train_seeds & eval_seeds
    assert not train_seeds & {scene_seed(1, "train", i) for i in range(100_000)}


def test_problems_are_valid_and_blocked(robot):
    with World(robot) as world:
        for seed in range(3):
            problem = make_problem("pillars", seed, world)
            if problem is None:
                continue
            assert world.is_valid(problem.start) and world.is_valid(problem.goal)
            assert not world.motion_valid(problem.start, problem.goal, resolution=BLOCKED_RESOLUTION)
            again = make_problem("pillars", seed, world)
            np.testing.assert_array_equal(again.start, problem.start)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data") / "pillars"
    make_dataset(folder, DatasetConfig(family="pillars", problems=6, seed=0, time_limit=1.0), workers=1, progress=False)
    return folder


def test_dataset_files_and_split_are_recorded(tiny_dataset):
    manifest = json.loads((tiny_dataset / "dataset.json").read_text())
    assert manifest["complete"] and manifest["config"]["family"] == "pillars"
    assert manifest["train_scene_seeds"] == [scene_seed(0, "train", 0), scene_seed(0, "train", 6)]
    assert manifest["hash"] == dataset_hash(tiny_dataset)
    data = load_dataset(tiny_dataset)
    assert len(data.starts) == manifest["solved"] >= 3
    assert data.states.shape[1] == 6 and len(data.owner) == len(data.states)
    assert data.occupancy.shape == (len(data.starts), DEFAULT_GRID.size)


def test_solved_paths_in_the_dataset_are_collision_free(tiny_dataset, robot):
    data = load_dataset(tiny_dataset)
    with World(robot) as world:
        for k, seed in enumerate(data.scene_seeds):
            world.set_scene(scenes.random_scene("pillars", int(seed)))
            path = data.states[data.owner == k]
            np.testing.assert_allclose(path[0], data.starts[k])
            np.testing.assert_allclose(path[-1], data.goals[k])
            for a, b in zip(path[:-1], path[1:]):
                assert world.motion_valid(a, b, resolution=np.radians(0.2))


def test_dataset_resumes_and_refuses_other_settings(tiny_dataset):
    before = dataset_hash(tiny_dataset)
    victim = tiny_dataset / "problems" / "p000002.npz"
    victim.unlink()
    make_dataset(tiny_dataset, DatasetConfig(family="pillars", problems=6, seed=0, time_limit=1.0), workers=1, progress=False)
    assert dataset_hash(tiny_dataset) == before  # the same problem, regenerated identically
    with pytest.raises(DatasetError, match="other settings"):
        make_dataset(tiny_dataset, DatasetConfig(family="shelf", problems=6), workers=1, progress=False)


def test_an_edited_dataset_is_not_rehashed_by_resuming(tiny_dataset, tmp_path):
    # hostile report S3: make_dataset "resumed" an edited complete dataset, re-hashed it and the
    # manifest then blessed the tampered paths for train_sampler.py --dataset
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    before = (copy / "dataset.json").read_text()
    victim = next(p for p in sorted((copy / "problems").glob("p*.npz")) if len(np.load(p)["path"]))
    with np.load(victim) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(victim, **{**arrays, "path": arrays["path"] + 0.5})
    config = DatasetConfig(family="pillars", problems=6, seed=0, time_limit=1.0)
    with pytest.raises(DatasetError, match=r"p0000\d\d.npz: does not match the hash the manifest recorded"):
        make_dataset(copy, config, workers=1, progress=False)
    assert (copy / "dataset.json").read_text() == before
    with pytest.raises(DatasetError, match="do not match the manifest's hash"):
        load_dataset(copy)
    (copy / "problems" / victim.name).unlink()  # removed, it is made again
    make_dataset(copy, config, workers=1, progress=False)
    assert load_dataset(copy).hash == dataset_hash(tiny_dataset)


def test_a_truncated_problem_file_is_named(tiny_dataset, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    victim = copy / "problems" / "p000001.npz"
    victim.write_bytes(victim.read_bytes()[:200])  # hostile report C9: zipfile.BadZipFile traceback
    with pytest.raises(DatasetError, match=r"p000001.npz: corrupt problem file"):
        load_dataset(copy)


def test_corrupt_dataset_is_refused(tiny_dataset, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    (copy / "problems" / "p000000.npz").write_bytes(b"not an npz")
    with pytest.raises(DatasetError, match="hash|corrupt"):
        load_dataset(copy)


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    data = load_dataset(tiny_dataset)
    log_dir = tmp_path_factory.mktemp("tb")
    return train(data, Robot.load(), epochs=2, batch=64, seed=0, log_dir=log_dir, progress=False), log_dir


def test_two_epoch_training_logs_and_is_seeded(trained, tiny_dataset):
    result, log_dir = trained
    assert len(result.losses) == 2 and all(np.isfinite(result.losses))
    assert any(log_dir.rglob("events.out.tfevents.*"))
    again = train(load_dataset(tiny_dataset), Robot.load(), epochs=2, batch=64, seed=0, progress=False)
    for a, b in zip(result.sampler.model.parameters(), again.sampler.model.parameters()):
        assert torch.equal(a, b)


def test_samples_respect_the_joint_limits(trained, robot):
    sampler = trained[0].sampler
    scene = scenes.random_scene("pillars", scene_seed(0, "eval", 0))
    q = sampler.sample(5000, robot.home, robot.home + 0.5, scene)
    assert q.shape == (5000, 6)
    assert np.all(q > robot.lower) and np.all(q < robot.upper)


def test_mixed_sampler_mixes_at_lambda_and_batches_network_calls(trained, robot):
    scene = scenes.random_scene("pillars", 1)
    mixed = MixedSampler(trained[0].sampler, robot.home, robot.home + 0.5, scene, lam=0.5, seed=3, batch=100)
    q = mixed.draw(1000)
    assert q.shape == (1000, 6)
    assert 400 < mixed.learned_drawn < 600
    assert mixed.calls == -(-mixed.learned_drawn // 100)  # one network call per 100 learned samples
    again = MixedSampler(trained[0].sampler, robot.home, robot.home + 0.5, scene, lam=0.5, seed=3, batch=100)
    np.testing.assert_array_equal(again.draw(1000), q)


def test_model_file_round_trip_and_bad_files(trained, tmp_path, robot):
    sampler = trained[0].sampler
    path = tmp_path / "sampler.pt"
    sampler.save(path)
    loaded = LearnedSampler.load(path, robot)
    scene = scenes.random_scene("pillars", 1)
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    np.testing.assert_array_equal(loaded.sample(10, robot.home, robot.home, scene, g()),
                                  sampler.sample(10, robot.home, robot.home, scene, g()))
    assert loaded.dataset_hash == sampler.dataset_hash != ""
    with pytest.raises(SamplerFileError, match="trained for robot 'irb140', not 'irb140-thesis'"):
        LearnedSampler.load(path, Robot.load("irb140-thesis"))
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00garbage")
    with pytest.raises(SamplerFileError, match="not a readable model file"):
        LearnedSampler.load(corrupt, robot)
    other = tmp_path / "other_grid.pt"
    coarse = LearnedSampler(sampler.model, robot, GridSpec(shape=(8, 8, 6)), sampler.dataset_hash)
    coarse.save(other)
    with pytest.raises(SamplerFileError, match="weights do not match the model's encoding"):
        LearnedSampler.load(other, robot)


def _small_sampler_file(path, robot):
    """An untrained sampler on a coarse grid, saved: what LearnedSampler.load reads (no dataset)."""
    from learning.cvae import CVAE, CVAEConfig

    grid = GridSpec(shape=(4, 4, 3))
    model = CVAE(robot.dof, grid.size, CVAEConfig(hidden=16, scene_code=8))
    LearnedSampler(model, robot, grid, "0" * 64).save(path)
    return torch.load(path, weights_only=True)


class _Shell:
    def __reduce__(self):
        import os

        return (os.system, ("touch PWNED_BY_SAMPLER",))


def test_a_sampler_file_with_nan_or_missing_weights_or_a_pickle_is_refused(tmp_path, robot, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "ok.pt"
    payload = _small_sampler_file(path, robot)
    assert LearnedSampler.load(path, robot).model.config.hidden == 16
    nan = tmp_path / "nan.pt"  # hostile report S5: loaded, and sample() gave NaN rows only
    torch.save({**payload, "state_dict": {k: v * float("nan") for k, v in payload["state_dict"].items()}}, nan)
    with pytest.raises(SamplerFileError, match=r"nan.pt: non-finite \(NaN or infinite\) weights in scene.0.weight"):
        LearnedSampler.load(nan, robot)
    missing = tmp_path / "missing.pt"  # hostile report C8: KeyError 'state_dict' traceback
    torch.save({k: v for k, v in payload.items() if k != "state_dict"}, missing)
    with pytest.raises(SamplerFileError, match=r"missing.pt: not a cellplan sampler \(KeyError: 'state_dict'\)"):
        LearnedSampler.load(missing, robot)
    evil = tmp_path / "evil.pt"  # a pickle is refused by weights_only=True, and nothing runs
    torch.save({**payload, "trained_on": _Shell()}, evil)
    with pytest.raises(SamplerFileError, match="not a readable model file"):
        LearnedSampler.load(evil, robot)
    assert not (tmp_path / "PWNED_BY_SAMPLER").exists()


@pytest.mark.slow
def test_scripts_make_a_dataset_and_train(tmp_path):
    out = tmp_path / "model"
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "train_sampler.py"), "--family", "pillars", "--problems", "4",
         "--epochs", "2", "--out", str(out), "--workers", "1"],
        capture_output=True, text=True, timeout=600,
    )
    assert run.returncode == 0, run.stderr
    assert (out / "sampler.pt").is_file() and (out / "dataset" / "dataset.json").is_file()
    bad = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_dataset.py"), "--family", "kitchen", "--problems", "2",
         "--out", str(tmp_path / "x")],
        capture_output=True, text=True, timeout=120,
    )
    assert bad.returncode == 1 and "Traceback" not in bad.stderr and "unknown scene family" in bad.stderr


@pytest.mark.slow
def test_dataset_on_a_local_ray_matches_the_process_pool(tmp_path, tiny_dataset):
    pytest.importorskip("ray")
    folder = tmp_path / "ray"
    make_dataset(folder, DatasetConfig(family="pillars", problems=6, seed=0, time_limit=1.0), ray_address="local",
                 progress=False)
    assert dataset_hash(folder) == dataset_hash(tiny_dataset)


def test_compare_runs_every_method_on_the_same_held_out_problems(trained):
    from learning.compare import compare, table

    sampler = trained[0].sampler
    rows, problems = compare("pillars", 2, 1, 2.0, learned=sampler, classical=("RRTConnect",), progress=False)
    assert [r.method for r in rows] == ["RRTConnect", "CVAE-PRM", "CVAE+RRTConnect"]
    assert all(p.scene_seed >= scene_seed(1, "eval", 0) for p in problems)
    for row in rows:
        assert row.problems == len(problems) == 2
    cvae = {r.method: r for r in rows}
    assert all(o.sampler_calls > 0 for o in cvae["CVAE-PRM"].outcomes)  # really called inside OMPL
    assert "CVAE-PRM" in table(rows)
    # Same seeds, same comparison (RRTConnect-based methods are deterministic given the seed).
    again, _ = compare("pillars", 2, 1, 2.0, learned=sampler, classical=("RRTConnect",), progress=False)
    for a, b in zip(rows, again):
        if a.method != "CVAE-PRM":  # PRM grows its roadmap in a helper thread: not bit-reproducible
            assert [o.checks for o in a.outcomes] == [o.checks for o in b.outcomes]
            assert [o.solved for o in a.outcomes] == [o.solved for o in b.outcomes]


def test_compare_refuses_a_sampler_trained_on_the_held_out_scenes(trained):
    from learning.compare import compare

    sampler = trained[0].sampler
    cheat = LearnedSampler(sampler.model, sampler.robot, sampler.grid, sampler.dataset_hash,
                           (scene_seed(1, "eval", 0), scene_seed(1, "eval", 100)))
    with pytest.raises(ValueError, match="overlap the held-out"):
        compare("pillars", 2, 1, 1.0, learned=cheat, classical=(), progress=False)


def test_seeded_paths_are_collision_free(trained, robot):
    from learning.compare import held_out_problems
    from planners import plan

    sampler = trained[0].sampler
    with World(robot) as world:
        for problem in held_out_problems("pillars", 2, 2, world):
            world.set_scene(problem.scene())
            for planner, lam in (("PRM", 0.5), ("RRTConnect", 1.0)):
                mixed = MixedSampler(sampler, problem.start, problem.goal, world.scene, lam=lam, seed=1)
                result = plan(world, problem.start, problem.goal, planner=planner, time_limit=3.0, seed=1, sampler=mixed)
                if result.solved:
                    for a, b in zip(result.path[:-1], result.path[1:]):
                        assert world.motion_valid(a, b, resolution=np.radians(0.2))


@pytest.mark.slow
def test_plan_script_takes_a_sampler_and_refuses_a_corrupt_one(trained, tmp_path):
    model = tmp_path / "sampler.pt"
    trained[0].sampler.save(model)
    (tmp_path / "start").write_text("-3.14159265 0 0 0 0 0\n")
    (tmp_path / "goal").write_text("3.14159265 0 0 0 0 0\n")
    common = [sys.executable, str(ROOT / "scripts" / "plan.py"), "--scene", "benchmark", "--start",
              str(tmp_path / "start"), "--goal", str(tmp_path / "goal"), "--seed", "1"]
    out = tmp_path / "validPath.csv"
    run = subprocess.run(common + ["--planner", "PRM", "--sampler", str(model), "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "drawn from the sampler" in run.stdout and out.is_file()
    bad = subprocess.run(common + ["--sampler", str(tmp_path / "start"), "--out", str(tmp_path / "x.csv")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and "not a readable model file" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.fixture(scope="module")
def tiny_policy(pillars_policy):
    """conftest's tiny PPO model (random pillars cells, joint goals, 40-step episodes)."""
    return pillars_policy / "model.zip"


@pytest.mark.slow
def test_policy_rollout_seeds_the_planner(tiny_policy, robot):
    from learning.compare import held_out_problems
    from learning.policy import Policy, RolloutSampler
    from planners import plan

    policy = Policy(tiny_policy, robot)
    assert policy.flat and policy.max_steps == 40 and policy.goal_kind == "joint"
    with World(robot) as world:
        problem = held_out_problems("pillars", 1, 3, world)[0]
        world.set_scene(problem.scene())
        rollout = policy.rollout(world.scene, problem.start, problem.goal, max_steps=50)
        assert rollout.states.shape[1] == 6 and 2 <= len(rollout.states) <= 52
        np.testing.assert_allclose(rollout.states[0], problem.start)
        assert all(world.is_valid(q) for q in rollout.states)  # refused steps keep the arm where it was
        sampler = RolloutSampler(rollout, robot, lam=1.0, seed=0)
        q = sampler.draw(500)
        assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
        result = plan(world, problem.start, problem.goal, time_limit=3.0, seed=1, sampler=sampler)
        assert result.solved and result.sampler_calls > 0
        for a, b in zip(result.path[:-1], result.path[1:]):
            assert world.motion_valid(a, b, resolution=np.radians(0.2))


@pytest.mark.slow
def test_compare_with_a_policy_and_bad_policy_files(tiny_policy, robot, tmp_path):
    from learning.compare import compare
    from learning.policy import Policy, PolicyFileError

    rows, _ = compare("pillars", 1, 4, 2.0, policy=Policy(tiny_policy, robot), classical=(), progress=False)
    assert [r.method for r in rows] == ["policy alone", "policy+RRTConnect", "policy+PRM"]
    assert all(r.problems == 1 for r in rows)
    broken = tmp_path / "model.zip"
    broken.write_bytes(b"PK not really")
    with pytest.raises(PolicyFileError, match="not a stable-baselines3 model"):
        Policy(broken, robot)
    with pytest.raises(PolicyFileError, match="does not exist"):
        Policy(tmp_path / "none.zip", robot)


def test_a_zip_that_is_no_model_says_why_it_failed_to_load(robot, tmp_path):
    import zipfile

    from learning.policy import Policy, PolicyFileError

    fake = tmp_path / "model.zip"
    with zipfile.ZipFile(fake, "w") as zf:
        zf.writestr("readme.txt", "not a policy")
    with pytest.raises(PolicyFileError) as info:
        Policy(fake, robot)
    message = str(info.value)
    assert message == f"{fake}: not a stable-baselines3 model (no 'data' entry)"
    with zipfile.ZipFile(fake, "w") as zf:  # SB3's entries, but weights of no PPO or SAC policy
        zf.writestr("data", json.dumps({"policy_kwargs": {"net_arch": [8]}}))
        buffer = io.BytesIO()
        torch.save({"layer.weight": torch.zeros(2, 2)}, buffer)
        zf.writestr("policy.pth", buffer.getvalue())
    with pytest.raises(PolicyFileError) as info:
        Policy(fake, robot)
    message = str(info.value)
    assert message.startswith(f"{fake}: cannot be read as a PPO or SAC model (as PPO: its weights do not fit ")
    assert "; as SAC: " in message and "\n" not in message


def test_reach_in_queries_put_the_flange_inside_two_shelf_compartments(robot):
    from learning.problems import shelf_compartments

    found = 0
    with World(robot) as world:
        for seed in range(6):
            problem = make_problem("shelf", scene_seed(0, "eval", seed), world, kind="reach-in")
            if problem is None:
                continue
            found += 1
            assert world.is_valid(problem.start) and world.is_valid(problem.goal)
            assert not world.motion_valid(problem.start, problem.goal, resolution=BLOCKED_RESOLUTION)
            compartments = shelf_compartments(world.scene)
            where = []
            for q in (problem.start, problem.goal):
                pose = robot.fk(q)
                # the tool axis points into the shelf, and the flange is past the shelf's front plane
                k = max(range(len(compartments)), key=lambda i: pose[:3, 2] @ compartments[i][1])
                centre, inward, _, clear = compartments[k]
                assert pose[:3, 2] @ inward > 0.999
                assert (pose[:3, 3] - centre) @ inward > 0.03
                where.append(int(np.argmin([abs(pose[2, 3] - c[0][2]) for c in compartments])))
            assert where[0] != where[1]
    assert found >= 2
    with World(robot) as world, pytest.raises(ValueError, match="need the shelf family"):
        make_problem("pillars", 0, world, kind="reach-in")
