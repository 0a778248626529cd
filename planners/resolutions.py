"""The planners' two step sizes, each named once (radians).

``PLANNING_RESOLUTION``: OMPL's motion-check step while planning and simplifying, the longest
Euclidean joint-space distance between two checked states of an edge (so no joint moves more than
this); for the IRB140 (space extent 18.31 rad) 0.0027 of the extent, where OMPL's default is 0.01
(0.18 rad). ``VERIFY_RESOLUTION``: the per-joint step of the dense re-check of every returned path,
spline and sampled trajectory: 0.2 degrees. Neither is the collision checkers' own default step of
``motion_valid`` (``envs.collision.protocol.MOTION_RESOLUTION``, 0.01 rad per joint).
"""

import math

#: OMPL's motion-check step (rad of Euclidean joint-space distance).
PLANNING_RESOLUTION = 0.05

#: Per-joint step (rad) of the dense re-check of returned paths: 0.2 degrees.
VERIFY_RESOLUTION = math.radians(0.2)

__all__ = ["PLANNING_RESOLUTION", "VERIFY_RESOLUTION"]
