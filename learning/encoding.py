"""A fixed-size encoding of a scene for learned models: an occupancy grid of the robot's workspace.

Why a grid and not a list of obstacle parameters: scenes hold any number of objects of four kinds
(boxes, cylinders, spheres, meshes) in any order; a grid has one size for all of them, needs no
ordering or padding rule, and is what Ichter et al. (2018) conditioned their sampler on. The grid is
coarse on purpose (12.5 cm cells over the 0.81 m reach): it tells a model where the free space is,
not the exact geometry (the collision checker stays the judge of validity).

Cell centres lie on a regular grid over ``GridSpec.lower`` .. ``GridSpec.upper`` (m, robot base frame);
a cell is occupied (1.0) when its centre lies inside an object, dilated by half a cell diagonal so
that thin objects (a 2 cm shelf board) are not missed between centres. The floor is left out (it is
in every scene).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import Delaunay

from scenes import Scene, SceneObject, quaternion_matrix


@dataclass(frozen=True)
class GridSpec:
    """The workspace box (m) and the number of cells along x, y, z."""

    lower: tuple[float, float, float] = (-1.0, -1.0, 0.0)
    upper: tuple[float, float, float] = (1.0, 1.0, 1.5)
    shape: tuple[int, int, int] = (16, 16, 12)

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(np.prod(self.shape))

    def centres(self) -> np.ndarray:
        """Cell centres, (X*Y*Z, 3) m, x slowest."""
        axes = [
            lo + (np.arange(n) + 0.5) * (hi - lo) / n for lo, hi, n in zip(self.lower, self.upper, self.shape)
        ]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    @property
    def cell(self) -> np.ndarray:
        """Cell edge lengths (3,) m."""
        return (np.array(self.upper) - np.array(self.lower)) / np.array(self.shape)

    def to_dict(self) -> dict:
        """Plain data for model and dataset files."""
        return {k: list(v) for k, v in asdict(self).items()}


DEFAULT_GRID = GridSpec()


def occupancy(scene: Scene, grid: GridSpec = DEFAULT_GRID) -> np.ndarray:
    """The scene's occupancy grid, flattened: (grid.size,) float32 in {0, 1}."""
    centres = _centres(grid)
    pad = 0.5 * float(np.linalg.norm(grid.cell))
    occupied = np.zeros(len(centres), dtype=bool)
    objects = [o for o in scene.objects if o.role != "floor"]
    boxes = [o for o in objects if o.type == "box"]
    if boxes:  # all boxes in one batched test (the common case: a query's scene code costs little)
        rot = np.array([quaternion_matrix(o.orientation) for o in boxes])  # (B, 3, 3)
        local = (centres[None] - np.array([o.position for o in boxes])[:, None]) @ rot
        half = np.array([o.size for o in boxes], dtype=float)[:, None, :] / 2 + pad
        occupied |= np.all(np.abs(local) <= half, axis=2).any(axis=0)
    for obj in objects:
        if obj.type != "box":
            occupied |= _inside(obj, centres, pad)
    return occupied.astype(np.float32)


_CENTRES: dict = {}


def _centres(grid: GridSpec) -> np.ndarray:
    """``grid.centres()``, computed once per grid."""
    if grid not in _CENTRES:
        _CENTRES[grid] = grid.centres()
    return _CENTRES[grid]


def _inside(obj: SceneObject, points: np.ndarray, pad: float) -> np.ndarray:
    """Whether each point lies inside the object grown by ``pad`` (m)."""
    rot = quaternion_matrix(obj.orientation)
    local = (points - np.array(obj.position)) @ rot  # into the object's frame
    if obj.type == "box":
        return np.all(np.abs(local) <= np.array(obj.size) / 2 + pad, axis=1)
    if obj.type == "cylinder":
        radius, height = obj.size
        radial = np.hypot(local[:, 0], local[:, 1])
        return (radial <= radius + pad) & (np.abs(local[:, 2]) <= height / 2 + pad)
    if obj.type == "sphere":
        return np.linalg.norm(local, axis=1) <= obj.size[0] + pad
    inside = np.zeros(len(points), dtype=bool)
    for part in obj.mesh.parts:
        verts = obj.mesh.vertices[part]
        centre = verts.mean(axis=0)
        grown = centre + (verts - centre) * (1 + pad / max(1e-9, np.linalg.norm(verts - centre, axis=1).min()))
        inside |= Delaunay(grown).find_simplex(local) >= 0
    return inside


#: Features per named object in ``object_pose_features``: x, y, z (m), cos and sin of its heading.
POSE_FEATURES = 5


def object_pose_features(scene: Scene, names: tuple[str, ...] | list[str]) -> np.ndarray:
    """The poses of the named objects, in that order: (len(names) * 5,) float32, per object its centre
    x, y, z (m, robot base frame) and the cosine and sine of its heading (the yaw of its local x axis).
    An object the scene lacks gives zeros. Beside the grid, this tells a model exactly where the
    objects of a problem family (a shelf's boards and cans, say) are, which 12.5 cm cells blur."""
    out = np.zeros((len(names), POSE_FEATURES), dtype=np.float32)
    present = {o.name: o for o in scene.objects}
    for k, name in enumerate(names):
        obj = present.get(name)
        if obj is None:
            continue
        x, y, z, w = obj.orientation  # the local x axis: quaternion_matrix(...)[:, 0], first two rows
        yaw = math.atan2(2 * (x * y + z * w), 1 - 2 * (y * y + z * z))
        px, py, pz = obj.position
        out[k] = (px, py, pz, math.cos(yaw), math.sin(yaw))
    return out.reshape(-1)

