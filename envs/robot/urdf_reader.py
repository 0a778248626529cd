"""The URDF + SRDF reader: ``read_urdf_robot(path, srdf=..., group=...)`` -> the fields of an
``envs.robot.Robot`` (a dict) whose kinematics is a per-joint transform chain (``parts.UrdfTree``).

What is read (plain ``xml.etree``): links (inertial, collision box / cylinder / sphere / mesh with its
origin, and PyBullet's capsule extension); joints (revolute, continuous, prismatic, fixed; origin xyz + rpy, axis, limit lower / upper /
effort / velocity, mimic); from the SRDF its groups (``chain``, ``joint``, ``group`` members), group
states and ``disable_collisions`` pairs. Mesh paths: ``package://NAME/rest`` is looked up next to the
URDF as ``NAME/rest``, then ``rest``, then ``../NAME/rest`` (the ROS layout, URDF in ``NAME/urdf/``);
relative paths are taken next to the URDF, ``file://`` paths as they are. Meshes are OBJ or STL; a
mesh's collision solid is the convex hull of its (scaled) vertices, which is what PyBullet checks for a
moving body's mesh.

The planning group: ``group`` names an SRDF group (default: the SRDF's first), or is a list of joint
names; without an SRDF and ``group`` every movable joint is planned. The group's joints must lie on
one path from the root (a serial chain); the tip (``Robot.fk``'s frame) is the SRDF chain's tip link,
else the last group joint's child followed down fixed joints while a link has one child. Each group
joint moves one *body*, the links rigidly attached to its
child link (through fixed joints and through the movable joints outside the group, which are held at
``hold[name]``, or at the value their ``mimic`` gives, or at 0 when 0 is inside their limits, else at
their lower limit). A continuous joint is planned over one turn, [-pi, pi].

Limits: position, velocity and effort from the URDF; accelerations (rad/s^2 or m/s^2, one per group
joint) from ``max_acceleration`` when given, else estimated as each joint's top speed reached in
0.25 s (the robot's description says which).

Every mistake raises ``RobotFileError`` naming the file and the element.
"""

from __future__ import annotations

import math
import os
import tomllib
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np

from envs.robot.errors import RobotFileError
from envs.robot.parts import MESH, ChainJoint, CollisionShape, Link, UrdfTree
from envs.robot.transforms import pose_matrix, rpy_from_matrix

MOVABLE = ("revolute", "continuous", "prismatic")
JOINT_TYPES = MOVABLE + ("fixed",)

#: Seconds a joint takes to reach its top speed when no acceleration limit is given (an estimate).
ACCELERATION_TIME = 0.25


# ---------------------------------------------------------------------- shipped robots
def shipped_folder(name: str) -> Path | None:
    """The folder of a shipped URDF robot (``envs/robot/data/NAME/robot.toml``), or None."""
    folder = Path(str(resources.files("envs.robot") / "data" / name))
    return folder if (folder / "robot.toml").is_file() else None


def shipped_urdf_names() -> list[str]:
    """Names of the URDF robots shipped in ``envs/robot/data/`` (folders with a ``robot.toml``)."""
    root = Path(str(resources.files("envs.robot") / "data"))
    return sorted(p.name for p in root.iterdir() if (p / "robot.toml").is_file())


def is_urdf_source(name_or_path) -> bool:
    """Whether ``Robot.load`` should read ``name_or_path`` as a URDF (a ``.urdf`` path or a shipped
    URDF robot's name)."""
    text = os.fspath(name_or_path)
    return text.lower().endswith(".urdf") or (os.sep not in text and shipped_folder(text) is not None)


def read_shipped(name: str, **overrides) -> dict:
    """A shipped URDF robot: its ``robot.toml`` names the URDF, SRDF, group and acceleration limits
    (with their source); keyword arguments of ``read_urdf_robot`` override them."""
    folder = shipped_folder(name)
    path = folder / "robot.toml"
    with open(path, "rb") as fh:
        spec = tomllib.load(fh)
    args = dict(
        srdf=folder / spec["srdf"] if "srdf" in spec else None,
        group=spec.get("group"),
        max_acceleration=spec.get("max_acceleration"),
        name=name,
        description=spec.get("description", ""),
    )
    args.update({k: v for k, v in overrides.items() if v is not None})
    return read_urdf_robot(folder / spec["urdf"], **args)


# ---------------------------------------------------------------------- small parsers
def _floats(text: str | None, n: int, where: str, default: tuple[float, ...] | None = None) -> np.ndarray:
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


def _number(element: ET.Element, key: str, where: str, default: float | None = None) -> float:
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


def _origin(parent: ET.Element, where: str) -> np.ndarray:
    """The 4x4 of an element's ``<origin xyz rpy>`` (identity when absent; rpy fixed axes x, y, z)."""
    origin = parent.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = _floats(origin.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    return pose_matrix(*xyz, *rpy)


def _parse_xml(path: Path, what: str) -> ET.Element:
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
def _collision(element: ET.Element, urdf_dir: Path, link: str, where: str) -> CollisionShape:
    pose = _origin(element, where)
    geometry = element.find("geometry")
    shape = geometry[0] if geometry is not None and len(geometry) else None
    if shape is None:
        raise RobotFileError(f"{where}: <collision> has no <geometry>")
    if shape.tag == "box":
        size = _floats(shape.get("size"), 3, f"{where} <box size>")
        return CollisionShape("box", pose, tuple(size), link=link)
    if shape.tag == "sphere":
        return CollisionShape("sphere", pose, (_number(shape, "radius", where),), link=link)
    if shape.tag in ("cylinder", "capsule"):  # capsule: PyBullet's extension, written for TOML robots
        return CollisionShape(shape.tag, pose, (_number(shape, "radius", where), _number(shape, "length", where)),
                              link=link)
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise RobotFileError(f"{where}: <mesh> has no filename")
        path = resolve_mesh(filename, urdf_dir, where)
        scale = _floats(shape.get("scale"), 3, f"{where} <mesh scale>", (1.0, 1.0, 1.0))
        vertices = hull_vertices(mesh_vertices(path) * scale, f"{where} ({path})")
        return CollisionShape(MESH, pose, tuple(scale), mesh=str(path), vertices=vertices, link=link)
    raise RobotFileError(f"{where}: geometry <{shape.tag}> is not box, cylinder, sphere, capsule or mesh")


def _inertial(element: ET.Element, where: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, 4x4 pose of the inertial frame, 3x3 inertia kg m^2 about the centre of mass)."""
    inertial = element.find("inertial")
    if inertial is None:
        return 0.0, np.eye(4), np.zeros((3, 3))
    mass_el = inertial.find("mass")
    mass = _number(mass_el, "value", f"{where} <mass>") if mass_el is not None else 0.0
    i = inertial.find("inertia")
    if i is None:
        inertia = np.zeros((3, 3))
    else:
        ixx, ixy, ixz, iyy, iyz, izz = (_number(i, k, f"{where} <inertia>", 0.0)
                                        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return mass, _origin(inertial, f"{where} <inertial>"), inertia


def _parse_urdf(path: Path) -> tuple[ET.Element, dict, dict]:
    """(root element, links {name: element}, joints {name: dict}) of a URDF file."""
    root = _parse_xml(path, "URDF")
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
        axis = _floats(element.find("axis").get("xyz") if element.find("axis") is not None else None, 3,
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
            lower, upper = _number(limit, "lower", f"{where} <limit>", 0.0), _number(limit, "upper", f"{where} <limit>", 0.0)
            if not lower < upper:
                raise RobotFileError(f"{where}: <limit lower={lower:g} upper={upper:g}>: lower must be below upper")
        else:
            lower, upper = -math.pi, math.pi
        mimic = element.find("mimic")
        joints[name] = dict(
            name=name, kind=kind, parent=parent, child=child, origin=_origin(element, where), axis=axis,
            lower=lower, upper=upper,
            effort=_number(limit, "effort", f"{where} <limit>", 0.0) if limit is not None else 0.0,
            velocity=_number(limit, "velocity", f"{where} <limit>", 0.0) if limit is not None else 0.0,
            mimic=(mimic.get("joint"), _number(mimic, "multiplier", where, 1.0), _number(mimic, "offset", where, 0.0))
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


def _origin_element(T: np.ndarray) -> ET.Element:
    roll, pitch, yaw = rpy_from_matrix(T[:3, :3])
    return ET.Element("origin", xyz=" ".join(repr(float(v)) for v in T[:3, 3]),
                      rpy=" ".join(repr(float(v)) for v in (roll, pitch, yaw)))


def _merge_into_root(root: ET.Element, bodies: dict, root_link: str) -> None:
    """Move the links rigidly fixed to the root link (through fixed or held joints) into it: their
    collision and visual elements go to the root with composed origins, the joints to them go, joints
    hanging from them hang from the root. PyBullet then treats them as the fixed base, as the fast
    backend does (neither checks the base against the scene; both refuse a scene touching it)."""
    merged = {name for name, (body, _) in bodies.items() if body == 0 and name != root_link}
    if not merged:
        return
    links = {element.get("name"): element for element in root.findall("link")}
    for name in merged:
        T = bodies[name][1]
        for tag in ("visual", "collision"):
            for element in links[name].findall(tag):
                local = _origin(element, name)
                for old in element.findall("origin"):
                    element.remove(old)
                element.insert(0, _origin_element(T @ local))
                links[root_link].append(element)
        root.remove(links[name])
    for joint in list(root.findall("joint")):
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        if child in merged:
            root.remove(joint)
        elif parent in merged:
            joint.find("parent").set("link", root_link)
            local = _origin(joint, joint.get("name"))
            for old in joint.findall("origin"):
                joint.remove(old)
            joint.insert(0, _origin_element(bodies[parent][1] @ local))


def _resolved_text(root: ET.Element, urdf_dir: Path, joints: dict, bodies: dict, root_link: str) -> str:
    """The URDF with every mesh path absolute, every movable joint's axis of unit length (as read
    here, by ROS and by Pinocchio; PyBullet would slide a prismatic joint by |axis| q) and the links
    fixed to the root merged into it (``_merge_into_root``); a visual mesh that cannot be found is
    dropped (PyBullet then draws the collision shapes)."""
    root = ET.fromstring(ET.tostring(root))
    for element in root.findall("joint"):
        joint = joints[element.get("name")]
        axis = element.find("axis")
        if joint["kind"] in MOVABLE and axis is not None:
            axis.set("xyz", " ".join(repr(float(v)) for v in joint["axis"]))
    for link in root.findall("link"):
        for tag in ("collision", "visual"):
            for element in list(link.findall(tag)):
                mesh = element.find("geometry/mesh")
                if mesh is None:
                    continue
                try:
                    mesh.set("filename", str(resolve_mesh(mesh.get("filename", ""), urdf_dir, "")))
                except RobotFileError:
                    if tag == "collision":
                        raise
                    link.remove(element)
    _merge_into_root(root, bodies, root_link)
    return ET.tostring(root, encoding="unicode")


# ---------------------------------------------------------------------- SRDF
def _parse_srdf(path: Path) -> tuple[dict, dict, list[tuple[str, str]]]:
    """(groups {name: element}, group states {(group, name): {joint: value}}, disabled link pairs)."""
    root = _parse_xml(path, "SRDF")
    groups = {g.get("name"): g for g in root.findall("group")}
    states = {}
    for state in root.findall("group_state"):
        states[(state.get("group"), state.get("name"))] = {
            j.get("name"): _number(j, "value", f"{path}: group_state {state.get('name')!r}") for j in state.findall("joint")
        }
    pairs = []
    for pair in root.findall("disable_collisions"):
        a, b = pair.get("link1"), pair.get("link2")
        if not a or not b:
            raise RobotFileError(f"{path}: a <disable_collisions> needs link1 and link2")
        pairs.append((a, b))
    return groups, states, pairs


def _path_to_root(link: str, joints_by_child: dict) -> list[str]:
    """Joint names from ``link`` up to the root."""
    out = []
    while link in joints_by_child:
        joint = joints_by_child[link]
        out.append(joint["name"])
        link = joint["parent"]
    return out


def _group_joints(group: ET.Element, groups: dict, joints: dict, source: str) -> tuple[list[str], str | None]:
    """The movable joints of an SRDF group and the tip link of its (last) chain, if any."""
    by_child = {j["child"]: j for j in joints.values()}
    names: list[str] = []
    tip = None
    for element in group:
        where = f"{source}: group {group.get('name')!r} <{element.tag}>"
        if element.tag == "chain":
            base, tip = element.get("base_link"), element.get("tip_link")
            up = _path_to_root(tip, by_child)
            above_base = set(_path_to_root(base, by_child))
            chain = [j for j in reversed(up) if j not in above_base]
            if base != tip and (not chain or joints[chain[0]]["parent"] != base):
                raise RobotFileError(f"{where}: {tip!r} does not hang below {base!r}")
            names += chain
        elif element.tag == "joint":
            if element.get("name") not in joints:
                raise RobotFileError(f"{where}: joint {element.get('name')!r} is not in the URDF")
            names.append(element.get("name"))
        elif element.tag == "group":
            sub, sub_tip = _group_joints(groups[element.get("name")], groups, joints, source)
            names += sub
            tip = sub_tip or tip
        else:
            raise RobotFileError(f"{where}: only chain, joint and group members are read")
    return [n for n in dict.fromkeys(names) if joints[n]["kind"] in MOVABLE], tip


def _motion(kind: str, axis: np.ndarray, value: float) -> np.ndarray:
    """The 4x4 motion of a joint at ``value`` (rad about / m along the unit ``axis``)."""
    T = np.eye(4)
    if kind == "prismatic":
        T[:3, 3] = axis * value
    elif kind in ("revolute", "continuous"):
        x, y, z = axis
        c, s = math.cos(value), math.sin(value)
        K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        T[:3, :3] = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    return T


# ---------------------------------------------------------------------- the robot
def read_urdf_robot(path: str | os.PathLike, srdf: str | os.PathLike | None = None, group=None, hold=None,
                    max_acceleration=None, name: str | None = None, description: str = "") -> dict:
    """The fields of a ``Robot`` read from a URDF (and an SRDF): see the module docstring."""
    path = Path(path)
    root, links, joints = _parse_urdf(path)
    urdf_dir = path.parent.resolve()
    groups, states, disabled = ({}, {}, [])
    if srdf is not None:
        groups, states, disabled = _parse_srdf(Path(srdf))
    tip = None
    if isinstance(group, (list, tuple)):
        for joint in group:
            if joint not in joints or joints[joint]["kind"] not in MOVABLE:
                raise RobotFileError(f"{path}: group joint {joint!r} is not a movable joint of the URDF")
        group_names, group_label = list(group), "joints"
    elif groups:
        group_label = group if group is not None else next(iter(groups))
        if group_label not in groups:
            raise RobotFileError(f"{srdf}: no group {group_label!r}; groups: {', '.join(groups)}")
        group_names, tip = _group_joints(groups[group_label], groups, joints, str(srdf))
    elif group is not None:
        raise RobotFileError(f"{path}: group {group!r} needs an SRDF (srdf=...) or a list of joint names")
    else:
        group_names, group_label = [j for j in joints if joints[j]["kind"] in MOVABLE], "all movable joints"
    if not group_names:
        raise RobotFileError(f"{path}: the planning group ({group_label}) has no movable joint")
    root_link = next(n for n in links if n not in {j["child"] for j in joints.values()})

    # Held values of the movable joints outside the group.
    hold = dict(hold or {})
    for joint in hold:
        if joint not in joints or joints[joint]["kind"] not in MOVABLE or joint in group_names:
            raise RobotFileError(f"{path}: hold names {joint!r}, which is not a movable joint outside the group")
    held = {}
    for j in joints.values():
        if j["kind"] in MOVABLE and j["name"] not in group_names and j["name"] not in hold and j["mimic"] is None:
            held[j["name"]] = 0.0 if j["lower"] <= 0.0 <= j["upper"] else j["lower"]
    held.update({k: float(v) for k, v in hold.items()})
    for j in joints.values():
        if j["kind"] in MOVABLE and j["name"] not in group_names and j["name"] not in held:
            source, mult, off = j["mimic"]
            held[j["name"]] = mult * held.get(source, 0.0) + off

    # Bodies: traverse from the root; a group joint starts a new body.
    index = {n: k for k, n in enumerate(group_names)}
    bodies = {root_link: (0, np.eye(4))}
    parents = {}
    chain: list[ChainJoint | None] = [None] * len(group_names)
    pending = [root_link]
    while pending:
        link = pending.pop()
        body, T = bodies[link]
        for j in joints.values():
            if j["parent"] != link:
                continue
            parents[j["child"]] = link
            if j["name"] in index:
                k = index[j["name"]]
                if body != k:
                    raise RobotFileError(
                        f"{path}: the group's joints must form one serial chain in order; joint {j['name']!r} "
                        f"(number {k + 1}) hangs from a link moved by joint number {body}"
                    )
                chain[k] = ChainJoint(j["name"], j["kind"], T @ j["origin"], j["axis"])
                bodies[j["child"]] = (k + 1, np.eye(4))
            else:
                bodies[j["child"]] = (body, T @ j["origin"] @ _motion(j["kind"], j["axis"], held.get(j["name"], 0.0)))
            pending.append(j["child"])
    if tip is None:  # the last group joint's child, followed down through fixed joints with one child
        tip = joints[group_names[-1]]["child"]
        while len(below := [j for j in joints.values() if j["parent"] == tip]) == 1 and below[0]["kind"] == "fixed":
            tip = below[0]["child"]
    for a, b in disabled:
        for link in (a, b):
            if link not in links:
                raise RobotFileError(f"{srdf}: <disable_collisions> names link {link!r}, which is not in the URDF")

    # Moving bodies as Links: shapes and inertials of their member links in the body frame.
    members: list[list[str]] = [[] for _ in range(len(group_names) + 1)]
    for link, (body, _) in bodies.items():
        members[body].append(link)
    heads = [root_link] + [joints[n]["child"] for n in group_names]
    out_links = []
    for body, names in enumerate(members):
        shapes, masses, coms, inertias = [], [], [], []
        for link in sorted(names, key=lambda n: list(links).index(n)):
            T = bodies[link][1]
            element = links[link]
            for c, collision in enumerate(element.findall("collision")):
                shape = _collision(collision, urdf_dir, link, f"{path}: link {link!r} collision {c}")
                shapes.append(CollisionShape(shape.kind, T @ shape.pose, shape.dims, shape.mesh, shape.vertices, link))
            mass, frame, inertia = _inertial(element, f"{path}: link {link!r}")
            if mass > 0:
                F = T @ frame
                masses.append(mass)
                coms.append(F[:3, 3])
                inertias.append(F[:3, :3] @ inertia @ F[:3, :3].T)
        out_links.append(_merged_link(heads[body], masses, coms, inertias, tuple(shapes)))

    group_joints = [joints[n] for n in group_names]
    lower = np.array([j["lower"] for j in group_joints])
    upper = np.array([j["upper"] for j in group_joints])
    velocity = np.array([j["velocity"] for j in group_joints])
    effort = np.array([j["effort"] for j in group_joints])
    for j in group_joints:
        if j["velocity"] <= 0 or j["effort"] <= 0:
            raise RobotFileError(f"{path}: joint {j['name']!r} needs positive <limit velocity> and effort")
    if max_acceleration is None:
        acceleration = velocity / ACCELERATION_TIME
        description = (description + " " if description else "") + (
            f"Acceleration limits estimated as top speed in {ACCELERATION_TIME:g} s (the URDF has none).")
    else:
        acceleration = np.asarray(max_acceleration, dtype=float)
        if acceleration.shape != lower.shape or not np.all(acceleration > 0):
            raise RobotFileError(f"{path}: max_acceleration must be {len(lower)} positive numbers, got {max_acceleration!r}")
    state = next((v for (g, _), v in states.items() if g == group_label), None)
    home = np.array([state[n] if state and n in state else min(max(0.0, lo), hi)
                     for n, lo, hi in zip(group_names, lower, upper)])
    nan = np.full(len(group_names), np.nan)
    tree = UrdfTree(tuple(chain), bodies, parents, tip, held, group_label, home, _resolved_text(root, urdf_dir, joints, bodies, root_link))
    return dict(
        name=name or root.get("name") or path.stem, description=description, source=str(path),
        joint_names=tuple(group_names), d=nan, a=nan, alpha=nan, offset=nan,
        lower=lower, upper=upper, max_velocity=velocity, max_acceleration=acceleration, max_torque=effort,
        links=tuple(out_links), allowed_collisions=tuple(disabled), payload=0.0, tree=tree,
    )


def _merged_link(name: str, masses, coms, inertias, shapes) -> Link:
    """One body's inertial from its members' (parallel-axis theorem) and its shapes."""
    if not masses:
        return Link(name, 0.0, np.zeros(3), np.zeros((3, 3)), shapes)
    total = float(sum(masses))
    com = sum(m * c for m, c in zip(masses, coms)) / total
    inertia = np.zeros((3, 3))
    for m, c, i in zip(masses, coms, inertias):
        r = c - com
        inertia += i + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return Link(name, total, com, inertia, shapes)
