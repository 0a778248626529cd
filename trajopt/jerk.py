"""Jerk-limited time(-energy)-optimal retiming: a sequence of convex problems, solved by the compiled
interior-point method of :mod:`trajopt.jerk_ipm` (:func:`solve_jerk_fast`, method "jerk", gamma = 0) or
as SOCPs by Clarabel (:func:`solve_jerk`, method "jerk-socp", the reference, any gamma).

Discretisation (grid s_0..s_K, rest to rest): b_k = s'^2 and a_k = s'' at the grid points, s'' linear in
s inside an interval, so b_{k+1} - b_k = (a_k + a_{k+1}) ds_k. The first and the last interval start and
end at rest with a constant jerk (s ~ t^3, the only finite-time start with bounded jerk): a_1 = 2 b_1 /
(3 ds_0), time 3 ds_0 / s'_1 (and mirrored at the end). The joint jerk is

    dddq = q' s''' + 3 q'' s' s'' + q''' s'^3 = sqrt(b) L,   L = q' a'(s) + 3 q'' a + q''' b,

with a'(s) = (a_{k+1} - a_k) / ds_k on interval k (a_1 / (3 ds_0) at the end of the first one). L is
linear in (a, b), but |sqrt(b) L| <= J is not convex. Written |L| <= J / sqrt(b), the right-hand side is
convex in b, so its tangent at a reference b_ref is below it:

    |L| <= J / sqrt(b_ref) (3/2 - b / (2 b_ref))

is a convex (linear) inner approximation: every profile that meets it meets the jerk limit. Solving
that SOCP and moving b_ref to its solution is the convex-concave procedure (Debrouwere et al., IEEE TRO
29(6), 2013): every iterate is feasible, the time never increases, and it stops when the time changes by
less than `rtol`. It starts from the time-optimal profile without a jerk limit (the same grid, the
reachability solver), whose time is a lower bound, so ``optimality_gap`` bounds how far the result is
from the best jerk-limited time on the grid from above by its distance to that bound. Velocity (at the
grid points), acceleration and torque rows (at the grid points and interval midpoints) are linear as
in :mod:`trajopt.socp`; the time-energy term of gamma > 0 enters the time cones the same way.

The trajectory (:class:`JerkTrajectory`) interpolates s(t) on each interval with the quintic that
matches s, s', s'' at both ends (C2 in time: the jerk is finite everywhere), the interval's time being
the model's, integrated exactly (Gauss-Legendre) on interior intervals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import clarabel
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .dynamics import InverseDynamics, path_dynamics
from .limits import Limits
from .path import Path
from .socp import FAST_SETTINGS
from .trajectory import Trajectory
from .velocity import velocity_caps, velocity_points

__all__ = ["solve_jerk", "JerkTrajectory", "JerkResult"]

#: in the first round the reference s'^2 of the tangent is at least this fraction of its largest value
REF_FLOOR = 1e-3
_GL_U, _GL_W = np.polynomial.legendre.leggauss(6)
_GL_U, _GL_W = 0.5 * (_GL_U + 1.0), 0.5 * _GL_W


@dataclass
class JerkResult:
    """b = s'^2 and a = s'' at the grid points ((K+1,), 1/s^2), interval times dt (K,), s; the
    convex-concave iterations, total Clarabel time (s) and iterations, the last status; the times of
    every iterate (s) and the lower bound (the time without a jerk limit, s)."""

    b: NDArray[np.float64]
    a: NDArray[np.float64]
    dt: NDArray[np.float64]
    rounds: int
    solve_time: float
    iterations: int
    status: str
    history: list = field(default_factory=list)
    lower_bound: float = float("nan")


class _Rows:
    """COO rows of A x <= h (or = h) with the variable layout of :func:`solve_jerk`."""

    def __init__(self) -> None:
        self.r, self.rows, self.cols, self.vals, self.h = 0, [], [], [], []

    def add(self, terms: list, h: NDArray) -> None:
        """terms: (column index array (m,), value array (m,)) pairs, one row per entry."""
        m = len(h)
        rr = self.r + np.arange(m)
        for col, val in terms:
            self.rows.append(rr)
            self.cols.append(np.broadcast_to(col, (m,)))
            self.vals.append(np.broadcast_to(val, (m,)))
        self.h.append(np.asarray(h, dtype=float))
        self.r += m


def _interval_times(s: NDArray, b: NDArray, a: NDArray) -> NDArray[np.float64]:
    """Time of each interval (K,): 3 ds / s' on the first and the last (constant jerk from or to rest),
    the integral of ds / sqrt(b(s)) with b quadratic (s'' linear in s) on the others."""
    K = len(s) - 1
    ds = np.diff(s)
    u = _GL_U[None, :]
    bq = b[:-1, None] + 2.0 * a[:-1, None] * u * ds[:, None] + (a[1:] - a[:-1])[:, None] * u**2 * ds[:, None]
    with np.errstate(divide="ignore"):
        dt = ds * np.sum(_GL_W[None, :] / np.sqrt(np.maximum(bq, 1e-300)), axis=1)
    dt[0] = 3.0 * ds[0] / np.sqrt(b[1])
    dt[K - 1] = 3.0 * ds[K - 1] / np.sqrt(b[K - 1])
    return dt


def _prepare(path: Path, s: NDArray, limits: Limits, inverse_dynamics, batched, pd=None):
    """The path data both jerk solvers need on grid `s` (K+1,): pd at the grid points, pd_mid at the
    interval midpoints (with dynamics only if a limit needs them), q''' per interval (K, n; constant
    there when every knot is a grid point, as in retime's grids), and the largest s'^2 at the grid
    points (velocity limits, lowered for the checks inside the intervals)."""
    if pd is None:
        pd = path_dynamics(path, s, inverse_dynamics, batched=batched)
    mid = 0.5 * (s[:-1] + s[1:])
    pd_mid = path_dynamics(path, mid, inverse_dynamics if limits.needs_dynamics else None, batched=batched)
    d3 = path.dddq(mid)
    vp = velocity_points(path, s, limits, q=pd.q, dq=pd.dq, ddq=pd.ddq)
    bmax, _ = velocity_caps(limits.speed_bound(pd.q, pd.dq), vp)
    return pd, pd_mid, d3, bmax


def _intervals_and_jerk_limits(s: NDArray[np.float64], limits: Limits) -> tuple[int, list]:
    """The grid's interval count K and the jerk limits of ``limits``; ValueError for a grid of fewer
    than 4 points or a limit set without a jerk limit."""
    K = len(s) - 1
    if K < 3:
        raise ValueError(f"jerk-limited retiming needs a grid of at least 4 points, got {K + 1}")
    jerks = limits.of_order(3)
    if not jerks:
        raise ValueError("solve_jerk needs a jerk limit (trajopt.Limits(..., jerk=...))")
    return K, jerks


def solve_jerk_fast(path: Path, s: NDArray[np.float64], limits: Limits, inverse_dynamics: Optional[InverseDynamics],
                    batched: Optional[bool], b_ref: NDArray[np.float64], lower_bound: float, rtol: float = 1e-3,
                    pd=None) -> JerkResult:
    """The same problem as :func:`solve_jerk` for gamma = 0, by the compiled interior-point method of
    :mod:`trajopt.jerk_ipm` (milliseconds where Clarabel takes seconds). Raises
    :class:`trajopt.jerk_ipm.IpmFailure` (a RuntimeError) when it finds no strictly feasible start or
    does not converge."""
    from .jerk_ipm import ipm_jerk

    _, jerks = _intervals_and_jerk_limits(s, limits)
    pd, pd_mid, d3, bmax = _prepare(path, s, limits, inverse_dynamics, batched, pd)
    rows, _ = limits.rows(pd)
    mrows, _ = limits.rows(pd_mid)
    b, a, steps, relin, hist, took = ipm_jerk(s, pd, rows, mrows, d3, bmax, [c.bounds for c in jerks], b_ref,
                                              lower_bound, rtol=rtol)
    return JerkResult(b=b, a=a, dt=_interval_times(s, b, a), rounds=relin, solve_time=took, iterations=steps,
                      status="Solved", history=hist, lower_bound=lower_bound)


def solve_jerk(path: Path, s: NDArray[np.float64], limits: Limits, inverse_dynamics: Optional[InverseDynamics],
               gamma: float, batched: Optional[bool], b_ref: NDArray[np.float64], lower_bound: float,
               max_rounds: int = 12, rtol: float = 1e-3, pd=None, **settings_kw) -> JerkResult:
    """The jerk-limited profile on grid `s` (K+1,) from rest to rest (module docstring), starting the
    convex-concave procedure at `b_ref` (K+1,) (the jerk-free optimum); `lower_bound` its time (s).
    It stops after `max_rounds` rounds or when the time changes by less than `rtol` (relative);
    `settings_kw` override Clarabel settings (default: :data:`trajopt.socp.FAST_SETTINGS`).

    Raises ValueError for a grid with fewer than 4 points or a limit set without a jerk limit, and
    RuntimeError when Clarabel fails.
    """
    K, jerks = _intervals_and_jerk_limits(s, limits)
    ds = np.diff(s)
    pd, pd_mid, d3, bmax = _prepare(path, s, limits, inverse_dynamics, batched, pd)
    B = float(np.median(b_ref[1:-1])) if np.any(b_ref[1:-1] > 0) else 1.0
    iB, iA, iC, iD = 0, K + 1, 2 * K + 2, 3 * K + 3
    nv = 4 * K + 3
    kk = np.arange(K)
    inner = np.arange(1, K)

    # equalities: rest at both ends, the trapezoid b_{k+1} - b_k = (a_k + a_{k+1}) ds_k inside, the
    # constant-jerk start and end
    eq = _Rows()
    ends = np.array([0, K])
    for base in (iB, iA, iC):
        eq.add([(base + ends, 1.0)], np.zeros(2))
    ki = np.arange(1, K - 1)
    eq.add([(iB + ki + 1, 1.0), (iB + ki, -1.0), (iA + ki, -ds[ki]), (iA + ki + 1, -ds[ki])], np.zeros(ki.size))
    eq.add([(np.array([iA + 1, iA + K - 1]), 1.0),
            (np.array([iB + 1, iB + K - 1]), np.array([-2.0 / (3.0 * ds[0]), 2.0 / (3.0 * ds[K - 1])]))], np.zeros(2))

    lin = _Rows()
    fin = inner[np.isfinite(bmax[inner])]
    lin.add([(iB + fin, 1.0)], bmax[fin] / B)
    # b >= 0 at the midpoint of every interior interval: b_k + ds (3 a_k + a_{k+1}) / 4 >= 0 (the trapezoid
    # rule alone lets a zigzag, and b dip below zero inside an interval, where q' vanishes)
    lin.add([(iB + ki, -1.0), (iA + ki, -0.75 * ds[ki]), (iA + ki + 1, -0.25 * ds[ki])], np.zeros(ki.size))

    def two_sided(cols_coefs: list, lo: NDArray, hi: NDArray, off: NDArray) -> None:
        """lo <= sum coef x + off <= hi, rows normalised by the larger bound."""
        sc = 1.0 / np.maximum(np.abs(lo), np.abs(hi))
        lin.add([(c, v * sc) for c, v in cols_coefs], (hi - off) * sc)
        lin.add([(c, -v * sc) for c, v in cols_coefs], (off - lo) * sc)

    rows, _ = limits.rows(pd)
    if rows is not None:
        for r in range(rows.A.shape[1]):
            p = inner
            two_sided([(iA + p, B * rows.A[p, r]), (iB + p, B * rows.Bq[p, r])], rows.lo[p, r], rows.hi[p, r], rows.C[p, r])
    mrows, _ = limits.rows(pd_mid)
    if mrows is not None:
        for r in range(mrows.A.shape[1]):
            k = ki  # interior intervals: b_mid = b_k + ds (3 a_k + a_{k+1}) / 4, a_mid = (a_k + a_{k+1}) / 2
            A_, Bq_ = B * mrows.A[k, r], B * mrows.Bq[k, r]
            two_sided([(iB + k, Bq_), (iA + k, 0.5 * A_ + 0.75 * ds[k] * Bq_), (iA + k + 1, 0.5 * A_ + 0.25 * ds[k] * Bq_)],
                      mrows.lo[k, r], mrows.hi[k, r], mrows.C[k, r])

    # the jerk at both ends of every interval: rows L = q' a' + 3 q'' a_p + q''' b_p; a' as (coef on a_k,
    # coef on a_{k+1}) per interval
    ap_k, ap_k1 = -1.0 / ds, 1.0 / ds
    ap_k[0], ap_k1[0] = 0.0, 1.0 / (3.0 * ds[0])
    ap_k[K - 1], ap_k1[K - 1] = -1.0 / (3.0 * ds[K - 1]), 0.0
    jrows = []  # (intervals k, their end points p, the limit's (2, n) bounds)
    for c in jerks:
        for e in (0, 1):
            k = kk[(kk + e >= 1) & (kk + e <= K - 1)]
            jrows.append((k, k + e, c.bounds))
    n = pd.dq.shape[1]
    # the first and the last interval: jerk = q'_i(end) * 2 b^{3/2} / (9 ds^2) there -> a box on b_1, b_{K-1}
    box = []
    for c in jerks:
        for p_end, p_in, d in ((0, 1, ds[0]), (K, K - 1, ds[K - 1])):
            dq0 = pd.dq[p_end]
            side = np.where(dq0 > 0, c.bounds[1], -c.bounds[0])
            with np.errstate(divide="ignore"):
                cap = np.min((9.0 * d * d * side / (2.0 * np.abs(dq0))) ** (2.0 / 3.0))
            if np.isfinite(cap):
                box.append((p_in, cap))
    for p_in, cap in box:
        lin.add([(np.array([iB + p_in]), 1.0)], np.array([cap / B]))

    def jerk_rows(bref: NDArray, floor: float) -> _Rows:
        out = _Rows()
        for k, p, bounds in jrows:
            br = np.maximum(bref[p], floor * np.max(bref))
            for i in range(n):
                # L in scaled variables: B (q'_i a'_k + 3 q''_i a_p + q'''_i b_p)
                ca_k = B * pd.dq[p, i] * ap_k[k]
                ca_k1 = B * pd.dq[p, i] * ap_k1[k]
                ca_p = 3.0 * B * pd.ddq[p, i]
                cb_p = B * d3[k, i]
                for sign, J in ((1.0, bounds[1, i]), (-1.0, -bounds[0, i])):
                    # sign L <= J / sqrt(br) (3/2 - b / (2 br)), b = B x_b
                    sc = np.sqrt(br) / J
                    tang = 0.5 * B / br
                    out.add([(iA + k, sign * ca_k * sc), (iA + k + 1, sign * ca_k1 * sc), (iA + p, sign * ca_p * sc),
                             (iB + p, sign * cb_p * sc + tang)], np.full(k.size, 1.5))
        return out

    # cones: c_p^2 <= b_p inside ([b + 1, 2 c, b - 1]); d_k (c_k + c_{k+1}) >= 1 + energy
    # ([c_k + c_{k+1} + d_k, 2, w tau_k.., w tau_{k+1}.., c_k + c_{k+1} - d_k])
    soc = _Rows()
    r3 = 3 * (inner - 1)
    soc.rows += [r3, r3 + 1, r3 + 2]
    soc.cols += [iB + inner, iC + inner, iB + inner]
    soc.vals += [np.full(K - 1, -1.0), np.full(K - 1, -2.0), np.full(K - 1, -1.0)]
    h3 = np.zeros(3 * (K - 1))
    h3[0::3], h3[2::3] = 1.0, -1.0
    energy = gamma > 0 and pd.m is not None
    dim = 3 + (2 * n if energy else 0)
    base = 3 * (K - 1) + dim * kk
    last = base + dim - 1
    soc.rows += [base, base, base, last, last, last]
    soc.cols += [iC + kk, iC + kk + 1, iD + kk, iC + kk, iC + kk + 1, iD + kk]
    soc.vals += [np.full(K, -1.0)] * 5 + [np.ones(K)]
    hs = np.zeros(dim * K)
    hs[1::dim] = 2.0
    if energy:
        tscale = limits.torque_scale()
        w = 2.0 * np.sqrt(gamma / 2.0) / (np.ones(n) if tscale is None else tscale)
        for e in (0, 1):
            p = kk + e
            for i in range(n):
                # element = w tau_p = w (B m_p x_a,p + B c_p x_b,p + g_p): A = -w B (m, c), h = w g
                rr = base + 2 + e * n + i
                soc.rows += [rr, rr]
                soc.cols += [iA + p, iB + p]
                soc.vals += [-w[i] * B * pd.m[p, i], -w[i] * B * pd.c[p, i]]
                hs[rr - 3 * (K - 1)] = w[i] * pd.g[p, i]
    soc.h = [h3, hs]
    soc.r = 3 * (K - 1) + dim * K
    qvec = np.zeros(nv)
    wt = 2.0 * ds
    wt[0], wt[K - 1] = 3.0 * ds[0], 3.0 * ds[K - 1]
    qvec[iD:] = wt
    history, total_t, total_it, status = [], 0.0, 0, ""
    bref = np.asarray(b_ref, dtype=float).copy()
    best = None
    def make_settings(overrides: dict) -> "clarabel.DefaultSettings":
        st = clarabel.DefaultSettings()
        st.verbose = False
        for key, value in overrides.items():
            setattr(st, key, value)
        return st

    # FAST_SETTINGS first; Clarabel's defaults (with settings_kw) if a solve does not get through
    settings, fallback = make_settings({**FAST_SETTINGS, **settings_kw}), make_settings(settings_kw)
    def coo(part: _Rows) -> sp.csr_matrix:
        return sp.csr_matrix((np.concatenate(part.vals), (np.concatenate(part.rows), np.concatenate(part.cols))),
                             shape=(part.r, nv))

    A_eq, h_eq, A_soc, h_soc = coo(eq), np.concatenate(eq.h), coo(soc), np.concatenate(soc.h)
    A_fix, h_fix = coo(lin), np.concatenate(lin.h)
    cones_soc = [clarabel.SecondOrderConeT(3)] * (K - 1) + [clarabel.SecondOrderConeT(dim)] * K
    x_prev = None
    for rnd in range(max_rounds):
        # any b_ref > 0 gives an inner approximation; in the first round (the jerk-free reference) a floor
        # keeps a near-stop of the reference (at a cusp) from pinning b to zero, later rounds linearise at
        # the last iterate itself, which then stays feasible (the time never increases)
        jr = jerk_rows(bref, REF_FLOOR if rnd == 0 else 1e-12)
        A_nn = sp.vstack([A_fix, coo(jr)], format="csr")
        h_nn = np.concatenate([h_fix, np.concatenate(jr.h)])
        unit = 1.0 / np.maximum(abs(A_nn).max(axis=1).toarray().ravel(), 1e-300)  # rows to a unit largest coefficient
        A_nn, h_nn = sp.diags(unit) @ A_nn, h_nn * unit
        # a working set: after the first round only the rows that were nearly active, then every row
        # the solution violates is added and the round solved again (the result meets all rows)
        keep = np.ones(len(h_nn), dtype=bool) if x_prev is None else h_nn - A_nn @ x_prev < 0.5 * np.abs(h_nn) + 1e-9
        while True:
            A = sp.vstack([A_eq, A_nn[keep], A_soc], format="csc")
            h = np.concatenate([h_eq, h_nn[keep], h_soc])
            cones = [clarabel.ZeroConeT(eq.r), clarabel.NonnegativeConeT(int(keep.sum()))] + cones_soc
            sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), qvec, A, h, cones, settings).solve()
            total_t += float(sol.solve_time)
            total_it += int(sol.iterations)
            status = str(sol.status)
            if status not in ("Solved", "AlmostSolved"):
                if settings is fallback:
                    break
                settings = fallback
                continue
            x = np.asarray(sol.x)
            over = ~keep & (A_nn @ x - h_nn > 1e-9 * (1.0 + np.abs(h_nn)))
            if not over.any():
                break
            keep |= over
        if status not in ("Solved", "AlmostSolved"):
            if best is not None:
                break  # keep the last feasible iterate
            raise RuntimeError(f"jerk-limited retiming: Clarabel stopped with status {status} in round {rnd + 1}")
        x_prev = x
        b = np.maximum(x[iB:iB + K + 1] * B, 0.0)
        a = x[iA:iA + K + 1] * B
        b[[0, K]], a[[0, K]] = 0.0, 0.0
        T = float(np.sum(_interval_times(s, b, a)))
        history.append(T)
        best = (b, a)
        bref = b
        if len(history) > 1 and abs(history[-2] - T) <= rtol * T:
            break
    b, a = best
    return JerkResult(b=b, a=a, dt=_interval_times(s, b, a), rounds=len(history), solve_time=total_t,
                      iterations=total_it, status=status, history=history, lower_bound=lower_bound)


def _quintic(p0, v0, a0, p1, v1, a1, T):
    """Coefficients (6, K) of s(tau) = sum c_i tau^i matching s, s', s'' at tau = 0 and tau = T."""
    dp = p1 - p0
    c3 = (20 * dp - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * dp + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * dp - 6 * (v1 + v0) * T + (a1 - a0) * T**2) / (2 * T**5)
    return np.vstack([p0, v0, 0.5 * a0, c3, c4, c5])


@dataclass
class JerkTrajectory(Trajectory):
    """A jerk-limited :class:`Trajectory`: ``a`` is s'' at the grid points ((K+1,), continuous), s(t) a
    quintic on each interval (C2 in time). ``jerk`` holds the convex-concave rounds' data
    (:class:`JerkResult`); ``optimality_gap`` = T / T_no_jerk_limit - 1, an upper bound on the gap to
    the best jerk-limited time on this grid."""

    jerk: Optional[JerkResult] = None

    @classmethod
    def from_result(cls, path: Path, limits: Limits, s: NDArray, res: JerkResult, **info) -> "JerkTrajectory":
        t = np.concatenate([[0.0], np.cumsum(res.dt)])
        traj = cls(path=path, limits=limits, s=np.asarray(s, float), b=res.b, a=res.a, t=t, jerk=res, **info)
        v = np.sqrt(res.b)
        traj._coef = _quintic(traj.s[:-1], v[:-1], res.a[:-1], traj.s[1:], v[1:], res.a[1:], res.dt)
        return traj

    @property
    def optimality_gap(self) -> float:
        return self.duration / self.jerk.lower_bound - 1.0

    def state_at(self, t: NDArray[np.float64], with_jerk: bool = False):
        """(s, s', s'') at times `t` (M,) (and s''' with `with_jerk`), from the quintics."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.s) - 2)
        tau = t - self.t[k]
        c = self._coef[:, k]
        s = ((((c[5] * tau + c[4]) * tau + c[3]) * tau + c[2]) * tau + c[1]) * tau + c[0]
        sd = (((5 * c[5] * tau + 4 * c[4]) * tau + 3 * c[3]) * tau + 2 * c[2]) * tau + c[1]
        sdd = ((20 * c[5] * tau + 12 * c[4]) * tau + 6 * c[3]) * tau + 2 * c[2]
        s = np.clip(s, self.s[k], self.s[k + 1])
        sd = np.maximum(sd, 0.0)
        if not with_jerk:
            return s, sd, sdd
        return s, sd, sdd, (60 * c[5] * tau + 24 * c[4]) * tau + 6 * c[3]

    def sample_at(self, t: NDArray[np.float64], with_torque: bool = True):
        """Samples at times `t` (s) with the joint jerk ``qddd`` (rad/s^3) as well."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd, sddd = self.state_at(t, with_jerk=True)
        q, dq, ddq, dddq = self.path.derivatives(s, 3)
        out = Trajectory.sample_at(self, t, with_torque=with_torque)
        out.qddd = dq * sddd[:, None] + 3.0 * ddq * (sd * sdd)[:, None] + dddq * (sd**3)[:, None]
        return out

    def check_samples(self):
        """(s, s', s'', s''', interval) at seven equal time steps inside every interval, for the sampled
        check (:func:`trajopt.grid.limit_excess`)."""
        u = np.arange(1, 8) / 8.0
        dt = np.diff(self.t)
        tt = (self.t[:-1, None] + u[None, :] * dt[:, None]).ravel()
        s, sd, sdd, sddd = self.state_at(tt, with_jerk=True)
        return s, sd, sdd, sddd, np.repeat(np.arange(len(dt)), len(u))


def retime_jerk(path: Path, s: NDArray, limits: Limits, inverse_dynamics, gamma: float, batched,
                t0: float, method: str = "jerk", pd=None, **kw) -> JerkTrajectory:
    """One jerk-limited solve on grid `s`: the reachability optimum without the jerk limit (the start
    and the lower bound), then :func:`solve_jerk_fast` (method "jerk", gamma = 0) or :func:`solve_jerk`
    (method "jerk-socp", Clarabel; any gamma). `pd`: the path data at `s` if already computed."""
    from .fast import solve_fast

    base = Limits(extra=[c for c in limits.constraints if c.order < 3])
    if pd is None:
        pd = path_dynamics(path, s, inverse_dynamics, batched=batched)
    vp = velocity_points(path, s, base, q=pd.q, dq=pd.dq, ddq=pd.ddq)
    ref = solve_fast(pd, base, 0.0, 0.0, vp)
    lower = float(Trajectory.from_profile(path, base, s, ref.b, status="", solve_time=0.0, setup_time=0.0,
                                          iterations=0, objective=float("nan")).duration)
    res = None
    if method == "jerk":
        from .jerk_ipm import IpmFailure

        try:
            res = solve_jerk_fast(path, s, limits, inverse_dynamics, batched, ref.b, lower, pd=pd, **kw)
            solver = "interior-point"
        except IpmFailure as exc:  # the reference solver takes over; the trajectory says so
            fallback = str(exc)
    if res is None and method == "jerk":
        res = solve_jerk(path, s, limits, inverse_dynamics, gamma, batched, ref.b, lower, pd=pd)
        solver = f"clarabel (after: {fallback})"
    elif res is None:
        res = solve_jerk(path, s, limits, inverse_dynamics, gamma, batched, ref.b, lower, pd=pd, **kw)
        solver = "clarabel"
    setup = time.perf_counter() - t0 - res.solve_time
    return JerkTrajectory.from_result(path, limits, s, res, status=res.status, solve_time=res.solve_time,
                                      setup_time=setup, iterations=res.iterations, objective=float("nan"),
                                      solver=solver, method=method, gamma=gamma,
                                      inverse_dynamics=inverse_dynamics, batched=batched)
