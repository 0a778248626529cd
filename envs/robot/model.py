"""The robot model: a serial arm described by a TOML file (standard DH table, limits, inertials,
collision shapes), with forward kinematics and the Jacobian compiled (``envs.robot.kernels``, numba). The file is read by ``envs.robot.robot_file``, the URDF
for PyBullet written by ``envs.robot.urdf``, the analytic IK is ``envs.robot.kinematics``.

A robot read from a URDF (``envs.robot.urdf_reader``) has no DH table (``d``, ``a``, ``alpha``,
``offset`` are NaN) but a per-joint transform chain (``tree``, a ``parts.UrdfTree``): body ``i + 1``
(link ``i + 1`` of ``links``: the group joint's child link and every link rigidly fixed to it) sits at
body ``i`` times the joint's fixed origin times its motion (a turn about, or a slide along, its axis).
Its collision shapes and inertials are in its body frames; ``fk`` is the pose of the group's tip link.
The DH robots' arithmetic is untouched by this (their FK stays bit for bit what it was).

Frames (all metres, 4x4 homogeneous transforms):

* DH frame ``i`` (i = 0..n) follows the standard convention
  ``T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; DH frame 0 is the base, DH frame n the
  flange (ABB's ``tool0`` for the IRB140 files shipped here).
* URDF link frame ``i`` (link ``i`` moves with joint ``i``) is DH frame ``i-1`` rotated by
  ``q_i + offset_i`` about its z axis, so that each URDF joint turns about its own z axis. The flange is
  a fixed child link ``tool0`` of the last link.

Collision shapes and inertials are declared in the file in the base frame with the robot at q = 0 and
are transformed into URDF link frames here.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from envs.robot.parts import MESH, SHAPE_TYPES, CollisionShape, Link, UrdfTree  # noqa: F401 (re-exported)
from envs.robot.transforms import dh, rotz

#: Named frames beyond the links, as functions of the number of joints n giving the index in the
#: stack of links 0..n, flange (n + 1), wrist (n + 2); "shoulder" is link 2.
_NAMED_FRAMES = {
    "tool0": lambda n: n + 1,
    "flange": lambda n: n + 1,
    "wrist": lambda n: n + 2,
    "shoulder": lambda n: 2,
}


@dataclass(frozen=True)
class Robot:
    """A serial arm with revolute joints, loaded from a TOML description (see ``envs/robot/data/``).

    Arrays of shape (n,) hold one value per joint, in SI units (rad, rad/s, rad/s^2, N m).
    """

    name: str
    description: str
    source: str
    joint_names: tuple[str, ...]
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_torque: np.ndarray
    links: tuple[Link, ...]
    allowed_collisions: tuple[tuple[str, str], ...]
    payload: float = 0.0
    tree: UrdfTree | None = None
    _urdf_cache: dict = field(default_factory=dict, repr=False, compare=False)
    _dynamics_cache: dict = field(default_factory=dict, repr=False, compare=False)
    _kinematics_cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name_or_path: str | os.PathLike = "irb140", srdf: str | os.PathLike | None = None, group=None,
             hold: dict | None = None, max_acceleration=None) -> "Robot":
        """Load a robot by name (a file shipped in ``envs/robot/data/``, e.g. ``"irb140"``,
        ``"irb140-thesis"``, ``"panda"``), from a path to a TOML file, or from a URDF (``.urdf``) with
        an optional SRDF: ``group`` an SRDF group name or a list of joint names, ``hold`` values for
        the movable joints outside the group, ``max_acceleration`` one per group joint (see
        ``envs.robot.urdf_reader``; for a shipped URDF robot they override its ``robot.toml``).

        Raises ``RobotFileError`` (a ``ValueError``) naming the file and key for a malformed file, and
        ``FileNotFoundError`` listing the shipped names for an unknown one.
        """
        from envs.robot.robot_file import read_robot_file
        from envs.robot.urdf_reader import is_urdf_source, read_shipped, read_urdf_robot, shipped_folder

        extra = dict(srdf=srdf, group=group, hold=hold, max_acceleration=max_acceleration)
        if is_urdf_source(name_or_path):
            text = os.fspath(name_or_path)
            if shipped_folder(text) is not None and not text.lower().endswith(".urdf"):
                return cls(**read_shipped(text, **extra))
            return cls(**read_urdf_robot(name_or_path, **extra))
        given = [k for k, v in extra.items() if v is not None]
        if given:
            raise ValueError(f"{', '.join(given)} apply to URDF robots only; {os.fspath(name_or_path)!r} is a TOML robot")
        return cls(**read_robot_file(name_or_path))

    @staticmethod
    def names() -> list[str]:
        """Names of the robots shipped with cellplan (TOML files and URDF folders)."""
        from envs.robot.robot_file import shipped_names
        from envs.robot.urdf_reader import shipped_urdf_names

        return sorted(shipped_names() + shipped_urdf_names())

    # ------------------------------------------------------------------ kinematics
    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def home(self) -> np.ndarray:
        """The home configuration, shape (n,): q = 0 (rad) for a DH robot; for a URDF robot the SRDF
        group's first group state, else each joint's 0 moved into its limits."""
        if self.tree is not None:
            return self.tree.home.copy()
        return np.zeros(self.dof)

    def dh_frames(self, q: np.ndarray) -> np.ndarray:
        """DH frames 0..n in the base frame for configuration(s) ``q`` of shape (..., n).

        Returns (..., n + 1, 4, 4); element 0 is the identity (base), element n the flange. Compiled
        (``envs.robot.kernels.chain_batch``). A URDF robot has no DH frames (ValueError): use
        ``link_frames`` or ``frames``.
        """
        from envs.robot import kernels

        if self.tree is not None:
            raise ValueError(f"robot {self.name!r} comes from a URDF and has no DH frames; use link_frames or frames")
        q = self._check_q(q)
        batch = q.shape[:-1]
        rows = np.ascontiguousarray(q.reshape(-1, self.dof))
        frames = np.empty((rows.shape[0], self.dof + 1, 4, 4))
        kernels.chain_batch(rows, self.dh_table, frames)
        return frames.reshape(batch + (self.dof + 1, 4, 4))

    @property
    def dh_table(self) -> np.ndarray:
        """The DH table as the compiled kinematics take it ((n, 5): d, a, cos alpha, sin alpha, offset;
        see ``envs.robot.kernels``), built once."""
        table = self._kinematics_cache.get("dh")
        if table is None:
            from envs.robot.kernels import dh_table

            table = self._kinematics_cache.setdefault("dh", dh_table(self.d, self.a, self.alpha, self.offset))
        return table

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Flange pose(s) in the base frame: (..., n) -> (..., 4, 4), metres (a URDF robot: the
        group's tip link)."""
        if self.tree is not None:
            return self.frames(q, ("tool0",))[..., 0, :, :]
        return self.dh_frames(q)[..., -1, :, :]

    def _chain_frames(self, q: np.ndarray) -> np.ndarray:
        """Body frames 0..n of a URDF robot: (..., n) -> (..., n + 1, 4, 4)."""
        q = self._check_q(q)
        batch = q.shape[:-1]
        out = np.empty(batch + (self.dof + 1, 4, 4))
        out[..., 0, :, :] = np.eye(4)
        for i, joint in enumerate(self.tree.joints):
            motion = np.broadcast_to(np.eye(4), batch + (4, 4)).copy()
            value = q[..., i]
            if joint.kind == "prismatic":
                motion[..., :3, 3] = value[..., None] * joint.axis
            else:
                x, y, z = joint.axis
                K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
                c, s = np.cos(value)[..., None, None], np.sin(value)[..., None, None]
                motion[..., :3, :3] = np.eye(3) + s * K + (1.0 - c) * (K @ K)
            out[..., i + 1, :, :] = out[..., i, :, :] @ joint.origin @ motion
        return out

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        """URDF link frames of links 0..n (0 = base) in the base frame: (..., n) -> (..., n + 1, 4, 4).

        Link i's frame is DH frame i-1 turned by q_i + offset_i about its z axis; collision shapes
        and inertials are expressed in these frames. For a URDF robot: its body frames (see the module
        docstring).
        """
        if self.tree is not None:
            return self._chain_frames(q)
        q = self._check_q(q)
        dh = self.dh_frames(q)
        out = np.empty_like(dh)
        out[..., 0, :, :] = dh[..., 0, :, :]
        for i in range(self.dof):
            out[..., i + 1, :, :] = dh[..., i, :, :] @ rotz(q[..., i] + self.offset[i])
        return out

    # ------------------------------------------------------------------ named frames
    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names ``frames`` knows: every link name (its URDF link frame), ``"tool0"`` (alias
        ``"flange"``, DH frame n), ``"wrist"`` (DH frame n - 2: for a spherical wrist its origin is the
        wrist centre, where the last three joint axes meet) and ``"shoulder"`` (link 2's frame: its origin
        lies on joint 2's axis, the centre of an industrial arm's reach). A URDF robot: every URDF link
        name, ``"tool0"``/``"flange"`` (the group's tip link, unless the URDF has links of those names),
        ``"wrist"`` (body n - 2's frame) and ``"shoulder"`` (body 2's)."""
        if self.tree is not None:
            return tuple(self.tree.bodies) + tuple(_NAMED_FRAMES)
        return tuple(link.name for link in self.links) + tuple(_NAMED_FRAMES)

    def _tree_frame(self, name: str) -> tuple[int, np.ndarray]:
        """(body index, 4x4 pose in that body's frame) of a named frame of a URDF robot."""
        tree = self.tree
        if name in tree.bodies:
            return tree.bodies[name]
        if name in ("tool0", "flange"):
            return tree.bodies[tree.tip]
        if name == "wrist":
            return max(self.dof - 2, 0), np.eye(4)
        if name == "shoulder":
            return min(2, self.dof), np.eye(4)
        raise ValueError(f"robot {self.name!r} has no frame {name!r}; frames: {', '.join(self.frame_names)}")

    def frame_index(self, name: str) -> int:
        """Index of the named frame in the stack ``link_frames`` returns with the flange and wrist
        appended (links 0..n, then n + 1 = tool0, n + 2 = wrist); ``ValueError`` naming the known
        names for an unknown one."""
        for i, link in enumerate(self.links):
            if link.name == name:
                return i
        if name in _NAMED_FRAMES:
            return _NAMED_FRAMES[name](self.dof)
        raise ValueError(f"robot {self.name!r} has no frame {name!r}; frames: {', '.join(self.frame_names)}")

    def frames(self, q: np.ndarray, names) -> np.ndarray:
        """The named frames (see ``frame_names``) in the base frame for configuration(s) ``q`` of shape
        (..., n): (..., k, 4, 4) for k names, metres."""
        if self.tree is not None:
            where = [self._tree_frame(name) for name in names]
            bodies = self._chain_frames(q)
            return np.stack([bodies[..., b, :, :] @ T for b, T in where], axis=-3)
        index = [self.frame_index(name) for name in names]
        q = self._check_q(q)
        dh_frames = self.dh_frames(q)
        n = self.dof
        out = np.empty(q.shape[:-1] + (len(index), 4, 4))
        for k, i in enumerate(index):
            if i == n + 1:
                out[..., k, :, :] = dh_frames[..., n, :, :]
            elif i == n + 2:
                out[..., k, :, :] = dh_frames[..., n - 2, :, :]
            elif i == 0:
                out[..., k, :, :] = dh_frames[..., 0, :, :]
            else:
                out[..., k, :, :] = dh_frames[..., i - 1, :, :] @ rotz(q[..., i - 1] + self.offset[i - 1])
        return out

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The geometric Jacobian of the flange (tool0) at one configuration ``q`` ((n,) rad): (6, n),
        rows 0-2 the flange origin's linear velocity (m/s) and rows 3-5 the angular velocity (rad/s) in
        the base frame per unit joint speed (rad/s). Compiled (``envs.robot.kernels.jacobian``)."""
        from envs.robot import kernels

        q = self._check_q(q)
        if q.ndim != 1:
            raise ValueError(f"jacobian takes one configuration of {self.dof} values, got shape {q.shape}")
        if self.tree is not None:
            return self._chain_jacobian(q)
        out = np.empty((6, self.dof))
        kernels.jacobian(np.ascontiguousarray(q), self.dh_table, out)
        return out

    def _chain_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``jacobian`` of a URDF robot: joint i's axis through its joint frame (body i times its origin)."""
        bodies = self._chain_frames(q)
        tip = self.fk(q)[:3, 3]
        out = np.zeros((6, self.dof))
        for i, joint in enumerate(self.tree.joints):
            frame = bodies[i] @ joint.origin
            axis = frame[:3, :3] @ joint.axis
            if joint.kind == "prismatic":
                out[:3, i] = axis
            else:
                out[:3, i] = np.cross(axis, tip - frame[:3, 3])
                out[3:, i] = axis
        return out

    def keep_out_boxes(self, margin: float = 0.05) -> tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]:
        """Axis-aligned boxes (lower, upper) in metres, one per link with collision shapes: the exact
        bounding box of the link's shapes with the robot at home (q = 0), grown by ``margin`` (m) on
        every side. ``scenes.random_scene(..., keep_out=robot.keep_out_boxes())`` keeps randomised
        objects away from the arm's base and home pose."""
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
            raise ValueError(f"keep-out margin must be a non-negative number of metres, got {margin!r}")
        frames = self.link_frames(self.home)
        boxes = []
        for frame, link in zip(frames, self.links):
            if not link.shapes:
                continue
            lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
            for shape in link.shapes:
                centre, half = _shape_half_extents(frame @ shape.pose, shape)
                lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
            boxes.append((tuple(float(v) for v in lo - margin), tuple(float(v) for v in hi + margin)))
        return tuple(boxes)

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        """Whether each configuration of (..., n) lies inside the joint limits (inclusive)."""
        q = self._check_q(q)
        return np.all((q >= self.lower) & (q <= self.upper), axis=-1)

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        arr = np.asarray(q)
        if arr.dtype.kind not in "fiu":
            raise ValueError(f"joint vector must be numeric, got dtype {arr.dtype}")
        arr = arr.astype(float)
        if arr.ndim == 0 or arr.shape[-1] != self.dof:
            raise ValueError(f"joint vector must have {self.dof} values (last axis), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"joint vector contains NaN or infinity: {arr}")
        return arr

    def with_payload(self, mass: float, offset: tuple[float, float, float] = (0.0, 0.0, 0.08)) -> "Robot":
        """A copy of this robot carrying a point mass ``mass`` (kg) at ``offset`` (m) in the flange
        frame (default 0.08 m out along the tool axis: the farthest ABB's load diagram allows the
        IRB 140's 6 kg, ``planners.thesis.PAYLOAD_OFFSET``), merged into the last link's inertial with
        the parallel-axis theorem. ``mass = 0`` returns the robot unchanged."""
        if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload mass must be a non-negative number of kg, got {mass!r}")
        try:
            offset_m = np.asarray(offset, dtype=float)
        except (TypeError, ValueError):
            offset_m = np.full(1, np.nan)
        if offset_m.shape != (3,) or not np.all(np.isfinite(offset_m)) or np.max(np.abs(offset_m)) > 10.0:
            raise ValueError(f"payload offset must be three finite numbers of m (within 10 m of the flange), got {offset!r}")
        if mass == 0:
            return self
        if self.tree is not None:
            raise ValueError(f"robot {self.name!r} comes from a URDF: add a payload to its URDF instead")
        last = self.dof - 1
        flange_in_link = dh(0.0, self.d[last], self.a[last], self.alpha[last])
        point = (flange_in_link @ np.array([*offset_m, 1.0]))[:3]
        link = self.links[-1]
        total = link.mass + mass
        com = (link.mass * link.com + mass * point) / total

        def shifted(inertia: np.ndarray, m: float, r: np.ndarray) -> np.ndarray:
            return inertia + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))

        inertia = shifted(link.inertia, link.mass, link.com - com) + shifted(np.zeros((3, 3)), mass, point - com)
        links = self.links[:-1] + (Link(link.name, total, com, inertia, link.shapes),)
        return Robot(
            name=f"{self.name}+{mass:g}kg", description=f"{self.description} Carrying {mass:g} kg.",
            source=self.source, joint_names=self.joint_names, d=self.d, a=self.a, alpha=self.alpha,
            offset=self.offset, lower=self.lower, upper=self.upper, max_velocity=self.max_velocity,
            max_acceleration=self.max_acceleration, max_torque=self.max_torque, links=links,
            allowed_collisions=self.allowed_collisions, payload=self.payload,
        )

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (N m) for (N, n) or (n,) positions (rad), velocities (rad/s), accelerations
        (rad/s^2), gravity 9.81 m/s^2 along -z: compiled recursive Newton-Euler on this file's DH table
        and inertials, payload included (see ``envs/robot/dynamics.py``); no PyBullet."""
        if self.tree is not None:
            from envs.robot.urdf_dynamics import inverse_dynamics as urdf_inverse_dynamics

            return urdf_inverse_dynamics(self, q, qd, qdd)
        from envs.robot import dynamics

        params = self._dynamics_cache.get("params") or self._dynamics_cache.setdefault("params", dynamics.parameters(self))
        return dynamics.inverse_dynamics(params, q, qd, qdd)

    # ------------------------------------------------------------------ URDF
    def urdf(self) -> str:
        """A URDF of this robot (links with inertials and collision/visual primitives, revolute joints
        with the file's limits, a fixed ``tool0`` flange link). A URDF robot: its own URDF with every
        mesh path made absolute."""
        if self.tree is not None:
            return self.tree.text
        from envs.robot.urdf import urdf_text

        return urdf_text(self)

    def urdf_path(self) -> str:
        """Path of a URDF file of this robot, written once per process into cellplan's temporary folder
        (removed when the process exits)."""
        from envs.robot.urdf import urdf_file

        path = self._urdf_cache.get("path")
        if path is None or not os.path.exists(path):
            path = urdf_file(self)
            self._urdf_cache["path"] = path
        return path


def _shape_half_extents(pose: np.ndarray, shape: CollisionShape) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and half extents (3,) of the exact axis-aligned bounding box of ``shape`` placed at
    ``pose`` (4x4, base frame), metres."""
    rot, centre = pose[:3, :3], pose[:3, 3]
    if shape.kind == "box":
        return centre, np.abs(rot) @ (np.asarray(shape.dims, dtype=float) / 2.0)
    if shape.kind == "sphere":
        return centre, np.full(3, float(shape.dims[0]))
    if shape.kind == MESH:
        points = shape.vertices @ rot.T + centre
        lo, hi = points.min(axis=0), points.max(axis=0)
        return (lo + hi) / 2.0, (hi - lo) / 2.0
    radius, length = float(shape.dims[0]), float(shape.dims[1])
    axis = rot[:, 2]
    if shape.kind == "capsule":
        return centre, np.abs(axis) * length / 2.0 + radius
    # A cylinder: its end discs reach radius * sqrt(1 - a_k^2) out along each coordinate axis k.
    return centre, np.abs(axis) * length / 2.0 + radius * np.sqrt(np.maximum(0.0, 1.0 - axis * axis))
