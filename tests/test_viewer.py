"""The browser viewer (viser): serving on loopback, port fallback, trajectories, playback, recordings,
the view script, and (when Debian's chromium is installed) that a headless browser draws the scene."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import scenes
from envs.show import playback
from envs.show.viewer import Viewer

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.zeros(6)
Q1 = np.array([1.0, 0.5, -0.3, 0.8, 0.6, 0.0])
CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install -y chromium)"
)
#: Flags for headless Chromium that draw viser's WebGL canvas here (software GL through SwiftShader).
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
    "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
]


def write_trajectory(path: Path, q0=Q0, q1=Q1, duration=1.0) -> Path:
    t = np.linspace(0.0, duration, 6)
    q = q0 + (t / duration)[:, None] * (q1 - q0)
    lines = ["t," + ",".join(f"q{i}" for i in range(1, 7))] + [
        ",".join(f"{v:.17g}" for v in (ti, *qi)) for ti, qi in zip(t, q)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def viewer(robot):
    v = Viewer(scenes.load("table"), robot, port=0)
    yield v
    v.stop()


def get(url: str) -> str:
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.read().decode("utf-8", "replace")


def test_serves_its_page_on_loopback(viewer):
    assert viewer.url.startswith("http://127.0.0.1:") and viewer.port > 0
    page = get(viewer.url)
    assert "<html" in page.lower() and "<script" in page


def test_busy_port_falls_back_to_a_free_one(robot):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        taken = busy.getsockname()[1]
        with Viewer(scenes.load("table"), robot, port=taken) as v:
            assert v.port != taken
            assert "<html" in get(v.url).lower()


def test_trajectories_side_by_side(viewer, robot):
    viewer.add_trajectory("classical", [0.0, 1.0], [Q0, Q1])
    viewer.add_trajectory("learned", [0.0, 2.0], [Q0, -Q1])
    assert viewer.names == ["classical", "learned"] and viewer.duration == pytest.approx(2.0)
    viewer.set_time(0.5)
    assert viewer.time == pytest.approx(0.5)
    assert viewer._joint_text[0].value.startswith("+0.500 rad")  # read-out of the first trajectory
    viewer._readout_for.value = "learned"
    assert viewer._joint_text[0].value.startswith("-0.250 rad")
    frame = viewer._ghosts[0].frames[2]  # link 2 follows the link frames of q(0.5)
    np.testing.assert_allclose(frame.position, robot.link_frames(0.5 * Q1)[2][:3, 3], atol=1e-6)
    viewer._ghosts[1].checkbox.value = False
    assert not any(node.visible for node in viewer._ghosts[1].nodes)
    with pytest.raises(ValueError, match="7 joints"):
        viewer.add_trajectory("seven", [0.0, 1.0], np.zeros((2, 7)))
    with pytest.raises(ValueError, match="already"):
        viewer.add_trajectory("classical", [0.0, 1.0], [Q0, Q1])


def test_play_and_pause(viewer):
    viewer.add_trajectory("a", [0.0, 5.0], [Q0, Q1])
    viewer.play()
    time.sleep(0.4)
    viewer.pause()
    assert 0.0 < viewer.time < 5.0 and not viewer.playing


def test_recording_is_written(viewer, tmp_path):
    viewer.add_motion("a", playback.read_motion(write_trajectory(tmp_path / "a.csv"), dof=6))
    written = viewer.record(tmp_path / "run.viser", fps=10)
    assert written == [str(tmp_path / "run.viser"), str(tmp_path / "run.html")]
    assert (tmp_path / "run.viser").stat().st_size > 1000
    assert "__VISER_EMBED_DATA__" in (tmp_path / "run.html").read_text()
    assert sorted(os.listdir(tmp_path)) == ["a.csv", "run.html", "run.viser"]
    with pytest.raises(ValueError, match=r"\.viser"):
        viewer.record(tmp_path / "run.bin")


# ------------------------------------------------------------------------------------------ the script
def view_script(*args):
    return [sys.executable, str(ROOT / "scripts" / "view.py"), *map(str, args)]


def test_script_records_and_exits(tmp_path):
    a, b = write_trajectory(tmp_path / "classical.csv"), write_trajectory(tmp_path / "learned.csv", q1=-Q1)
    result = subprocess.run(view_script("--scene", "table", a, b, "--record", tmp_path / "out.viser"),
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out.viser").stat().st_size > 1000 and (tmp_path / "out.html").is_file()


def test_script_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "seven.csv"
    bad.write_text("t,q1,q2,q3,q4,q5,q6,q7\n0,0,0,0,0,0,0,0\n")
    result = subprocess.run(view_script("--scene", "table", bad, "--record", tmp_path / "out.viser"),
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "7 joint columns" in result.stderr
    assert not (tmp_path / "out.viser").exists()


def test_script_serves_until_ctrl_c(tmp_path):
    traj = write_trajectory(tmp_path / "a.csv")
    proc = subprocess.Popen(view_script("--scene", "table", traj, "--port", 0), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line).group(0)
        assert "<html" in get(url).lower()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_script_says_when_the_port_asked_for_is_busy(tmp_path):
    """Before, view.py moved to the next port without a word."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        taken = busy.getsockname()[1]
        proc = subprocess.Popen(view_script("--scene", "table", "--port", taken), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            url = re.search(r"http://127\.0\.0\.1:(\d+)/", proc.stdout.readline())
            port = int(url.group(1))
            assert port != taken
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=20) == 0
            assert (f"view.py: port {taken} on 127.0.0.1 is busy; listening on port {port} instead"
                    in proc.stderr.read())
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_viewer_keeps_the_port_asked_for(robot):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        taken = busy.getsockname()[1]
        with Viewer(scenes.load("table"), robot, port=taken) as v:
            assert v.requested_port == taken and v.port != taken


# ------------------------------------------------------------------------------------------ in a browser
def assert_shows_the_scene(png: Path) -> None:
    """Not blank: many colours, spread, mostly not the white page, and the orange robot is there."""
    image = iio.imread(png)[:, :, :3].astype(int)
    colours = len(np.unique(image.reshape(-1, 3), axis=0))
    background = np.all(image > 245, axis=2).mean()
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    orange = ((r > 120) & (r - g > 60) & (g - b > 30) & (b < 60)).sum()  # the first ghost, not the table
    assert colours > 500, f"only {colours} colours"
    assert image.std() > 20 and background < 0.7, f"std {image.std():.1f}, {background:.0%} white"
    assert orange > 2000, f"only {orange} orange (robot) pixels"


@pytest.mark.slow
@needs_chromium
def test_chromium_draws_the_live_scene(viewer, tmp_path):
    viewer.add_trajectory("a", [0.0, 1.0], [Q0, Q1])
    viewer.set_time(0.5)
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
           "--window-size=800,600", "--virtual-time-budget=10000", viewer.url]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and shot.is_file(), result.stderr[-2000:]
    assert_shows_the_scene(shot)


def cdp_screenshot(url: str, out: Path, wait: float = 8.0) -> None:
    """Open ``url`` in headless Chromium and save a screenshot after ``wait`` s of real time, through the
    DevTools protocol: ``--screenshot`` with ``--virtual-time-budget`` never finishes on a recording's
    page (its playback never lets the page go idle)."""
    from websockets.sync.client import connect

    profile = tempfile.mkdtemp(prefix="cellplan-chromium-")
    proc = subprocess.Popen([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--window-size=800,600",
                             "--remote-debugging-port=0", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:
            match = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if match:
                break
        else:
            raise AssertionError("chromium did not start its DevTools server")
        targets = json.loads(get(f"http://127.0.0.1:{match.group(1)}/json"))
        page = next(t for t in targets if t["type"] == "page")
        with connect(page["webSocketDebuggerUrl"], max_size=None) as ws:
            def call(ident, method, **params):
                ws.send(json.dumps({"id": ident, "method": method, "params": params}))
                while True:
                    message = json.loads(ws.recv(timeout=60))
                    if message.get("id") == ident:
                        return message

            call(1, "Page.navigate", url=url)
            time.sleep(wait)
            out.write_bytes(base64.b64decode(call(2, "Page.captureScreenshot", format="png")["result"]["data"]))
    finally:
        proc.kill()
        proc.wait()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.mark.slow
@needs_chromium
def test_recording_page_plays_without_python(viewer, tmp_path):
    viewer.add_trajectory("a", [0.0, 1.0], [Q0, Q1])
    _, page = viewer.record(tmp_path / "run.viser", fps=10)
    viewer.stop()  # nothing serves it: the page holds the client and the recording
    shot = tmp_path / "rec.png"
    cdp_screenshot(Path(page).resolve().as_uri(), shot)
    assert_shows_the_scene(shot)


def test_a_urdf_robot_is_drawn_with_its_mesh_links_as_the_checked_hulls():
    """The Panda's links are meshes: each is drawn as the convex hull both backends check, in place
    (its bounds are those of the hull's vertices posed in the link frame), not as a stand-in shape."""
    from envs import Robot
    from envs.show.viewer import link_meshes

    panda = Robot.load("panda")
    drawn = link_meshes(panda)
    assert len(drawn) == len(panda.links)
    meshes = 0
    for link, mesh in zip(panda.links, drawn):
        points = [np.asarray(s.vertices) @ s.pose[:3, :3].T + s.pose[:3, 3] for s in link.shapes if s.kind == "mesh"]
        if not points or len(points) != len(link.shapes):
            continue
        meshes += 1
        points = np.vstack(points)
        assert np.allclose(mesh.bounds, [points.min(axis=0), points.max(axis=0)], atol=1e-9)
        assert mesh.is_watertight and np.ptp(mesh.bounds, axis=0).max() < 0.5  # metres: a Panda link
    assert meshes >= 7
