"""The world: one PyBullet DIRECT client holding the robot and a scene, used as the collision checker
for planning and RL, and for the robot's inverse dynamics.

A configuration ``q`` (shape (n,), radians) is *valid* when it lies inside the joint limits (inclusive,
within float32 rounding: each limit is widened by one float32 spacing, 2.4e-7 rad at pi, so that a
float32 copy of a limit is inside; see ``envs.collision.protocol.limit_bounds``) and no link of the robot is in contact with another non-adjacent link or with a scene object at a
distance below ``margin`` (metres, default 0: touching is allowed, penetration is not; measured on
analytic cases this holds to 0.01 mm, and to 0.05 mm between two cylinders, see the README). With
``margin = 0`` PyBullet's contact points decide (fast); with a positive margin its closest points
within the margin do, for every obstacle and every checked pair of links (about 2.6 times slower:
PyBullet's contact generation does not report separated pairs reliably). The base link
stands on the floor by design; any other scene object that intersects the base is refused when the
world is built, because PyBullet never reports contacts between the fixed base and static obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs.collision.bullet.client import pybullet as p
from envs.collision.bullet.bodies import body_key as _body_key
from envs.collision.bullet.bodies import make_bodies
from envs.collision.protocol import MOTION_RESOLUTION, Abilities, bisection_order, limit_bounds, motion_steps
from envs.collision.configs import as_configuration, as_configurations, contact_sentence, limit_violation
from envs.collision.errors import WorldClosedError
from envs.robot import Robot
from scenes import Scene, load as load_scene

__all__ = ["Contact", "World", "bisection_order", "make_bodies"]

GRAVITY = 9.81

#: ``set_scene`` resets the simulation once this many obstacle shapes were created since the last
#: reset (PyBullet never frees the shapes of removed bodies; about 4 kB each, so a few MB at most).
_REBUILD_AFTER_SHAPES = 1000


@dataclass(frozen=True)
class Contact:
    """One contact found at a configuration: the two parts (link or object names) and the signed
    distance (m, negative = penetration)."""

    a: str
    b: str
    distance: float


class World:
    """The robot in a work cell, in its own PyBullet DIRECT client.

    ``robot``: a ``Robot`` or a robot name/path; ``scene``: a ``Scene``, a scene name/path, or None for
    an empty cell (just the floor is *not* added: pass ``scenes.load("table")`` or similar for one).
    ``margin`` (m): configurations closer than this to a collision are invalid.

    ``checks`` counts configurations checked (``is_valid`` calls, including those made by
    ``motion_valid``). Use as a context manager, or call ``close()``; after that every method that
    needs the simulation raises ``WorldClosedError`` (a ``RuntimeError``) saying so. ``abilities``:
    no whole-edge checks, no compiled batches (a batch is a loop of single checks), its own verifier.
    """

    abilities = Abilities(backend="bullet")

    def __init__(self, robot: Robot | str = "irb140", scene: Scene | str | None = None, margin: float = 0.0):
        self.robot = robot if isinstance(robot, Robot) else Robot.load(robot)
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be a non-negative number of metres, got {margin!r}")
        self.margin = float(margin)
        self.checks = 0
        self._cid = p.connect(p.DIRECT)
        self._closed = False
        self._n = self.robot.dof
        self._joints = list(range(self._n))
        self._lower, self._upper = (b.tolist() for b in limit_bounds(self.robot.lower, self.robot.upper))
        self.scene: Scene = Scene("empty", ())
        self._body_names: dict[int, str] = {}
        self._body_keys: dict[int, tuple] = {}
        self._robot_id: int | None = None
        self._shapes_since_rebuild = 0
        self._rebuilds = 0  # simulation resets with a robot reload (see set_scene)
        self.set_scene(scene if scene is not None else Scene("empty", ()))

    # ------------------------------------------------------------------ building
    def set_scene(self, scene: Scene | str) -> None:
        """Replace the cell; the robot is back at q = 0 with its motors off, as after construction.

        The robot is loaded once and kept: only the obstacle bodies are removed and re-created (about
        0.3 ms per body instead of about 15 ms for a reset and URDF reload), and a body whose object is
        identical in the new scene (the floor of random scenes, say) is kept as it is. PyBullet's
        ``removeBody`` keeps the bodies' collision and visual shapes (bullet3 #3319, about 4 kB each), so
        once ``_REBUILD_AFTER_SHAPES`` shapes have been created since the last rebuild the simulation is
        reset and rebuilt from scratch, which frees them: memory stays bounded however many scenes are
        set.

        A scene with an object (other than a floor) that intersects the base is refused with a
        ValueError, and the world keeps the scene it had."""
        self._require_open()
        scene = load_scene(scene) if isinstance(scene, str) else scene
        previous = self.scene
        try:
            self._load_scene(scene)
        except ValueError:
            self._load_scene(previous)  # it was accepted before, so it is again
            raise

    def _load_scene(self, scene: Scene) -> None:
        """``set_scene``'s work: the obstacle bodies of ``scene`` created (or kept), then the base
        checked (ValueError when an object intersects it; the bodies stay until the next call)."""
        cid = self._cid
        needed = sum(len(obj.mesh.parts) if obj.type == "mesh" else 1 for obj in scene.objects)
        reusable: dict[tuple, list[int]] = {}
        old_bodies: list[int] = []
        if self._robot_id is None or self._shapes_since_rebuild + needed > _REBUILD_AFTER_SHAPES:
            self._rebuild()
        else:
            old_bodies = list(self._body_names)
            for body, key in self._body_keys.items():
                reusable.setdefault(key, []).append(body)
            # Back to the state a fresh load gives: q = 0, at rest, motors off, same parameters.
            p.resetJointStatesMultiDof(
                self._robot_id, self._joints, [[0.0]] * self._n, targetVelocities=[[0.0]] * self._n,
                physicsClientId=cid,
            )
            self._motors_off()
            self._set_parameters()
        self._body_names = {}
        self._body_keys = {}
        self._floor_ids: set[int] = set()
        for obj in scene.objects:
            key = _body_key(obj)
            kept = reusable.get(key) if key is not None else None
            if kept:
                bodies = [kept.pop()]
            else:
                bodies = make_bodies(obj, cid)
                self._shapes_since_rebuild += len(bodies)
            for body in bodies:
                self._body_names[body] = obj.name
                if key is not None:
                    self._body_keys[body] = key
                if obj.role == "floor":
                    self._floor_ids.add(body)
        for body in old_bodies:
            if body not in self._body_names:
                p.removeBody(body, physicsClientId=cid)
        self.scene = scene
        self._check_base_clear()

    def _rebuild(self) -> None:
        """Reset the simulation (freeing every shape) and load the robot again."""
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        self._set_parameters()
        # Implicit cylinders: PyBullet otherwise loads a URDF cylinder as a convex hull of points with a
        # 1 mm collision margin, which made the robot's cylinders 1 mm fatter than the file says (and
        # the contract "touching allowed, penetration not" hold only to +-1 mm).
        flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER
        self._robot_id = p.loadURDF(self.robot.urdf_path(), useFixedBase=True, flags=flags, physicsClientId=cid)
        self._link_names = {-1: self.robot.links[0].name}
        for j in range(p.getNumJoints(self._robot_id, physicsClientId=cid)):
            self._link_names[j] = p.getJointInfo(self._robot_id, j, physicsClientId=cid)[12].decode()
        index = {name: j for j, name in self._link_names.items()}
        if self.robot.tree is not None:  # links fixed to the root are part of the base (urdf_reader)
            index.update({name: -1 for name, (body, _) in self.robot.tree.bodies.items() if body == 0 and name not in index})
        # setCollisionFilterPair does not act on self-collision pairs: filter them when reading contacts.
        self._allowed_pairs = {(index[a], index[b]) for a, b in self.robot.allowed_collisions}
        self._allowed_pairs |= {(j, i) for i, j in self._allowed_pairs}
        if self.robot.tree is not None:
            self._load_urdf_robot(index)
        else:
            # The link pairs PyBullet checks for self-collision (not parent and child), less the allowed ones.
            links = range(-1, self._n)
            self._self_pairs = [(a, b) for a in links for b in links if b >= a + 2 and (a, b) not in self._allowed_pairs]
        self._motors_off()
        self._body_names = {}
        self._body_keys = {}
        self._shapes_since_rebuild = 0
        self._rebuilds += 1

    def _load_urdf_robot(self, index: dict[str, int]) -> None:
        """For a robot read from a URDF: the group's joints by name (PyBullet numbers every URDF joint,
        fixed ones too), the joints outside the group set to their held values, the movable joints in
        PyBullet's order (for inverse dynamics) and the checked link pairs (not parent and child)."""
        cid, rid = self._cid, self._robot_id
        info = [p.getJointInfo(rid, j, physicsClientId=cid) for j in range(p.getNumJoints(rid, physicsClientId=cid))]
        by_name = {row[1].decode(): row[0] for row in info}
        self._joints = [by_name[name] for name in self.robot.joint_names]
        for name, value in self.robot.tree.held.items():
            if name in by_name:  # a held joint between links fixed to the root is merged into the base
                p.resetJointState(rid, by_name[name], value, physicsClientId=cid)
        self._dofs = [row[0] for row in info if row[2] != p.JOINT_FIXED]
        self._dof_values = np.array([self.robot.tree.held.get(row[1].decode(), 0.0) for row in info if row[2] != p.JOINT_FIXED])
        self._group_dofs = [self._dofs.index(j) for j in self._joints]
        parent = {row[0]: row[16] for row in info}
        links = [-1] + [row[0] for row in info]
        self._self_pairs = [(a, b) for a in links for b in links
                            if b > a and parent.get(b) != a and parent.get(a) != b and (a, b) not in self._allowed_pairs]

    def _set_parameters(self) -> None:
        """Gravity, and the distance up to which contacts are generated: the margin, plus 1 mm, so
        that far-apart pairs cost nothing."""
        p.setGravity(0, 0, -GRAVITY, physicsClientId=self._cid)
        p.setPhysicsEngineParameter(contactBreakingThreshold=self.margin + 1e-3, physicsClientId=self._cid)

    def _motors_off(self) -> None:
        for j in self._joints:  # no motors: joints are set kinematically or by torque
            p.setJointMotorControl2(self._robot_id, j, p.VELOCITY_CONTROL, force=0, physicsClientId=self._cid)

    def _check_base_clear(self) -> None:
        cid = self._cid
        for body, name in self._body_names.items():
            if body in self._floor_ids:
                continue
            for pt in p.getClosestPoints(self._robot_id, body, self.margin, linkIndexA=-1, physicsClientId=cid):
                if pt[8] < self.margin:
                    raise ValueError(
                        f"scene {self.scene.name!r}: object {name!r} intersects the robot's base "
                        f"(distance {pt[8]:.3f} m); move it away from the base"
                    )

    # ------------------------------------------------------------------ validity
    def is_valid(self, q) -> bool:
        """True when ``q`` ((n,) rad) is inside the joint limits (within float32 rounding, see the
        module docstring) and free of self-collision and of collision with the scene. NaN, a wrong
        length or a non-numeric dtype raise ValueError; a closed world raises WorldClosedError."""
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self._n,):
            values = q.tolist()  # fast path for the common case; the same checks as _as_q
            total = sum(values)
            if total - total != 0:  # NaN or infinity somewhere
                self._as_q(q)
            return self.is_valid_unchecked(values)
        return self.is_valid_unchecked(self._as_q(q).tolist())

    def is_valid_unchecked(self, q) -> bool:
        """``is_valid`` without input checks, for hot loops (OMPL callbacks): ``q`` must be a sequence
        of n finite floats."""
        if self._closed:
            self._require_open()
        self.checks += 1
        for v, lo, hi in zip(q, self._lower, self._upper):
            if v < lo or v > hi:
                return False
        cid = self._cid
        p.resetJointStatesMultiDof(self._robot_id, self._joints, [[v] for v in q], physicsClientId=cid)
        if self.margin > 0:
            return next(self._points_within_margin(), None) is None
        p.performCollisionDetection(physicsClientId=cid)
        robot, allowed = self._robot_id, self._allowed_pairs
        for pt in p.getContactPoints(bodyA=robot, physicsClientId=cid):
            if pt[8] < 0.0 and not (pt[2] == robot and (pt[3], pt[4]) in allowed):
                return False
        return True

    def _points_within_margin(self):
        """PyBullet's closest points (tuples as ``getClosestPoints`` gives them) closer than the margin
        (> 0) between the robot at its current joint values and each obstacle (not the base on the
        floor), then between each checked pair of its links."""
        cid, robot, margin = self._cid, self._robot_id, self.margin
        for body in self._body_names:
            floor = body in self._floor_ids
            for pt in p.getClosestPoints(robot, body, margin, physicsClientId=cid):
                if pt[8] < margin and not (floor and pt[3] == -1):
                    yield pt
        for a, b in self._self_pairs:
            for pt in p.getClosestPoints(robot, robot, margin, linkIndexA=a, linkIndexB=b, physicsClientId=cid):
                if pt[8] < margin:
                    yield pt

    def is_valid_batch(self, Q) -> np.ndarray:
        """Validity of each row of ``Q`` ((m, n) rad) as an (m,) bool array (one ``is_valid`` per row;
        the same input checks, applied to the whole batch first)."""
        rows = as_configurations(Q, self._n)
        return np.fromiter((self.is_valid_unchecked(q) for q in rows.tolist()), dtype=bool, count=len(rows))

    def motion_valid(self, q0, q1, resolution: float = MOTION_RESOLUTION) -> bool:
        """Whether the straight joint-space segment q0 -> q1 is valid, checked at configurations at most
        ``resolution`` rad apart on every joint (both ends included)."""
        a, b = self._as_q(q0), self._as_q(q1)
        steps = motion_steps(a, b, resolution)
        for t in bisection_order(steps):
            if not self.is_valid_unchecked((a + (b - a) * (t / steps)).tolist()):
                return False
        return True

    def contacts(self, q) -> list[Contact]:
        """The contacts at ``q`` closer than the margin: which link touches which link or object."""
        self._require_open()
        q = self._as_q(q)
        cid = self._cid
        p.resetJointStatesMultiDof(self._robot_id, self._joints, [[v] for v in q], physicsClientId=cid)
        if self.margin > 0:
            points = list(self._points_within_margin())
        else:
            p.performCollisionDetection(physicsClientId=cid)
            points = p.getContactPoints(bodyA=self._robot_id, physicsClientId=cid)
        out = []
        for pt in points:
            if pt[2] == self._robot_id and (pt[3], pt[4]) in self._allowed_pairs:
                continue
            if pt[8] < self.margin:
                a = self._link_names[pt[3]]
                b = self._link_names[pt[4]] if pt[2] == self._robot_id else self._body_names.get(pt[2], str(pt[2]))
                out.append(Contact(a, b, float(pt[8])))
        return out

    def why_invalid(self, q) -> str | None:
        """One sentence saying why ``q`` is invalid (the joint outside its limit, or the colliding
        pair), or None when it is valid."""
        self._require_open()
        q = self._as_q(q)
        outside = limit_violation(q, self.robot, self._lower, self._upper)
        if outside is not None:
            return outside
        found = self.contacts(q)
        if not found:
            return None
        worst = min(found, key=lambda c: c.distance)
        kind = "self-collision" if worst.b in self._link_names.values() else "collision"
        return contact_sentence(kind, worst.a, worst.b, worst.distance, self.margin)

    def clearance(self, q, max_distance: float = 1.0) -> float:
        """Smallest distance (m) between the robot's moving links and the scene at ``q`` (negative when
        penetrating); ``max_distance`` when nothing is closer than that. The base against the floor is
        not counted. ``max_distance`` (m) must be a positive number (ValueError otherwise)."""
        self._require_open()
        q = self._as_q(q)
        if not (isinstance(max_distance, (int, float, np.floating)) and math.isfinite(max_distance)
                and max_distance > 0):
            raise ValueError(f"max_distance must be a positive number of metres, got {max_distance!r}")
        best = float(max_distance)
        cid = self._cid
        p.resetJointStatesMultiDof(self._robot_id, self._joints, [[v] for v in q], physicsClientId=cid)
        for body in self._body_names:
            for pt in p.getClosestPoints(self._robot_id, body, max_distance, physicsClientId=cid):
                if pt[3] == -1 and body in self._floor_ids:
                    continue
                best = min(best, pt[8])
        return best

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques (N m) for positions q (rad), velocities qd (rad/s) and accelerations qdd
        (rad/s^2), with gravity 9.81 m/s^2 along -z, from the robot's URDF inertials. Each argument is
        (n,) or (N, n); the result has the same shape."""
        self._require_open()
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        if not (q.shape == qd.shape == qdd.shape) or q.shape[-1] != self._n or q.ndim > 2:
            raise ValueError(f"q, qd, qdd must all be ({self._n},) or (N, {self._n}); got {q.shape}, {qd.shape}, {qdd.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
            raise ValueError("q, qd, qdd must be finite (found NaN or infinity)")
        rows = q.reshape(-1, self._n), qd.reshape(-1, self._n), qdd.reshape(-1, self._n)
        out = np.empty((rows[0].shape[0], self._n))
        rid, cid = self._robot_id, self._cid
        if self.robot.tree is not None:  # every movable joint, the held ones at rest at their values
            group = self._group_dofs
            full = [self._dof_values.copy(), np.zeros(len(self._dofs)), np.zeros(len(self._dofs))]
            for k in range(out.shape[0]):
                for f, r in zip(full, rows):
                    f[group] = r[k]
                out[k] = np.asarray(p.calculateInverseDynamics(
                    rid, full[0].tolist(), full[1].tolist(), full[2].tolist(), physicsClientId=cid))[group]
            return out.reshape(q.shape)
        for k in range(out.shape[0]):
            out[k] = p.calculateInverseDynamics(
                rid, rows[0][k].tolist(), rows[1][k].tolist(), rows[2][k].tolist(), physicsClientId=cid
            )
        return out.reshape(q.shape)

    # ------------------------------------------------------------------ motors (the env's dynamic mode)
    def start_motors(self, q) -> None:
        """Put the arm at rest at ``q`` ((n,) rad) with position control holding it there (motor
        targets reset too, bullet3 #3242). ``set_scene`` turns the motors off again."""
        self._require_open()
        q = self._as_q(q)
        p.resetJointStatesMultiDof(
            self._robot_id, self._joints, [[v] for v in q], targetVelocities=[[0.0]] * self._n,
            physicsClientId=self._cid,
        )
        self._motor_targets(q)

    def drive(self, q, qd, target, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Simulate ``steps`` steps of 1/240 s (gravity on) from positions ``q`` (rad) and velocities
        ``qd`` (rad/s) with position control driving the joints toward ``target`` (rad) at the robot's
        ``max_torque`` and ``max_velocity``; returns the positions and velocities reached, (n,) each.
        The state is set from ``q``, ``qd`` first (validity checks in between leave the arm at rest
        elsewhere). Checks nothing: ask ``is_valid`` of the result."""
        self._require_open()
        q, qd, target = self._as_q(q), np.asarray(qd, dtype=float), self._as_q(target)
        cid, rid = self._cid, self._robot_id
        p.resetJointStatesMultiDof(
            rid, self._joints, [[v] for v in q], targetVelocities=[[v] for v in qd], physicsClientId=cid
        )
        self._motor_targets(target)
        for _ in range(int(steps)):
            p.stepSimulation(physicsClientId=cid)
        states = p.getJointStates(rid, self._joints, physicsClientId=cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _motor_targets(self, target: np.ndarray) -> None:
        robot = self.robot
        for k, j in enumerate(self._joints):
            p.setJointMotorControl2(
                self._robot_id, j, p.POSITION_CONTROL, targetPosition=float(target[k]), targetVelocity=0.0,
                force=float(robot.max_torque[k]), maxVelocity=float(robot.max_velocity[k]),
                physicsClientId=self._cid,
            )

    # ------------------------------------------------------------------ state and life cycle
    @property
    def rebuilds(self) -> int:
        """How many times the simulation was reset and the robot reloaded (see ``set_scene``)."""
        return self._rebuilds

    @property
    def client(self) -> int:
        """The PyBullet client id (for rendering and custom queries)."""
        self._require_open()
        return self._cid

    @property
    def robot_id(self) -> int:
        """The robot's body id in the client."""
        return self._robot_id

    def set_configuration(self, q) -> None:
        """Place the robot at ``q`` (for rendering); does not count as a check."""
        self._require_open()
        q = self._as_q(q)
        p.resetJointStatesMultiDof(self._robot_id, self._joints, [[v] for v in q], physicsClientId=self._cid)

    def _as_q(self, q) -> np.ndarray:
        return as_configuration(q, self._n)

    @property
    def closed(self) -> bool:
        """Whether ``close()`` was called."""
        return self._closed

    def _require_open(self) -> None:
        if self._closed:
            raise WorldClosedError(
                f"this World (robot {self.robot.name!r}, scene {self.scene.name!r}) is closed: it was closed by "
                "close() or at the end of its with block; build a new World to go on"
            )

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent). Files in cellplan's temporary folder (URDFs,
        unit meshes) stay until the process exits: other open worlds may still load them."""
        self._closed = True
        if self._cid is not None and self._cid >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:
                pass
            self._cid = -1

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    def __getstate__(self):
        raise TypeError("a World owns a PyBullet client and cannot be pickled; build one per process")
