"""The robot TOML reader: ``read_robot_file(name_or_path)`` -> the fields of an ``envs.robot.Robot`` (a dict), with one-sentence
``RobotFileError`` messages naming the file, the joint or link and the key. The format is described in
``envs/robot/data/irb140.toml`` (comments) and the README."""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from envs.robot.errors import RobotFileError
from envs.robot.parts import SHAPE_TYPES, CollisionShape, Link
from envs.robot.transforms import dh, frame_along, rotz


def read_robot_file(name_or_path: str | os.PathLike) -> dict:
    """Load a robot by shipped name or TOML path (see ``Robot.load``)."""
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise RobotFileError(f"{path}: not a robot file (not UTF-8 text)") from None
    return _parse(data, str(path))


def shipped_names() -> list[str]:
    """Names of the robot files shipped in ``envs/robot/data/``."""
    folder = resources.files("envs.robot") / "data"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _resolve(name_or_path: str | os.PathLike) -> Path:
    text = os.fspath(name_or_path)
    if text.endswith(".toml") or os.sep in text or os.path.exists(text):
        path = Path(text)
        if path.is_dir():
            raise RobotFileError(f"{text}: is a folder, not a robot file (.toml or .urdf)")
        if not path.is_file():
            raise FileNotFoundError(f"robot file {text!r} does not exist")
        return path
    shipped = resources.files("envs.robot") / "data" / f"{text}.toml"
    if not shipped.is_file():
        from envs.robot.urdf_reader import shipped_urdf_names

        raise FileNotFoundError(
            f"no robot named {text!r}; shipped robots: {', '.join(sorted(shipped_names() + shipped_urdf_names()))} "
            "(or give a .toml or .urdf path)"
        )
    return Path(str(shipped))


def _number(table: dict, key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise RobotFileError(f"{where}: missing key {key!r}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RobotFileError(f"{where}: {key!r} must be a finite number, got {value!r}")
    return float(value)


def _angle(table: dict, key: str, where: str, default: float | None = None) -> float:
    """Read ``key`` (radians) or ``key_deg`` (degrees); exactly one may be present."""
    if key in table and f"{key}_deg" in table:
        raise RobotFileError(f"{where}: give {key!r} or {key + '_deg'!r}, not both")
    if f"{key}_deg" in table:
        return math.radians(_number(table, f"{key}_deg", where))
    if key not in table and default is None:
        raise RobotFileError(f"{where}: missing key {key!r} (radians) or {key + '_deg'!r} (degrees)")
    return _number(table, key, where, default)


def _as_written(table: dict, key: str) -> str:
    """``key`` as the file gives it, with its value in the file's unit: ``max_velocity_deg = -200``."""
    given = f"{key}_deg" if f"{key}_deg" in table else key
    return f"{given} = {table[given]!r}"


def _count_mismatch(joints: list, links: list, source: str) -> str:
    """The sentence for a file whose [[link]] count is not its [[joint]] count plus one: both lists
    by name, and which joint or link is missing when the names are numbered (joint_k moves link_k)."""
    joint_names = [str(j.get("name", "?")) if isinstance(j, dict) else "?" for j in joints]
    link_names = [str(link.get("name", "?")) for link in links]
    text = (
        f"{source}: {len(joints)} [[joint]] tables ({', '.join(joint_names)}) need {len(joints) + 1} [[link]] "
        f"tables (the base link and the one each joint moves), found {len(links)} ({', '.join(link_names)})"
    )
    link_numbers = [_trailing_number(n) for n in link_names[1:]]
    joint_numbers = [_trailing_number(n) for n in joint_names]
    if len(links) == len(joints) + 2 and None not in link_numbers and None not in joint_numbers:
        missing = sorted(set(link_numbers) - set(joint_numbers))
        if len(missing) == 1:
            k = missing[0]
            moved = link_names[1 + link_numbers.index(k)]
            text += f"; the joint numbered {k}, which moves {moved!r}, is missing"
    elif len(links) == len(joints) and None not in link_numbers and None not in joint_numbers:
        missing = sorted(set(joint_numbers) - set(link_numbers))
        if len(missing) == 1:
            k = missing[0]
            text += f"; the link numbered {k}, which {joint_names[joint_numbers.index(k)]!r} moves, is missing"
    return text


def _trailing_number(name: str) -> int | None:
    digits = len(name) - len(name.rstrip("0123456789"))
    return int(name[-digits:]) if digits else None


def _vector(table: dict, key: str, where: str, n: int = 3) -> np.ndarray:
    value = table.get(key)
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise RobotFileError(f"{where}: {key!r} must be a list of {n} numbers, got {value!r}")
    arr = np.array(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise RobotFileError(f"{where}: {key!r} must be finite, got {value!r}")
    return arr


_TOP_KEYS = {"name", "description", "payload", "allowed_collisions", "joint", "link"}
_JOINT_KEYS = {"name", "d", "a", "alpha", "alpha_deg", "offset", "offset_deg", "lower", "lower_deg", "upper",
               "upper_deg", "max_velocity", "max_velocity_deg", "max_acceleration", "max_acceleration_deg",
               "max_torque"}
_LINK_KEYS = {"name", "mass", "frame_origin", "com", "inertia", "collision"}


def _no_unknown(table: dict, allowed: set[str], where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")


def _parse(data: dict, source: str) -> dict:
    _no_unknown(data, _TOP_KEYS, source)
    joints = data.get("joint")
    if not isinstance(joints, list) or not joints:
        raise RobotFileError(f"{source}: needs at least one [[joint]] table")
    links = data.get("link")
    if not isinstance(links, list) or not all(isinstance(link, dict) for link in links):
        raise RobotFileError(f"{source}: needs [[link]] tables: the base link and one per joint")
    if len(links) != len(joints) + 1:
        raise RobotFileError(_count_mismatch(joints, links, source))
    names, d, a, alpha, offset = [], [], [], [], []
    lower, upper, vel, acc, torque = [], [], [], [], []
    for i, joint in enumerate(joints):
        where = f"{source}: joint {i + 1} ({joint.get('name', '?')})"
        _no_unknown(joint, _JOINT_KEYS, where)
        names.append(str(joint.get("name", f"joint_{i + 1}")))
        d.append(_number(joint, "d", where))
        a.append(_number(joint, "a", where))
        alpha.append(_angle(joint, "alpha", where))
        offset.append(_angle(joint, "offset", where, 0.0))
        lo, hi = _angle(joint, "lower", where), _angle(joint, "upper", where)
        if not lo < hi:
            raise RobotFileError(
                f"{where}: the lower limit {_as_written(joint, 'lower')} must be below the upper limit "
                f"{_as_written(joint, 'upper')}"
            )
        lower.append(lo)
        upper.append(hi)
        for key, dest in (("max_velocity", vel), ("max_acceleration", acc)):
            value = _angle(joint, key, where)
            if value <= 0:
                raise RobotFileError(f"{where}: {_as_written(joint, key)} must be positive")
            dest.append(value)
        value = _number(joint, "max_torque", where)
        if value <= 0:
            raise RobotFileError(f"{where}: 'max_torque' must be positive, got {value}")
        torque.append(value)

    table = np.array([d, a, alpha, offset], dtype=float)
    q0 = np.zeros(len(joints))
    # URDF link frames at q = 0, to move the file's home-pose data into them.
    home = _home_link_frames(table, q0)
    parsed_links = []
    for i, link in enumerate(links):
        where = f"{source}: link {i} ({link.get('name', '?')})"
        parsed_links.append(_parse_link(link, home[i], where, i))
    link_names = [link.name for link in parsed_links]
    allowed = []
    for pair in data.get("allowed_collisions", []):
        if not (isinstance(pair, list) and len(pair) == 2 and all(p in link_names for p in pair)):
            raise RobotFileError(f"{source}: allowed_collisions entry {pair!r} must name two links of {link_names}")
        allowed.append((str(pair[0]), str(pair[1])))
    return dict(
        name=str(data.get("name", Path(source).stem)),
        description=str(data.get("description", "")),
        source=source,
        joint_names=tuple(names),
        d=table[0],
        a=table[1],
        alpha=table[2],
        offset=table[3],
        lower=np.array(lower),
        upper=np.array(upper),
        max_velocity=np.array(vel),
        max_acceleration=np.array(acc),
        max_torque=np.array(torque),
        links=tuple(parsed_links),
        allowed_collisions=tuple(allowed),
        payload=_number(data, "payload", source, 0.0),
    )


def _home_link_frames(table: np.ndarray, q: np.ndarray) -> np.ndarray:
    frames = [np.eye(4)]
    current = np.eye(4)
    for i in range(table.shape[1]):
        frames.append(current @ rotz(q[i] + table[3, i]))
        current = current @ dh(q[i] + table[3, i], table[0, i], table[1, i], table[2, i])
    return np.array(frames)


def _parse_link(link: dict, frame: np.ndarray, where: str, index: int) -> Link:
    _no_unknown(link, _LINK_KEYS, where)
    name = str(link.get("name", f"link_{index}"))
    mass = _number(link, "mass", where)
    if mass <= 0:
        raise RobotFileError(f"{where}: 'mass' must be positive, got {mass}")
    origin = _vector(link, "frame_origin", where) if "frame_origin" in link else np.zeros(3)
    com_base = origin + _vector(link, "com", where)
    ixx, iyy, izz, ixy, ixz, iyz = _vector(link, "inertia", where, 6)
    inertia_base = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if np.any(np.linalg.eigvalsh(inertia_base) <= 0):
        raise RobotFileError(f"{where}: 'inertia' is not positive definite")
    rot, pos = frame[:3, :3], frame[:3, 3]
    com = rot.T @ (com_base - pos)
    inertia = rot.T @ inertia_base @ rot
    inv = np.linalg.inv(frame)
    shapes = []
    for j, spec in enumerate(link.get("collision", [])):
        shapes.append(_parse_shape(spec, inv, f"{where}: collision[{j}]"))
    if not shapes:
        raise RobotFileError(f"{where}: needs at least one collision shape")
    return Link(name=name, mass=mass, com=com, inertia=inertia, shapes=tuple(shapes))


def _parse_shape(spec: dict, to_link: np.ndarray, where: str) -> CollisionShape:
    kind = spec.get("type") if isinstance(spec, dict) else None
    if kind not in SHAPE_TYPES:
        raise RobotFileError(f"{where}: 'type' must be one of {', '.join(SHAPE_TYPES)}, got {kind!r}")
    if kind == "box":
        size = _vector(spec, "size", where)
        if np.any(size <= 0):
            raise RobotFileError(f"{where}: box 'size' must be positive, got {size.tolist()}")
        pose = np.eye(4)
        pose[:3, 3] = _vector(spec, "center", where)
        return CollisionShape("box", to_link @ pose, tuple(size))
    radius = _number(spec, "radius", where)
    if radius <= 0:
        raise RobotFileError(f"{where}: 'radius' must be positive, got {radius}")
    if kind == "sphere":
        pose = np.eye(4)
        pose[:3, 3] = _vector(spec, "center", where)
        return CollisionShape("sphere", to_link @ pose, (radius,))
    p0, p1 = _vector(spec, "from", where), _vector(spec, "to", where)
    length = float(np.linalg.norm(p1 - p0))
    if length <= 0:
        raise RobotFileError(f"{where}: 'from' and 'to' must differ")
    return CollisionShape(kind, to_link @ frame_along(p0, p1), (radius, length))
