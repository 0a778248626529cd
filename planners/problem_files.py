"""Problem-set folders: one YAML file per problem and a manifest.

Layout::

    DIR/manifest.json        format, family, the config files (paths and SHA-256), robot, placement,
                             seed, problems asked for, written, skipped (by reason), the fraction with a
                             valid IK start and goal, and "hash": SHA-256 over the problem files and
                             every other manifest field (so an edited family or placement is caught too)
    DIR/problem_0007.yaml    family, index, seed, robot, tag ("ready->Front"), start and goal (rad),
                             goal_query / start_query (tag, object, target pose 4x4 of the end-effector
                             frame in the robot base frame, tolerances), world_offset (4x4), and the
                             scene as a MoveIt PlanningScene (robot base frame, metres)

Every file is written atomically and holds no wall-clock value, so the same seed gives the same hash.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes import moveit
from planners.problem_sets import Problem, ProblemSpec
from cellio import atomic_path, read_manifest

#: /2: the hash covers the manifest fields too (a /1 set must be made again).
FORMAT = "cellplan-problem-set/2"


class ProblemSetError(ValueError):
    """A problem-set folder is missing, corrupt or does not match its manifest."""


def _sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _manifest_fields(digest, manifest: dict) -> str:
    """The hex SHA-256 of ``digest`` (the problem files so far) updated with every manifest field
    but "hash", as canonical JSON (sorted keys): what a manifest's "hash" holds."""
    fields = {k: v for k, v in manifest.items() if k != "hash"}
    digest.update(b"manifest\0" + json.dumps(fields, sort_keys=True, separators=(",", ":")).encode())
    return digest.hexdigest()


def _query_record(query: dict | None) -> dict | None:
    if query is None:
        return None
    return {**query, "target": np.asarray(query["target"]).tolist()}


def problem_record(problem: Problem, robot_name: str) -> dict:
    """A problem as plain data (what its YAML file holds)."""
    return {
        "format": FORMAT, "family": problem.family, "index": problem.index, "seed": problem.seed,
        "robot": robot_name, "tag": problem.tag,
        "start": [float(v) for v in problem.start], "goal": [float(v) for v in problem.goal],
        "start_query": _query_record(problem.start_query), "goal_query": _query_record(problem.goal_query),
        "world_offset": np.asarray(problem.world_offset).tolist(),
        "scene": moveit.to_message(problem.scene),
    }


def _identity(spec: ProblemSpec, seed: int, robot_name: str) -> dict:
    """What makes two runs draw the same problems: the manifest's fields before the counts."""
    return {
        "format": FORMAT, "family": spec.family, "robot": robot_name, "seed": seed,
        "files": {k: {"path": getattr(spec, k), "sha256": _sha256(getattr(spec, k))} for k in ("scene", "variation", "queries")},
        "placement": {"x": spec.placement.x, "y": spec.placement.y, "z": spec.placement.z,
                      "yaw_deg": float(np.degrees(spec.placement.yaw)), "text": spec.placement.text()},
        "start": spec.start,
    }


def _problem_text(problem: Problem, robot_name: str) -> str:
    import yaml

    return yaml.safe_dump(problem_record(problem, robot_name), sort_keys=False, default_flow_style=None, width=120)


def _problem_name(index: int) -> str:
    return f"problem_{index:04d}.yaml"


#: The journal of an unfinished set in its folder: the set's identity, then one line per drawn problem.
PROGRESS = "progress.jsonl"


class ProblemSetWriter:
    """Writes a problem set into folder ``out`` problem by problem, so that an interrupted run resumes.

    Each drawn problem's file is written (atomically) and its index, with the reason when it was
    skipped, appended to ``out/progress.jsonl``, whose first line is the set's identity (family, robot,
    seed, the files' hashes, placement, start mode). A folder holding the journal of the same identity
    is resumed (``done``: the indices already drawn); of another identity it is refused
    (``ProblemSetError``). Otherwise any earlier set's problem files and manifest there are removed first.
    ``finish(asked)`` writes the manifest of problems ``0 .. asked-1`` (files, hash and skip reasons as
    ``write_problem_set`` gives them) and removes the journal; ``discard()`` removes what this writer
    made (used when no problem was valid).
    """

    def __init__(self, out: str | os.PathLike, spec: ProblemSpec, seed: int, robot_name: str):
        self.out, self.robot_name = Path(out), robot_name
        self.identity = _identity(spec, seed, robot_name)
        self.created = not self.out.exists()
        self.done: dict[int, str | None] = {}
        journal = self.out / PROGRESS
        if journal.is_file():
            lines = journal.read_text().splitlines()
            try:
                header = json.loads(lines[0]) if lines else None
                entries = [json.loads(line) for line in lines[1:] if line.strip()]
            except json.JSONDecodeError:
                header, entries = None, []
            if header != self.identity:
                raise ProblemSetError(f"{journal}: an unfinished set of another family, robot, seed, placement or "
                                      "scene files; remove the folder or choose another --out")
            self.done = {int(e["index"]): e["skipped"] for e in entries if isinstance(e, dict) and "index" in e}
            self.done = {i: why for i, why in self.done.items() if why is not None or (self.out / _problem_name(i)).is_file()}
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            for old in self.out.glob("problem_*.yaml"):
                old.unlink()
            (self.out / "manifest.json").unlink(missing_ok=True)  # an earlier set's: not this unfinished one's
            with atomic_path(journal) as tmp, open(tmp, "w") as fh:
                fh.write(json.dumps(self.identity, sort_keys=True) + "\n")
        self._journal = open(journal, "a")

    def add(self, index: int, result: Problem | str) -> None:
        """Record problem ``index``: its file, or the reason (``str``) it was skipped."""
        skipped = result if isinstance(result, str) else None
        if skipped is None:
            with atomic_path(self.out / _problem_name(index)) as tmp, open(tmp, "w") as fh:
                fh.write(_problem_text(result, self.robot_name))
        self._journal.write(json.dumps({"index": index, "skipped": skipped}) + "\n")
        self._journal.flush()
        self.done[index] = skipped

    def finish(self, asked: int) -> dict:
        """The manifest of problems ``0 .. asked-1`` (all drawn), written into the folder; the journal
        is removed. Returns the manifest."""
        missing = [i for i in range(asked) if i not in self.done]
        if missing:
            raise ValueError(f"internal error: problems {missing[:5]} of {self.out} were never drawn")
        self._journal.close()
        written = [i for i in range(asked) if self.done[i] is None]
        digest = hashlib.sha256()
        for index in written:
            name = _problem_name(index)
            digest.update(name.encode())
            digest.update((self.out / name).read_bytes())
        skipped = Counter(why for i, why in self.done.items() if i < asked and why is not None)
        manifest = {
            **self.identity, "asked": asked, "written": len(written), "skipped": dict(sorted(skipped.items())),
            "valid_fraction": len(written) / asked if asked else 0.0,
            "problems": [_problem_name(i) for i in written],
        }
        manifest["hash"] = _manifest_fields(digest, manifest)
        with atomic_path(self.out / "manifest.json") as tmp, open(tmp, "w") as fh:
            json.dump(manifest, fh, indent=2)
        for extra in self.out.glob("problem_*.yaml"):  # drawn by an earlier, longer run of this set
            if extra.name not in manifest["problems"]:
                extra.unlink()
        (self.out / PROGRESS).unlink()
        return manifest

    def discard(self) -> None:
        """Remove the journal and this run's problem files, and the folder if this writer made it."""
        self._journal.close()
        for index, why in self.done.items():
            if why is None:
                (self.out / _problem_name(index)).unlink(missing_ok=True)
        (self.out / PROGRESS).unlink(missing_ok=True)
        if self.created and not any(self.out.iterdir()):
            self.out.rmdir()


def write_problem_set(out: str | os.PathLike, problems: list[Problem], skipped: Counter, spec: ProblemSpec,
                      seed: int, asked: int, robot_name: str) -> dict:
    """Write the problem files and the manifest into folder ``out`` (created; any problem files of an
    earlier set there are removed first), for problems already drawn (``skipped``: reason -> count of
    the others, ``asked`` in all). Returns the manifest."""
    manifest = {
        **_identity(spec, seed, robot_name), "asked": asked, "written": len(problems),
        "skipped": dict(sorted(skipped.items())), "valid_fraction": len(problems) / asked if asked else 0.0,
    }
    return _write_set(out, [(_problem_name(p.index), _problem_text(p, robot_name)) for p in problems], manifest)


def _write_set(out: str | os.PathLike, files: list[tuple[str, str]], manifest: dict) -> dict:
    """Write ``files`` ((name, text) in index order) into folder ``out`` (created; earlier problem files
    there removed first) and ``manifest`` with their names and the hash over both. Returns the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("problem_*.yaml"):
        old.unlink()
    digest = hashlib.sha256()
    for name, text in files:
        with atomic_path(out / name) as tmp, open(tmp, "w") as fh:
            fh.write(text)
        digest.update(name.encode())
        digest.update(text.encode())
    manifest = {**manifest, "problems": [name for name, _ in files]}
    manifest["hash"] = _manifest_fields(digest, manifest)
    with atomic_path(out / "manifest.json") as tmp, open(tmp, "w") as fh:
        json.dump(manifest, fh, indent=2)
    return manifest


def write_published_set(out: str | os.PathLike, problems: list, family: str, seed: int, source: str,
                        robot_name: str, asked: int) -> dict:
    """Write MotionBenchMaker's published problems (``planners.mbm_problems.MbmProblem``: scene, start,
    goal in the robot's group order) as a problem-set folder ``out`` of this module's layout (tag
    "published", no queries, the published index as ``index``), so that training and comparison read
    them as they read generated sets. ``seed`` labels the split (sets of different seeds share no
    problem when the caller splits them so); ``source`` names where they came from. Returns the manifest."""
    import yaml

    files = []
    for problem in problems:
        record = {"format": FORMAT, "family": family, "index": int(problem.index), "seed": int(seed),
                  "robot": robot_name, "tag": "published", "start": [float(v) for v in problem.start],
                  "goal": [float(v) for v in problem.goal], "start_query": None, "goal_query": None,
                  "world_offset": np.eye(4).tolist(), "source": os.path.basename(problem.request),
                  "scene": moveit.to_message(problem.scene)}
        files.append((_problem_name(problem.index),
                      yaml.safe_dump(record, sort_keys=False, default_flow_style=None, width=120)))
    manifest = {
        "format": FORMAT, "family": family, "robot": robot_name, "seed": int(seed), "files": {},
        "source": source, "placement": None, "start": "published", "asked": asked, "written": len(problems),
        "skipped": {}, "valid_fraction": len(problems) / asked if asked else 0.0,
    }
    return _write_set(out, files, manifest)


@dataclass
class StoredProblem:
    """A problem read back: its record (see ``problem_record``), the scene, start and goal (rad), and
    the file it came from."""

    record: dict
    scene: object
    start: np.ndarray
    goal: np.ndarray
    source: str = ""  # the problem's file

    @property
    def family(self) -> str:
        return self.record["family"]

    @property
    def seed(self) -> int:
        return int(self.record["seed"])

    @property
    def index(self) -> int:
        return int(self.record["index"])


@dataclass
class ProblemSet:
    """A loaded folder: the manifest and the problems in index order."""

    folder: Path
    manifest: dict
    problems: list[StoredProblem]

    @property
    def family(self) -> str:
        return self.manifest["family"]


def load_problem_set(folder: str | os.PathLike, limit: int | None = None) -> ProblemSet:
    """Read a problem-set folder, checking the manifest's hash (``ProblemSetError`` names what is wrong).
    ``limit``: read only the first ``limit`` problems (the hash is still checked over all files)."""
    import yaml

    folder = Path(folder)
    manifest = read_manifest(folder, "manifest.json", FORMAT, ProblemSetError, "not a problem set",
                             hint="; make one with scripts/make_problems.py")
    digest = hashlib.sha256()
    texts = []
    for name in manifest["problems"]:
        file = folder / name
        if not file.is_file():
            raise ProblemSetError(f"{file}: listed in the manifest but missing")
        text = file.read_text()
        digest.update(name.encode())
        digest.update(text.encode())
        texts.append((file, text))
    if _manifest_fields(digest, manifest) != manifest.get("hash"):
        raise ProblemSetError(f"{folder}: problem files or manifest fields do not match the manifest's hash "
                              "(changed or corrupt)")
    problems = []
    for file, text in texts[:limit]:
        record = yaml.safe_load(text)
        missing = [key for key in ("scene", "start", "goal", "family", "seed", "index")
                   if not isinstance(record, dict) or key not in record]
        if missing:
            raise ProblemSetError(f"{file}: not a problem record: no {', '.join(missing)}")
        scene = moveit.parse(record["scene"], str(file))
        try:
            start, goal = np.array(record["start"], float), np.array(record["goal"], float)
        except (TypeError, ValueError):
            raise ProblemSetError(f"{file}: start and goal must be lists of joint angles (rad)") from None
        problems.append(StoredProblem(record, scene, start, goal, str(file)))
    return ProblemSet(folder, manifest, problems)
