"""Headless pictures of a world: PyBullet's TinyRenderer through a fixed camera that shows the cell
(``Camera``, ``camera_matrices``, ``render``). The env's renderer (``envs.gym.render``) and the GUI use it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.collision.bullet.client import pybullet as p
from envs.collision.bullet.world import World


@dataclass(frozen=True)
class Camera:
    """An orbit camera: looks at ``target`` (m) from ``distance`` (m) at ``yaw``/``pitch`` (degrees,
    PyBullet's convention), with a vertical field of view ``fov`` (degrees)."""

    target: tuple[float, float, float] = (0.25, 0.0, 0.45)
    distance: float = 2.6
    yaw: float = 50.0
    pitch: float = -25.0
    fov: float = 45.0

    @classmethod
    def parse(cls, text: str) -> "Camera":
        """From ``"yaw,pitch,distance"`` or ``"yaw,pitch,distance,tx,ty,tz"`` (degrees, metres)."""
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise ValueError(f"camera {text!r}: expected numbers 'yaw,pitch,distance[,tx,ty,tz]'") from None
        if len(values) not in (3, 6) or values[2] <= 0:
            raise ValueError(f"camera {text!r}: expected 'yaw,pitch,distance[,tx,ty,tz]' with distance > 0")
        target = tuple(values[3:]) if len(values) == 6 else cls.target
        return cls(target=target, distance=values[2], yaw=values[0], pitch=values[1])


#: Near and far clipping planes (m) of every picture.
NEAR, FAR = 0.05, 20.0


def camera_matrices(camera: Camera, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The view and projection matrices (4x4, acting on column vectors) of ``camera`` at this image
    size, as ``render`` uses them."""
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=list(camera.target), distance=camera.distance, yaw=camera.yaw, pitch=camera.pitch,
        roll=0, upAxisIndex=2,
    )
    proj = p.computeProjectionMatrixFOV(camera.fov, width / height, NEAR, FAR)
    # PyBullet returns OpenGL's column-major 16-vectors
    return np.array(view).reshape(4, 4).T, np.array(proj).reshape(4, 4).T


def render(world: World, q=None, width: int = 640, height: int = 480, camera: Camera | None = None) -> np.ndarray:
    """An RGB picture (height, width, 3) uint8 of the world, with the robot at ``q`` when given."""
    if q is not None:
        world.set_configuration(q)
    view, proj = camera_matrices(camera or Camera(), width, height)
    _, _, rgba, _, _ = p.getCameraImage(
        width, height, view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist(), renderer=p.ER_TINY_RENDERER,
        lightDirection=[1.0, 1.5, 3.0], shadow=1, physicsClientId=world.client,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
