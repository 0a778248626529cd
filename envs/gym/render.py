"""The env's renderer: what an env's ``render()`` needs, kept on the show side of the house so that the
env itself imports no PyBullet (the env builds an ``EnvRenderer`` on its first ``render()``)."""

from __future__ import annotations

import numpy as np

from envs.collision.bullet.client import pybullet as p
from envs.collision.bullet.world import World
from envs.show.render import Camera, render


class EnvRenderer:
    """What an env's ``render()`` needs, kept on the renderer side so that the env imports no PyBullet.

    ``mode="rgb_array"``: ``frame(scene, q)`` returns a TinyRenderer picture (height, width, 3) uint8
    through ``camera`` from a PyBullet ``World`` of ``robot`` that this renderer builds on first use and
    owns (the env's collision checker may be any backend). ``mode="human"``: ``frame`` shows the arm in
    a PyBullet GUI window (needs a display; one per process) and returns None."""

    def __init__(self, robot, mode: str, size: tuple[int, int] = (320, 240), camera: Camera | None = None):
        self.robot, self.mode, self.size, self.camera = robot, mode, size, camera
        self._world: World | None = None
        self._gui: int | None = None
        self._gui_scene = None
        self._gui_robot: int | None = None

    def frame(self, scene, q) -> np.ndarray | None:
        """The picture of ``robot`` at ``q`` (rad) in ``scene``, or None in human mode (shown instead)."""
        if self.mode == "rgb_array":
            if self._world is None:
                self._world = World(self.robot, scene)
            elif self._world.scene is not scene:
                self._world.set_scene(scene)
            return render(self._world, q, self.size[0], self.size[1], self.camera)
        self._show(scene, q)
        return None

    def _show(self, scene, q) -> None:
        # The window is the one render.py --gui opens (camera, no debug panels, rendering paused while
        # loading, the OpenGL banner kept off stdout); without a display it raises DisplayError
        # instead of PyBullet ending the process.
        from envs.show.gui import load_cell, open_window, quiet_c_stdout

        if self._gui is None:
            with quiet_c_stdout():
                self._gui, self._gui_robot = open_window(self.robot, scene, self.camera)
        elif self._gui_scene is not scene:
            self._gui_robot = load_cell(self._gui, self.robot, scene)
        if self._gui_scene is not scene:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=self._gui)
            self._gui_scene = scene
        p.resetJointStatesMultiDof(
            self._gui_robot, list(range(len(q))), [[float(v)] for v in q], physicsClientId=self._gui
        )

    def close_window(self) -> None:
        """Close the GUI window, if one is open (idempotent)."""
        if self._gui is not None:
            try:
                p.disconnect(physicsClientId=self._gui)
            except p.error:
                pass
            self._gui = None
            self._gui_scene = None

    def close(self) -> None:
        """Close the picture world and the GUI window (idempotent)."""
        if self._world is not None:
            self._world.close()
            self._world = None
        self.close_window()
