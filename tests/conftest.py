"""Shared fixtures: the default robot, worlds that are closed after each test, and the trained policies
that several test files use (each trained once per session by scripts/train_policy.py, as a user would);
and how `make test` shares the tests between its two worker processes (pytest-xdist, `-n 2`)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

# One OpenMP/BLAS thread per process (torch's, OpenBLAS's), set before anything imports torch; the
# scripts the tests start inherit it. On a busy two-core machine two torch threads spin: a tiny PPO
# update costs 5x the CPU of one thread. Numba's kernels keep their own thread count
# (NUMBA_NUM_THREADS). Set OMP_NUM_THREADS to override.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import signal  # noqa: E402

# Ctrl-C as at a terminal: a suite started in the background of a non-interactive shell (`cmd &`)
# inherits SIGINT ignored, and with it every command a test starts, so the tests of what Ctrl-C does
# would see nothing happen. A handler set here is reset to the default in the commands the tests start.
try:
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
except ValueError:  # not the main thread: leave it
    pass

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import scenes  # noqa: E402
from envs import Robot, World  # noqa: E402


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The default IRB140 model."""
    return Robot.load("irb140")


@pytest.fixture
def make_world(robot):
    """Factory ``make_world(scene_name_or_Scene, **kw) -> World``; every world is closed afterwards."""
    made: list[World] = []

    def factory(scene="table", **kw) -> World:
        world = World(robot, scenes.load(scene) if isinstance(scene, str) else scene, **kw)
        made.append(world)
        return world

    yield factory
    for world in made:
        world.close()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so failures reproduce."""
    return np.random.default_rng(12345)


TRAIN_POLICY = Path(__file__).resolve().parents[1] / "scripts" / "train_policy.py"


def train_policy(out: Path, *args: str) -> Path:
    """Run scripts/train_policy.py into ``out``; the folder, after asserting it succeeded."""
    run = subprocess.run([sys.executable, str(TRAIN_POLICY), *args, "--out", str(out), "--no-progress"],
                         capture_output=True, text=True, timeout=900, cwd=out.parent)
    assert run.returncode == 0, run.stderr
    assert "wrote" in run.stdout
    return out


#: The reach policy's training: SAC + HER on the learnable preset (position goals 10-15 cm away), long
#: enough to learn it (test_env_training checks it beats a random policy), evaluated at 2000 and 4000
#: steps on 40 episodes each. ``goal_radius`` is the id's default, given to show it is recorded.
REACH_STEPS, REACH_EVAL_EVERY, REACH_EVAL_EPISODES = 4000, 2000, 40


@pytest.fixture(scope="session")
def reach_policy(tmp_path_factory) -> Path:
    """The training folder of one SAC + HER run on cellplan/IRB140Reach-v1 (seed 0), shared by the tests
    of training, evaluation and position-goal policy seeding."""
    return train_policy(tmp_path_factory.mktemp("reach") / "sac", "--algo", "sac", "--her", "--env-id",
                        "cellplan/IRB140Reach-v1", "--env-kw", "goal_radius=0.15", "--steps", str(REACH_STEPS),
                        "--eval-every", str(REACH_EVAL_EVERY), "--eval-episodes", str(REACH_EVAL_EPISODES))


#: The pillars policy's training: a tiny PPO run (512 steps, one update) in random pillars cells.
PILLARS_PPO_ARGS = ("--algo", "ppo", "--scene", "random", "--family", "pillars", "--steps", "512",
                    "--net", "32,32", "--max-episode-steps", "40", "--eval-episodes", "3")


@pytest.fixture(scope="session")
def pillars_policy(tmp_path_factory) -> Path:
    """The training folder of one tiny PPO run on cellplan/IRB140ReachFlat-v0 in random pillars cells
    (joint goals, flat observations, 40-step episodes), shared by the training and policy-seeding tests."""
    return train_policy(tmp_path_factory.mktemp("pillars") / "ppo", *PILLARS_PPO_ARGS)


#: Test files that share the session's trained policies (``reach_policy``, ``pillars_policy``): one
#: worker runs them all, so each policy is trained once per suite, not once per worker.
TRAINED_POLICY_FILES = ("test_env_training.py", "test_learning.py", "test_policy_seeding.py")

#: Files that run longest (seconds on one core, `--durations`), started first so that no long file
#: is left for the end while the other worker idles: the README's blocks, then the trained policies.
LONG_FILES_FIRST = ("test_readme.py", *TRAINED_POLICY_FILES)


def _group(item: pytest.Item) -> str:
    name = item.path.name
    return "trained-policies" if name in TRAINED_POLICY_FILES else name


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist's ``--dist loadgroup``, keep each test file on one worker (its module
    fixtures are built once) and the files of the trained policies together, longest files first.
    Without xdist the order is the same, files unchanged within."""
    rank = {name: k for k, name in enumerate(LONG_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept otherwise
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_group(item)))
