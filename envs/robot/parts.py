"""The parts a robot model is made of, as plain data: collision primitives and links (no kinematics).
``envs.robot.model.Robot`` holds them; the robot-file reader and the URDF writer build and read them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The primitive kinds a robot file may declare.
SHAPE_TYPES = ("box", "capsule", "cylinder", "sphere")


@dataclass(frozen=True)
class CollisionShape:
    """One collision primitive of a link, in that link's URDF frame.

    ``kind`` is one of box, capsule, cylinder, sphere. ``pose`` (4x4) places the primitive's centre
    (capsules and cylinders along their local z axis). ``dims``: box full extents (3,), capsule and
    cylinder (radius, length of the axis segment), sphere (radius,). Metres.
    """

    kind: str
    pose: np.ndarray
    dims: tuple[float, ...]


@dataclass(frozen=True)
class Link:
    """One rigid link: name, inertial (mass kg, centre of mass (3,) m and inertia (3, 3) kg m^2 about
    the centre of mass, both in the URDF link frame) and collision shapes."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    shapes: tuple[CollisionShape, ...]
