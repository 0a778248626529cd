"""The gym room: the Gymnasium envs. ``arm_env`` (``ArmEnv``: composes a collision checker, a task
from ``tasks/``, the observation encoder of ``observation`` and an action mapping of ``actions``),
``reach_env`` (the reach envs and their documented spaces, built from keywords by ``reach_parts``),
``cells`` (scene sources), ``vector_env`` (the batched env), ``sb3_vec`` (it as an SB3 VecEnv),
``registration`` (the env ids),
``arguments`` (keyword checks), ``render`` (the env's pictures, through the show room).

Imports: the collision and robot rooms, ``scenes``, gymnasium; the show room only for pictures, lazily.
Importing this package registers nothing and loads no gymnasium: ``envs.gym.registration`` does.
"""
