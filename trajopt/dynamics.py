"""Inverse dynamics along a path: batching detection and the coefficients m(s), c(s), g(s).

The user's ``inverse_dynamics(q, qd, qdd) -> tau`` takes joint positions (rad), velocities (rad/s)
and accelerations (rad/s^2) and returns joint torques (N m). It may be a per-state function
((n,) arrays in, (n,) out) or a batched one ((N, n) in, (N, n) out). :func:`batch_inverse_dynamics`
decides which: with ``batched=None`` it calls the function once on the (N, n) arrays and uses the
result if it has shape (N, n) *and* its first and last rows equal per-state calls on those rows
(so a per-state function that happens to broadcast is not mistaken for a batched one); otherwise,
or if the batched call raises, it loops over the rows. ``batched=True``/``False`` skips the test.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from numpy.typing import NDArray

__all__ = ["InverseDynamics", "batch_inverse_dynamics", "PathDynamics", "path_dynamics", "extend_path_dynamics"]

InverseDynamics = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]


def _loop(fn: InverseDynamics, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray[np.float64]:
    out = np.empty_like(q)
    n = q.shape[1]
    for i in range(q.shape[0]):
        tau = np.asarray(fn(q[i], qd[i], qdd[i]), dtype=float)
        if tau.size != n:
            raise ValueError(
                f"inverse_dynamics must return {n} joint torques for one state, got shape {tau.shape}"
            )
        out[i] = tau.reshape(n)
    return out


def batch_inverse_dynamics(
    fn: InverseDynamics,
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    qdd: NDArray[np.float64],
    batched: Optional[bool] = None,
) -> NDArray[np.float64]:
    """Evaluate `fn` on every row of the (N, n) arrays; returns (N, n) torques (N m).

    See the module docstring for how `batched` (None: detect) is handled.
    """
    return _batch(fn, q, qd, qdd, batched)[0]


def _batch(fn, q, qd, qdd, batched) -> tuple[NDArray[np.float64], bool]:
    """(torques (N, n), whether the batched call was used)."""
    q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
    if batched is False or q.shape[0] == 1:
        return _loop(fn, q, qd, qdd), False
    try:
        out = np.asarray(fn(q, qd, qdd), dtype=float)
    except Exception:
        if batched:
            raise
        return _loop(fn, q, qd, qdd), False
    if batched:
        if out.shape != q.shape:
            raise ValueError(f"batched inverse_dynamics returned shape {out.shape}, expected {q.shape}")
        return out, True
    if out.shape == q.shape:
        ends = [0, q.shape[0] - 1]
        ref = _loop(fn, q[ends], qd[ends], qdd[ends])
        if np.allclose(out[ends], ref, rtol=1e-9, atol=1e-9):
            return out, True
    return _loop(fn, q, qd, qdd), False


@dataclass(frozen=True)
class PathDynamics:
    """Path quantities on a grid s_0..s_K (K+1 points, n joints).

    q, dq, ddq: (K+1, n) q(s), q'(s), q''(s). m, c, g: (K+1, n) or None (no dynamics), such that
    tau = m(s) s'' + c(s) s'^2 + g(s) (N m). batched: whether the inverse dynamics was called batched
    (None: not called), so that later calls on the same path can pass it on instead of testing again.
    """

    s: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    m: Optional[NDArray[np.float64]]
    c: Optional[NDArray[np.float64]]
    g: Optional[NDArray[np.float64]]
    batched: Optional[bool] = None


def path_dynamics(
    path: "object",
    s: NDArray[np.float64],
    inverse_dynamics: Optional[InverseDynamics] = None,
    batched: Optional[bool] = None,
) -> PathDynamics:
    """Evaluate q, q', q'' and (if `inverse_dynamics`) m, c, g at the grid `s` (K+1,).

    Three inverse-dynamics evaluations per grid point, stacked into one (3(K+1), n) batch:
    g = ID(q, 0, 0), m = ID(q, 0, q') - g, c = ID(q, q', q'') - g.
    """
    q, dq, ddq = path.derivatives(s, 2)
    if inverse_dynamics is None:
        return PathDynamics(s, q, dq, ddq, None, None, None)
    z = np.zeros_like(q)
    tau, used = _batch(inverse_dynamics, np.vstack([q, q, q]), np.vstack([z, z, dq]), np.vstack([z, dq, ddq]),
                       batched)
    n = len(s)
    g = tau[:n]
    if not np.all(np.isfinite(tau)):
        raise ValueError("inverse_dynamics returned non-finite torques on the path")
    return PathDynamics(s, q, dq, ddq, tau[n : 2 * n] - g, tau[2 * n :] - g, g, used)


def extend_path_dynamics(path: "object", old: PathDynamics, s: NDArray[np.float64],
                         inverse_dynamics: Optional[InverseDynamics] = None,
                         batched: Optional[bool] = None) -> PathDynamics:
    """:func:`path_dynamics` on grid `s` (K+1,) that contains every point of ``old.s``: the rows of
    `old` are reused and only the new points are evaluated (each row is evaluated on its own, so the
    result equals ``path_dynamics(path, s, ...)``). Used by the grid refinement, which only adds points."""
    s = np.asarray(s, dtype=float)
    i = np.clip(np.searchsorted(s, old.s), 0, len(s) - 1)
    if len(old.s) > len(s) or not np.array_equal(s[i], old.s):
        return path_dynamics(path, s, inverse_dynamics, batched)
    new = np.ones(len(s), dtype=bool)
    new[i] = False
    if not new.any():
        return old
    add = path_dynamics(path, s[new], inverse_dynamics, batched)
    fields = {}
    for name in ("q", "dq", "ddq", "m", "c", "g"):
        a, b = getattr(old, name), getattr(add, name)
        if a is None:
            fields[name] = None
            continue
        out = np.empty((len(s), a.shape[1]))
        out[i], out[new] = a, b
        fields[name] = out
    return PathDynamics(s=s, batched=old.batched if add.batched is None else add.batched, **fields)
