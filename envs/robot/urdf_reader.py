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
from envs.robot.parts import ChainJoint, CollisionShape, Link, UrdfTree
from envs.robot.transforms import rpy_from_matrix
from envs.robot.urdf_elements import (MOVABLE, collision_shape, inertial, origin, parse_srdf, parse_urdf,
                                      resolve_mesh)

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
                local = origin(element, name)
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
            local = origin(joint, joint.get("name"))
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
    root, links, joints = parse_urdf(path)
    urdf_dir = path.parent.resolve()
    groups, states, disabled = ({}, {}, [])
    if srdf is not None:
        groups, states, disabled = parse_srdf(Path(srdf))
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
                shape = collision_shape(collision, urdf_dir, link, f"{path}: link {link!r} collision {c}")
                shapes.append(CollisionShape(shape.kind, T @ shape.pose, shape.dims, shape.mesh, shape.vertices, link))
            mass, frame, inertia = inertial(element, f"{path}: link {link!r}")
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
