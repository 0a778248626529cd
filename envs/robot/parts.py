"""The parts a robot model is made of, as plain data: collision primitives and links (no kinematics).
``envs.robot.model.Robot`` holds them; the robot-file reader and the URDF writer build and read them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The primitive kinds a robot file may declare.
SHAPE_TYPES = ("box", "capsule", "cylinder", "sphere")

#: The kind of a mesh collision shape read from a URDF (checked as the convex hull of its vertices).
MESH = "mesh"


@dataclass(frozen=True)
class CollisionShape:
    """One collision primitive of a link, in that link's URDF frame.

    ``kind`` is one of box, capsule, cylinder, sphere, or ``MESH`` (from a URDF). ``pose`` (4x4) places
    the primitive's centre (capsules and cylinders along their local z axis). ``dims``: box full
    extents (3,), capsule and cylinder (radius, length of the axis segment), sphere (radius,), mesh
    its scale (3,). Metres. A mesh also has ``mesh`` (the file's absolute path) and ``vertices``
    ((V, 3) m, scaled, in the shape's frame: the vertices of the mesh's convex hull, the solid both
    backends check). ``link`` names the URDF link the shape belongs to when a URDF robot merges links
    rigidly fixed together into one moving body ("" for TOML robots: the shape's own link).
    """

    kind: str
    pose: np.ndarray
    dims: tuple[float, ...]
    mesh: str = ""
    vertices: np.ndarray | None = None
    link: str = ""


@dataclass(frozen=True)
class ChainJoint:
    """One moving joint of a URDF robot's planning group: the body it moves (``index`` + 1) sits at
    ``origin`` (4x4, the joint frame at q = 0 in the frame of body ``index``) times the joint's motion,
    a turn by q rad about ``axis`` (unit (3,), joint frame) for ``kind`` "revolute" (and "continuous"),
    a slide by q m along it for "prismatic"."""

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class Link:
    """One rigid link: name, inertial (mass kg, centre of mass (3,) m and inertia (3, 3) kg m^2 about
    the centre of mass, both in the URDF link frame) and collision shapes."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    shapes: tuple[CollisionShape, ...]


@dataclass(frozen=True)
class UrdfTree:
    """What a robot read from a URDF keeps beside its moving bodies (``envs.robot.urdf_reader``).

    ``joints``: the planning group's joints in chain order (n,); ``bodies``: URDF link name ->
    (index of the moving body it is rigidly part of, 0 = the root's, and its 4x4 pose in that body's
    frame); ``parents``: URDF link -> its parent link (the root has none); ``tip``: the link whose
    pose ``Robot.fk`` returns (the group's tip); ``held``: the URDF's movable joints outside the group
    and the values (rad or m) they are held at; ``group``: the planning group's name; ``home``: the
    home configuration ((n,) rad or m); ``text``: the URDF with every mesh path made absolute, for
    PyBullet."""

    joints: tuple[ChainJoint, ...]
    bodies: dict
    parents: dict
    tip: str
    held: dict
    group: str
    home: np.ndarray
    text: str
