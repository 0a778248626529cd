"""Scene files (TOML) and the standard scenes shipped with cellplan.

A scene file::

    name = "table"
    unit = "m"                  # m, dm or mm: the unit of every length below (default m)

    [[object]]
    name = "floor"
    type = "box"                # box | cylinder | sphere | mesh
    role = "floor"              # floor, table, conveyor, part, pillar, shelf, wall, obstacle (colour)
    size = [3.0, 3.0, 0.05]     # box: full extents
    position = [0.0, 0.0, -0.025]
    rpy_deg = [0, 0, 0]         # or rpy (radians) or quaternion = [x, y, z, w]

    [[object]]
    name = "pillar"
    type = "cylinder"
    radius = 0.08
    height = 1.5
    position = [0.0, 0.55, 0.75]

    [[object]]
    name = "airbox"
    type = "mesh"
    file = "airbox.raw"         # .raw (Blender, nine numbers a line), .obj or .stl; relative to this file
    unit = "dm"                 # an object may override the file's unit

Lengths are converted to metres on load and must be finite and at most ``MAX_LENGTH`` (1 km) in
magnitude; a malformed file raises ``SceneFileError`` naming the file and the object or key (and, for a
mesh, the mesh file and its line or vertex), before anything is returned (nothing is half-loaded).
A file with no keys at all (zero bytes, blanks or comments only: a truncated file, most likely) is
refused too; a cell with no objects on purpose says so with a ``name`` and no ``[[object]]``.
MoveIt PlanningScene YAML files load too (``scenes.moveit``); ``scenes.save`` writes either format.
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path

from scenes import moveit
from scenes.errors import SceneFileError
from scenes.meshes import read_mesh_file
from scenes.model import MAX_LENGTH, OBJECT_TYPES, ROLE_COLORS, Scene, SceneObject, quaternion_from_rpy

UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001}


def names() -> list[str]:
    """Names of the standard scenes shipped with cellplan."""
    folder = resources.files("scenes") / "data"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load(name_or_path: str | os.PathLike) -> Scene:
    """Load a standard scene by name (see ``names()``) or a scene file by path: cellplan TOML (.toml) or a
    MoveIt PlanningScene (.yaml/.yml, see ``scenes.moveit``). A .raw, .obj or .stl path loads as a scene
    of that one mesh (in metres) with a floor added."""
    text = os.fspath(name_or_path)
    suffix = os.path.splitext(text)[1].lower()
    if suffix in moveit.SUFFIXES:
        return moveit.read(text)
    if suffix in (".raw", ".obj", ".stl"):
        mesh = read_mesh_file(text)
        obj = SceneObject(name=Path(text).stem, type="mesh", size=(), mesh=mesh, role="obstacle")
        return Scene(name=Path(text).stem, objects=(floor(), obj), source=text)
    if suffix == ".toml" or os.sep in text or os.path.exists(text):
        path = Path(text)
        if path.is_dir():
            raise SceneFileError(f"{text}: is a folder, not a scene file")
        if not path.is_file():
            raise SceneFileError(f"{text}: scene file does not exist")
    else:
        path = Path(str(resources.files("scenes") / "data" / f"{text}.toml"))
        if not path.is_file():
            raise SceneFileError(
                f"no standard scene named {text!r}; standard scenes: {', '.join(names())} (or give a .toml path)"
            )
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise SceneFileError(f"{path}: not a scene file (not UTF-8 text)") from None
    if not data:  # zero bytes, blanks or comments only: a truncated file, not a deliberately empty cell
        raise SceneFileError(f"{path}: empty scene file (no name and no [[object]] tables)")
    return parse(data, str(path))


def floor(size: float = 4.0, thickness: float = 0.05) -> SceneObject:
    """A square floor slab whose top face is the robot's base plane (z = 0)."""
    return SceneObject(
        name="floor", type="box", size=(size, size, thickness), position=(0.0, 0.0, -thickness / 2), role="floor"
    )


def parse(data: dict, source: str) -> Scene:
    """Build a ``Scene`` from a parsed TOML table; ``source`` names the file in error messages and is
    the folder that relative mesh paths are read from."""
    unit = _unit(data, source, default=1.0)
    objects = data.get("object", [])
    if not isinstance(objects, list) or not all(isinstance(o, dict) for o in objects):
        raise SceneFileError(f"{source}: 'object' must be an array of tables ([[object]])")
    unknown = set(data) - {"name", "description", "unit", "object"}
    if unknown:
        raise SceneFileError(f"{source}: unknown key(s) {', '.join(sorted(unknown))}")
    parsed = [_object(o, i, source, unit) for i, o in enumerate(objects)]
    try:
        return Scene(
            name=str(data.get("name", Path(source).stem)),
            objects=tuple(parsed),
            source=source,
            description=str(data.get("description", "")),
        )
    except ValueError as exc:
        raise SceneFileError(f"{source}: {exc}") from None


_OBJECT_KEYS = {"name", "type", "role", "size", "radius", "height", "position", "rpy", "rpy_deg",
                "quaternion", "file", "unit", "color"}


def _object(table: dict, index: int, source: str, file_unit: float) -> SceneObject:
    name = table.get("name", f"object{index + 1}")
    where = f"{source}: object {name!r}"
    unknown = set(table) - _OBJECT_KEYS
    if unknown:
        raise SceneFileError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    kind = table.get("type")
    if kind not in OBJECT_TYPES:
        raise SceneFileError(f"{where}: 'type' must be one of {', '.join(OBJECT_TYPES)}, got {kind!r}")
    role = table.get("role", "obstacle")
    if role not in ROLE_COLORS:
        raise SceneFileError(f"{where}: 'role' must be one of {', '.join(ROLE_COLORS)}, got {role!r}")
    scale = _unit(table, where, default=file_unit)
    position = _lengths(_numbers(table, "position", where, 3, default=(0.0, 0.0, 0.0)), scale, "position", where)
    orientation = _orientation(table, where)
    color = None
    if "color" in table:
        rgba = _numbers(table, "color", where, 4)
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise SceneFileError(f"{where}: 'color' values must lie in [0, 1]")
        color = tuple(rgba)
    mesh = None
    if kind == "box":
        size = _lengths(_numbers(table, "size", where, 3), scale, "size", where)
        _positive(size, "size", where)
    elif kind == "cylinder":
        size = _lengths((_length(table, "radius", where), _length(table, "height", where)), scale, "radius/height", where)
    elif kind == "sphere":
        size = _lengths((_length(table, "radius", where),), scale, "radius", where)
    else:
        file = table.get("file")
        if not isinstance(file, str):
            raise SceneFileError(f"{where}: a mesh needs 'file' (a .raw, .obj or .stl path)")
        path = file if os.path.isabs(file) else os.path.join(os.path.dirname(source), file)
        try:
            mesh = read_mesh_file(path, scale)
        except SceneFileError as exc:  # say which scene file and object asked for the mesh
            raise SceneFileError(f"{where}: {exc}") from None
        size = ()
    try:
        return SceneObject(
            name=str(name), type=kind, size=size, position=position, orientation=orientation,
            role=role, mesh=mesh, color=color,
        )
    except ValueError as exc:  # SceneObject's own checks, for anything the ones above let through
        raise SceneFileError(f"{source}: {exc}") from None


def _lengths(values: tuple[float, ...], scale: float, key: str, where: str) -> tuple[float, ...]:
    """``values`` (in the file's unit) in metres; refuses a magnitude beyond ``MAX_LENGTH``."""
    metres = tuple(v * scale for v in values)
    if any(abs(v) > MAX_LENGTH for v in metres):
        raise SceneFileError(
            f"{where}: {key!r} {list(values)} is beyond the {MAX_LENGTH:g} m bound of a work cell "
            f"(every coordinate and size must be at most {MAX_LENGTH:g} m)"
        )
    return metres


def _unit(table: dict, where: str, default: float) -> float:
    if "unit" not in table:
        return default
    unit = table["unit"]
    if unit not in UNITS:
        raise SceneFileError(f"{where}: 'unit' must be one of {', '.join(UNITS)}, got {unit!r}")
    return UNITS[unit]


def _numbers(table: dict, key: str, where: str, n: int, default=None) -> tuple[float, ...]:
    if key not in table:
        if default is None:
            raise SceneFileError(f"{where}: missing {key!r}")
        return tuple(default)
    value = table[key]
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise SceneFileError(f"{where}: {key!r} must be a list of {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _length(table: dict, key: str, where: str) -> float:
    if key not in table:
        raise SceneFileError(f"{where}: missing {key!r}")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneFileError(f"{where}: {key!r} must be a number, got {value!r}")
    _positive((value,), key, where)
    return float(value)


def _positive(values: tuple[float, ...], key: str, where: str) -> None:
    if any(v <= 0 for v in values):
        raise SceneFileError(f"{where}: {key!r} must be positive, got {list(values)}")


def _orientation(table: dict, where: str) -> tuple[float, float, float, float]:
    given = [k for k in ("rpy", "rpy_deg", "quaternion") if k in table]
    if len(given) > 1:
        raise SceneFileError(f"{where}: give one of 'rpy', 'rpy_deg', 'quaternion', not {' and '.join(given)}")
    if not given:
        return (0.0, 0.0, 0.0, 1.0)
    if given[0] == "quaternion":
        q = _numbers(table, "quaternion", where, 4)
        norm = math.sqrt(sum(v * v for v in q))
        if abs(norm - 1.0) > 1e-3:
            raise SceneFileError(f"{where}: 'quaternion' [x, y, z, w] must have unit length, got length {norm:.6g}")
        return tuple(v / norm for v in q)
    rpy = _numbers(table, given[0], where, 3)
    if given[0] == "rpy_deg":
        rpy = tuple(math.radians(v) for v in rpy)
    return quaternion_from_rpy(*rpy)
