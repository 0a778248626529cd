"""Sparse SOCP of Verscheure et al. (2009) for time(-energy)-optimal retiming, solved by Clarabel.

Grid s_0 < ... < s_K, ds_k = s_{k+1} - s_k. Unknowns b_k = s'^2 (k = 0..K); s'' = a_k is constant on
interval k and eliminated, a_k = (b_{k+1} - b_k) / (2 ds_k). Time T = sum_k 2 ds_k d_k with
c_k <= sqrt(b_k) and d_k (c_k + c_{k+1}) >= 1 + gamma/2 (|tau_k^+ / tau_max|^2 + |tau_{k+1}^- / tau_max|^2)
(rotated cones; the right-hand side of the seed's (5.32) must read c_{k+1} + c_k + d_k), where
tau_k^+ and tau_{k+1}^- are the torques at the two ends of interval k. Acceleration
qdd = q' a + q'' b and torque tau = m a + c b + g are bounded at BOTH ends of every interval (with
b_k and with b_{k+1}, both with a_k); velocity as q'_i^2 b <= v_i^2 at the grid points and at the
interior points chosen by :func:`velocity_points`, folded into the bounds at the grid points
(:func:`velocity_caps`). b_0, b_K (and c_0, c_K) are fixed by the
boundary speeds (zero cone, no end cones: with b = 0 they would have no interior); b >= 0 needs
no rows, the cones imply it. Acceleration/torque rows that are redundant within their own
interval are dropped exactly (:func:`_redundant`), which removes most of them.

Variables are scaled for conditioning: b = B x_b, c = sqrt(B) x_c, d = x_d / sqrt(B), objective
sum 2 ds_k x_d,k = T sqrt(B), with B a typical value of s'^2 estimated from the limits.
Clarabel's form: min q^T x  s.t.  A x + s = h, s in (zero cone, nonnegative cone, SOCs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import clarabel
import numpy as np
import scipy.sparse as sp
from numba import njit
from numpy.typing import NDArray

from .constraints import Rows
from .dynamics import PathDynamics
from .limits import Limits
from .velocity import VelocityPoints, velocity_bound, velocity_caps, velocity_points

__all__ = [
    "VelocityPoints", "velocity_points", "Socp", "build_socp", "solve_socp", "max_boundary_speed",
    "SolveResult", "velocity_bound", "FAST_SETTINGS",
]


@dataclass
class Socp:
    """The assembled conic problem plus the metadata needed to read the solution back.

    Variable layout x = [x_b (K+1), x_c (K+1), x_d (K)]. `rows_*` describe the nonnegative-cone
    rows: label (index into `labels`, the (kind, joint 0-based or -1) of every speed row and then of
    every row limit's row), grid index of the point where the row is evaluated (the interval's start
    for midpoints), its s value, side (+1 upper, -1 lower).
    """

    P: sp.csc_matrix
    q: NDArray[np.float64]
    A: sp.csc_matrix
    h: NDArray[np.float64]
    cones: list
    n_zero: int
    n_nonneg: int
    K: int
    B: float
    labels: list
    rows_label: NDArray[np.int64]
    rows_point: NDArray[np.int64]
    rows_s: NDArray[np.float64]
    rows_side: NDArray[np.int64]
    bmax: NDArray[np.float64]
    build_time: float = 0.0
    n_candidates: int = 0

    @property
    def n_var(self) -> int:
        return 3 * self.K + 2


@dataclass
class SolveResult:
    """Solver output: status name, b = s'^2 on the grid (K+1,), objective T (s) and timing."""

    status: str
    b: NDArray[np.float64]
    objective: float
    solve_time: float
    iterations: int
    x: NDArray[np.float64]


@njit(cache=True, error_model="numpy")
def _point_scale(bmax, A, Bq, C, lo, hi, est):  # pragma: no cover - compiled
    for k in range(bmax.shape[0]):
        e = bmax[k]
        for r in range(A.shape[1]):
            room = max(min(hi[k, r] - C[k, r], C[k, r] - lo[k, r]), 1e-3 * (hi[k, r] - lo[k, r]))
            d = abs(A[k, r]) + abs(Bq[k, r])
            if d > 0.0 and room / d < e:
                e = room / d
        est[k] = e


def _scale_estimate(pd: PathDynamics, rows: Optional[Rows], bmax: NDArray[np.float64]) -> float:
    """Order of magnitude of s'^2 on this path, from whichever limits are given: the median over the
    grid of the smallest of the speed bound and, per row lo <= A a + Bq b + C <= hi, the room left at
    rest over |A| + |Bq|."""
    est = np.empty(len(bmax))
    if rows is None:
        est[:] = bmax
    else:
        _point_scale(np.ascontiguousarray(bmax, dtype=float), *(np.ascontiguousarray(x, dtype=float) for x in
                     (rows.A, rows.Bq, rows.C, rows.lo, rows.hi)), est)
    return float(_median_positive(est))


@njit(cache=True)
def _median_positive(est):  # pragma: no cover - compiled
    """The median of the finite positive entries of `est` (1.0 if there are none)."""
    keep = np.empty(est.shape[0])
    m = 0
    for v in est:
        if np.isfinite(v) and v > 0.0:
            keep[m] = v
            m += 1
    if m == 0:
        return 1.0
    return np.median(keep[:m])


_BIG = 1e9  # stands in for an absent box bound (scaled s'^2 units are O(1))


def _redundant(
    alpha: NDArray, beta: NDArray, h: NDArray, x0max: NDArray, x1max: NDArray, rtol: float = 1e-9
) -> NDArray[np.bool_]:
    """Rows alpha x + beta y <= h ((K, R) arrays, one polygon per interval, (x, y) = (x_k, x_{k+1}))
    that are redundant in their interval's polygon, which also has the box rows x >= 0, y >= 0,
    x <= x0max_k, y <= x1max_k (always kept; inf: absent).

    Exact 2-D test by polar duality: with p0 = (t, t) strictly inside the polygon, row i is
    d_i . (p - p0) <= 1 with d_i = (alpha_i, beta_i) / (h_i - (alpha_i + beta_i) t), and the
    irredundant rows are the vertices of the convex hull of the points d_i. The hulls of all
    intervals are found at once: first drop the points strictly inside the polygon of the
    extreme points in 8 directions (hull vertices, so this is exact), then sort the rest by angle
    and repeatedly drop every point strictly inside the triangle (origin, previous live point,
    next live point). Points on a hull edge (within `rtol`) and duplicates are kept, so
    nearly-active rows stay. Intervals without a strictly interior p0 are left unpruned. Every
    dropped row is implied by kept rows of its own interval: the feasible set is unchanged.
    """
    K, R = alpha.shape
    X0 = np.minimum(x0max, _BIG)
    X1 = np.minimum(x1max, _BIG)
    sab = alpha + beta
    with np.errstate(divide="ignore", invalid="ignore"):
        tl = np.where(sab > 0, h / sab, np.inf).min(axis=1)
    t = 0.5 * np.minimum(np.minimum(tl, X0), X1)
    t = np.where(np.isfinite(t) & (t > 0), t, np.where(np.isfinite(t), 0.0, 1.0))
    one, zer = np.ones((1, K)), np.zeros((1, K))
    # layout (R + 4, K): rows of the polygon along axis 0, intervals along axis 1
    ax = np.vstack([alpha.T, -one, zer, one, zer])
    ay = np.vstack([beta.T, zer, -one, zer, one])
    hh = np.vstack([h.T, zer, zer, X0[None, :], X1[None, :]])
    sl = hh - (ax + ay) * t[None, :]
    scale = np.abs(ax) + np.abs(ay) + np.abs(hh)
    ok = np.all(sl > 1e-12 * scale, axis=0)  # p0 strictly inside
    sl = np.where(ok[None, :], sl, 1.0)
    dx, dy = ax / sl, ay / sl
    R4 = R + 4
    cols = np.arange(K)[None, :]

    def cross_inside(ux, uy, wx, wy, px, py):
        """p strictly left of the directed segment u -> w (the origin's side), beyond rtol."""
        vx, vy, qx, qy = wx - ux, wy - uy, px - ux, py - uy
        # L1 norms bound the L2 norms from above: a slightly stricter, still cheap test
        return vx * qy - vy * qx > rtol * (np.abs(vx) + np.abs(vy)) * (np.abs(qx) + np.abs(qy))

    # 1) points strictly inside the polygon of the support points in 8 directions
    ang = np.arange(8) * (np.pi / 4)
    sup = np.argmax(np.cos(ang)[:, None, None] * dx[None] + np.sin(ang)[:, None, None] * dy[None], axis=1)
    vx_, vy_ = dx[sup, cols], dy[sup, cols]  # (8, K), counter-clockwise
    inner = np.ones((R4, K), dtype=bool)
    for m in range(8):
        u, w = m, (m + 1) % 8
        same = sup[u] == sup[w]  # a repeated support point: no edge there
        inner &= same[None, :] | cross_inside(vx_[u], vy_[u], vx_[w], vy_[w], dx, dy)
    inner[sup, np.broadcast_to(cols, sup.shape)] = False  # the support points themselves stay
    alive0 = ~inner & ok[None, :]
    # 2) compact the survivors (padding: dead entries), sort by angle, peel non-hull points
    n_alive = alive0.sum(axis=0)
    Rm = int(max(1, n_alive.max()))
    pick = np.argsort(~alive0, axis=0, kind="stable")[:Rm]  # survivors first, (Rm, K)
    live = np.take_along_axis(alive0, pick, axis=0)
    px_, py_ = np.take_along_axis(dx, pick, axis=0), np.take_along_axis(dy, pick, axis=0)
    order = np.argsort(np.where(live, np.arctan2(py_, px_), 10.0), axis=0, kind="stable")
    pick = np.take_along_axis(pick, order, axis=0)
    alive = np.take_along_axis(live, order, axis=0)
    px_, py_ = np.take_along_axis(px_, order, axis=0), np.take_along_axis(py_, order, axis=0)
    idx = np.arange(Rm)[:, None]
    hi = np.full((1, K), Rm)
    for _ in range(Rm):
        pin = np.maximum.accumulate(np.where(alive, idx, -1), axis=0)
        last = pin[-1:]
        prev = np.vstack([last, pin[:-1]])
        prev = np.where(prev < 0, last, prev)
        nin = np.minimum.accumulate(np.where(alive, idx, hi)[::-1], axis=0)[::-1]
        first = nin[:1]
        nxt = np.vstack([nin[1:], first])
        nxt = np.where(nxt >= Rm, first, nxt)
        prev = np.clip(prev, 0, Rm - 1)  # columns with nothing alive
        nxt = np.clip(nxt, 0, Rm - 1)
        ux, uy = np.take_along_axis(px_, prev, axis=0), np.take_along_axis(py_, prev, axis=0)
        wx, wy = np.take_along_axis(px_, nxt, axis=0), np.take_along_axis(py_, nxt, axis=0)
        inside = alive & (prev != nxt) & cross_inside(ux, uy, wx, wy, px_, py_)
        if not inside.any():
            break
        alive &= ~inside
    kept = np.zeros((R4, K), dtype=bool)
    np.put_along_axis(kept, pick, alive, axis=0)
    kept |= ~ok[None, :]
    return ~kept[:R].T


class _Rows:
    """Accumulates nonnegative-cone rows  coef_k x_b[k] + coef_k1 x_b[k+1] <= h  (COO form,
    A = coef so that s = h - A x >= 0) with their metadata."""

    def __init__(self, row0: int) -> None:
        self.r = row0
        self.rows: list = []
        self.cols: list = []
        self.vals: list = []
        self.h: list = []
        self.meta: dict[str, list] = {"label": [], "point": [], "s": [], "side": []}

    def add(self, k: NDArray, ck: NDArray, ck1: Optional[NDArray], h: NDArray, label: NDArray,
            point: NDArray, sval: NDArray, side: NDArray) -> None:
        nr = len(k)
        rr = self.r + np.arange(nr)
        self.rows.append(rr); self.cols.append(k); self.vals.append(ck)
        if ck1 is not None:
            self.rows.append(rr); self.cols.append(k + 1); self.vals.append(ck1)
        self.h.append(h)
        for key, v in (("label", label), ("point", point), ("s", sval), ("side", side)):
            self.meta[key].append(np.broadcast_to(np.asarray(v), (nr,)))
        self.r += nr


def build_socp(
    pd: PathDynamics,
    limits: Limits,
    gamma: float = 0.0,
    start_b: float = 0.0,
    end_b: float = 0.0,
    pd_mid: Optional[PathDynamics] = None,
    vel_points: Optional["VelocityPoints"] = None,
    prune: bool = True,
) -> Socp:
    """Assemble the sparse SOCP for the grid data `pd` (see module docstring).

    start_b, end_b: s'^2 at s = 0 and s = 1 (1/s^2). pd_mid: path data at the interval midpoints
    (K points); when given, acceleration and (if pd_mid has dynamics) torque limits are also
    enforced there, with b = (b_k + b_{k+1}) / 2 and s'' = a_k. vel_points: extra velocity checks
    inside intervals (see :func:`velocity_points`). prune: drop the rows that
    are redundant on their own interval (exact: the feasible set is unchanged, see _redundant).
    """
    t0 = time.perf_counter()
    s = pd.s
    K = len(s) - 1
    n = pd.dq.shape[1]
    ds = np.diff(s)
    bmax, vj = velocity_caps(limits.speed_bound(pd.q, pd.dq), vel_points, start_b, end_b)
    rows_pd, names = limits.rows(pd)
    speed_rows = limits.speed_rows()
    labels = speed_rows + names
    B = _scale_estimate(pd, rows_pd, bmax)
    iB, iC, iD = 0, K + 1, 2 * K + 2
    nv = 3 * K + 2
    kk = np.arange(K)

    # zero cone: x_b0, x_bK fixed by the boundary speeds, and x_c0, x_cK = their square roots
    # (no cone at the ends: with b = 0 it would have no strictly feasible point, which slows the
    # interior-point method down; likewise no x_b >= 0 or velocity rows at the ends)
    z_rows, z_cols, z_vals = [np.arange(4)], [np.array([iB, iB + K, iC, iC + K])], [np.ones(4)]
    z_h = np.array([start_b / B, end_b / B, np.sqrt(start_b / B), np.sqrt(end_b / B)])
    n_zero = 4
    k1 = np.arange(1, K)  # interior grid points

    rows = _Rows(n_zero)
    # (x_b >= 0 needs no rows: the cone x_c^2 <= x_b below implies it)
    # velocity at grid points: x_b,k <= bmax_k / B (normalised), only where bounded
    fin = k1[np.isfinite(bmax[k1])]
    rows.add(fin, B / bmax[fin], None, np.ones(fin.size), vj[fin], fin, s[fin], np.ones(fin.size, dtype=np.int64))

    # Rows on interval k couple only (x_k, x_{k+1}): collect them as (K, R) arrays
    #   alpha x_k + beta x_{k+1} <= h,  normalised by the bound magnitude,
    # drop those redundant within the interval's own polygon (see _redundant), then emit.
    cand: dict[str, list] = {"alpha": [], "beta": [], "h": [], "label": [], "point": [], "s": [], "side": []}

    def put(alpha, beta, h, label, point, sval, side) -> None:
        for key, v in (("alpha", alpha), ("beta", beta), ("h", h), ("label", label), ("point", point),
                       ("s", sval), ("side", np.full(alpha.shape, side))):
            cand[key].append(np.broadcast_to(v, alpha.shape))

    if limits.needs_dynamics and pd.m is None:
        raise ValueError("torque limits need inverse_dynamics")
    nspeed = len(speed_rows)
    checks = []  # (u, rows, their points' data, grid index of the points, label per row)
    if rows_pd is not None:
        lab = nspeed + np.arange(len(names))
        checks += [(0.0, rows_pd, pd, kk, lab), (1.0, rows_pd, pd, kk + 1, lab)]
    if pd_mid is not None:
        mid_rows, mid_names = limits.rows(pd_mid)
        if mid_rows is not None:
            # the midpoints' rows are a subset of the grid's (those without dynamics when pd_mid has none)
            checks.append((0.5, mid_rows, pd_mid, kk, nspeed + np.array([names.index(nm) for nm in mid_names])))
    B2ds = B / (2.0 * ds)
    for u, src, at, p, lab in checks:
        lab = lab[None, :]
        # value = A (x_{k+1} - x_k) B / (2 ds) + Bq B ((1 - u) x_k + u x_{k+1}) + C
        la = src.A[p] * B2ds[:, None]
        lb = src.Bq[p] * B
        ck = -la + (1.0 - u) * lb
        ck1 = la + u * lb
        offv = src.C[p]
        lo, hi = src.lo[p], src.hi[p]
        sc = 1.0 / np.maximum(np.abs(lo), np.abs(hi))
        pt, sv = p[:, None], at.s[p][:, None]
        put(ck * sc, ck1 * sc, (hi - offv) * sc, lab, pt, sv, 1)
        put(-ck * sc, -ck1 * sc, (offv - lo) * sc, lab, pt, sv, -1)
    n_candidates = 0
    if cand["alpha"]:
        C = {key: np.concatenate(v, axis=1) for key, v in cand.items()}
        n_candidates = C["alpha"].size
        xmax = np.where(np.isfinite(bmax), bmax / B, np.inf)
        keep = ~_redundant(C["alpha"], C["beta"], C["h"], xmax[:-1], xmax[1:]) if prune else np.ones(C["alpha"].shape, bool)
        kidx = np.broadcast_to(kk[:, None], keep.shape)[keep]
        rows.add(kidx, C["alpha"][keep], C["beta"][keep], C["h"][keep], C["label"][keep],
                 C["point"][keep], C["s"][keep], C["side"][keep])
    n_nonneg = rows.r - n_zero
    r = rows.r

    soc_rows, soc_cols, soc_vals, soc_h = [], [], [], []
    # SOC(3) per interior grid point: [x_b + 1, 2 x_c, x_b - 1]
    base = r + 3 * (k1 - 1)
    soc_rows += [base, base + 1, base + 2]
    soc_cols += [iB + k1, iC + k1, iB + k1]
    soc_vals += [-np.ones(K - 1), -2.0 * np.ones(K - 1), -np.ones(K - 1)]
    hb = np.zeros(3 * (K - 1))
    hb[0::3], hb[2::3] = 1.0, -1.0
    soc_h.append(hb)
    r += 3 * (K - 1)

    # SOC per interval: [x_ck + x_ck1 + x_dk, 2, energy..., x_ck + x_ck1 - x_dk]
    energy = gamma > 0
    if energy and pd.m is None:
        raise ValueError("gamma > 0 needs inverse_dynamics (the energy term uses torques)")
    dim = 3 + (2 * n if energy else 0)
    base = r + dim * kk
    last = base + dim - 1
    soc_rows += [base, base, base, last, last, last]
    soc_cols += [iC + kk, iC + kk + 1, iD + kk, iC + kk, iC + kk + 1, iD + kk]
    soc_vals += [-np.ones(K)] * 5 + [np.ones(K)]
    hs = np.zeros(dim * K)
    hs[1::dim] = 2.0
    if energy:
        tscale = limits.torque_scale()
        w = 2.0 * np.sqrt(gamma / 2.0) / (np.ones(n) if tscale is None else tscale)
        for end in (0, 1):
            p = kk + end
            la = pd.m[p] * B2ds[:, None]
            lb = pd.c[p] * B
            ck, ck1 = (lb - la, la) if end == 0 else (-la, lb + la)
            for i in range(n):
                rr = base + 2 + end * n + i
                # element = w tau = w (ck x_k + ck1 x_{k+1} + g)  ->  A = -w ck, h = w g
                soc_rows += [rr, rr]
                soc_cols += [iB + kk, iB + kk + 1]
                soc_vals += [-w[i] * ck[:, i], -w[i] * ck1[:, i]]
                hs[rr - r] = w[i] * pd.g[p, i]
    soc_h.append(hs)
    r += dim * K

    A = sp.csc_matrix(
        (
            np.concatenate(z_vals + rows.vals + soc_vals),
            (np.concatenate(z_rows + rows.rows + soc_rows), np.concatenate(z_cols + [iB + c for c in rows.cols] + soc_cols)),
        ),
        shape=(r, nv),
    )
    qvec = np.zeros(nv)
    qvec[iD:] = 2.0 * ds
    cones = [clarabel.ZeroConeT(n_zero), clarabel.NonnegativeConeT(n_nonneg)]
    cones += [clarabel.SecondOrderConeT(3)] * (K - 1) + [clarabel.SecondOrderConeT(dim)] * K
    meta = {key: np.concatenate(v) for key, v in rows.meta.items()}
    return Socp(
        P=sp.csc_matrix((nv, nv)),
        q=qvec,
        A=A,
        h=np.concatenate([z_h] + rows.h + soc_h),
        cones=cones,
        n_zero=n_zero,
        n_nonneg=n_nonneg,
        K=K,
        B=B,
        labels=labels,
        rows_label=meta["label"],
        rows_point=meta["point"],
        rows_s=meta["s"],
        rows_side=meta["side"],
        bmax=bmax,
        build_time=time.perf_counter() - t0,
        n_candidates=n_candidates,
    )


# Clarabel defaults except iterative refinement, off: on these well-scaled problems it costs a
# third of the solve time and changes the optimum by ~1e-13; solve_socp re-solves with the
# defaults if the fast settings do not reach "Solved".
FAST_SETTINGS = {"iterative_refinement_enable": False}


def _settings(**overrides) -> "clarabel.DefaultSettings":
    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in overrides.items():
        if not hasattr(st, k):
            raise ValueError(f"unknown Clarabel setting {k!r}")
        setattr(st, k, v)
    return st


def solve_socp(prob: Socp, **settings) -> SolveResult:
    """Solve with Clarabel. `settings` override clarabel.DefaultSettings fields; without any,
    FAST_SETTINGS are tried first and the Clarabel defaults used if they do not reach Solved
    (solve_time and iterations then add up both runs)."""
    tries = [settings] if settings else [FAST_SETTINGS, {}]
    total_t, total_it = 0.0, 0
    for kw in tries:
        solver = clarabel.DefaultSolver(prob.P, prob.q, prob.A, prob.h, prob.cones, _settings(**kw))
        sol = solver.solve()
        total_t += float(sol.solve_time)
        total_it += int(sol.iterations)
        status = str(sol.status)
        if status == "Solved":
            break
    x = np.asarray(sol.x, dtype=float)
    return SolveResult(
        status=status,
        b=x[: prob.K + 1] * prob.B,
        objective=float(sol.obj_val) / np.sqrt(prob.B),
        solve_time=total_t,
        iterations=total_it,
        x=x,
    )


def max_boundary_speed(prob: Socp, which: int) -> tuple[str, float, NDArray[np.float64]]:
    """LP: the largest s'^2 at the start (which=0) or end (which=1) that the linear limits allow,
    the other boundary speed kept. Returns (status, max s'^2, s'^2 profile (K+1,))."""
    K = prob.K
    idx = 0 if which == 0 else K
    m = prob.n_zero + prob.n_nonneg
    other = 1 - which  # zero row fixing the other end's x_b
    A_lin = prob.A[prob.n_zero : m, : K + 1]
    h_lin = prob.h[prob.n_zero : m]
    # x_b >= 0 everywhere (in the SOCP the cones imply it) and the velocity bound at idx
    Er, Ec, Ev, extra_h = list(range(K + 1)), list(range(K + 1)), [-1.0] * (K + 1), [0.0] * (K + 1)
    if np.isfinite(prob.bmax[idx]):
        Er.append(K + 1); Ec.append(idx); Ev.append(1.0); extra_h.append(prob.bmax[idx] / prob.B)
    E = sp.csc_matrix((Ev, (Er, Ec)), shape=(len(extra_h), K + 1))
    A = sp.vstack([prob.A[[other], : K + 1], A_lin, E], format="csc")
    h = np.concatenate([prob.h[[other]], h_lin, extra_h])
    qv = np.zeros(K + 1)
    qv[idx] = -1.0
    cones = [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(prob.n_nonneg + len(extra_h))]
    solver = clarabel.DefaultSolver(sp.csc_matrix((K + 1, K + 1)), qv, A, h, cones, _settings())
    sol = solver.solve()
    x = np.asarray(sol.x, dtype=float) * prob.B
    return str(sol.status), float(x[idx]), x
