"""MotionBenchMaker-style problem sets: variations, placements, IK start/goal, files and manifest."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenes
from envs import Robot, World
from planners.problem_files import ProblemSetError, load_problem_set, write_problem_set
from planners.problem_sets import EE_OFFSET, PLACEMENTS, ProblemSpec, generate, parse_placement
from scenes import SceneFileError, mbm

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def robot():
    return Robot.load()


@pytest.fixture(scope="module")
def world(robot):
    with World(robot) as w:
        yield w


def test_every_family_has_files_and_a_placement():
    assert set(PLACEMENTS) == set(mbm.FAMILIES)
    for family in mbm.FAMILIES:
        scene_file, variation_file, queries_file = mbm.family_files(family)
        scene = scenes.load(str(scene_file))
        for v in mbm.read_variations(variation_file):
            assert all(n == "World" or n in {o.name for o in scene.objects} for n in v.names)
        queries = mbm.read_queries(queries_file)
        assert all(o in {x.name for x in scene.objects} for q in queries.goals + queries.starts for o in q.objects)


def test_variation_moves_objects_within_their_ranges():
    scene = scenes.load(str(mbm.resolve("bookshelf/scene_small.yaml")))
    variations = mbm.read_variations("bookshelf/variation_small.yaml")
    rng = np.random.default_rng(3)
    for _ in range(50):
        drawn = mbm.perturb(scene, variations, rng)
        for name in ("Can1", "Can2", "Can3"):
            d = np.array(drawn.scene[name].position) - scene[name].position
            assert d[0] == 0 and d[2] == 0 and abs(d[1]) <= 0.45  # the cans slide along the shelf only
        assert drawn.scene["shelf_top"].position == scene["shelf_top"].position
        assert np.all(np.abs(drawn.world[:3, 3]) <= [0.1, 0.1, 0.4])
        yaw = math.atan2(drawn.world[1, 0], drawn.world[0, 0])
        assert abs(yaw) <= 1.57 + 1e-12 and drawn.world[2, 2] == pytest.approx(1.0)


def test_placement_parses_numbers_in_degrees_or_a_family_name():
    p = parse_placement("0.1 -0.2 -0.5 90")
    assert (p.x, p.y, p.z) == (0.1, -0.2, -0.5) and p.yaw == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(p.matrix()[:3, 0], [0, 1, 0], atol=1e-12)
    assert parse_placement("box") == PLACEMENTS["box"]
    with pytest.raises(ValueError, match=r"placement 'shelf' must be four numbers 'x y z yaw_deg'"):
        parse_placement("shelf")
    with pytest.raises(ValueError, match=r"must be four numbers"):
        parse_placement("0 0 nan 0")


def test_the_ee_frame_points_the_tool_forward_at_home(robot):
    ee = robot.fk(np.zeros(6)) @ EE_OFFSET
    np.testing.assert_allclose(ee[:3, :3], np.eye(3), atol=1e-12)


@pytest.mark.parametrize("family", list(mbm.FAMILIES))
def test_every_start_and_goal_is_valid_and_meets_its_query(robot, world, family):
    spec = ProblemSpec.for_family(family)
    problems, skipped = generate(spec, robot, world, 8, seed=5)
    assert len(problems) + sum(skipped.values()) == 8
    assert len(problems) >= 5, skipped
    for p in problems:
        world.set_scene(p.scene)
        assert world.is_valid(p.start) and world.is_valid(p.goal)
        for q, query in ((p.goal, p.goal_query), (p.start, p.start_query)):
            if query is None:
                continue
            dp, dr = mbm.pose_error(robot.fk(q) @ EE_OFFSET, query["target"])
            assert np.all(np.abs(dp) <= np.array(query["position_tol"]) + 1e-9)
            assert np.all(np.abs(dr) <= np.array(query["orientation_tol"]) + 1e-9)
        floor = p.scene["floor"]
        assert floor.aabb()[1][2] <= 1e-12  # the ground is never above the base plane


def test_the_target_sits_at_the_query_offset_from_its_object(robot, world):
    spec = ProblemSpec.for_family("bookshelf_tall")
    problems, _ = generate(spec, robot, world, 3, seed=2)
    for p in problems:
        can = p.scene[p.goal_query["object"]]
        target = np.asarray(p.goal_query["target"])
        local = np.linalg.inv(mbm.pose_matrix(can.position, can.orientation)) @ target
        np.testing.assert_allclose(local[:3, 3], [-0.2, 0.0, 0.05], atol=1e-9)  # "Front": 20 cm before, 5 cm up


def test_problem_sets_are_deterministic_and_round_trip(tmp_path, robot, world):
    spec = ProblemSpec.for_family("table_under_pick")
    manifests = []
    for k in range(2):
        problems, skipped = generate(spec, robot, world, 6, seed=11)
        manifests.append(write_problem_set(tmp_path / f"s{k}", problems, skipped, spec, 11, 6, robot.name))
    assert manifests[0]["hash"] == manifests[1]["hash"]
    other, skipped = generate(spec, robot, world, 6, seed=12)
    assert write_problem_set(tmp_path / "o", other, skipped, spec, 12, 6, robot.name)["hash"] != manifests[0]["hash"]
    loaded = load_problem_set(tmp_path / "s0")
    assert [p.index for p in loaded.problems] == [p.index for p in problems]
    assert loaded.manifest["skipped"] == manifests[0]["skipped"]
    first = loaded.problems[0]
    assert first.record["tag"] == "Under->Front"
    world.set_scene(first.scene)
    assert world.is_valid(first.start) and world.is_valid(first.goal)
    # a changed file is caught by the hash
    path = tmp_path / "s0" / loaded.manifest["problems"][0]
    path.write_text(path.read_text().replace("Under", "Over"))
    with pytest.raises(ProblemSetError, match=r"do not match the manifest's hash"):
        load_problem_set(tmp_path / "s0")


@pytest.mark.parametrize("field, value", [("family", "nonsense"), ("seed", 12), ("placement", {"x": 9.0}),
                                          ("skipped", {"edited": 1})])
def test_an_edited_manifest_field_is_caught_by_the_hash(tmp_path, robot, world, field, value):
    # hostile report S7: "family" edited to "nonsense" was accepted and reported as that family
    spec = ProblemSpec.for_family("table_under_pick")
    problems, skipped = generate(spec, robot, world, 2, seed=11)
    write_problem_set(tmp_path / "s", problems, skipped, spec, 11, 2, robot.name)
    assert load_problem_set(tmp_path / "s").family == "table_under_pick"
    path = tmp_path / "s" / "manifest.json"
    manifest = json.loads(path.read_text())
    path.write_text(json.dumps({**manifest, field: value}))
    with pytest.raises(ProblemSetError, match=r"manifest fields do not match the manifest's hash"):
        load_problem_set(tmp_path / "s")
    path.write_text(json.dumps({**manifest, "format": "cellplan-problem-set/1"}))  # made before fields were hashed
    with pytest.raises(ProblemSetError, match=r"format 'cellplan-problem-set/1', expected 'cellplan-problem-set/2'"):
        load_problem_set(tmp_path / "s")


def test_malformed_query_file_names_file_and_entry(tmp_path):
    path = tmp_path / "q.yaml"
    path.write_text("goal_queries:\n  - objects: [Can1]\n    tag: Front\n    offset: {position: [0, 0], orientation: [0, 0, 0, 1]}\n")
    with pytest.raises(SceneFileError, match=r"q.yaml: goal_queries\[0\] \(tag 'Front'\): 'position' must be a list of 3"):
        mbm.read_queries(path)
    path.write_text("- names: [World]\n  position: [0.1, 0.1]\n")
    with pytest.raises(SceneFileError, match=r"q.yaml: variation 1: 'position' must be a list of 3"):
        mbm.read_variations(path)


def test_make_problems_script_writes_a_set_and_refuses_bad_input(tmp_path):
    out = tmp_path / "box"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_problems.py"), "--family", "box", "--problems", "4",
                          "--seed", "3", "--placement", "box", "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["asked"] == 4 and manifest["seed"] == 3 and manifest["placement"]["text"] == "-0.1 0 -0.8 0"
    assert len(list(out.glob("problem_*.yaml"))) == manifest["written"]
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_problems.py"), "--family", "box", "--problems", "4",
                          "--seed", "3", "--placement", "1 2", "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr
    assert bad.stderr.startswith("error: placement '1 2' must be four numbers")
    assert not (tmp_path / "x").exists()


def test_queries_start_goes_from_one_can_to_another(robot, world):
    spec = ProblemSpec.for_family("bookshelf_tall", start="queries")
    problems, skipped = generate(spec, robot, world, 6, seed=4)
    assert len(problems) >= 5, skipped
    for p in problems:
        assert p.start_query is not None and p.start_query["object"] != p.goal_query["object"]
        assert p.tag == "Front->Front"
        world.set_scene(p.scene)
        assert world.is_valid(p.start) and world.is_valid(p.goal)
        dp, dr = mbm.pose_error(robot.fk(p.start) @ EE_OFFSET, p.start_query["target"])
        assert np.all(np.abs(dp) <= 0.01 + 1e-9) and np.all(np.abs(dr) <= 0.01 + 1e-9)
    with pytest.raises(ValueError, match=r"start must be one of ready, queries"):
        ProblemSpec.for_family("box", start="home")


def _one_problem_set_edited(folder, robot, world, edit) -> str:
    """A one-problem table_under_pick set in ``folder`` whose record ``edit(record, problems)`` changed,
    with the manifest's hash recomputed as a user editing it by hand would; returns the problem file's name."""
    import hashlib

    import yaml

    from planners.problem_files import _manifest_fields

    spec = ProblemSpec.for_family("table_under_pick")
    problems, skipped = generate(spec, robot, world, 1, seed=11)
    write_problem_set(folder, problems, skipped, spec, 11, 1, robot.name)
    manifest = json.loads((folder / "manifest.json").read_text())
    name = manifest["problems"][0]
    record = yaml.safe_load((folder / name).read_text())
    edit(record, problems)
    text = yaml.safe_dump(record)
    (folder / name).write_text(text)
    digest = hashlib.sha256()
    digest.update(name.encode())
    digest.update(text.encode())
    manifest["hash"] = _manifest_fields(digest, manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return name


def test_a_record_without_its_start_is_one_sentence_even_with_a_recomputed_hash(tmp_path, robot, world):
    # hostile report C10: a record without "start:" (hash recomputed by hand) raised KeyError: 'start'
    name = _one_problem_set_edited(tmp_path / "s", robot, world, lambda record, problems: record.pop("start"))
    with pytest.raises(ProblemSetError, match=rf"{name}: not a problem record: no start"):
        load_problem_set(tmp_path / "s")


def test_compare_on_a_set_whose_start_collides_names_the_problem_file(tmp_path, robot, world):
    # hostile report M6: "start configuration is invalid: ..." without naming the problem file
    import subprocess
    import sys

    def colliding_start(record, problems):
        world.set_scene(problems[0].scene)
        rng = np.random.default_rng(0)
        record["start"] = next(q for q in rng.uniform(robot.lower, robot.upper, (500, 6)) if not world.is_valid(q)).tolist()

    name = _one_problem_set_edited(tmp_path / "s", robot, world, colliding_start)
    r = subprocess.run([sys.executable, "-m", "cellplan", "compare", "--problem-set", str(tmp_path / "s"), "--problems", "1",
                        "--time", "0.5", "--json", str(tmp_path / "c.json")], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert f"{name}: start configuration is invalid" in r.stderr
