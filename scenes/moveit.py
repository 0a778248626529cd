"""MoveIt ``PlanningScene`` YAML: read one into a ``Scene``, write a ``Scene`` as one.

What is read (``moveit_msgs/PlanningScene`` as YAML, the form MotionBenchMaker's scene files use)::

    name: cell                          # optional
    world:
      collision_objects:
        - header: {frame_id: base_link} # the same frame for every object: the scene frame
          id: shelf_bottom
          pose: {position: [0, 0, 0], orientation: [0, 0, 0, 1]}   # optional object pose
          primitives:
            - type: box                 # box | cylinder | sphere (or the message's numbers 1, 3, 2)
              dimensions: [1.2, 1, 0.04]  # box: x, y, z extents; cylinder: [height, radius]; sphere: [radius]
          primitive_poses:              # one pose per primitive, relative to the object pose
            - position: [1, 0, 1]       # or {x: 1, y: 0, z: 1}
              orientation: [0, 0, 0, 1] # quaternion x, y, z, w (or {x:, y:, z:, w:})
          meshes:                       # optional: triangles (vertex indices) and vertices, in metres
            - triangles: [[0, 1, 2]]    # or [{vertex_indices: [0, 1, 2]}]
              vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]   # or [{x:, y:, z:}]
          mesh_poses: [...]             # one pose per mesh
      object_colors:                    # optional: [{id: shelf_bottom, color: {r:, g:, b:, a:}}]

Lengths are metres. Each primitive and each mesh becomes one ``SceneObject``: named by the object's
``id`` when the object has one shape, ``id_1``, ``id_2``, ... when it has several. A cellplan role
travels in the message's own ``type`` field (``{key: <role>, db: cellplan}``); objects without one are
obstacles. A malformed file raises ``SceneFileError`` naming the file and the object.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from scenes.errors import SceneFileError
from scenes.meshes import mesh_from_triangles
from scenes.model import ROLE_COLORS, Scene, SceneObject, quaternion_matrix

#: shape_msgs/SolidPrimitive type numbers, and the dimension count of each supported type.
PRIMITIVE_NUMBERS = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
DIMENSIONS = {"box": 3, "cylinder": 2, "sphere": 1}
ROLE_DB = "cellplan"
SUFFIXES = (".yaml", ".yml")


def read(path: str | os.PathLike) -> Scene:
    """Read a PlanningScene YAML file (see the module docstring) into a ``Scene``."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise SceneFileError(f"{path}: scene file does not exist")
    try:
        data = yaml.safe_load(read_utf8(path))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark is not None else ""
        raise SceneFileError(f"{path}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    return parse(data, str(path))


def parse(data, source: str) -> Scene:
    """Build a ``Scene`` from a parsed PlanningScene mapping; ``source`` names the file in errors."""
    if not isinstance(data, dict) or not isinstance(data.get("world"), dict):
        raise SceneFileError(f"{source}: not a MoveIt PlanningScene (no 'world' mapping)")
    objects = data["world"].get("collision_objects") or []
    if not isinstance(objects, list) or not all(isinstance(o, dict) for o in objects):
        raise SceneFileError(f"{source}: 'world.collision_objects' must be a list of mappings")
    colors = _colors(data["world"].get("object_colors") or [], source)
    frames = {}
    parsed: list[SceneObject] = []
    for index, entry in enumerate(objects):
        name = str(entry.get("id", f"object{index + 1}"))
        where = f"{source}: object {name!r}"
        frame = (entry.get("header") or {}).get("frame_id", "")
        frames.setdefault(frame, name)
        if len(frames) > 1:
            first_frame, first = next(iter(frames.items()))
            raise SceneFileError(f"{where}: frame_id {frame!r} differs from {first!r}'s {first_frame!r}; "
                                 "every object must be given in the one scene frame")
        parsed += _collision_object(entry, name, where, colors.get(name))
    try:
        return Scene(name=str(data.get("name") or Path(source).stem), objects=tuple(parsed), source=source)
    except ValueError as exc:
        raise SceneFileError(f"{source}: {exc}") from None


def _collision_object(entry: dict, name: str, where: str, color) -> list[SceneObject]:
    operation = str(entry.get("operation", "ADD")).upper()
    if operation not in ("ADD", "0", "APPEND", "1"):
        raise SceneFileError(f"{where}: operation {entry.get('operation')!r} cannot be read as a scene (only ADD)")
    role = _role(entry.get("type"), where)
    base = _pose(entry["pose"], where, "pose") if "pose" in entry else np.eye(4)
    primitives = _list(entry, "primitives", where)
    poses = _list(entry, "primitive_poses", where)
    meshes = _list(entry, "meshes", where)
    mesh_poses = _list(entry, "mesh_poses", where)
    for shapes, shape_poses, kind in ((primitives, poses, "primitive"), (meshes, mesh_poses, "mesh")):
        if len(shape_poses) < len(shapes):
            raise SceneFileError(f"{where}: {kind} {len(shape_poses) + 1} has no pose ({len(shapes)} {kind}s, "
                                 f"{len(shape_poses)} entries in {kind}_poses)")
        if len(shape_poses) > len(shapes):
            raise SceneFileError(f"{where}: {len(shape_poses)} {kind}_poses for {len(shapes)} {kind}s")
    if not primitives and not meshes:
        raise SceneFileError(f"{where}: has no primitives and no meshes")
    count = len(primitives) + len(meshes)
    names = [name] if count == 1 else [f"{name}_{k + 1}" for k in range(count)]
    out = []
    for k, (shape, pose) in enumerate(zip(primitives, poses)):
        kind, size = _primitive(shape, where, k + 1)
        T = base @ _pose(pose, where, f"primitive_poses[{k}]")
        out.append(_object(names[k], kind, size, T, role, color, where=where))
    for k, (mesh, pose) in enumerate(zip(meshes, mesh_poses)):
        T = base @ _pose(pose, where, f"mesh_poses[{k}]")
        out.append(_object(names[len(primitives) + k], "mesh", (), T, role, color, _mesh(mesh, where, k + 1), where))
    return out


def _object(name, kind, size, T, role, color, mesh=None, where: str = "") -> SceneObject:
    try:
        return SceneObject(name=name, type=kind, size=size, position=tuple(float(v) for v in T[:3, 3]),
                           orientation=quaternion_from_matrix(T[:3, :3]), role=role, mesh=mesh, color=color)
    except ValueError as exc:  # the model's own bounds (lengths beyond a work cell, say)
        raise SceneFileError(f"{where.rsplit(': object', 1)[0]}: {exc}") from None


def _list(entry: dict, key: str, where: str) -> list:
    value = entry.get(key) or []
    if not isinstance(value, list):
        raise SceneFileError(f"{where}: {key!r} must be a list, got {type(value).__name__}")
    return value


def _role(value, where: str) -> str:
    if isinstance(value, dict) and value.get("db") == ROLE_DB:
        role = value.get("key")
        if role not in ROLE_COLORS:
            raise SceneFileError(f"{where}: role {role!r} must be one of {', '.join(ROLE_COLORS)}")
        return str(role)
    return "obstacle"


def _primitive(shape, where: str, number: int) -> tuple[str, tuple[float, ...]]:
    if not isinstance(shape, dict):
        raise SceneFileError(f"{where}: primitive {number} must be a mapping with 'type' and 'dimensions'")
    kind = shape.get("type")
    kind = PRIMITIVE_NUMBERS.get(kind, kind) if isinstance(kind, int) else str(kind).lower()
    if kind not in DIMENSIONS:
        raise SceneFileError(f"{where}: primitive {number} has type {shape.get('type')!r}; "
                             f"supported: {', '.join(DIMENSIONS)}")
    dims = shape.get("dimensions")
    want = DIMENSIONS[kind]
    if not _numbers_ok(dims, want):
        raise SceneFileError(f"{where}: a {kind} primitive needs {want} finite dimension(s) "
                             f"({_DIM_HELP[kind]}), got {dims!r}")
    if any(v <= 0 for v in dims):
        raise SceneFileError(f"{where}: {kind} dimensions must be positive, got {dims!r}")
    dims = tuple(float(v) for v in dims)
    if kind == "cylinder":  # MoveIt: [height, radius]; cellplan: (radius, height)
        return kind, (dims[1], dims[0])
    return kind, dims


_DIM_HELP = {"box": "x, y, z extents in m", "cylinder": "height, radius in m", "sphere": "radius in m"}


def _numbers_ok(value, n: int) -> bool:
    return (isinstance(value, list) and len(value) == n
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value))


def _vector(value, keys: str, where: str, what: str) -> list[float]:
    if isinstance(value, dict):
        if set(keys) - set(value):
            raise SceneFileError(f"{where}: {what} needs keys {', '.join(keys)}, got {sorted(value)}")
        value = [value[k] for k in keys]
    if not _numbers_ok(value, len(keys)):
        raise SceneFileError(f"{where}: {what} must be {len(keys)} finite numbers ({', '.join(keys)}), got {value!r}")
    return [float(v) for v in value]


def _pose(pose, where: str, what: str) -> np.ndarray:
    if not isinstance(pose, dict) or "position" not in pose:
        raise SceneFileError(f"{where}: {what} needs a 'position' (and an 'orientation'), got {pose!r}")
    T = np.eye(4)
    T[:3, 3] = _vector(pose["position"], "xyz", where, f"{what} position")
    q = _vector(pose.get("orientation", [0, 0, 0, 1]), "xyzw", where, f"{what} orientation")
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > 1e-2:
        raise SceneFileError(f"{where}: {what} orientation [x, y, z, w] must have unit length, got {norm:.6g}")
    T[:3, :3] = quaternion_matrix(tuple(v / norm for v in q))
    return T


def _mesh(mesh, where: str, number: int):
    if not isinstance(mesh, dict) or "vertices" not in mesh or "triangles" not in mesh:
        raise SceneFileError(f"{where}: mesh {number} needs 'vertices' and 'triangles'")
    vertices = np.array([_vector(v, "xyz", where, f"mesh {number} vertex") for v in mesh["vertices"]]).reshape(-1, 3)
    faces = []
    for tri in mesh["triangles"]:
        idx = tri.get("vertex_indices") if isinstance(tri, dict) else tri
        if not (isinstance(idx, list) and len(idx) == 3 and all(isinstance(i, int) and 0 <= i < len(vertices) for i in idx)):
            raise SceneFileError(f"{where}: mesh {number} triangle {tri!r} must be 3 indices into its "
                                 f"{len(vertices)} vertices")
        faces.append(idx)
    if not faces:
        raise SceneFileError(f"{where}: mesh {number} has no triangles")
    return mesh_from_triangles(vertices[np.array(faces)])


def _colors(entries, source: str) -> dict:
    out = {}
    if not isinstance(entries, list):
        raise SceneFileError(f"{source}: 'world.object_colors' must be a list")
    for entry in entries:
        if not isinstance(entry, dict) or "id" not in entry:
            raise SceneFileError(f"{source}: every object_colors entry needs an 'id' and a 'color'")
        rgba = _vector(entry.get("color"), "rgba", f"{source}: object {entry['id']!r}", "color")
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise SceneFileError(f"{source}: object {entry['id']!r}: color values must lie in [0, 1]")
        out[str(entry["id"])] = tuple(rgba)
    return out


def quaternion_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix."""
    R = np.asarray(R, dtype=float)
    w2 = 1.0 + np.trace(R)
    candidates = [w2, 1 + R[0, 0] - R[1, 1] - R[2, 2], 1 - R[0, 0] + R[1, 1] - R[2, 2], 1 - R[0, 0] - R[1, 1] + R[2, 2]]
    k = int(np.argmax(candidates))
    s = 2.0 * math.sqrt(max(candidates[k], 1e-300))
    if k == 0:
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4)
    elif k == 1:
        q = (s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s)
    elif k == 2:
        q = ((R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s)
    else:
        q = ((R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s)
    q = np.array(q) / np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return tuple(float(v) for v in q)


# ---------------------------------------------------------------------- writing
def to_message(scene: Scene, frame_id: str = "base_link") -> dict:
    """The scene as a PlanningScene mapping (one collision object per scene object, metres)."""
    objects, colors = [], []
    for obj in scene.objects:
        pose = {"position": [float(v) for v in obj.position], "orientation": [float(v) for v in obj.orientation]}
        entry = {"header": {"frame_id": frame_id}, "id": obj.name, "type": {"key": obj.role, "db": ROLE_DB},
                 "operation": "ADD"}
        if obj.type == "mesh":
            entry["meshes"] = [{"triangles": obj.mesh.faces.astype(int).tolist(),
                                "vertices": obj.mesh.vertices.astype(float).tolist()}]
            entry["mesh_poses"] = [pose]
        else:
            dims = list(obj.size) if obj.type != "cylinder" else [obj.size[1], obj.size[0]]
            entry["primitives"] = [{"type": obj.type, "dimensions": [float(v) for v in dims]}]
            entry["primitive_poses"] = [pose]
        objects.append(entry)
        if obj.color is not None:
            colors.append({"id": obj.name, "color": dict(zip("rgba", (float(c) for c in obj.color)))})
    world = {"collision_objects": objects}
    if colors:
        world["object_colors"] = colors
    return {"name": scene.name, "is_diff": False, "world": world}


def dump(scene: Scene, frame_id: str = "base_link") -> str:
    """The scene as PlanningScene YAML text."""
    import yaml

    return yaml.safe_dump(to_message(scene, frame_id), sort_keys=False, default_flow_style=None, width=120)


def read_utf8(path: Path) -> str:
    """The text of ``path``; a file that is not UTF-8 text (binary) is one sentence naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SceneFileError(f"{path}: not a YAML file (not UTF-8 text)") from None
