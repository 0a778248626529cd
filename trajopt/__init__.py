"""trajopt: time-optimal (and time-energy-optimal) retiming of joint-space paths.

Pipeline: ``Path(states)`` fits a C2 spline q(s), s in [0, 1], through a planner's states (compiled,
:mod:`trajopt.spline`); the limits are objects (:mod:`trajopt.constraints`: one class per kind, any list
of them, ``Limits(velocity, acceleration, torque, jerk=..., extra=[...])`` builds it);
``retime(path, Limits(...), inverse_dynamics)`` finds the fastest speed profile on a grid that holds
the path's states (refined until the sampled trajectory meets the limits, :mod:`trajopt.grid`) and
returns a :class:`Trajectory`: for gamma = 0 by compiled reachability (:mod:`trajopt.reachability`,
:mod:`trajopt.polish`), for gamma > 0 (time-energy) or ``method="socp"`` by the SOCP of Verscheure
et al. (2009) with Clarabel (:mod:`trajopt.socp`), with a jerk limit by a convex-concave procedure
(:mod:`trajopt.jerk`) solved by a compiled interior-point method (:mod:`trajopt.jerk_ipm`; Clarabel SOCPs
as the reference and for gamma > 0); ``traj.sample(dt)`` gives t, q, qd, qdd, tau (and the jerk)
arrays; ``check_trajectory`` re-checks the spline with a validity callable; ``trajopt.plots`` draws
the thesis' figures. SI units throughout (rad, s, N m). No simulator or planner imports; numba is
loaded with the package (the path spline is compiled, ``trajopt.spline``).
"""

from .check import check_trajectory, fit_checked_path
from .dynamics import batch_inverse_dynamics, path_dynamics
from .limits import Limits
from .path import Path
from .grid import DEFAULT_GRID, auto_grid, make_grid
from .retime import retime
from .samples import Samples, load_csv, save_csv
from .trajectory import Trajectory

__all__ = [
    "Path",
    "Limits",
    "retime",
    "Trajectory",
    "Samples",
    "check_trajectory",
    "fit_checked_path",
    "save_csv",
    "load_csv",
    "batch_inverse_dynamics",
    "path_dynamics",
    "make_grid",
    "auto_grid",
    "DEFAULT_GRID",
    "plot_trajectory",
]


def __getattr__(name: str):
    if name == "plot_trajectory":  # lazy: keeps matplotlib out of `import trajopt`
        from .plots import plot_trajectory

        return plot_trajectory
    raise AttributeError(f"module 'trajopt' has no attribute {name!r}")
