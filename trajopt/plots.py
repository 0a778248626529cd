"""Figures of a retimed trajectory, as in the thesis' Figures 5.4-5.9 (matplotlib, Agg backend).

joint angles, joint velocities (dotted: limits), joint accelerations (dotted: limits), joint
torques (dotted: limits; only with inverse dynamics), joint jerks (dotted: limits; only for a
jerk-limited trajectory), s(t), and s'(s) with the velocity limit
curve (the largest s' the velocity limits allow at each s).
"""

from __future__ import annotations

import os
from typing import Optional

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cellio import atomic_path  # noqa: E402
from .trajectory import Samples, Trajectory  # noqa: E402

__all__ = ["plot_trajectory"]


def _save(fig, path: str, dpi: int) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return path


def _joint_figure(t, y, lim: Optional[np.ndarray], ylabel: str, title: str):
    fig, ax = plt.subplots(figsize=(7, 4))
    n = y.shape[1]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(n):
        c = colors[i % len(colors)]
        ax.plot(t, y[:, i], color=c, label=f"joint {i + 1}")
        if lim is not None:
            ax.plot(t[[0, -1]], [lim[1, i]] * 2, ":", color=c, lw=1)
            ax.plot(t[[0, -1]], [lim[0, i]] * 2, ":", color=c, lw=1)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


def plot_trajectory(
    traj: Trajectory, out_dir: "str | os.PathLike", dt: float = 1e-3, prefix: str = "", dpi: int = 100,
    samples: Optional[Samples] = None,
) -> list[str]:
    """Write the PNG figures of `traj` into `out_dir` (created if needed); returns their paths.

    Files: {prefix}joint_angles.png, joint_velocities.png, joint_accelerations.png,
    joint_torques.png (when torques are available), joint_jerks.png (for a jerk-limited trajectory),
    path_coordinate.png (s(t)),
    velocity_profile.png (s'(s) with the velocity limit curve). Sampled every `dt` seconds
    unless `samples` is given. Each file is written atomically.
    """
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    sm = samples if samples is not None else traj.sample(dt)
    lim = traj.limits
    paths = []

    def target(name: str) -> str:
        return os.path.join(out_dir, f"{prefix}{name}.png")

    paths.append(_save(_joint_figure(sm.t, sm.q, None, "q [rad]", "Joint angles"), target("joint_angles"), dpi))
    paths.append(_save(_joint_figure(sm.t, sm.qd, lim.velocity, "qd [rad/s]", "Joint velocities (dotted: limits)"),
                       target("joint_velocities"), dpi))
    paths.append(_save(_joint_figure(sm.t, sm.qdd, lim.acceleration, "qdd [rad/s^2]",
                                     "Joint accelerations (dotted: limits)"), target("joint_accelerations"), dpi))
    if sm.tau is not None:
        paths.append(_save(_joint_figure(sm.t, sm.tau, lim.torque, "tau [N m]", "Joint torques (dotted: limits)"),
                           target("joint_torques"), dpi))
    if sm.qddd is not None:
        paths.append(_save(_joint_figure(sm.t, sm.qddd, lim.jerk, "dddq [rad/s^3]", "Joint jerks (dotted: limits)"),
                           target("joint_jerks"), dpi))

    s, _, _ = traj.state_at(sm.t) if sm.s is None else (sm.s, None, None)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(sm.t, s)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("path coordinate s")
    ax.set_title("Path coordinate s(t)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(_save(fig, target("path_coordinate"), dpi))

    fig, ax = plt.subplots(figsize=(7, 4))
    ss = np.linspace(0.0, 1.0, max(400, 4 * len(traj.s)))
    ax.plot(traj.s, np.sqrt(traj.b), label="s'(s), solution")
    if lim.velocity is not None:
        ax.plot(ss, traj.velocity_limit_curve(ss), ":", color="k", label="velocity limit curve")
        top = np.max(np.sqrt(traj.b))
        ax.set_ylim(0, 1.5 * top if top > 0 else 1.0)
    ax.set_xlabel("path coordinate s")
    ax.set_ylabel("s' [1/s]")
    ax.set_title("Velocity profile")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    paths.append(_save(fig, target("velocity_profile"), dpi))
    return paths
