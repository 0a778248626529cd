"""``FastChecker``: the compiled collision-checker backend (numba), answering the same question as the
PyBullet ``envs.World`` from the same robot and scene files, without PyBullet.

Validity is World's: ``q`` inside the joint limits (inclusive, compared as ``envs.collision.protocol.limit_bounds``
says), no robot link closer than ``margin`` (m, default 0: touching is allowed) to a scene object or to
a link it is checked against (not its parent or child, not a pair of the robot file's
``allowed_collisions``). The solids are the files' own, exactly (``envs.collision.fast.geometry``): the
robot's capsules, spheres, boxes and cylinders and the scene's boxes, cylinders, spheres and convex
mesh parts (their hulls), with sharp edges, rims and corners and no margin added (a URDF robot's mesh
links are their convex hulls too, which fills a concave link in, as PyBullet does for a moving body), compared by exact
distances (closed form for capsule-capsule and capsule-box, GJK otherwise). A pair GJK cannot
separate to within 1e-7 m counts as colliding, so no configuration is called valid where two shapes
overlap. PyBullet rounds box and cylinder edges by 1 mm and sweeps meshes 1 mm outward, so the two
backends differ there (the README's contract section). As in World, the fixed base never meets the
scene, and a scene that intersects the base is refused when it is set.

Every answer is a function of ``q`` and the scene alone. The planners' callbacks (``state_callbacks``)
remember, per pair of solids, the direction that last separated them, but only to try it first: a
pair is passed over only when that direction proves it apart, or called colliding only when the hull
vertex deepest along it proves it, in both cases by GJK's tolerance (1e-7 m) beyond the decision, so
their verdicts are ``is_valid``'s whatever came before. The first use in a fresh checkout compiles the
kernels (about 20 s, see the README); later processes load them from numba's on-disk cache in well
under a second.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from envs.collision.protocol import MOTION_RESOLUTION, Abilities, motion_steps
from envs.collision.configs import as_configuration, as_configurations, contact_sentence, limit_violation
from envs.collision.fast import kernels, paths, sweep
from envs.collision.fast.gjk import HULL, collides, gjk
from envs.collision.fast.geometry import (CHAIN_REVOLUTE, KIND_MESH, RobotGeometry, SceneGeometry, penetration_estimate,
                                          robot_geometry, scene_geometry)
from envs.robot import Robot
from scenes import Scene, load as load_scene

#: Batches at least this long go to the multi-threaded kernel when ``threads`` > 1.
PARALLEL_ROWS = 20000

#: An object this close (m) to the base, or closer than ``margin`` by at most this much, counts as
#: touching it (allowed, as in World): GJK's tolerance is 1e-7 m.
BASE_TOUCH_TOL = 1e-6


def joint_reach(g: RobotGeometry) -> np.ndarray | None:
    """``reach`` (n, S) of ``sweep.motion_rates``: ``reach[j, s]`` (m) bounds the distance from joint
    j's axis to any point of shape s for every configuration, for the joints that move it (0 for the
    others): the origin of link frame j + 1 lies on joint j's axis, and the path from it along the
    frame origins of the links up to the shape's link, to the shape's centre and out to its bounding
    sphere is a chain of configuration-independent lengths when every joint turns (their distances
    are measured once at q = 0). None for a robot with a prismatic joint (its lengths change with q):
    its motions are then checked state by state."""
    n = g.lower.shape[0]
    if g.dh.shape[1] != 5 and np.any(g.dh[:, 15] != CHAIN_REVOLUTE):
        return None
    L = np.empty((n + 1, 3, 4))
    kernels.link_frames(np.zeros(n), g.dh, L)
    hop = np.zeros(n + 1)  # hop[i]: |origin of frame i + 1 - origin of frame i|, i >= 1
    hop[1:n] = np.linalg.norm(L[2:, :, 3] - L[1:n, :, 3], axis=1)
    reach = np.zeros((n, len(g.link)))
    for s, k in enumerate(g.link):
        tail = float(np.linalg.norm(g.local[s, :, 3])) + float(g.bound[s])
        for j in range(k):
            reach[j, s] = hop[j + 1:k].sum() + tail
    return np.ascontiguousarray(reach)


class FastChecker:
    """The robot in a work cell, checked by compiled kernels (the ``"fast"`` backend).

    ``robot``: a ``Robot`` or a robot name/path; ``scene``: a ``Scene``, a scene name/path, or None for
    an empty cell; ``margin`` (m) as in ``World``; ``threads``: numba threads for large batches
    (default 1, see ``is_valid_batch``). ``checks`` counts configurations checked (single
    calls, batch rows, and the states ``motion_valid`` and ``motions_valid`` looked at, not those
    ``motions_valid`` proved valid without checking). ``abilities`` declares whole-edge
    checks (``edge_valid``: ``planners.ompl_setup`` then checks each OMPL edge in one call) and compiled
    batches (planners re-check whole paths as one batch), the thesis' smoothBSpline in one compiled call
    (``smooth_bspline``), and no second backend: its own dense re-check
    verifies its paths (PyBullet's stays available, ``plan(..., verifier="bullet")``). Holds no
    external resources; ``close()`` and the context manager exist for the protocol.
    """

    abilities = Abilities(backend="fast", edge_checks=True, batch_checks=True, motion_batches=True,
                          compiled_smoothing=True, state_callbacks=True)

    def __init__(self, robot: Robot | str = "irb140", scene: Scene | str | None = None, margin: float = 0.0,
                 threads: int = 1):
        self.robot = robot if isinstance(robot, Robot) else Robot.load(robot)
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be a non-negative number of metres, got {margin!r}")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        self.margin = float(margin)
        self.threads = threads
        self.checks = 0
        self._n = self.robot.dof
        self._rg: RobotGeometry = robot_geometry(self.robot)
        g = self._rg
        self._robot_args = (g.dh, g.lower, g.upper, g.link, g.kind, g.radius, g.local, g.dims, g.bound, g.self_pairs)
        self._lower, self._upper = g.lower.tolist(), g.upper.tolist()
        self._reach = joint_reach(g)
        self.scene: Scene = Scene("empty", ())
        self.set_scene(scene if scene is not None else Scene("empty", ()))
        # Load the single-state and edge kernels now (from numba's cache: milliseconds), so that the
        # first timed query does not pay for it.
        home = np.zeros(self._n)
        kernels.check_one(home, *self._args)
        kernels.check_edge(home, home, 1.0, *self._args)
        kernels.check_segment(home, home, 1.0, *self._args)
        kernels.packed_check(home, self._F, self._I)
        kernels.packed_motion(home, home, 1.0, self._F, self._I)

    # ------------------------------------------------------------------ building
    def set_scene(self, scene: Scene | str) -> None:
        """Replace the cell. Raises ValueError (World's sentence) if an object other than the floor
        intersects the robot's base."""
        scene = load_scene(scene) if isinstance(scene, str) else scene
        sg = scene_geometry(scene)
        offset = len(self._rg.verts)
        # One vertex array for the kernels: the robot's mesh hulls (URDF robots) first, with their
        # neighbours on the hull, then the scene's.
        verts = self._rg.vertex_table(sg.verts)
        self._check_base_clear(scene, sg, verts, offset)
        self._sg: SceneGeometry = sg
        self._verts = verts
        self._scene_args = (sg.kind, sg.radius, sg.rot, sg.center, sg.dims, sg.vstart + offset, sg.vcount,
                            self._verts, sg.lo, sg.hi)
        self._args = self._robot_args + self._scene_args + (self.margin,)
        self._F, self._I = kernels.pack(self._args)
        self.scene = scene

    def _check_base_clear(self, scene: Scene, sg: SceneGeometry, verts: np.ndarray, offset: int) -> None:
        """World's refusal: an object other than the floor closer than ``margin`` to the base (``verts``:
        the robot's hull vertices, then the scene's from row ``offset``)."""
        rg = self._rg
        W, keep = np.empty((8, 3)), np.empty(8, dtype=np.int64)
        frames = self.robot.link_frames(self.robot.home)
        C, R = np.zeros((len(rg.link), 3)), np.zeros((len(rg.link), 3, 3))
        kernels.pose_shapes(frames[:, :3, :], rg.link, rg.local, C, R, rg.kind)
        for s in np.flatnonzero(rg.link == 0):
            for o in range(len(sg.kind)):
                if sg.floor[o]:
                    continue
                r = rg.radius[s] + sg.radius[o]  # the solids' sweep radii
                lo, up = gjk(rg.kind[s], C, R, rg.dims, s, sg.kind[o], sg.center, sg.rot, sg.dims, o,
                             verts, sg.vstart[o] + offset, sg.vcount[o], r + self.margin, False, W, keep)
                if not collides(lo, up, r + self.margin):
                    continue
                distance = lo - r if up > 0 else -penetration_estimate(self._robot_shape(s, C, R), self._part(sg, o))
                if distance < self.margin - BASE_TOUCH_TOL:  # touching is allowed, as in World
                    raise ValueError(
                        f"scene {scene.name!r}: object {sg.names[o]!r} intersects the robot's base "
                        f"(distance {distance:.3f} m); move it away from the base"
                    )

    def _robot_shape(self, s: int, C: np.ndarray, R: np.ndarray) -> tuple:
        """Robot shape ``s`` posed at centres ``C`` and rotations ``R`` as ``penetration_estimate`` takes
        it (a mesh hull as a hull of its posed vertices)."""
        rg = self._rg
        if rg.kind[s] != KIND_MESH:
            return rg.kind[s], rg.radius[s], np.c_[R[s], C[s]], rg.dims[s, :3], None
        start, count = int(rg.dims[s, 0]), int(rg.dims[s, 1])
        hull = rg.verts[start:start + count] @ R[s].T + C[s]
        return HULL, rg.radius[s], np.c_[np.eye(3), C[s]], np.zeros(3), hull

    @staticmethod
    def _part(sg: SceneGeometry, o: int) -> tuple:
        hull = sg.verts[sg.vstart[o]: sg.vstart[o] + sg.vcount[o]] if sg.kind[o] == HULL else None
        return sg.kind[o], sg.radius[o], np.c_[sg.rot[o], sg.center[o]], sg.dims[o], hull

    # ------------------------------------------------------------------ validity
    def is_valid(self, q) -> bool:
        """True when ``q`` ((n,) rad) is inside the joint limits and free of self-collision and of
        collision with the scene. NaN, a wrong length or a non-numeric dtype raise ValueError."""
        q = self._array(q)
        code = kernels.check_one(q, *self._args)
        if code == kernels.LIMITS and not np.isfinite(q).all():
            as_configuration(q, self._n)  # NaN and infinity fail the limit test first: raise their error
        self.checks += 1
        return code == kernels.VALID

    def is_valid_batch(self, Q) -> np.ndarray:
        """``is_valid`` of each row of ``Q`` ((m, n) rad) as an (m,) bool array, compiled, on one numba
        thread; with ``threads`` > 1, batches of ``PARALLEL_ROWS`` rows or more are spread over that many
        threads (on a busy machine threads cost more than they bring: measure first). On one thread
        the rows go straight to the chunk worker (``kernels.check_rows``, one scratch set for all rows:
        measured 1.4x faster than a plain loop over them), without starting a parallel region, whose
        launch waits for numba's thread pool (milliseconds on a busy machine)."""
        Q = as_configurations(Q, self._n)
        out = np.empty(len(Q), dtype=np.bool_)
        threads = self.threads if len(Q) >= PARALLEL_ROWS else 1
        if threads == 1:
            kernels.check_rows(Q, out, 0, len(Q), *self._args)
        elif len(Q):
            before = numba.get_num_threads()
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            try:
                kernels.check_batch(Q, out, *self._args)
            finally:
                numba.set_num_threads(before)
        self.checks += len(Q)
        return out

    def motion_valid(self, q0, q1, resolution: float = MOTION_RESOLUTION) -> bool:
        """Whether the straight joint-space segment q0 -> q1 is valid, checked at configurations at most
        ``resolution`` rad apart on every joint (both ends included), the same states as
        ``World.motion_valid``, in a raked order (a comb over the whole edge, finer each round), so a
        collision anywhere on the edge is found after few checks."""
        a, b = self._array(q0), self._array(q1)
        motion_steps(a, b, resolution)  # a resolution that is no number, or far too fine, is refused
        valid, count = kernels.check_segment(a, b, float(resolution), *self._args)
        if count < 0:  # NaN or infinity: raise World's error for the first bad end
            as_configuration(a, self._n)
            as_configuration(b, self._n)
        self.checks += count
        return bool(valid)

    def _array(self, q) -> np.ndarray:
        """``q`` itself when it is already a contiguous float64 (n,) array (finiteness is left to the
        kernel), else ``as_configuration(q)``."""
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self._n,) and q.flags.c_contiguous:
            return q
        return as_configuration(q, self._n)

    def edge_valid(self, q0, q1, resolution: float) -> bool:
        """Whether the segment q0 -> q1 is valid at OMPL's states: ceil(|q1 - q0| / resolution) equal
        segments (Euclidean joint-space norm, rad), both ends included, raked. No input checks (``q0``,
        ``q1``: sequences of n finite floats): for ``planners.motion_validator.EdgeValidator``."""
        valid, count = kernels.check_edge(np.array(q0, dtype=float), np.array(q1, dtype=float), resolution, *self._args)
        self.checks += count
        return bool(valid)

    def state_callbacks(self, read, resolution: float):
        """The two callbacks a planner calls hundreds of times a plan, lean: ``(is_valid_state,
        check_motion)``. ``read(state, out)`` writes a planner state's n joint values (rad) into the
        float64 array ``out`` (OMPL: an identity projection's ``project``); ``is_valid_state(state)`` is
        ``is_valid`` of it, ``check_motion(s1, s2)`` OMPL's ``checkMotion``: the states of ``edge_valid``
        (ceil(|s2 - s1| / ``resolution``) segments, rad), raked, with ``s1`` assumed valid (OMPL's own
        validator assumes it too) and not checked again. Each call is one compiled call on the packed
        arrays (``kernels.pack``: two arrays instead of 22, with preallocated scratch), so numba's
        dispatch costs a fraction of ``is_valid``'s. The states must be finite (a planner's are); the
        callbacks follow ``set_scene``."""
        a, b = np.empty(self._n), np.empty(self._n)
        check, motion, valid = kernels.packed_check, kernels.packed_motion, kernels.VALID
        resolution = float(resolution)

        def is_valid_state(state) -> bool:
            read(state, a)
            self.checks += 1
            return check(a, self._F, self._I) == valid

        def check_motion(s1, s2) -> bool:
            read(s1, a)
            read(s2, b)
            count = motion(a, b, resolution, self._F, self._I)
            self.checks += abs(count)
            return count > 0

        return is_valid_state, check_motion

    def motions_valid(self, A, B, steps) -> np.ndarray:
        """Whether each straight motion ``A[j] -> B[j]`` ((m, n) finite rad) is valid at ``steps[j]`` + 1
        equally spaced states (ends included; (m,) integers >= 1), all m in one compiled call: (m,)
        bool, the verdicts of checking every state. Motions with states close together (the dense
        re-check's 0.2 degrees) are swept from both ends, each checked state's clearance proving the
        next ones valid without checking them (``envs.collision.fast.sweep``; ``checks`` counts only
        the states checked: about a sixteenth on the thesis' paths); others, and every motion of a
        robot with a prismatic joint, are checked raked as ``motion_valid`` checks. Motions that form a path
        (``A[j + 1] == B[j]``) check each shared vertex once (``sweep.sweep_path``). No input checks:
        for the planners' dense re-check and simplification (``planners.batch_checks``)."""
        A, B = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float)
        out = np.empty(len(A), dtype=np.bool_)
        steps = np.ascontiguousarray(steps, dtype=np.int64)
        if self._reach is None:
            self.checks += kernels.check_motions(A, B, steps, out, *self._args)
        elif len(A) > 1 and np.array_equal(A[1:], B[:-1]):  # a path: each vertex checked once for both its segments
            self.checks += sweep.sweep_path(np.concatenate([A, B[-1:]]), steps, out, sweep.SKIP_CAP, self._reach,
                                            *self._args)
        else:
            self.checks += sweep.sweep_motions(A, B, steps, out, sweep.SKIP_CAP, self._reach, *self._args)
        return out

    def smooth_bspline(self, P, resolution: float, max_steps: int, min_change: float) -> np.ndarray:
        """``planners.smoothing.smooth_bspline(self, P, resolution, max_steps, min_change)`` in one
        compiled call (``envs.collision.fast.paths``): the same states, bit for bit. ``P``: (N, n) rad
        with valid edges; no input checks."""
        P = np.ascontiguousarray(P, dtype=float)
        out, count = paths.smooth_bspline(P, float(resolution), int(max_steps), float(min_change), *self._args)
        self.checks += count
        return out

    def why_invalid(self, q) -> str | None:
        """One sentence saying why ``q`` is invalid (the joint outside its limit, or the deepest
        colliding pair with its penetration depth), or None when it is valid."""
        q = as_configuration(q, self._n)
        outside = limit_violation(q, self.robot, self._lower, self._upper)
        if outside is not None:
            return outside
        found = self.contacts(q)
        if not found:
            return None
        kind, a, b, distance = min(found, key=lambda c: c[3])
        return contact_sentence(kind, a, b, distance, self.margin)

    def contacts(self, q) -> list[tuple[str, str, str, float]]:
        """The colliding pairs at ``q`` (joint limits not looked at): (kind "collision" or
        "self-collision", link, object or link, signed distance in m, negative = penetration, below
        ``margin``) per pair of shapes, the deepest first. The depth is exact (to 1e-7 m) where a
        capsule's or sphere's axis stays outside the other solid, else the smallest overlap of the two
        solids' projections on 4,000 directions refined by a local search (an upper bound within well
        under 1e-6 m, ``geometry.penetration_estimate``)."""
        q = as_configuration(q, self._n)
        if kernels.check_one(q, *self._args) == kernels.VALID:
            return []
        rg, sg = self._rg, self._sg
        shapes, parts = len(rg.link), len(sg.kind)
        out = np.empty((shapes * parts + len(rg.self_pairs), 3))
        kernels.contact_bounds(q, rg.dh, rg.link, rg.kind, rg.radius, rg.local, rg.dims, rg.bound, rg.self_pairs,
                               *self._scene_args, self.margin, out)
        frames = self.robot.link_frames(q)
        C, R = np.zeros((shapes, 3)), np.zeros((shapes, 3, 3))
        kernels.pose_shapes(frames[:, :3, :], rg.link, rg.local, C, R, rg.kind)

        def shape(s: int) -> tuple:
            return self._robot_shape(s, C, R)

        found = []
        for row in np.flatnonzero((out[:, 0] < out[:, 2]) | (out[:, 1] <= 0)):
            if row < shapes * parts:
                s, o = divmod(int(row), parts)
                kind, name_a, name_b, other = "collision", rg.names[s], sg.names[o], self._part(sg, o)
            else:
                s, t = rg.self_pairs[row - shapes * parts]
                kind, name_a, name_b, other = "self-collision", rg.names[s], rg.names[t], shape(t)
            lo, up, r = out[row]
            depth = r - lo - self.margin if up > 0 else penetration_estimate(shape(s), other)
            found.append((kind, name_a, name_b, -float(depth)))
        return sorted(found, key=lambda c: c[3])

    def clearance(self, q, max_distance: float = 1.0) -> float:
        """A lower bound (m, exact to 1e-7 m) on the smallest distance between the robot's links and
        the scene at ``q``; ``max_distance`` when nothing is closer. The base against the floor is not
        counted. Negative means penetrating; the value is then minus the sum of the pair's sweep radii
        (capsule and sphere radii; -1e-9 m for two boxes, cylinders or hulls), not the depth.
        ``max_distance`` (m) must be a positive number (ValueError otherwise), as in World."""
        q = as_configuration(q, self._n)
        if not (isinstance(max_distance, (int, float, np.floating)) and math.isfinite(max_distance)
                and max_distance > 0):
            raise ValueError(f"max_distance must be a positive number of metres, got {max_distance!r}")
        rg, sg = self._rg, self._sg
        return float(kernels.clearance(q, rg.dh, rg.link, rg.kind, rg.radius, rg.local, rg.dims, rg.bound,
                                       *self._scene_args, sg.floor, float(max_distance)))

    # ------------------------------------------------------------------ life cycle
    def close(self) -> None:
        """Nothing to release (no external resources); kept for the checker protocol."""

    def __enter__(self) -> "FastChecker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
