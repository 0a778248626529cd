"""MotionBenchMaker's scene variations and end-effector queries, as plain data (no robot here).

Files (MotionBenchMaker's own formats, Chamzas et al., RA-L 2022; the bookshelf, box and table configs
ship in ``scenes/data/motionbenchmaker``, BSD 3-Clause):

* variation YAML: a list of ``{names: [...], position: [dx, dy, dz], orientation: [droll, dpitch, dyaw],
  type: uniform | normal}``. Per sampled problem every named object gets its own offset: uniform in
  ``[-r, r]`` per component (normal: standard deviation ``r``), metres and radians. Position offsets add
  in the scene frame; the rotation turns the object about its own centre (scene axes). The name
  ``World`` perturbs the whole scene instead (``Perturbation.world``, applied by whoever places the scene
  relative to a robot).
* queries YAML: ``goal_queries`` (and optionally ``start_queries``): ``{objects: [...], tag, offset:
  {position, orientation (quaternion x, y, z, w), position_tol, orientation_tol}}``. A query's target is
  the end-effector pose ``T_object @ offset`` (the end-effector frame's x axis is the approach
  direction, MotionBenchMaker's convention); any pose within ``position_tol`` (m, per axis of the target
  frame) and ``orientation_tol`` (rad, per component of the rotation vector in the target frame) of it
  meets the query.

``FAMILIES`` names the six families (scene, variation and query file of each, as MotionBenchMaker's
own Panda problem files pair them). Malformed files raise ``SceneFileError`` naming the file and entry.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from scenes.errors import SceneFileError
from scenes.model import Scene, SceneObject, quaternion_from_rpy, quaternion_matrix
from scenes.moveit import quaternion_from_matrix, read_utf8

DISTRIBUTIONS = ("uniform", "normal")

#: family -> (scene, variation, queries), paths relative to the shipped MotionBenchMaker folder.
FAMILIES: dict[str, tuple[str, str, str]] = {
    "bookshelf_small": ("bookshelf/scene_small.yaml", "bookshelf/variation_small.yaml", "bookshelf/all_queries_small.yaml"),
    "bookshelf_tall": ("bookshelf/scene_tall.yaml", "bookshelf/variation_tall.yaml", "bookshelf/all_queries_tall.yaml"),
    "bookshelf_thin": ("bookshelf/scene_thin.yaml", "bookshelf/variation_thin.yaml", "bookshelf/all_queries_thin.yaml"),
    "box": ("box/scene_box.yaml", "box/variation_box.yaml", "box/all_queries_box.yaml"),
    "table_pick": ("table/scene_table.yaml", "table/variation_table.yaml", "table/queries_pick_table.yaml"),
    "table_under_pick": ("table/scene_table.yaml", "table/variation_table.yaml", "table/queries_under_pick_table.yaml"),
}


def data_folder() -> Path:
    """The shipped MotionBenchMaker config folder."""
    return Path(str(resources.files("scenes") / "data" / "motionbenchmaker"))


def resolve(name_or_path: str | os.PathLike) -> Path:
    """A config file: an existing path, or a path relative to the shipped folder (``box/scene_box.yaml``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = data_folder() / path
    if shipped.is_file():
        return shipped
    raise SceneFileError(f"{name_or_path}: no such file (nor in the shipped MotionBenchMaker configs {data_folder()})")


def family_files(family: str) -> tuple[Path, Path, Path]:
    """The scene, variation and queries files of a family (``FAMILIES``)."""
    if family not in FAMILIES:
        raise SceneFileError(f"unknown MotionBenchMaker family {family!r}; families: {', '.join(FAMILIES)}")
    return tuple(resolve(f) for f in FAMILIES[family])


# ---------------------------------------------------------------------- variations
@dataclass(frozen=True)
class Variation:
    """How the named objects move per problem: ranges (3,) m and (3,) rad (roll, pitch, yaw)."""

    names: tuple[str, ...]
    position: tuple[float, float, float]
    orientation: tuple[float, float, float]
    distribution: str = "uniform"

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One offset: (6,) = dx, dy, dz (m), droll, dpitch, dyaw (rad)."""
        r = np.array(self.position + self.orientation)
        if self.distribution == "normal":
            return rng.normal(0.0, 1.0, 6) * r
        return rng.uniform(-1.0, 1.0, 6) * r


def _load_yaml(path: Path):
    import yaml

    try:
        return yaml.safe_load(read_utf8(path))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark is not None else ""
        raise SceneFileError(f"{path}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None


def _floats(value, n: int, where: str, key: str) -> tuple[float, ...]:
    if not (isinstance(value, list) and len(value) == n
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise SceneFileError(f"{where}: {key!r} must be a list of {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def read_variations(path: str | os.PathLike) -> list[Variation]:
    """A variation file (see the module docstring)."""
    path = resolve(path)
    data = _load_yaml(path)
    if not isinstance(data, list):
        raise SceneFileError(f"{path}: a variation file is a list of entries with 'names', 'position', 'orientation'")
    out = []
    for k, entry in enumerate(data):
        where = f"{path}: variation {k + 1}"
        if not isinstance(entry, dict) or not isinstance(entry.get("names"), list) or not entry["names"]:
            raise SceneFileError(f"{where}: needs 'names', a non-empty list of object names (or 'World')")
        kind = str(entry.get("type", "uniform"))
        if kind not in DISTRIBUTIONS:
            raise SceneFileError(f"{where}: type {kind!r} must be one of {', '.join(DISTRIBUTIONS)}")
        position = _floats(entry.get("position", [0, 0, 0]), 3, where, "position")
        orientation = _floats(entry.get("orientation", [0, 0, 0]), 3, where, "orientation")
        if any(v < 0 for v in position + orientation):
            raise SceneFileError(f"{where}: ranges must be non-negative, got {list(position + orientation)}")
        out.append(Variation(tuple(str(n) for n in entry["names"]), position, orientation, kind))
    return out


@dataclass(frozen=True)
class Perturbation:
    """One draw of a variation file: the perturbed scene (scene frame) and the whole scene's offset
    ``world`` (4, 4) (identity when the file has no ``World`` entry)."""

    scene: Scene
    world: np.ndarray


def perturb(scene: Scene, variations: list[Variation], rng: np.random.Generator, source: str = "") -> Perturbation:
    """Draw every variation once (in file order, objects in list order) and apply it."""
    known = {o.name for o in scene.objects}
    offsets: dict[str, np.ndarray] = {}
    world = np.eye(4)
    for v in variations:
        for name in v.names:
            if name != "World" and name not in known:
                raise SceneFileError(f"{source or 'variation'}: object {name!r} is not in scene {scene.name!r}")
            d = v.draw(rng)
            if name == "World":
                world = pose_matrix(d[:3], quaternion_from_rpy(*d[3:])) @ world
            else:
                offsets[name] = d
    objects = []
    for obj in scene.objects:
        d = offsets.get(obj.name)
        if d is None:
            objects.append(obj)
            continue
        R = quaternion_matrix(quaternion_from_rpy(*d[3:])) @ quaternion_matrix(obj.orientation)
        objects.append(_moved(obj, np.array(obj.position) + d[:3], R))
    return Perturbation(Scene(scene.name, tuple(objects), scene.source, scene.description, dict(scene.metadata)), world)


def transformed(scene: Scene, T: np.ndarray, name: str | None = None) -> Scene:
    """The scene with every object's pose premultiplied by ``T`` (4, 4)."""
    objects = []
    for obj in scene.objects:
        M = T @ pose_matrix(obj.position, obj.orientation)
        objects.append(_moved(obj, M[:3, 3], M[:3, :3]))
    return Scene(name or scene.name, tuple(objects), scene.source, scene.description, dict(scene.metadata))


def _moved(obj: SceneObject, position, R: np.ndarray) -> SceneObject:
    return SceneObject(obj.name, obj.type, obj.size, tuple(float(v) for v in position), quaternion_from_matrix(R),
                       obj.role, obj.mesh, obj.color)


def pose_matrix(position, quaternion) -> np.ndarray:
    """4x4 pose from a position (3,) m and a quaternion (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = quaternion_matrix(tuple(quaternion))
    T[:3, 3] = position
    return T


# ---------------------------------------------------------------------- queries
@dataclass(frozen=True)
class Query:
    """An end-effector pose relative to one of ``objects``: ``offset`` (4, 4), tolerances (3,) m and (3,) rad."""

    objects: tuple[str, ...]
    tag: str
    offset: np.ndarray
    position_tol: tuple[float, float, float]
    orientation_tol: tuple[float, float, float]


@dataclass(frozen=True)
class QuerySet:
    """A queries file: goal queries and (possibly empty) start queries."""

    goals: tuple[Query, ...]
    starts: tuple[Query, ...]
    source: str


def read_queries(path: str | os.PathLike) -> QuerySet:
    """A queries file (see the module docstring)."""
    path = resolve(path)
    data = _load_yaml(path)
    if not isinstance(data, dict) or not data.get("goal_queries"):
        raise SceneFileError(f"{path}: a queries file needs a non-empty 'goal_queries' list")
    lists = {}
    for key in ("goal_queries", "start_queries"):
        entries = data.get(key) or []
        if not isinstance(entries, list):
            raise SceneFileError(f"{path}: {key!r} must be a list")
        lists[key] = tuple(_query(e, f"{path}: {key}[{k}]") for k, e in enumerate(entries))
    return QuerySet(lists["goal_queries"], lists["start_queries"], str(path))


def _query(entry, where: str) -> Query:
    if not isinstance(entry, dict) or not isinstance(entry.get("objects"), list) or not entry["objects"]:
        raise SceneFileError(f"{where}: needs 'objects', a non-empty list of object names")
    where = f"{where} (tag {entry.get('tag', '?')!r})"
    offset = entry.get("offset")
    if not isinstance(offset, dict):
        raise SceneFileError(f"{where}: needs an 'offset' with position, orientation and tolerances")
    position = _floats(offset.get("position"), 3, where, "position")
    q = _floats(offset.get("orientation"), 4, where, "orientation")
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > 1e-2:
        raise SceneFileError(f"{where}: orientation [x, y, z, w] must have unit length, got {norm:.6g}")
    ptol = _floats(offset.get("position_tol", [0, 0, 0]), 3, where, "position_tol")
    otol = _floats(offset.get("orientation_tol", [0, 0, 0]), 3, where, "orientation_tol")
    if any(v < 0 for v in ptol + otol):
        raise SceneFileError(f"{where}: tolerances must be non-negative")
    return Query(tuple(str(o) for o in entry["objects"]), str(entry.get("tag", "")),
                 pose_matrix(position, tuple(v / norm for v in q)), ptol, otol)


def target_pose(scene: Scene, query: Query, obj: str) -> np.ndarray:
    """The end-effector target (4, 4) of ``query`` at object ``obj`` of ``scene`` (the scene's frame)."""
    try:
        o = scene[obj]
    except KeyError:
        raise SceneFileError(f"query {query.tag!r}: object {obj!r} is not in scene {scene.name!r}") from None
    return pose_matrix(o.position, o.orientation) @ query.offset


def pose_error(T: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error (3,) m and rotation-vector error (3,) rad of ``T`` from ``target``, both in the
    target's frame (what the query tolerances bound)."""
    rel = np.linalg.inv(target) @ T
    R = rel[:3, :3]
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(axis)
    rotvec = axis / s * angle if s > 1e-12 else np.zeros(3)
    return rel[:3, 3], rotvec


def within_tolerance(T: np.ndarray, target: np.ndarray, query: Query, slack: float = 1e-9) -> bool:
    """Whether pose ``T`` meets ``query``'s tolerances around ``target``."""
    dp, dr = pose_error(T, target)
    return bool(np.all(np.abs(dp) <= np.array(query.position_tol) + slack)
                and np.all(np.abs(dr) <= np.array(query.orientation_tol) + slack))
