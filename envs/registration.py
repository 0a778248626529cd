"""Gymnasium ids of cellplan's environments.

``register_envs()`` is called when ``envs`` is imported, and it is the ``gymnasium.envs`` entry point
declared in pyproject. Gymnasium 1.x no longer loads that entry point group by itself (its plugin
system was removed in 1.0), so ``gym.make("cellplan/IRB140Reach-v0")`` needs ``import envs`` first, or
the module-qualified id ``gym.make("envs:cellplan/IRB140Reach-v0")``, which imports ``envs`` itself.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: Steps per episode of the registered ids (TimeLimit): 10 s at the default control period of 0.05 s.
MAX_EPISODE_STEPS = 200

#: Registered ids and their classes.
ENV_IDS = {
    "cellplan/IRB140Reach-v0": "envs.reach:IRB140ReachEnv",
    "cellplan/IRB140ReachFlat-v0": "envs.reach:IRB140ReachFlatEnv",
}


def register_envs() -> None:
    """Register the cellplan ids with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=entry_point,
            max_episode_steps=MAX_EPISODE_STEPS,
        )
