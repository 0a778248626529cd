"""Is a sampled trajectory one motion? Checks that its columns agree with each other and with the
robot's dynamics, so that a file whose time column was edited, whose positions jump, or whose torque
columns are zero or missing is refused before it reaches a controller (``scripts/export.py``).

Plain arrays in (t (M,) s; q, qd, qdd, tau (M, n) rad, rad/s, rad/s^2, N m), limits (n,) and an
optional inverse-dynamics callable; nothing here knows a robot model. For each interval k (between
samples k and k+1, length dt_k):

* the mean velocity ``(q[k+1] - q[k]) / dt_k`` is within ``1 + tolerance`` times the velocity limit, and
  the mean acceleration ``(qd[k+1] - qd[k]) / dt_k`` within ``1 + tolerance`` times the acceleration
  limit (the mean of a derivative is bounded by its bound: exact for any motion that meets its limits);
* the mean velocity agrees with the ``qd`` column: ``|mean - (qd[k] + qd[k+1]) / 2| <= tolerance * v_max
  + (1 + tolerance) * a_max * dt_k / 4`` (the largest gap between the two for a motion whose
  acceleration stays within ``a_max``; the first term allows rounding);
* with ``inverse_dynamics``, the torques are recomputed from (q, qd, qdd) and must be within ``1 +
  tolerance`` times the torque limit; a ``tau`` column must agree with them within ``tolerance`` times
  the torque limit.

Each failure is a ``ValueError`` with one sentence naming the sample, time, joint, value and limit.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from .dynamics import InverseDynamics, batch_inverse_dynamics

__all__ = ["check_motion"]


def _where(source: str, t: NDArray, k: int, j: int) -> str:
    return f"{source}, samples {k + 1}-{k + 2} (t = {t[k]:.4f}-{t[k + 1]:.4f} s): joint {j + 1}"


def check_motion(
    t: NDArray, q: NDArray, qd: NDArray, qdd: NDArray, *, max_velocity: NDArray, max_acceleration: NDArray,
    max_torque: Optional[NDArray] = None, tau: Optional[NDArray] = None,
    inverse_dynamics: Optional[InverseDynamics] = None, tolerance: float = 0.01, source: str = "trajectory",
) -> Optional[NDArray[np.float64]]:
    """Raise ValueError unless the samples are one motion within the limits (see the module docstring).
    Times must increase strictly (``trajopt.export.check_against_limits`` checks that first). Returns the
    recomputed torques (M, n) N m when ``inverse_dynamics`` is given, else None."""
    t, q, qd, qdd = (np.asarray(a, dtype=float) for a in (t, q, qd, qdd))
    v_max, a_max = np.asarray(max_velocity, dtype=float), np.asarray(max_acceleration, dtype=float)
    dt = np.diff(t)[:, None]
    mean_v = np.diff(q, axis=0) / dt
    mean_a = np.diff(qd, axis=0) / dt
    for name, mean, limit, unit in (("velocity", mean_v, v_max, "rad/s"), ("acceleration", mean_a, a_max, "rad/s^2")):
        ratio = np.abs(mean) / limit
        if np.any(ratio > 1.0 + tolerance):
            k, j = (int(x) for x in np.unravel_index(np.argmax(ratio), ratio.shape))
            deg = unit.replace("rad", "deg")
            raise ValueError(
                f"{_where(source, t, k, j)} moves at a mean {name} of {mean[k, j]:.6g} {unit} "
                f"({math.degrees(mean[k, j]):.1f} {deg}), {ratio[k, j]:.3f} times its limit "
                f"{limit[j]:.6g} {unit}: the time column and the positions do not make a motion within the limits"
            )
    gap = np.abs(mean_v - 0.5 * (qd[:-1] + qd[1:]))
    allowed = tolerance * v_max + (1.0 + tolerance) * a_max * dt / 4.0
    if np.any(gap > allowed):
        k, j = (int(x) for x in np.unravel_index(np.argmax(gap / allowed), gap.shape))
        raise ValueError(
            f"{_where(source, t, k, j)} moves at a mean {mean_v[k, j]:.6g} rad/s but its qd column says "
            f"{qd[k, j]:.6g} and {qd[k + 1, j]:.6g} rad/s: the qd column does not belong to these positions and times"
        )
    if inverse_dynamics is None:
        return None
    computed = batch_inverse_dynamics(inverse_dynamics, q, qd, qdd)
    if max_torque is not None:
        tau_max = np.asarray(max_torque, dtype=float)
        ratio = np.abs(computed) / tau_max
        if np.any(ratio > 1.0 + tolerance):
            k, j = (int(x) for x in np.unravel_index(np.argmax(ratio), ratio.shape))
            raise ValueError(
                f"{source}, sample {k + 1} (t = {t[k]:.4f} s): joint {j + 1} needs a torque of {computed[k, j]:.6g} N m "
                f"(the robot's dynamics on q, qd, qdd), {ratio[k, j]:.3f} times its limit {tau_max[j]:.6g} N m"
            )
        if tau is not None:
            off = np.abs(np.asarray(tau, dtype=float) - computed) / tau_max
            if np.any(off > tolerance):
                k, j = (int(x) for x in np.unravel_index(np.argmax(off), off.shape))
                raise ValueError(
                    f"{source}, sample {k + 1} (t = {t[k]:.4f} s): the tau{j + 1} column says {tau[k][j]:.6g} N m but "
                    f"the robot's dynamics give {computed[k, j]:.6g} N m ({off[k, j]:.1%} of the limit; retimed with "
                    "a payload? give the same --payload)"
                )
    return computed
