"""MotionBenchMaker's published problem folders (as VAMP ships them for the Panda) as a problem source.

A folder holds ``requestNNNN.yaml`` (a MoveIt MotionPlanRequest: ``start_state.joint_state`` names and
positions, ``goal_constraints[0].joint_constraints`` one joint goal per planned joint) beside
``sceneNNNN.yaml`` (a MoveIt PlanningScene, read by ``scenes.moveit``), one pair per problem; a folder
of such folders (``problems/box_panda``, ...) is read family by family, the family being the folder's
name less a trailing ``_panda``. The joint values are matched to the robot's planning-group joints by
name; start-state values of joints outside the group must equal the robot's held values (the Panda's
fixed fingers need none). A ``.tar.bz2`` / ``.tar.gz`` / ``.tar`` archive of such folders is unpacked
into cellplan's temporary folder first; ``"published"`` names the shipped archive of the published
Panda sets (``scenes/data/motionbenchmaker/published``). ``MbmError`` names the file and entry at fault.
"""

from __future__ import annotations

import os
import re
import tarfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from scenes import Scene, moveit


class MbmError(ValueError):
    """A MotionBenchMaker request or scene file is missing or malformed."""


@dataclass(frozen=True)
class MbmProblem:
    """One published problem: ``family``, ``index`` (NNNN of its files), ``scene``, ``start`` and
    ``goal`` ((n,) in the robot's group order, rad), ``request`` (the request file's path)."""

    family: str
    index: int
    scene: Scene
    start: np.ndarray
    goal: np.ndarray
    request: str


_REQUEST = re.compile(r"request(\d+)\.yaml$")


def family_name(folder: Path) -> str:
    """A family's name from its folder: ``box_panda`` -> ``box``."""
    return re.sub(r"_panda$", "", folder.name)


#: The name of the shipped archive of the published Panda problems.
PUBLISHED = "published"

_UNPACKED: dict[str, Path] = {}


def published_archive() -> Path:
    """The shipped archive of MotionBenchMaker's published Panda problems."""
    return Path(str(resources.files("scenes") / "data" / "motionbenchmaker" / "published" / "problems.tar.bz2"))


def source_folder(source: str | os.PathLike) -> Path:
    """The folder to read for ``source``: ``PUBLISHED``, an archive (unpacked once per process into
    cellplan's temporary folder), or a folder as it is."""
    from cellio.tempfiles import temp_folder

    path = published_archive() if os.fspath(source) == PUBLISHED else Path(source)
    if not path.is_file() or not path.name.endswith((".tar", ".tar.bz2", ".tar.gz", ".tgz")):
        return path
    key = str(path.resolve())
    if key not in _UNPACKED:
        target = Path(temp_folder()) / f"mbm-{len(_UNPACKED)}"
        try:
            with tarfile.open(path) as archive:
                archive.extractall(target, filter="data")
        except (tarfile.TarError, OSError) as exc:
            raise MbmError(f"{path}: cannot unpack the archive ({exc})") from None
        _UNPACKED[key] = target
    return _UNPACKED[key]


def family_folders(folder: str | os.PathLike) -> list[Path]:
    """The problem folders under ``folder`` (see ``source_folder``): itself when it holds request
    files, else its sub-folders that do, at any depth (sorted by path)."""
    folder = source_folder(folder)
    if not folder.is_dir():
        raise MbmError(f"{folder}: no such folder of MotionBenchMaker problems")
    if any(_REQUEST.search(p.name) for p in folder.iterdir()):
        return [folder]
    found = sorted(p for p in folder.rglob("*") if p.is_dir() and any(_REQUEST.search(f.name) for f in p.iterdir()))
    if not found:
        raise MbmError(f"{folder}: holds no requestNNNN.yaml files, nor folders of them")
    return found


def _joint_values(names, positions, where: str) -> dict[str, float]:
    if not isinstance(names, list) or not isinstance(positions, list) or len(names) != len(positions):
        raise MbmError(f"{where}: joint_state needs lists 'name' and 'position' of the same length")
    try:
        return {str(n): float(v) for n, v in zip(names, positions)}
    except (TypeError, ValueError):
        raise MbmError(f"{where}: joint positions must be numbers, got {positions!r}") from None


def _yaml(path: Path):
    """A YAML file's data (libyaml's safe loader where installed: 600 problems in seconds)."""
    import yaml

    try:
        return yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as exc:
        raise MbmError(f"{path}: not valid YAML ({exc})") from None


def read_request(path: Path, robot) -> tuple[np.ndarray, np.ndarray]:
    """(start, goal), (n,) each in ``robot``'s group order, from a MotionPlanRequest YAML file."""
    data = _yaml(path)
    try:
        state = data["start_state"]["joint_state"]
        constraints = data["goal_constraints"][0]["joint_constraints"]
    except (KeyError, IndexError, TypeError):
        raise MbmError(f"{path}: needs start_state.joint_state and goal_constraints[0].joint_constraints") from None
    start_values = _joint_values(state.get("name"), state.get("position"), f"{path}: start_state")
    goal_values = {}
    for k, c in enumerate(constraints):
        try:
            goal_values[str(c["joint_name"])] = float(c["position"])
        except (KeyError, TypeError, ValueError):
            raise MbmError(f"{path}: goal joint constraint {k} needs joint_name and a numeric position") from None
    out = []
    for values, what in ((start_values, "start_state"), (goal_values, "goal_constraints")):
        missing = [n for n in robot.joint_names if n not in values]
        if missing:
            raise MbmError(f"{path}: {what} gives no value for joint(s) {', '.join(missing)} of robot {robot.name!r}")
        out.append(np.array([values[n] for n in robot.joint_names]))
    held = robot.tree.held if robot.tree is not None else {}
    for name, value in start_values.items():
        if name in held and abs(held[name] - value) > 1e-9:
            raise MbmError(f"{path}: start_state puts {name} at {value}, but robot {robot.name!r} holds it at {held[name]}; "
                           f"load the robot with hold={{{name!r}: {value}}}")
    return out[0], out[1]


def read_folder(folder: str | os.PathLike, robot, limit: int | None = None) -> list[MbmProblem]:
    """Every problem under ``folder`` (see ``family_folders``) for ``robot``, family by family in index
    order; ``limit``: at most this many per family."""
    problems = []
    for family_folder in family_folders(folder):
        requests = sorted((int(m.group(1)), p) for p in family_folder.iterdir() if (m := _REQUEST.search(p.name)))
        for index, request in requests[:limit]:
            scene_file = request.with_name(f"scene{request.name[len('request'):]}")
            if not scene_file.is_file():
                raise MbmError(f"{request}: its scene file {scene_file.name} is missing")
            try:
                scene = moveit.parse(_yaml(scene_file), str(scene_file))
            except (ValueError, KeyError) as exc:
                raise MbmError(str(exc) if str(scene_file) in str(exc) else f"{scene_file}: {exc}") from None
            start, goal = read_request(request, robot)
            problems.append(MbmProblem(family_name(family_folder), index, scene, start, goal, str(request)))
    return problems
