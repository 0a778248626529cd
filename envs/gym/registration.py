"""Gymnasium ids of cellplan's environments: one line per id in ``ENV_IDS`` (entry point and the
keyword arguments that make the version; a new task is a new task module plus a line here).

``register_envs()`` is the ``gymnasium.envs`` entry point declared in pyproject. Gymnasium 1.x no longer
loads that entry point group by itself (its plugin system was removed in 1.0), so importing ``envs``
registers the ids (``register_when_gymnasium_loads``): at once when gymnasium is already imported,
else the moment it is, so that ``import envs`` (and ``import planners``, which imports it) loads no
gymnasium. ``gym.make("cellplan/IRB140Reach-v0")`` needs ``import envs`` first, or the
module-qualified id ``gym.make("envs:cellplan/IRB140Reach-v0")``, which imports ``envs`` itself.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys

from scenes import KEEP_OUT

#: Steps per episode of the v0 ids (TimeLimit): 10 s at the default control period of 0.05 s.
MAX_EPISODE_STEPS = 200

#: The v0 ids keep the keep-out boxes their random scenes were always drawn with (the IRB140's,
#: sized by hand) rather than the ones the robot derives, so that their seeded scenes stay the same.
_V0 = {"keep_out": KEEP_OUT}

#: The learnable defaults of v1 (see ``ArmReachEnv``'s version history and the README for why each):
#: reach a flange position 10-15 cm from the home pose, 5 cm tolerance, a Cartesian action of up
#: to 5 cm per step, joint limits clipped, sparse reward for HER, 50-step episodes, an empty cell.
V1 = {
    "scene": "empty", "start": "home", "goal": "position", "action": "cartesian", "cartesian_step": 0.05, "limits": "clip",
    "reward": "sparse", "goal_tolerance": 0.05, "min_goal_distance": 0.1, "goal_radius": 0.15,
    "blocked_fraction": 0.0,
}

#: The curriculum from the learnable task to the kit's real problem: preset name -> (id, kwargs over V1,
#: episode steps). Each is also a registered id.
CURRICULUM: dict[str, tuple[str, dict, int]] = {
    "free": ("cellplan/IRB140Reach-v1", {}, 50),
    "obstacles": ("cellplan/IRB140ReachObstacles-v1", {"scene": "benchmark", "goal_radius": 0.3}, 100),
    "blocked": ("cellplan/IRB140ReachBlocked-v1",
                {"scene": "benchmark", "goal_radius": 0.6, "blocked_fraction": 0.5, "max_tries": 1000}, 100),
    "shelf": ("cellplan/IRB140ReachShelf-v1",
              {"scene": "random", "family": "shelf", "goal_radius": None, "blocked_fraction": 0.5, "max_tries": 1000},
              100),
}

#: v2, reach from anywhere: v1's task from a random valid start (``start="random"``) to goals anywhere
#: the arm reaches (the flange position of a random valid configuration, ``goal_radius=None``), with the
#: Cartesian action locking a joint at its limit and solving the step with the others
#: (``lock_limits=True``: a clipped step stalls the flange from random starts near the limits).
#: The observation ends with the previous step's refused flag (``observe_refused=True``): a refused step
#: leaves the rest of it unchanged, and a deterministic policy would repeat the refused action forever.
#: The reward is dense (progress, a collision penalty, a success bonus): what PPO learns from.
V2 = {**V1, "reward": "dense", "start": "random", "goal_radius": None, "lock_limits": True, "observe_refused": True,
      "max_tries": 1000}

#: The from-anywhere presets: preset name -> (id, kwargs over V2, episode steps).
ANYWHERE: dict[str, tuple[str, dict, int]] = {
    "anywhere": ("cellplan/IRB140ReachAnywhere-v2", {"scene": "benchmark"}, 100),
    "anywhere-shelf": ("cellplan/IRB140ReachAnywhereShelf-v2", {"scene": "random", "family": "shelf"}, 100),
}

#: Every preset of ``train_policy --preset``: the v1 curriculum, then the v2 from-anywhere tasks;
#: preset name -> (id, complete kwargs, episode steps).
PRESETS: dict[str, tuple[str, dict, int]] = {
    **{name: (env_id, {**V1, **kw}, steps) for name, (env_id, kw, steps) in CURRICULUM.items()},
    **{name: (env_id, {**V2, **kw}, steps) for name, (env_id, kw, steps) in ANYWHERE.items()},
}

#: Registered ids: (entry point, keyword arguments, episode steps).
ENV_IDS: dict[str, tuple[str, dict, int]] = {
    "cellplan/IRB140Reach-v0": ("envs.gym.reach_env:ArmReachEnv", _V0, MAX_EPISODE_STEPS),
    "cellplan/IRB140ReachFlat-v0": ("envs.gym.reach_env:ArmReachFlatEnv", _V0, MAX_EPISODE_STEPS),
    "cellplan/IRB140ReachFlat-v1": ("envs.gym.reach_env:ArmReachFlatEnv", V1, 50),
    **{env_id: ("envs.gym.reach_env:ArmReachEnv", kw, steps) for env_id, kw, steps in PRESETS.values()},
    **{env_id.replace("-v2", "Flat-v2"): ("envs.gym.reach_env:ArmReachFlatEnv", {**V2, **kw}, steps)
       for env_id, kw, steps in ANYWHERE.values()},
}

#: The batched env (``envs.gym.vector_env``) behind ``gym.make_vec(id, num_envs=N,
#: vectorization_mode="vector_entry_point")``, for every id whose scene is fixed.
VECTOR_ENTRY_POINTS: dict[str, str] = {
    env_id: "envs.gym.vector_env:" + ("ArmReachFlatVectorEnv" if entry.endswith("FlatEnv") else "ArmReachVectorEnv")
    for env_id, (entry, kwargs, _) in ENV_IDS.items() if kwargs.get("scene") != "random"
}


def register_envs() -> None:
    """Register the cellplan ids with Gymnasium (idempotent; imports gymnasium)."""
    from gymnasium.envs.registration import register, registry

    for env_id, (entry_point, kwargs, steps) in ENV_IDS.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=entry_point, vector_entry_point=VECTOR_ENTRY_POINTS.get(env_id),
                 max_episode_steps=steps, kwargs=dict(kwargs))


def register_when_gymnasium_loads() -> None:
    """Register the ids now if gymnasium is imported, else as soon as it is (without importing it)."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(finder, _AfterGymnasium) for finder in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds ``gymnasium`` like the normal finders do, with a loader that registers the ids once the
    package has run (its ``__init__`` builds the registry); then steps aside."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


class _RegisteringLoader(importlib.abc.Loader):
    def __init__(self, loader):
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        self._loader.exec_module(module)
        register_envs()
