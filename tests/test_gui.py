"""The PyBullet GUI paths on a virtual X display (Xvfb, Mesa's software OpenGL): ``render.py --gui``
and the env's ``render_mode="human"`` open a window, and a screenshot of the display shows the orange
robot. Skipped, saying why, where Xvfb (or Pillow's X11 screen grab) is missing; ``.ci/run`` installs
Debian's xvfb and Mesa."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
XVFB = shutil.which("Xvfb")

ON_LINUX = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the $DISPLAY checks are for X11 on Linux")
NEEDS_XVFB = pytest.mark.skipif(XVFB is None, reason="Xvfb is not installed (Debian: apt-get install -y xvfb "
                                                     "libgl1-mesa-dri libglx-mesa0; .ci/run does it)")

#: Seconds to wait for a window to show the robot before calling it a failure (a limit, not a speed test:
#: Mesa's software renderer on a loaded two-core machine opens the window in a few seconds).
WAIT = 180.0


def _has_x11_grab() -> bool:
    from PIL import features

    return bool(features.check("xcb"))


@pytest.fixture(scope="module")
def display():
    """A fresh Xvfb display (":N"), stopped afterwards."""
    if not _has_x11_grab():
        pytest.skip("this Pillow cannot grab an X11 screen (built without XCB)")
    read, write = os.pipe()
    proc = subprocess.Popen([XVFB, "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        pytest.fail("Xvfb started but gave no display number")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=30)


def screenshot(display: str) -> np.ndarray:
    from PIL import ImageGrab

    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB")).astype(float)


def robot_pixels(image: np.ndarray) -> int:
    """Pixels of the robot's orange (0.95, 0.45, 0.1), shaded: green about half of red, little blue. The
    table (green 0.7 of red), red obstacles (green 0.25 of red), grey floor and sky do not count."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return int(((r > 100) & (g > 0.3 * r) & (g < 0.6 * r) & (b < 0.25 * r)).sum())


def wait_for_robot(display: str, proc: subprocess.Popen, at_least: int) -> np.ndarray:
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the GUI process ended (status {proc.returncode}) before the robot showed: "
                        f"{proc.stderr.read()[-2000:]}")
        image = screenshot(display)
        if robot_pixels(image) >= at_least:
            return image
        time.sleep(0.5)
    pytest.fail(f"no window showed the robot within {WAIT:.0f} s (last screenshot: {robot_pixels(image)} robot pixels)")


def _path_file(tmp_path: Path) -> Path:
    path = tmp_path / "path.csv"
    path.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0.5,0.3,-0.2,0.4,0.5,0\n1.0,0.5,-0.3,0.8,0.6,0\n")
    return path


def _env(display: str) -> dict:
    return dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT))


@pytest.mark.slow
@ON_LINUX
@NEEDS_XVFB
def test_render_gui_opens_a_window_that_shows_the_robot(display, tmp_path):
    assert robot_pixels(screenshot(display)) == 0  # the bare display: no robot before the window
    cmd = [sys.executable, str(ROOT / "scripts" / "render.py"), str(_path_file(tmp_path)), "--scene", "table",
           "--gui", "--loop"]
    proc = subprocess.Popen(cmd, env=_env(display), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        image = wait_for_robot(display, proc, at_least=1000)
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100  # a shaded scene, not a flat fill
        proc.send_signal(signal.SIGINT)  # Ctrl-C closes the window
        assert proc.wait(timeout=60) == 130
        out, err = proc.stdout.read(), proc.stderr.read()
        assert "Traceback" not in err and "interrupted" in err
        assert out == ""  # PyBullet's OpenGL banner is kept off standard output
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
@ON_LINUX
@NEEDS_XVFB
def test_render_gui_without_loop_plays_once_and_exits(display, tmp_path):
    cmd = [sys.executable, str(ROOT / "scripts" / "render.py"), str(_path_file(tmp_path)), "--scene", "table", "--gui"]
    result = subprocess.run(cmd, env=_env(display), capture_output=True, text=True, timeout=WAIT)
    assert result.returncode == 0, result.stderr
    assert result.stdout == "" and result.stderr == ""


_HUMAN = """
import gymnasium as gym
import envs
env = gym.make("cellplan/IRB140Reach-v0", render_mode="human")
env.reset(seed=0)
print("stepping", flush=True)
while True:
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.1)
    if terminated or truncated:
        env.reset()
"""


@pytest.mark.slow
@ON_LINUX
@NEEDS_XVFB
def test_human_render_mode_shows_the_robot(display):
    proc = subprocess.Popen([sys.executable, "-c", _HUMAN], env=_env(display), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for_robot(display, proc, at_least=300)
    finally:
        proc.kill()
        proc.wait()


@ON_LINUX
def test_human_render_mode_without_a_display_is_an_error_not_an_exit():
    """Before, PyBullet printed "cannot connect to X server" and ended the whole process."""
    code = (
        "import gymnasium as gym, envs\n"
        "from envs.show.gui import DisplayError\n"
        "env = gym.make('cellplan/IRB140Reach-v0', render_mode='human')\n"
        "try:\n"
        "    env.reset(seed=0)\n"
        "except DisplayError as exc:\n"
        "    print('DisplayError:', exc)\n"
    )
    environ = dict(os.environ, PYTHONPATH=str(ROOT))
    environ.pop("DISPLAY", None)
    result = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "DisplayError: no display for a PyBullet GUI window ($DISPLAY is not set)" in result.stdout
