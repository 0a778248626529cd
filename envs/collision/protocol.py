"""The collision-checker protocol: what planners, seeding, retiming, learning and the env may ask of
a world, whatever answers it (PyBullet's ``envs.World``, the compiled fast backend, or a stand-in).

A configuration ``q`` is an (n,) float array in radians (n = ``robot.dof``); a batch ``Q`` is (m, n).
A configuration is *valid* when it lies inside the joint limits (inclusive, within float32 rounding)
and no link of the robot penetrates another non-adjacent link (other than the robot file's allowed
pairs) or an object of the scene. Every method that takes a configuration raises ``ValueError`` with
one sentence for NaN, infinity, a wrong shape or a non-numeric dtype.

What a checker can do beyond the required answers is *declared*, never probed: ``abilities`` (an
``Abilities``) says whether it checks whole edges in one call (``edge_valid``), whether its
``is_valid_batch`` is compiled (so batches pay), and which backend, if any, must re-verify the paths
planned with it. Planners read ``abilities`` and nothing else; a verifier backend is built by
``envs.collision.factory.make_verifier`` and closed by whoever asked for it.

Adding a backend: implement these members (a class need not inherit from anything), declare its
``abilities``, and add a branch to ``envs.collision.factory.make_checker``. This module imports no backend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from envs.robot.model import Robot
    from scenes import Scene

#: Joint-space step (rad, largest joint displacement between two checks) of a checker's
#: ``motion_valid`` when none is given. Not the planners' motion-check step
#: (``planners.PLANNING_RESOLUTION``, 0.05 rad of Euclidean joint-space distance).
MOTION_RESOLUTION = 0.01
#: The name ``MOTION_RESOLUTION`` had until now (``envs.DEFAULT_RESOLUTION``), kept for callers.
DEFAULT_RESOLUTION = MOTION_RESOLUTION


@dataclass(frozen=True)
class Abilities:
    """What a checker declares it can do beyond the protocol's required answers.

    ``backend``: the factory's name for it (one of ``envs.collision.factory.BACKENDS``), or "" for a
    checker the factory does not build. ``edge_checks``: it has ``edge_valid(q0, q1, resolution) ->
    bool``, deciding OMPL's states of a straight edge (ceil(|q1 - q0| / resolution) equal segments,
    Euclidean joint-space norm, rad, both ends) in one call, without input checks (the planners'
    motion validator uses it). ``batch_checks``: ``is_valid_batch`` runs compiled, so one batch of m
    rows costs far less than m ``is_valid`` calls (planners then check whole paths and edge sets as
    one batch). ``motion_batches``: it has ``motions_valid(A, B, steps) -> (m,) bool``, deciding the
    straight motions ``A[j] -> B[j]`` ((m, n) rad) at ``steps[j]`` equal segments each (ends included)
    in one call, without input checks (planners prefer it to a batch of states they build).
    ``compiled_smoothing``: it has ``smooth_bspline(P, resolution, max_steps, min_change) -> (N', n)``,
    ``planners.smoothing.smooth_bspline``'s result (OMPL's smoothBSpline, the same states bit for bit)
    in one compiled call. ``state_callbacks``: it has ``state_callbacks(read, resolution) ->
    (is_valid_state, check_motion)``, lean callbacks for OMPL on its own states (``read(state, out)``
    writes a state's joint values into ``out``; ``check_motion`` leaves the edge's first state
    unchecked, as OMPL's own validator does); ``planners.ompl_setup.make_setup`` installs them. ``verify_with``: the backend (a name of ``BACKENDS``) that must re-verify every path
    planned with this checker before it is returned, or None when the checker's own dense re-check
    is enough; that verifier is built by ``envs.collision.factory.make_verifier`` for the same robot,
    scene and margin, and closed by whoever built it."""

    backend: str = ""
    edge_checks: bool = False
    batch_checks: bool = False
    motion_batches: bool = False
    compiled_smoothing: bool = False
    state_callbacks: bool = False
    verify_with: str | None = None


#: The most states one ``motion_valid`` call may check (a resolution so fine that it asks for more is
#: refused rather than left to fill memory or run for hours).
MAX_MOTION_STATES = 10_000_000


def motion_steps(q0: np.ndarray, q1: np.ndarray, resolution) -> int:
    """Segments of ``motion_valid``'s q0 -> q1 ((n,) rad) at ``resolution`` rad per joint: at least 1.
    Raises ValueError for a resolution that is not a positive finite number, or one that would ask for
    more than ``MAX_MOTION_STATES`` states."""
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float, np.floating, np.integer)) or not (
            math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive number of radians, got {resolution!r}")
    span = float(np.max(np.abs(np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float))))
    steps = max(1, math.ceil(span / resolution)) if math.isfinite(span) else 1
    if steps > MAX_MOTION_STATES:
        raise ValueError(f"resolution {resolution:g} rad would check {steps:.3g} states on this motion of "
                         f"{span:g} rad; at most {MAX_MOTION_STATES:,} are allowed")
    return steps


def limit_bounds(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """The bounds a backend compares configurations with: the joint limits ``lower``, ``upper`` ((n,)
    rad) widened by one float32 spacing of each limit (2.4e-7 rad at pi). A float32 copy of a limit
    (observations, torch samplers, files written in single precision) differs from it by up to half
    that spacing and still counts as inside; nothing measurably outside the limits does."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    return lo - _float32_spacing(lo), hi + _float32_spacing(hi)


def _float32_spacing(values: np.ndarray) -> np.ndarray:
    return np.spacing(np.abs(values).astype(np.float32)).astype(float)


@runtime_checkable
class CollisionChecker(Protocol):
    """What a collision checker offers (see the module docstring for validity and input checks).

    ``robot``: the ``envs.Robot`` checked; ``scene``: the current ``scenes.Scene``; ``checks``: the
    number of configurations checked so far (``is_valid`` calls, each row of ``is_valid_batch`` and each
    state ``motion_valid`` looked at), which planners report; ``abilities``: what else it can do
    (``Abilities``; a class attribute is enough)."""

    robot: "Robot"
    scene: "Scene"
    checks: int
    abilities: Abilities

    def set_scene(self, scene: "Scene | str") -> None:
        """Replace the cell (a ``Scene`` or a scene name/path)."""

    def is_valid(self, q) -> bool:
        """Whether ``q`` ((n,) rad) is valid."""

    def is_valid_batch(self, Q) -> np.ndarray:
        """Validity of each row of ``Q`` ((m, n) rad) as an (m,) bool array."""

    def motion_valid(self, q0, q1, resolution: float = MOTION_RESOLUTION) -> bool:
        """Whether the straight joint-space segment q0 -> q1 is valid at configurations at most
        ``resolution`` rad apart on every joint, both ends included."""

    def why_invalid(self, q) -> str | None:
        """One sentence saying why ``q`` is invalid (the joint and its limit, or the two parts in
        contact), or None when it is valid."""

    def clearance(self, q, max_distance: float = 1.0) -> float:
        """Smallest distance (m) between the robot's moving links and the scene at ``q`` (negative when
        penetrating), at most ``max_distance``."""

    def close(self) -> None:
        """Release what the checker holds (idempotent)."""

    def __enter__(self) -> "CollisionChecker": ...

    def __exit__(self, *exc) -> None: ...


def bisection_order(steps: int) -> list[int]:
    """0..steps with the ends first, then midpoints of ever finer halves (finds collisions early)."""
    order = [0, steps]
    seen = {0, steps}
    queue = [(0, steps)]
    while queue:
        nxt = []
        for lo, hi in queue:
            if hi - lo < 2:
                continue
            mid = (lo + hi) // 2
            if mid not in seen:
                seen.add(mid)
                order.append(mid)
            nxt += [(lo, mid), (mid, hi)]
        queue = nxt
    return order
