"""The thesis' Figures 5.4-5.9 (table) and 5.11-5.16 (clouded), each with the six-joint dynamics and the
three-link model side by side (matplotlib, Agg backend), one contact sheet per scene, and Figures 5.3
and 5.10 (the path in its cell: six rendered frames).

Figure numbers follow the thesis: angles, velocities, accelerations, torques (dotted: the torque
limits), s(t), s'(s). Every file is written atomically.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planners.thesis import ThesisRun  # noqa: E402
from cellio import atomic_path  # noqa: E402

#: First figure number per scene in the thesis (5.4 for the table, 5.11 for the clouded cell).
FIRST_FIGURE = {"table": 4, "clouded": 11}
#: (file stem, title, y label) of the six figures, in the thesis' order.
PANELS = (
    ("joint_angles", "Joint angles", "q [rad]"),
    ("joint_velocities", "Joint velocities", "qd [rad/s]"),
    ("joint_accelerations", "Joint accelerations", "qdd [rad/s^2]"),
    ("joint_torques", "Joint torques (dotted: limits)", "tau [N m]"),
    ("path_coordinate", "Path coordinate s(t)", "s"),
    ("velocity_profile", "Velocity profile s'(s)", "s' [1/s]"),
)


def _draw(ax, run: ThesisRun, kind: str) -> None:
    sm = run.samples
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if kind == "path_coordinate":
        ax.plot(sm.t, sm.s)
        ax.set_xlabel("time t [s]")
        return
    if kind == "velocity_profile":
        ax.plot(run.trajectory.s, np.sqrt(run.trajectory.b))
        ax.set_xlabel("path coordinate s")
        return
    values = {"joint_angles": sm.q, "joint_velocities": sm.qd, "joint_accelerations": sm.qdd,
              "joint_torques": sm.tau}[kind]
    for i in range(values.shape[1]):
        c = colors[i % len(colors)]
        ax.plot(sm.t, values[:, i], color=c, lw=1.2, label=f"joint {i + 1}")
        if kind == "joint_torques":
            for bound in run.limits.torque[:, i]:
                ax.axhline(bound, ls=":", color=c, lw=1)
    ax.set_xlabel("time t [s]")
    ax.legend(loc="best", fontsize=7, ncol=2)


def _caption(run: ThesisRun) -> str:
    return (f"{run.model}: T = {run.duration:.3f} s, torque active {run.torque_active:.1%}, "
            f"longest gap {run.longest_gap * 1e3:.1f} ms")


def scene_figures(scene: str, by_model: dict[str, ThesisRun], out_dir: str, dpi: int = 80) -> list[str]:
    """Write the six figures of ``scene`` (one file each, the models side by side) into ``out_dir``;
    returns their paths, named ``fig5_<n>_<stem>.png``."""
    os.makedirs(out_dir, exist_ok=True)
    runs = list(by_model.values())
    paths = []
    for offset, (stem, title, ylabel) in enumerate(PANELS):
        fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 3.4), squeeze=False, sharey=True)
        for ax, run in zip(axes[0], runs):
            _draw(ax, run, stem)
            ax.set_title(f"{title}: {run.model}", fontsize=9)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
        fig.suptitle(f"Figure 5.{FIRST_FIGURE.get(scene, 0) + offset} ({scene})", fontsize=10)
        fig.tight_layout()
        path = os.path.join(out_dir, f"fig5_{FIRST_FIGURE.get(scene, 0) + offset}_{stem}.png")
        paths.append(_save(fig, path, dpi))
    return paths


def contact_sheet(scene: str, by_model: dict[str, ThesisRun], path: str, dpi: int = 60) -> str:
    """All six figures of ``scene`` in one PNG (rows: the figures; columns: the models)."""
    runs = list(by_model.values())
    fig, axes = plt.subplots(len(PANELS), len(runs), figsize=(4.6 * len(runs), 2.3 * len(PANELS)), squeeze=False)
    for row, (stem, title, ylabel) in enumerate(PANELS):
        for col, run in enumerate(runs):
            ax = axes[row][col]
            _draw(ax, run, stem)
            ax.set_title(f"5.{FIRST_FIGURE.get(scene, 0) + row} {title}", fontsize=8)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
    for col, run in enumerate(runs):
        axes[0][col].annotate(_caption(run), (0.5, 1.25), xycoords="axes fraction", ha="center", fontsize=8)
    fig.tight_layout()
    return _save(fig, path, dpi)


def path_pictures(world, run: ThesisRun, path: str, frames: int = 6, size: tuple[int, int] = (320, 240)) -> str:
    """Figure 5.3 / 5.10: the robot in ``world`` at ``frames`` evenly spread times of ``run``'s six-joint
    motion, each frame stamped with its time, in one PNG at ``path``."""
    import imageio.v3 as iio

    from envs.show.playback import contact_sheet
    from envs.show.render import render

    sm = run.samples
    wrist = run.path[0, sm.q.shape[1]:]  # the three-link model holds joints 4-6 at these values
    picks = np.linspace(0, len(sm.t) - 1, frames).round().astype(int)
    images = []
    for k in picks:
        image = render(world, np.concatenate([sm.q[k], wrist]), *size)
        fig = plt.figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
        fig.figimage(image)
        fig.text(0.03, 0.92, f"t = {sm.t[k]:.3f} s", fontsize=8)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
        plt.close(fig)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, contact_sheet(images), extension=".png")
    return path


def _save(fig, path: str, dpi: int) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return path


def jerk_figure(scene: str, run: ThesisRun, traj, samples, path: str, dpi: int = 70) -> str:
    """The joint accelerations and jerks of the six-joint torque-only trajectory (its jerk: the finite
    difference of the sampled accelerations, spikes where s'' steps) beside the same path retimed with
    a jerk limit (dotted: the limits), one PNG at ``path``."""
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    free = run.samples
    jerk_free = np.diff(free.qdd, axis=0) / np.diff(free.t)[:, None]
    columns = ((f"torque only: T = {run.duration:.3f} s", free.t, free.qdd, free.t[:-1], jerk_free, None),
               (f"torque + jerk limit {traj.limits.jerk[1, 0]:g} rad/s^3: T = {traj.duration:.3f} s",
                samples.t, samples.qdd, samples.t, samples.qddd, traj.limits.jerk))
    fig, axes = plt.subplots(2, 2, figsize=(10.4, 6.2), squeeze=False, sharex="col")
    for col, (title, t, qdd, tj, qddd, bounds) in enumerate(columns):
        for i in range(qdd.shape[1]):
            c = colors[i % len(colors)]
            axes[0][col].plot(t, qdd[:, i], color=c, lw=1.1, label=f"joint {i + 1}")
            axes[1][col].plot(tj, qddd[:, i], color=c, lw=1.0)
            if bounds is not None:
                for b in bounds[:, i]:
                    axes[1][col].axhline(b, ls=":", color=c, lw=1)
        axes[0][col].set_title(title, fontsize=9)
        axes[0][col].set_ylabel("qdd [rad/s^2]")
        axes[1][col].set_ylabel("dddq [rad/s^3]")
        axes[1][col].set_xlabel("time t [s]")
        for ax in (axes[0][col], axes[1][col]):
            ax.grid(True, alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=7, ncol=2)
    fig.suptitle(f"Joint accelerations and jerks ({scene}, six-joint dynamics)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi)
