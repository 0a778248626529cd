"""A URDF's and an SRDF's elements read into plain values, each mistake a ``RobotFileError`` naming the
file and the element: numbers and origins, mesh files (their paths resolved, their vertices read from
OBJ or STL, their convex hulls), collision shapes and inertials of a link, the links and joints of a
URDF, and an SRDF's groups, group states and ``disable_collisions`` pairs. ``envs.robot.urdf_reader``
builds a robot from them (its docstring says what is read and how mesh paths are searched).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from envs.robot.errors import RobotFileError
from envs.robot.parts import MESH, CollisionShape
from envs.robot.transforms import pose_matrix

MOVABLE = ("revolute", "continuous", "prismatic")
JOINT_TYPES = MOVABLE + ("fixed",)


# ---------------------------------------------------------------------- small parsers
def floats(text: str | None, n: int, where: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise RobotFileError(f"{where}: missing {n} numbers")
        return np.array(default, dtype=float)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise RobotFileError(f"{where}: {text!r} is not {n} numbers") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise RobotFileError(f"{where}: {text!r} must be {n} finite numbers")
    return np.array(values)


def number(element: ET.Element, key: str, where: str, default: float | None = None) -> float:
    text = element.get(key)
    if text is None:
        if default is None:
            raise RobotFileError(f"{where}: missing attribute {key!r}")
        return default
    try:
        value = float(text)
    except ValueError:
        raise RobotFileError(f"{where}: {key}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise RobotFileError(f"{where}: {key}={text!r} must be finite")
    return value


def origin(parent: ET.Element, where: str) -> np.ndarray:
    """The 4x4 of an element's ``<origin xyz rpy>`` (identity when absent; rpy fixed axes x, y, z)."""
    element = parent.find("origin")
    if element is None:
        return np.eye(4)
    xyz = floats(element.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = floats(element.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    return pose_matrix(*xyz, *rpy)


def parse_xml(path: Path, what: str) -> ET.Element:
    if not path.is_file():
        raise FileNotFoundError(f"{what} file {str(path)!r} does not exist")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(f"{path}: not valid XML ({exc})") from None


# ---------------------------------------------------------------------- meshes
def resolve_mesh(filename: str, urdf_dir: Path, where: str) -> Path:
    """The absolute path of a URDF mesh reference (see the module docstring for the search order)."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        package, _, inner = rest.partition("/")
        candidates = [urdf_dir / rest, urdf_dir / inner, urdf_dir.parent / package / inner]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [urdf_dir / filename]
    for path in candidates:
        if path.is_file():
            return path.resolve()
    raise RobotFileError(f"{where}: mesh {filename!r} not found (looked at {', '.join(str(c) for c in candidates)})")


def mesh_vertices(path: Path) -> np.ndarray:
    """Vertices (V, 3) of an OBJ or STL (binary or ASCII) file, in the file's units."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        rows = [line.split()[1:4] for line in open(path, encoding="utf-8", errors="replace") if line.startswith("v ")]
        return np.array(rows, dtype=float).reshape(-1, 3)
    if suffix == ".stl":
        data = path.read_bytes()
        if data[:5].lower() == b"solid" and b"facet" in data[:512]:
            rows = [line.split()[1:4] for line in data.decode("utf-8", "replace").splitlines()
                    if line.strip().startswith("vertex")]
            return np.array(rows, dtype=float).reshape(-1, 3)
        count = int(np.frombuffer(data[80:84], dtype="<u4")[0])
        records = np.frombuffer(data[84:84 + 50 * count], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                                         ("attr", "<u2")]))
        return records["v"].reshape(-1, 3).astype(float)
    raise RobotFileError(f"{path}: mesh format {suffix!r} not read (OBJ or STL)")


def hull_vertices(points: np.ndarray, where: str) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (V, 3)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 4:
        raise RobotFileError(f"{where}: a mesh needs at least 4 vertices, it has {len(points)}")
    try:
        return np.ascontiguousarray(points[ConvexHull(points).vertices])
    except QhullError:
        raise RobotFileError(f"{where}: the mesh is flat (no convex hull with volume)") from None


# ---------------------------------------------------------------------- URDF
def collision_shape(element: ET.Element, urdf_dir: Path, link: str, where: str) -> CollisionShape:
    pose = origin(element, where)
    geometry = element.find("geometry")
    shape = geometry[0] if geometry is not None and len(geometry) else None
    if shape is None:
        raise RobotFileError(f"{where}: <collision> has no <geometry>")
    if shape.tag == "box":
        size = floats(shape.get("size"), 3, f"{where} <box size>")
        return CollisionShape("box", pose, tuple(size), link=link)
    if shape.tag == "sphere":
        return CollisionShape("sphere", pose, (number(shape, "radius", where),), link=link)
    if shape.tag in ("cylinder", "capsule"):  # capsule: PyBullet's extension, written for TOML robots
        return CollisionShape(shape.tag, pose, (number(shape, "radius", where), number(shape, "length", where)),
                              link=link)
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise RobotFileError(f"{where}: <mesh> has no filename")
        path = resolve_mesh(filename, urdf_dir, where)
        scale = floats(shape.get("scale"), 3, f"{where} <mesh scale>", (1.0, 1.0, 1.0))
        vertices = hull_vertices(mesh_vertices(path) * scale, f"{where} ({path})")
        return CollisionShape(MESH, pose, tuple(scale), mesh=str(path), vertices=vertices, link=link)
    raise RobotFileError(f"{where}: geometry <{shape.tag}> is not box, cylinder, sphere, capsule or mesh")


def inertial(element: ET.Element, where: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, 4x4 pose of the inertial frame, 3x3 inertia kg m^2 about the centre of mass)."""
    block = element.find("inertial")
    if block is None:
        return 0.0, np.eye(4), np.zeros((3, 3))
    mass_el = block.find("mass")
    mass = number(mass_el, "value", f"{where} <mass>") if mass_el is not None else 0.0
    i = block.find("inertia")
    if i is None:
        inertia = np.zeros((3, 3))
    else:
        ixx, ixy, ixz, iyy, iyz, izz = (number(i, k, f"{where} <inertia>", 0.0)
                                        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return mass, origin(block, f"{where} <inertial>"), inertia


def parse_urdf(path: Path) -> tuple[ET.Element, dict, dict]:
    """(root element, links {name: element}, joints {name: dict}) of a URDF file."""
    root = parse_xml(path, "URDF")
    if root.tag != "robot":
        raise RobotFileError(f"{path}: the root element is <{root.tag}>, not <robot>")
    links = {}
    for element in root.findall("link"):
        name = element.get("name")
        if not name or name in links:
            raise RobotFileError(f"{path}: a <link> without a name or named twice ({name!r})")
        links[name] = element
    joints = {}
    for element in root.findall("joint"):
        name = element.get("name")
        where = f"{path}: joint {name!r}"
        kind = element.get("type")
        if kind not in JOINT_TYPES:
            raise RobotFileError(f"{where}: type {kind!r} is not one of {', '.join(JOINT_TYPES)}")
        parent, child = element.find("parent"), element.find("child")
        parent = parent.get("link") if parent is not None else None
        child = child.get("link") if child is not None else None
        for role, link in (("parent", parent), ("child", child)):
            if link not in links:
                raise RobotFileError(f"{where}: its {role} link {link!r} is not a <link> of the file")
        axis = floats(element.find("axis").get("xyz") if element.find("axis") is not None else None, 3,
                       f"{where} <axis>", (1.0, 0.0, 0.0))
        limit = element.find("limit")
        if kind in MOVABLE:
            norm = float(np.linalg.norm(axis))
            if norm == 0:
                raise RobotFileError(f"{where}: <axis xyz> must not be zero")
            axis = axis / norm
        if kind in ("revolute", "prismatic"):
            if limit is None:
                raise RobotFileError(f"{where}: a {kind} joint needs a <limit>")
            lower, upper = number(limit, "lower", f"{where} <limit>", 0.0), number(limit, "upper", f"{where} <limit>", 0.0)
            if not lower < upper:
                raise RobotFileError(f"{where}: <limit lower={lower:g} upper={upper:g}>: lower must be below upper")
        else:
            lower, upper = -math.pi, math.pi
        mimic = element.find("mimic")
        joints[name] = dict(
            name=name, kind=kind, parent=parent, child=child, origin=origin(element, where), axis=axis,
            lower=lower, upper=upper,
            effort=number(limit, "effort", f"{where} <limit>", 0.0) if limit is not None else 0.0,
            velocity=number(limit, "velocity", f"{where} <limit>", 0.0) if limit is not None else 0.0,
            mimic=(mimic.get("joint"), number(mimic, "multiplier", where, 1.0), number(mimic, "offset", where, 0.0))
            if mimic is not None else None,
        )
    children = [j["child"] for j in joints.values()]
    for link in set(children):
        if children.count(link) > 1:
            raise RobotFileError(f"{path}: link {link!r} is the child of more than one joint")
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise RobotFileError(f"{path}: the links must form one tree; its roots are {roots}")
    return root, links, joints


# ---------------------------------------------------------------------- SRDF
def parse_srdf(path: Path) -> tuple[dict, dict, list[tuple[str, str]]]:
    """(groups {name: element}, group states {(group, name): {joint: value}}, disabled link pairs)."""
    root = parse_xml(path, "SRDF")
    groups = {g.get("name"): g for g in root.findall("group")}
    states = {}
    for state in root.findall("group_state"):
        states[(state.get("group"), state.get("name"))] = {
            j.get("name"): number(j, "value", f"{path}: group_state {state.get('name')!r}") for j in state.findall("joint")
        }
    pairs = []
    for pair in root.findall("disable_collisions"):
        a, b = pair.get("link1"), pair.get("link2")
        if not a or not b:
            raise RobotFileError(f"{path}: a <disable_collisions> needs link1 and link2")
        pairs.append((a, b))
    return groups, states, pairs
