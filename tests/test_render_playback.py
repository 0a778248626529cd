"""Playback: reading path/trajectory CSVs, sampling, rendering to GIF/MP4 and a contact sheet, and the
render script's handling of bad input (one line, exit 1, no output left behind)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest

from envs.show import playback
from envs.collision.bullet.client import pybullet as p
from envs.show.render import Camera

ROOT = Path(__file__).resolve().parents[1]
SIZE = (160, 120)
Q0 = np.array([-0.6, 0.0, 0.0, 0.0, 0.0, 0.0])
Q1 = np.array([0.6, 0.5, -0.3, 0.8, 0.6, 0.0])


def write_trajectory(path: Path, duration: float = 1.0, rows: int = 11, n: int = 6, header=None) -> Path:
    """A trajectory CSV in the project's format: q from Q0 to Q1 linearly over ``duration`` s."""
    names = ["t"] + [f"{k}{i}" for k in ("q", "qd", "qdd", "tau") for i in range(1, n + 1)]
    t = np.linspace(0.0, duration, rows)
    q = Q0[:n] + (t / duration)[:, None] * (Q1[:n] - Q0[:n])
    qd = np.broadcast_to((Q1[:n] - Q0[:n]) / duration, q.shape)
    data = np.hstack([t[:, None], q, qd, np.zeros_like(q), np.zeros_like(q)])
    lines = [",".join(header or names)] + [",".join(f"{v:.17g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_path(path: Path, states) -> Path:
    states = np.asarray(states, dtype=float)
    lines = [",".join(f"q{i + 1}" for i in range(states.shape[1]))]
    lines += [",".join(f"{v:.17g}" for v in row) for row in states]
    path.write_text("\n".join(lines) + "\n")
    return path


def gif_frames(path) -> np.ndarray:
    return iio.imread(path, index=None)


def mp4_frames(path) -> np.ndarray:
    with imageio.get_reader(path) as reader:
        return np.stack([frame for frame in reader])


# ------------------------------------------------------------------------------------------ reading
def test_reads_trajectory_and_interpolates(tmp_path):
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    assert motion.timed and motion.duration == pytest.approx(1.0)
    assert motion.q.shape == (11, 6)
    np.testing.assert_allclose(motion.at(0.25), Q0 + 0.25 * (Q1 - Q0), atol=1e-12)
    np.testing.assert_allclose(motion.at([0.0, 5.0]), [Q0, Q1], atol=1e-12)  # clamped after the end


def test_path_is_timed_by_joint_speed(tmp_path):
    states = [Q0, Q0 + [0.3, 0, 0, 0, 0, 0], Q0 + [0.3, 0.4, 0, 0, 0, 0]]  # segments of 0.3 and 0.4 rad
    motion = playback.read_motion(write_path(tmp_path / "path.csv", states), dof=6, speed=0.5)
    assert not motion.timed
    np.testing.assert_allclose(motion.t, [0.0, 0.6, 1.4])
    np.testing.assert_allclose(motion.at(0.3), Q0 + [0.15, 0, 0, 0, 0, 0])


def test_frame_times_cover_the_clip():
    times = playback.frame_times(1.0, 30)
    assert len(times) == 31 and times[-1] == pytest.approx(1.0)
    assert len(playback.frame_times(0.0, 30)) == 1


BAD_FILES = {
    # name: (file text, words the message must contain)
    "another robot": ("t," + ",".join(f"q{i}" for i in range(1, 8)) + "\n0,0,0,0,0,0,0,0\n",
                      ["line 1", "7 joint columns", "6 joints"]),
    "missing column": ("t,q1,q2,q4,q5,q6\n0,0,0,0,0,0\n", ["line 1", "missing column q3"]),
    "not a number": ("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0,0,abc,0,0,0\n", ["line 3", "q3", "'abc'"]),
    "time goes back": ("t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n",
                       ["line 4", "does not increase"]),
    "short row": ("q1,q2,q3,q4,q5,q6\n0,0,0,0,0\n", ["line 2", "5 values"]),
    "no rows": ("q1,q2,q3,q4,q5,q6\n", ["no rows"]),
    "empty": ("", ["line 1", "empty"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_files_name_the_file_and_line(tmp_path, case):
    text, words = BAD_FILES[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(playback.MotionFileError) as info:
        playback.read_motion(path, dof=6, robot_name="irb140")
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    for word in words:
        assert word in message


def test_missing_file_is_a_value_error_and_file_not_found(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        playback.read_motion(tmp_path / "nope.csv", dof=6)
    with pytest.raises(FileNotFoundError):
        playback.read_motion(tmp_path / "nope.csv", dof=6)


# ------------------------------------------------------------------------------------------ rendering
def test_trajectory_to_gif_and_contact_sheet(make_world, tmp_path):
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    out, sheet = tmp_path / "run.gif", tmp_path / "sheet.png"
    result = playback.render_motion(make_world("table"), motion, out, sheet, fps=10, size=SIZE, progress=False)
    frames = gif_frames(out)
    assert abs(len(frames) - 10 * 1.0) <= 1 and result.frames == len(frames)
    assert frames.shape[1:3] == (SIZE[1], SIZE[0])
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0  # the robot moved
    image = iio.imread(sheet)
    w, h = SIZE
    assert image.shape[:2] == (2 * h + 4, 3 * w + 2 * 4)  # 6 frames, 3 columns, 4-pixel gaps
    assert sorted(os.listdir(tmp_path)) == ["run.gif", "sheet.png", "traj.csv"]  # no temporary files left


def test_path_to_mp4(make_world, tmp_path):
    states = [Q0, Q0 + [0.5, 0.2, 0, 0, 0, 0], Q1]
    motion = playback.read_motion(write_path(tmp_path / "path.csv", states), dof=6, speed=2.0)
    out = tmp_path / "run.mp4"
    playback.render_motion(make_world("table"), motion, out, fps=12, size=SIZE, progress=False)
    frames = mp4_frames(out)
    assert abs(len(frames) - 12 * motion.duration) <= 1
    assert frames.shape[1:3] == (SIZE[1], SIZE[0])
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0


def test_sheet_alone_renders_only_its_frames(make_world, tmp_path, monkeypatch):
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    result = playback.render_motion(make_world("table"), motion, sheet=tmp_path / "s.png", fps=30, size=SIZE,
                                    progress=False)
    assert result.rendered == 6 and result.frames == 31


def test_interrupted_render_leaves_nothing(make_world, tmp_path, monkeypatch):
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    calls = []

    def flaky(world, q, width, height, camera):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return np.zeros((height, width, 3), np.uint8)

    monkeypatch.setattr(playback, "render", flaky)
    with pytest.raises(KeyboardInterrupt):
        playback.render_motion(make_world("table"), motion, tmp_path / "run.mp4", tmp_path / "sheet.png",
                               fps=10, size=SIZE, progress=False)
    assert sorted(os.listdir(tmp_path)) == ["traj.csv"]


def test_flange_trace_projects_onto_the_robot(make_world):
    """The projection used for the trace matches TinyRenderer's: the flange's pixel shows the robot."""
    world = make_world("table")
    width, height, cam = 320, 240, Camera()
    q = np.array([0.3, 0.4, -0.2, 0.0, 0.8, 0.0])
    world.set_configuration(q)
    view, proj = playback.camera_matrices(cam, width, height)
    _, _, _, _, seg = p.getCameraImage(width, height, view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist(),
                                       renderer=p.ER_TINY_RENDERER, physicsClientId=world.client)
    seg = np.asarray(seg).reshape(height, width)
    px, front = playback.project(world.robot.fk(q)[None, :3, 3], cam, width, height)
    assert front[0]
    x, y = int(px[0, 0]), int(px[0, 1])
    window = seg[max(0, y - 3):y + 4, max(0, x - 3):x + 4] & ((1 << 24) - 1)  # body id in the low 24 bits
    assert np.any(window == world.robot_id)


def test_bad_output_names(make_world, tmp_path):
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        playback.render_motion(make_world("table"), motion, tmp_path / "run.avi", size=SIZE)
    with pytest.raises(ValueError, match="even"):
        playback.render_motion(make_world("table"), motion, tmp_path / "run.mp4", size=(161, 120))
    with pytest.raises(ValueError):
        playback.parse_size("640by480")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the $DISPLAY check is for X11 on Linux")
def test_gui_without_display_is_a_clear_error(monkeypatch, robot, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    motion = playback.read_motion(write_trajectory(tmp_path / "traj.csv"), dof=6)
    import scenes

    with pytest.raises(playback.DisplayError, match=r"\$DISPLAY"):
        playback.play_gui(robot, scenes.load("table"), motion)


# ------------------------------------------------------------------------------------------ the script
def run_script(*args, env=None):
    environ = dict(os.environ, **(env or {}))
    environ.pop("DISPLAY", None)
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "render.py"), *map(str, args)],
                          capture_output=True, text=True, env=environ, timeout=120)


def test_script_renders_gif_and_sheet(tmp_path):
    traj = write_trajectory(tmp_path / "traj.csv", duration=0.5, rows=6)
    out, sheet = tmp_path / "run.gif", tmp_path / "sheet.png"
    result = run_script(traj, "--scene", "table", "--out", out, "--sheet", sheet, "--fps", 10, "--size", "160x120")
    assert result.returncode == 0, result.stderr
    assert len(gif_frames(out)) == 6 and sheet.is_file()


SCRIPT_CASES = {
    "another robot": ("t,q1,q2,q3,q4,q5,q6,q7\n0,0,0,0,0,0,0,0\n", "7 joint columns"),
    "missing column": ("t,q1,q2,q4,q5,q6\n0,0,0,0,0,0\n", "missing column q3"),
    "not a number": ("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0,x,0,0,0,0\n", "line 3"),
    "missing file": (None, "no such file"),
}


@pytest.mark.parametrize("case", sorted(SCRIPT_CASES))
def test_script_bad_input_one_line_and_no_output(tmp_path, case):
    text, words = SCRIPT_CASES[case]
    src = tmp_path / "in.csv"
    if text is not None:
        src.write_text(text)
    out = tmp_path / "run.mp4"
    result = run_script(src, "--scene", "table", "--out", out, "--size", "160x120")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert words in lines[0] and str(src) in lines[0]
    assert sorted(os.listdir(tmp_path)) == (["in.csv"] if text is not None else [])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the $DISPLAY check is for X11 on Linux")
def test_script_gui_without_display(tmp_path):
    traj = write_trajectory(tmp_path / "traj.csv")
    result = run_script(traj, "--scene", "table", "--gui")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "$DISPLAY" in result.stderr and len(result.stderr.strip().splitlines()) == 1
