"""Real-time playback in a PyBullet GUI window (X11 on Linux, needs a display; under Xvfb with Mesa
it runs headless too, as the tests do).

PyBullet prints its OpenGL banner and thread chatter on the C standard output; ``play_gui`` sends that
to /dev/null for the window's lifetime so that scripts' own output stays clean. Rendering is paused
while the robot, the scene and the flange trace are loaded (each GUI command otherwise waits for a
frame: about 8 s instead of 1 s with Mesa's software renderer).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import time
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np

from envs.collision.bullet.client import pybullet as p
from envs.show.render import Camera
from envs.robot import Robot
from envs.collision.bullet.bodies import make_bodies
from scenes import Scene

if TYPE_CHECKING:
    from envs.show.motion import Motion

#: Colour (RGB 0..1) and width (pixels) of the flange trace drawn in the window.
TRACE_COLOR, TRACE_WIDTH = (1.0, 0.55, 0.0), 2.0


class DisplayError(RuntimeError):
    """A GUI window was asked for where there is no display."""


def require_display() -> None:
    """Raise ``DisplayError`` when a PyBullet GUI window cannot open (no X display on Linux). PyBullet
    kills the whole process instead of raising when it finds none, so this is checked first."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise DisplayError(
            "no display for a PyBullet GUI window ($DISPLAY is not set); render to a file with --out "
            "instead, or run on a desktop"
        )


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Send what C code writes to file descriptor 1 to /dev/null inside the block (Python's own
    ``sys.stdout`` is flushed first and works again after)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
        yield
    finally:
        with contextlib.suppress(Exception):
            ctypes.CDLL(None).fflush(None)
        os.dup2(saved, 1)
        os.close(saved)


def open_window(robot: Robot, scene: Scene, camera: Camera | None = None) -> tuple[int, int]:
    """Connect a PyBullet GUI client showing ``scene`` and ``robot`` (at q = 0) through ``camera``;
    returns (client id, robot body id). Call inside ``quiet_c_stdout`` to keep PyBullet's banner off."""
    require_display()
    cid = p.connect(p.GUI)
    if cid < 0:
        raise DisplayError("PyBullet could not open a GUI window")
    try:
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        cam = camera or Camera()
        p.resetDebugVisualizerCamera(cam.distance, cam.yaw, cam.pitch, list(cam.target), physicsClientId=cid)
        body = load_cell(cid, robot, scene)
    except BaseException:
        with contextlib.suppress(Exception):
            p.disconnect(cid)
        raise
    return cid, body


def load_cell(cid: int, robot: Robot, scene: Scene) -> int:
    """Empty the GUI client ``cid`` and load ``robot`` (at q = 0) and ``scene`` into it with rendering
    paused (it stays paused: turn ``COV_ENABLE_RENDERING`` on when the picture is complete); returns the
    robot's body id."""
    p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=cid)
    p.resetSimulation(physicsClientId=cid)
    body = p.loadURDF(robot.urdf_path(), useFixedBase=True, physicsClientId=cid)
    for obj in scene.objects:
        make_bodies(obj, cid)
    return body


def play_gui(robot: Robot, scene: Scene, motion: "Motion", loop: bool = False,
             camera: Camera | None = None, sleep: Callable[[float], None] = time.sleep) -> None:
    """Play ``motion`` in real time in a PyBullet GUI window showing ``scene``; returns when it has
    played (once, or until the window is closed when ``loop``). Ctrl-C closes the window."""
    require_display()
    if motion.dof != robot.dof:
        raise ValueError(f"{motion.source}: {motion.dof} joints, but {robot.name} has {robot.dof}")
    with quiet_c_stdout():
        cid, body = open_window(robot, scene, camera)
        try:
            flange = robot.fk(motion.at(np.linspace(0, motion.duration, 200)))[:, :3, 3]
            for a, b in zip(flange[:-1], flange[1:]):
                p.addUserDebugLine(a.tolist(), b.tolist(), list(TRACE_COLOR), TRACE_WIDTH, physicsClientId=cid)
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=cid)
            _play(cid, body, robot.dof, motion, loop, sleep)
        finally:
            with contextlib.suppress(Exception):
                p.disconnect(cid)


def _play(cid: int, body: int, dof: int, motion: "Motion", loop: bool, sleep: Callable[[float], None]) -> None:
    joints = list(range(dof))
    while True:
        start = time.perf_counter()
        while True:
            t = time.perf_counter() - start
            q = motion.at(min(t, motion.duration))
            if not p.isConnected(cid):
                return
            p.resetJointStatesMultiDof(body, joints, [[v] for v in q], physicsClientId=cid)
            if t >= motion.duration:
                break
            sleep(1.0 / 60.0)
        if not loop:
            sleep(1.0)
            return
        sleep(0.5)
