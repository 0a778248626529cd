"""The Gymnasium reach environment: API conventions, checkers, seeding, task semantics, rewards."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs
import scenes
from envs import IRB140ReachEnv, IRB140ReachFlatEnv, World
from scenes import Scene, SceneObject

ENV_ID = "cellplan/IRB140Reach-v0"
FLAT_ID = "cellplan/IRB140ReachFlat-v0"


@pytest.fixture
def make_env():
    """Factory ``make_env(**kwargs) -> IRB140ReachEnv``; every env is closed afterwards."""
    made = []

    def factory(cls=IRB140ReachEnv, **kw):
        env = cls(**kw)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()


def _no_warnings(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn()
    return [f"{w.category.__name__}: {w.message}" for w in caught]


# ---------------------------------------------------------------------- registration
def test_ids_are_registered_on_import_and_registration_is_idempotent():
    assert ENV_ID in gym.registry and FLAT_ID in gym.registry
    envs.register_envs()
    envs.register_envs()
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 200
    assert spec.entry_point == "envs.gym.reach_env:ArmReachEnv"


def test_make_finds_the_id_without_an_explicit_import_in_a_fresh_process():
    # Gymnasium 1.x dropped its entry-point plugin loading: the module-qualified id imports envs itself.
    code = (
        "import gymnasium as gym, sys\n"
        "assert 'envs' not in sys.modules\n"
        "env = gym.make('envs:cellplan/IRB140Reach-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, sorted(obs))\n"
        "from importlib.metadata import entry_points\n"
        "(ep,) = [e for e in entry_points(group='gymnasium.envs') if e.name == 'cellplan']\n"
        "ep.load()()\n"
        "print(ep.value)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ArmReachEnv ['achieved_goal', 'desired_goal', 'observation']" in out.stdout
    assert "envs:register_envs" in out.stdout


def test_make_wraps_in_a_time_limit_that_truncates():
    env = gym.make(ENV_ID, max_episode_steps=5, terminate_on_success=False)
    try:
        env.reset(seed=0)
        flags = [env.step(np.zeros(6, np.float32))[2:4] for _ in range(5)]
        assert flags[-1] == (False, True)
        assert all(type(t) is bool and type(tr) is bool for t, tr in flags)
    finally:
        env.close()


# ---------------------------------------------------------------------- checkers
CHECKED = [
    ("dict", IRB140ReachEnv, {}),
    ("flat", IRB140ReachFlatEnv, {}),
    ("random-pillars", IRB140ReachEnv, {"scene": "random", "family": "pillars"}),
    ("position-goal", IRB140ReachEnv, {"goal": "position"}),
    ("sparse", IRB140ReachEnv, {"reward": "sparse"}),
    ("dynamic", IRB140ReachEnv, {"dynamic": True}),
    ("terminate-swept", IRB140ReachEnv, {"on_collision": "terminate", "step_resolution": 0.05}),
]


@pytest.mark.parametrize("name,cls,kw", CHECKED, ids=[c[0] for c in CHECKED])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(make_env, name, cls, kw, capsys):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = make_env(cls, **kw)
    assert _no_warnings(lambda: gym_check(env, skip_render_check=True)) == []
    assert _no_warnings(lambda: sb3_check(env, warn=True)) == []


def test_gym_make_passive_checker_has_no_warnings():
    def run():
        # Gymnasium's own version notice (v1 exists) is the one warning v0 may give.
        warnings.filterwarnings("ignore", message=".*is out of date. You should consider upgrading", category=DeprecationWarning)
        env = gym.make(ENV_ID, scene="random", family="conveyor", render_mode="rgb_array")
        env.reset(seed=3)
        for _ in range(5):
            env.step(env.action_space.sample())
        env.render()
        env.close()

    assert _no_warnings(run) == []


def test_spaces(make_env):
    env = make_env()
    assert env.action_space == gym.spaces.Box(-1, 1, (6,), np.float32)
    obs_space = env.observation_space
    assert set(obs_space) == {"observation", "achieved_goal", "desired_goal"}
    assert obs_space["observation"].shape == (12 + 6 * 8,)
    assert obs_space["desired_goal"].shape == (6,)
    pos = make_env(goal="position", n_obstacles=3, dynamic=True)
    assert pos.observation_space["observation"].shape == (12 + 18 + 6,)
    assert pos.observation_space["achieved_goal"].shape == (3,)
    flat = make_env(IRB140ReachFlatEnv)
    assert flat.observation_space.shape == (60 + 12,)
    assert not hasattr(flat, "compute_reward")
    assert env.metadata["render_fps"] == pytest.approx(1 / env.dt)


# ---------------------------------------------------------------------- seeding and scenes
def test_same_seed_same_problem_and_scene(make_env):
    env = make_env(scene="random", family="table")
    obs1, info1 = env.reset(seed=7)
    scene1 = env.world.scene.name
    env.reset(seed=8)
    obs2, info2 = env.reset(seed=7)
    assert env.world.scene.name == scene1
    for key in obs1:
        np.testing.assert_array_equal(obs1[key], obs2[key])
    np.testing.assert_array_equal(info1["start"], info2["start"])
    np.testing.assert_array_equal(info1["goal"], info2["goal"])


def test_random_mode_draws_different_scenes_and_fixed_mode_keeps_one(make_env):
    env = make_env(scene="random", family="pillars")
    names = set()
    for seed in range(4):
        env.reset(seed=seed)
        names.add(env.world.scene.name)
    assert len(names) == 4
    fixed = make_env(scene="benchmark")
    world, scene = fixed.world, fixed.world.scene
    fixed.reset(seed=0)
    fixed.reset(seed=1)
    assert fixed.world is world and fixed.world.scene is scene


def test_start_and_goal_are_valid_far_apart_and_blocked_as_asked(make_env):
    env = make_env(blocked_fraction=1.0)
    for seed in range(5):
        _, info = env.reset(seed=seed)
        world = env.unwrapped.world
        assert world.is_valid(info["start"]) and world.is_valid(info["goal"])
        assert np.linalg.norm(info["goal"] - info["start"]) >= env.task.min_goal_distance
        assert info["blocked"] and info["fallback"] == ""
        assert not world.motion_valid(info["start"], info["goal"], 0.01)
    free = make_env(blocked_fraction=0.0)
    for seed in range(3):
        _, info = free.reset(seed=seed)
        assert not info["blocked"]
        assert free.world.motion_valid(info["start"], info["goal"], free.task.blocked_resolution)


def test_drawing_falls_back_clearly_when_no_blocked_pair_exists(make_env):
    empty = Scene("empty", (scenes.floor(),))
    env = make_env(scene=empty, blocked_fraction=1.0, max_tries=30, min_goal_distance=0.5)
    with pytest.warns(UserWarning, match="no start-goal pair with a blocked straight segment in 30 tries"):
        _, info = env.reset(seed=0)
    assert "no start-goal pair" in info["fallback"]
    assert info["blocked"] is False
    assert info["checks"] < 30 * 16 + 9 * 300  # bounded: probes per try, then a few full checks
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per env
        _, info = env.reset(seed=1)
    assert info["fallback"]


def test_drawing_gives_up_with_a_sentence_when_nothing_fits(make_env):
    env = make_env(scene="benchmark", min_goal_distance=50.0, max_tries=20)
    with pytest.raises(RuntimeError, match="no collision-free start and goal at least 50.0 apart found in 20 tries"):
        env.reset(seed=0)


def test_reset_options_pose_a_given_problem(make_env):
    env = make_env(scene="benchmark")
    start, goal = np.array([-np.pi, 0, 0, 0, 0, 0]), np.array([np.pi, 0, 0, 0, 0, 0])
    obs, info = env.reset(seed=0, options={"start": start, "goal": goal})
    np.testing.assert_allclose(info["start"], start)
    assert info["blocked"]  # the thesis' benchmark query: the pillars block the straight sweep
    assert info["distance"] == pytest.approx(2 * np.pi, rel=1e-5)
    with pytest.raises(ValueError, match="reset option 'start' is not a valid configuration: joint 2"):
        env.reset(options={"start": [0, 3.0, 0, 0, 0, 0]})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"goals": goal})
    env.reset(seed=0, options={"scene": "table"})
    assert env.world.scene.name == "table"
    env.reset(seed=0)
    assert env.world.scene.name == "benchmark"


# ---------------------------------------------------------------------- dynamics of a step
def _pillar_scene():
    """A thick pillar in front of the arm: joint 1 sweeping the stretched arm hits it."""
    pillar = SceneObject("pillar", "cylinder", (0.1, 1.5), (0.0, 0.6, 0.75), role="pillar")
    return Scene("pillar", (scenes.floor(), pillar))


def test_a_step_into_an_obstacle_is_refused_and_penalised(make_env):
    env = make_env(scene=_pillar_scene(), max_step=0.2)
    start, goal = np.zeros(6), np.radians([150, 0, 0, 0, 0, 0])
    env.reset(seed=0, options={"start": start, "goal": goal})
    refused = None
    for _ in range(20):
        before = env.configuration
        obs, reward, terminated, truncated, info = env.step(np.array([1, 0, 0, 0, 0, 0], np.float32))
        if info["refused"]:
            refused = (before, reward, info)
            break
    assert refused is not None, "the pillar should stop the sweep"
    before, reward, info = refused
    np.testing.assert_array_equal(env.configuration, before)  # the arm stays
    assert info["collision"] and not terminated
    assert reward == pytest.approx(-env.task.collision_penalty)
    assert env.world.is_valid(env.configuration)
    ending = make_env(scene=_pillar_scene(), max_step=0.2, on_collision="terminate")
    ending.reset(seed=0, options={"start": start, "goal": goal})
    for _ in range(20):
        *_, terminated, truncated, info = ending.step(np.array([1, 0, 0, 0, 0, 0], np.float32))
        if info["refused"]:
            break
    assert terminated is True and info["collision"]


def test_a_step_past_a_joint_limit_is_refused_but_is_no_collision(make_env):
    env = make_env(scene="table", max_step=0.3)
    start = np.array([0, 0, 0, 0, 0, env.robot.upper[5] - 0.1])
    env.reset(seed=0, options={"start": start, "goal": np.zeros(6)})
    *_, info = env.step(np.array([0, 0, 0, 0, 0, 1], np.float32))
    assert info["refused"] and not info["collision"]
    np.testing.assert_array_equal(env.configuration, start)


def test_kinematic_step_moves_by_the_scaled_action_and_reaches_the_goal(make_env):
    env = make_env(scene="table")
    start, goal = np.zeros(6), np.array([0.3, 0.1, -0.1, 0.2, 0.2, 0.5])
    env.reset(seed=0, options={"start": start, "goal": goal})
    action = np.array([0.5, -0.25, 0, 0, 1, 0], np.float32)
    obs, reward, *_ = env.step(action)
    np.testing.assert_allclose(env.configuration, start + action * env.actions.max_step, rtol=1e-6)
    np.testing.assert_array_equal(obs["observation"][6:12], action)
    assert env.actions.max_step == pytest.approx(env.robot.max_velocity * env.dt)
    for _ in range(50):  # a proportional controller reaches it
        step = np.clip((goal - env.configuration) / env.actions.max_step, -1, 1).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(step)
        if terminated:
            break
    assert terminated and info["is_success"] and info["distance"] < env.task.goal_tolerance
    assert reward > 1.0 - 1e-9  # progress plus the success bonus


def test_dynamic_mode_moves_with_position_control_and_holds_against_gravity(make_env):
    env = make_env(scene="table", dynamic=True)
    start = np.array([0.0, 0.4, -0.3, 0.0, 0.5, 0.0])
    env.reset(seed=0, options={"start": start, "goal": np.zeros(6)})
    for _ in range(10):
        env.step(np.zeros(6, np.float32))
    np.testing.assert_allclose(env.configuration, start, atol=2e-3)  # holds
    for _ in range(5):
        obs, *_ = env.step(np.array([1, 0, 0, 0, 0, 0], np.float32))
    assert env.configuration[0] > 0.2  # moved towards the targets
    assert np.any(obs["observation"][-6:] != 0)  # joint velocities are observed
    world = env.world
    world.is_valid(np.zeros(6))  # a planner using the shared world does not disturb the episode
    before = env.configuration
    env.step(np.zeros(6, np.float32))
    assert np.abs(env.configuration - before).max() < 0.05


def test_steps_count_validity_checks(make_env):
    env = make_env()
    _, info = env.reset(seed=0)
    assert info["checks"] >= 2
    *_, info = env.step(np.zeros(6, np.float32))
    assert info["checks"] == 1
    swept = make_env(step_resolution=0.01)
    swept.reset(seed=0)
    *_, info = swept.step(np.ones(6, np.float32))
    assert info["checks"] > 10 or info["refused"]


def test_bad_actions_and_arguments_raise_one_sentence(make_env):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="an action must be finite"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="an action must have 6 values"):
        env.step(np.zeros(5, np.float32))
    for kw, message in [
        ({"goal": "pose"}, "goal must be one of 'joint', 'position'"),
        ({"blocked_fraction": 1.5}, "blocked_fraction must be a finite number >= 0.0 and <= 1.0"),
        ({"dt": 0}, "dt must be a finite number > 0.0"),
        ({"scene": "random", "family": "kitchen"}, "unknown scene family 'kitchen'"),
        ({"scene": "nowhere"}, "no standard scene named 'nowhere'"),
        ({"reward": "sparse", "on_collision": "terminate"}, "rewards crashing"),
        ({"render_mode": "ansi"}, "render_mode must be one of"),
    ]:
        with pytest.raises(ValueError, match=message):
            IRB140ReachEnv(**kw)


# ---------------------------------------------------------------------- rewards
def _rollout(env, steps=40, seed=0):
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(steps):
        nxt, reward, terminated, truncated, info = env.step(env.action_space.sample())
        rows.append((nxt["achieved_goal"], nxt["desired_goal"], info, reward))
        if terminated or truncated:
            env.reset()
    return rows


@pytest.mark.parametrize("kw", [{}, {"reward": "sparse"}, {"goal": "position"}], ids=["dense", "sparse", "position"])
def test_compute_reward_matches_step_singly_and_in_batches(make_env, kw):
    env = make_env(scene="benchmark", **kw)
    env.action_space.seed(0)
    rows = _rollout(env)
    ag = np.stack([r[0] for r in rows])
    dg = np.stack([r[1] for r in rows])
    infos = [r[2] for r in rows]
    rewards = np.array([r[3] for r in rows])
    assert [env.compute_reward(a, d, i) for a, d, i in rows_abc(rows)] == rewards.tolist()
    np.testing.assert_array_equal(env.compute_reward(ag, dg, infos), rewards)
    np.testing.assert_array_equal(env.compute_reward(ag, dg, np.array(infos, dtype=object)), rewards)
    batched = {k: np.stack([i[k] for i in infos]) for k in ("previous_achieved_goal", "refused")}
    np.testing.assert_array_equal(env.compute_reward(ag, dg, batched), rewards)
    assert env.compute_reward(ag, dg, infos).shape == (len(rows),)


def rows_abc(rows):
    return [(a, d, i) for a, d, i, _ in rows]


def test_compute_reward_relabels_goals_as_her_does(make_env):
    env = make_env(scene="benchmark")
    env.action_space.seed(1)
    rows = _rollout(env, steps=10)
    ag = np.stack([r[0] for r in rows])
    infos = [r[2] for r in rows]
    # Relabel every transition with its own achieved goal: all succeed.
    rewards = env.compute_reward(ag, ag, infos)
    prev = np.stack([i["previous_achieved_goal"] for i in infos])
    progress = env.task.distance(prev, ag)
    refused = np.array([i["refused"] for i in infos], dtype=float)
    np.testing.assert_allclose(rewards, progress - env.task.collision_penalty * refused + env.task.success_bonus)
    sparse = make_env(scene="benchmark", reward="sparse")
    np.testing.assert_array_equal(sparse.compute_reward(ag, ag, [{}] * len(ag)), np.zeros(len(ag)))
    with pytest.raises(ValueError, match="copy_info_dict=True"):
        env.compute_reward(ag, ag, [{}] * len(ag))


# ---------------------------------------------------------------------- world, rendering
def test_the_env_shares_its_world_with_planners(make_env):
    env = make_env(scene="random", family="pillars")
    _, info = env.reset(seed=2)
    world = env.unwrapped.world
    assert isinstance(world, World)
    assert world.scene.name == info["scene"]
    checks = world.checks
    assert world.is_valid(info["goal"])
    assert world.checks == checks + 1


def test_obstacle_encoding_is_fixed_size_nearest_first_and_zero_padded(make_env):
    env = make_env(scene="benchmark", n_obstacles=12)
    obs, _ = env.reset(seed=0)
    enc = obs["observation"][12:].reshape(12, 6)
    objects = [o for o in env.world.scene.objects if o.role != "floor"]
    assert np.all(enc[len(objects):] == 0) and np.all(enc[: len(objects), 3:] > 0)
    lo, hi = min((o.aabb() for o in objects), key=lambda b: np.linalg.norm(np.maximum(0, np.maximum(b[0] - env.encoder.shoulder, env.encoder.shoulder - b[1]))))
    np.testing.assert_allclose(enc[0], np.concatenate([(lo + hi) / 4, (hi - lo) / 4]), atol=1e-6)
    obs2, *_ = env.step(np.zeros(6, np.float32))
    np.testing.assert_array_equal(obs2["observation"][12:], obs["observation"][12:])


def test_rgb_array_render(make_env):
    env = make_env(scene="benchmark", render_mode="rgb_array", render_size=(96, 72))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not blank
    assert make_env().render() is None
