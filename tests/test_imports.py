"""Importing a package does what its name says and no more (checked in a fresh interpreter each)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("pybullet", "gymnasium", "torch", "ompl", "stable_baselines3", "matplotlib", "cvxpy", "numba")


def _loaded_after(statement: str) -> dict:
    code = (
        f"import sys, json\n{statement}\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "reg = None\n"
        "if 'gymnasium' in sys.modules:\n"
        "    from gymnasium.envs.registration import registry\n"
        "    reg = sorted(k for k in registry if k.startswith('cellplan/'))\n"
        "print(json.dumps({'heavy': heavy, 'registered': reg}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("package", ["scenes", "trajopt", "cellio"])
def test_bottom_packages_load_no_simulator_env_or_learning_library(package):
    # trajopt's path spline is compiled (trajopt.spline), so it loads numba, and nothing else heavy
    allowed = {"numba"} if package == "trajopt" else set()
    assert set(_loaded_after(f"import {package}")["heavy"]) <= allowed


def test_import_envs_registers_the_ids_and_loads_no_pybullet():
    assert _loaded_after("import envs")["heavy"] == []  # not even gymnasium (registered when it loads)
    loaded = _loaded_after("import envs\nimport gymnasium")
    assert "pybullet" not in loaded["heavy"] and "torch" not in loaded["heavy"]
    assert "cellplan/IRB140Reach-v0" in loaded["registered"]


def test_import_planners_builds_no_world():
    loaded = _loaded_after("import planners")
    assert "pybullet" not in loaded["heavy"] and "gymnasium" not in loaded["heavy"]


def test_world_is_served_on_first_use():
    loaded = _loaded_after("import envs\nenvs.World")
    assert "pybullet" in loaded["heavy"]
