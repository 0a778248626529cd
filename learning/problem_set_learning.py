"""Learned sampling on MotionBenchMaker-style problem sets (``scripts/make_problems.py``): a training
dataset labelled from one set, and the learned-vs-classical comparison on another.

Held out. Problem ``i`` of a set made with seed ``s`` counts as scene seed ``s * SET_STRIDE + i``
(``set_scene_seed``): a dataset records the range it was trained on (``train_scene_seeds``, as for the
random families), and the comparison refuses a test set whose range overlaps it, or of another family.
Sets of different seeds share no problem (``planners.problem_sets``), so training on seed 0 and testing
on seed 1 is a held-out evaluation.

The scene encoding is an occupancy grid over ``SET_GRID``, which covers the MotionBenchMaker cells as
placed for the IRB140 (their objects reach 1 m below the base plane, where the robot stands on a
pedestal, and 1.4 m above it).
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from learning.compare import CLASSICAL, LAMBDA, Row, cvae_method, methods, retrieval_method, run_methods, summarise
from learning.cvae import LearnedSampler
from learning.dataset import FORMAT as DATASET_FORMAT
from learning.dataset import Dataset, DatasetError, _atomic_json, _atomic_save, _read_manifest, dataset_hash, iter_problems
from learning.encoding import GridSpec, object_pose_features, occupancy
from learning.problems import LABEL_PLANNER, LABEL_TIME, Labelling
from learning.retrieval import ExperienceLibrary, build_library, fit
from planners import plan
from planners.ompl_setup import DEFAULT_RESOLUTION
from planners.problem_files import ProblemSet

SET_STRIDE = 1_000_000
SET_GRID = GridSpec(lower=(-1.2, -1.2, -1.0), upper=(1.2, 1.2, 1.4), shape=(16, 16, 16))

#: What the comparison runs on a problem set: these planners (uniform sampling) and, with a sampler,
#: CVAE-PRM (lambda = 0.5), the lazy roadmap over uniform samples with its RRTConnect fallback
#: ("uniform+RRTConnect", the ablation) and the learned hybrid: the same over a half-CVAE, half-uniform
#: mix (lambda = 0.5, "CVAE+RRTConnect"; ``planners.lazy_chain``).
SET_CLASSICAL = ("RRTConnect", "BITstar", "PRM")


class UniformSampler:
    """Configurations uniform in the joint limits (the hybrid's ablation: the same lazy roadmap, no model)."""

    def __init__(self, robot, seed: int = 0):
        self.robot, self.rng = robot, np.random.default_rng(seed)

    def draw(self, n: int) -> np.ndarray:
        """(n, dof) rad."""
        return self.rng.uniform(self.robot.lower, self.robot.upper, size=(n, self.robot.dof))


def uniform_hybrid(world, problem, seed, time_limit):
    sampler = UniformSampler(world.robot, seed)
    return plan(world, problem.start, problem.goal, planner="RRTConnect", time_limit=time_limit, seed=seed,
                sampler=sampler), ""


def set_scene_seed(seed: int, index: int) -> int:
    """The scene seed that problem ``index`` of a set of seed ``seed`` counts as."""
    return seed * SET_STRIDE + index


def set_seed_range(problem_set: ProblemSet, count: int | None = None) -> tuple[int, int]:
    """Half-open scene-seed range of the first ``count`` problems' indices (all by default)."""
    indices = [p.index for p in problem_set.problems[:count]]
    seed = int(problem_set.manifest["seed"])
    return set_scene_seed(seed, min(indices)), set_scene_seed(seed, max(indices) + 1)


def make_set_dataset(problem_set: ProblemSet, out: str | os.PathLike, checker, count: int | None = None,
                     planner: str = LABEL_PLANNER, time_limit: float = LABEL_TIME, grid: GridSpec = SET_GRID,
                     object_poses: bool = False, blocked_only: bool = True, progress: bool = True,
                     seeds: int = 1) -> Path:
    """Label the first ``count`` problems of ``problem_set`` with ``planner`` (up to ``seeds`` runs of
    ``time_limit`` s each, planner seeds ``scene seed + k``, until one solves it) into a dataset folder
    ``out`` (``learning.dataset``'s layout, so ``load_dataset`` reads it); the manifest's
    ``unlabelled`` lists the blocked problems no run solved (count, their indices in the set, problem
    files). With
    ``object_poses`` each problem also records the poses of the family's objects (every object of the
    first problem's scene but the floor and pedestal; ``learning.encoding.object_pose_features``), and
    a sampler trained on it reads them beside the grid. With ``blocked_only`` (default) only problems
    whose straight segment is blocked are labelled (``found`` marks them; the others are kept as
    records, unsolved): a free segment needs no sampler (the lazy roadmap tries it first), and its
    solution, states on that segment, would teach the model to propose the segment the planner
    already tried. A set without a blocked problem is labelled whole."""
    out = Path(out)
    (out / "problems").mkdir(parents=True, exist_ok=True)
    for old in (out / "problems").glob("p*.npz"):
        old.unlink()
    chosen = problem_set.problems[:count]
    if not chosen:
        raise ValueError(f"{problem_set.folder}: no problems to label")
    names = [o.name for o in chosen[0].scene.objects if o.role != "floor"] if object_poses else []
    manifest = {
        "format": DATASET_FORMAT,
        "config": {"family": problem_set.family, "problems": len(chosen), "seed": int(problem_set.manifest["seed"]),
                   "queries": "problem-set", "planner": planner, "time_limit": time_limit,
                   "robot": problem_set.manifest["robot"], "grid": grid.to_dict(), "object_names": names,
                   "blocked_only": blocked_only, "seeds": seeds},
        "train_scene_seeds": list(set_seed_range(problem_set, count)),
        "problem_set": {"folder": str(problem_set.folder), "hash": problem_set.manifest["hash"]},
    }
    _atomic_json(out / "dataset.json", {**manifest, "complete": False})
    started = time.perf_counter()
    blocked = [is_blocked(checker, p) for p in chosen] if blocked_only else [True] * len(chosen)
    if not any(blocked):  # a family whose straight segments are all free: learn from all of them
        blocked, manifest["config"]["blocked_only"] = [True] * len(chosen), False
    for k, problem in enumerate(tqdm(chosen, desc=f"label {problem_set.family}", unit="problem", disable=not progress)):
        checker.set_scene(problem.scene)
        seed = set_scene_seed(problem.seed, problem.index)
        ok, result = False, None
        for run in range(seeds if blocked[k] else 0):
            result = plan(checker, problem.start, problem.goal, planner=planner, time_limit=time_limit, seed=seed + run)
            ok = bool(result.solved and result.exact)
            if ok:
                break
        _atomic_save(out / "problems" / f"p{k:06d}.npz", {
            "index": k, "scene_seed": seed, "found": blocked[k], "solved": ok, "exact": bool(result and result.exact),
            "start": problem.start, "goal": problem.goal, "path": np.asarray(result.path) if ok else np.zeros((0, len(problem.start))),
            "planning_time": float(result.planning_time) if result else 0.0, "checks": int(result.checks) if result else 0,
            "occupancy": occupancy(problem.scene, grid).astype(np.uint8),
            **({"object_features": object_pose_features(problem.scene, names)} if names else {}),
        })
    records = list(iter_problems(out))
    solved = sum(1 for r in records if r["solved"])
    missed = [int(r["index"]) for r in records if bool(r["found"]) and not bool(r["solved"])]
    unlabelled = {"count": len(missed), "blocked": sum(blocked), "indices": [chosen[k].index for k in missed],
                  "files": [chosen[k].source for k in missed]}
    _atomic_json(out / "dataset.json", {**manifest, "complete": True, "hash": dataset_hash(out), "solved": solved,
                                         "unlabelled": unlabelled, "seconds": time.perf_counter() - started})
    return out


def labelling_report(dataset: str | os.PathLike) -> str:
    """One line on what a ``make_set_dataset`` folder labelled and what it could not: the blocked
    problems no labelling run solved, by index (the first ten), and how to give them more."""
    manifest = _read_manifest(Path(dataset))
    config, missed = manifest["config"], manifest.get("unlabelled", {"count": 0, "indices": [], "blocked": 0})
    runs = f"{config['planner']}, {config.get('seeds', 1)} x {config['time_limit']:g} s"
    line = (f"labelled {manifest.get('solved', 0)} of {missed.get('blocked', 0)} blocked problems of "
            f"{config['family']} ({runs}, {manifest.get('seconds', 0.0):.1f} s)")
    if missed["count"]:
        shown = ", ".join(str(i) for i in missed["indices"][:10]) + (", ..." if missed["count"] > 10 else "")
        line += (f"; {missed['count']} could not be labelled (problems {shown}; listed in {Path(dataset) / 'dataset.json'}; "
                 "try a longer --label-time, --label-seeds or --label-planner BITstar)")
    return line


def merge_datasets(datasets: list[Dataset]) -> Dataset:
    """Several problem-set datasets (of different families, the same grid, no object poses) as one to
    train on: their solved problems side by side; the manifest's family is theirs joined by "+",
    its hash one of their hashes, its scene-seed range spans theirs."""
    if len(datasets) == 1:
        return datasets[0]
    configs = [d.manifest["config"] for d in datasets]
    if any(c["grid"] != configs[0]["grid"] or c.get("object_names") for c in configs):
        raise ValueError("datasets of several families must share the grid and carry no object poses "
                         "(their objects differ): label them without --object-poses")
    if len({c["robot"] for c in configs}) > 1:
        raise ValueError("the datasets are for different robots")
    offsets = np.cumsum([0, *[len(d.starts) for d in datasets[:-1]]])
    seeds = np.array([d.manifest["train_scene_seeds"] for d in datasets])
    manifest = {**datasets[0].manifest, "config": {**configs[0], "family": "+".join(c["family"] for c in configs)},
                "hash": hashlib.sha256("".join(d.hash for d in datasets).encode()).hexdigest(),
                "train_scene_seeds": [int(seeds[:, 0].min()), int(seeds[:, 1].max())]}
    return Dataset(manifest=manifest, starts=np.vstack([d.starts for d in datasets]),
                   goals=np.vstack([d.goals for d in datasets]), occupancy=np.vstack([d.occupancy for d in datasets]),
                   states=np.vstack([d.states for d in datasets]),
                   owner=np.concatenate([d.owner + o for d, o in zip(datasets, offsets)]),
                   scene_seeds=np.concatenate([d.scene_seeds for d in datasets]))


def is_blocked(checker, problem) -> bool:
    """Whether the problem's straight segment start -> goal is in collision at the planning resolution."""
    checker.set_scene(problem.scene)
    return not checker.motion_valid(problem.start, problem.goal, DEFAULT_RESOLUTION / np.sqrt(6))


def make_set_library(problem_set: ProblemSet | list[ProblemSet], dataset, checker, progress: bool = True
                     ) -> ExperienceLibrary:
    """The experience library of a labelled problem set (``make_set_dataset``'s folder ``dataset``, made
    from ``problem_set``): one experience per solved problem, scene features of the family's objects
    (every object of the first problem's scene but the floor and pedestal), the similarity fitted on
    them (``learning.retrieval.fit``) with ``checker``. ``DatasetError`` when the dataset was labelled
    from another set or is incomplete; ``ValueError`` when it solved nothing. Several sets (of
    different families) with a dataset each: one library over all of them, for a family none of them
    is (the occupancy scene feature and the gate, ``learning.retrieval``)."""
    if isinstance(problem_set, (list, tuple)):
        if len(problem_set) != len(dataset):
            raise ValueError("give one labelled dataset per problem set")
        if len({s.family for s in problem_set}) != len(problem_set):
            raise ValueError("the problem sets must be of different families (one set per family)")
        if len(problem_set) > 1:
            parts = [_solved(s, d) for s, d in zip(problem_set, dataset)]
            chosen = [p for problems, _, _ in parts for p in problems]
            paths = [q for _, qs, _ in parts for q in qs]
            source = np.concatenate([np.full(len(problems), k) for k, (problems, _, _) in enumerate(parts)])
            seeds = np.array([r for _, _, r in parts])
            library = build_library(problem_set[0].manifest["robot"], "+".join(s.family for s in problem_set), chosen,
                                    paths, (), (int(seeds[:, 0].min()), int(seeds[:, 1].max())), source=source)
            return fit(library, chosen, checker, progress=progress)
        problem_set, dataset = problem_set[0], dataset[0]
    chosen, paths, seeds = _solved(problem_set, dataset)
    names = [o.name for o in problem_set.problems[0].scene.objects if o.role != "floor"]
    library = build_library(problem_set.manifest["robot"], problem_set.family, chosen, paths, names, seeds)
    return fit(library, chosen, checker, progress=progress)


def _solved(problem_set: ProblemSet, dataset) -> tuple[list, list[np.ndarray], tuple[int, int]]:
    """The solved problems of a labelled set, their paths and the dataset's scene-seed range (the
    checks of ``make_set_library``)."""
    manifest = _read_manifest(Path(dataset))
    if not manifest.get("complete"):
        raise DatasetError(f"{dataset}: the dataset is incomplete; label it again")
    if dataset_hash(dataset) != manifest["hash"]:
        raise DatasetError(f"{dataset}: problem files do not match the manifest's hash (changed or corrupt)")
    made_from = manifest.get("problem_set", {}).get("hash")
    if made_from != problem_set.manifest["hash"]:
        raise DatasetError(f"{dataset}: labelled from another problem set than {problem_set.folder}")
    records = [r for r in iter_problems(dataset) if bool(r["solved"])]
    if not records:
        raise ValueError(f"{dataset}: no solved problems to build an experience library from")
    chosen = [problem_set.problems[int(r["index"])] for r in records]
    return chosen, [r["path"] for r in records], tuple(manifest["train_scene_seeds"])


def check_held_out(learned, problem_set: ProblemSet, count: int | None, what: str = "sampler") -> None:
    """Refuse a test set the sampler (or the experience library, ``what``) was trained on (overlapping
    scene seeds)."""
    lo, hi = learned.train_scene_seeds
    first, last = set_seed_range(problem_set, count)
    if lo < last and first < hi:
        raise ValueError(f"the {what} was trained on problems {lo}..{hi - 1}, which overlap this set's {first}..{last - 1}; "
                         "test on a set made with another --seed")


def check_unseen_family(learned, problem_set: ProblemSet, what: str = "sampler") -> None:
    """Refuse a test set of a family the sampler (or library, ``what``) was trained on (``--holdout-family``)."""
    families = (learned.family or "").split("+")
    if problem_set.family in families:
        raise ValueError(f"the {what} was trained on family {problem_set.family!r} (its families: {', '.join(families)}); "
                         "a held-out family must be one it never saw")


def compare_set(problem_set: ProblemSet, checker, time_limit: float, learned: LearnedSampler | None = None,
                count: int | None = None, classical=SET_CLASSICAL, library: ExperienceLibrary | None = None,
                progress: bool = True, holdout_family: bool = False) -> tuple[list[Row], list[Row]]:
    """Every method on the first ``count`` problems of the set (classical only without ``learned`` or
    ``library``; with a library, "retrieval+RRTConnect", and the uniform lazy roadmap beside it).
    Returns the rows over all problems and over the blocked ones only (those whose straight segment
    start -> goal is in collision at the planning resolution: where a planner must search).
    ``holdout_family``: the set's family must be one the sampler and library never saw (refused
    otherwise) instead of their own."""
    for model, what in ((learned, "sampler"), (library, "experience library")):
        if model is not None:
            if holdout_family:
                check_unseen_family(model, problem_set, what)
            else:
                check_held_out(model, problem_set, count, what)
    chosen = problem_set.problems[:count]
    if not chosen:
        raise ValueError(f"{problem_set.folder}: the problem set is empty")
    table = methods(learned, None, classical)
    if learned is not None:  # the ablation sits beside the hybrid it ablates; both mix like CVAE-PRM
        del table["CVAE+RRTConnect"]
        table["uniform+RRTConnect"] = uniform_hybrid
        table["CVAE+RRTConnect"] = cvae_method(learned, "RRTConnect", LAMBDA)
    if library is not None:
        if library.family != problem_set.family and not holdout_family:
            raise ValueError(f"the experience library is of family {library.family!r}, the set of {problem_set.family!r}")
        table.setdefault("uniform+RRTConnect", uniform_hybrid)
        table["retrieval+RRTConnect"] = retrieval_method(library)
    rows = run_methods(checker, chosen, table, time_limit, lambda p: p.scene, progress)
    blocked = [is_blocked(checker, problem) for problem in chosen]
    blocked_rows = [summarise(r.method, [o for o in r.outcomes if blocked[o.problem]]) for r in rows] if any(blocked) else []
    return rows, blocked_rows


def set_json(rows: list[Row], blocked_rows: list[Row], problem_set: ProblemSet, settings: dict) -> dict:
    """The comparison on a set as JSON: settings, the set's manifest summary, rows with outcomes, and
    the rows over the blocked problems (their outcomes are among the first rows')."""
    return {
        "settings": settings,
        "problem_set": {k: problem_set.manifest[k] for k in ("family", "seed", "hash", "placement", "asked", "written")},
        "rows": [{**{k: v for k, v in asdict(r).items() if k != "outcomes"},
                  "outcomes": [asdict(o) for o in r.outcomes]} for r in rows],
        "blocked_rows": [{k: v for k, v in asdict(r).items() if k != "outcomes"} for r in blocked_rows],
        "blocked_problems": [o.problem for o in blocked_rows[0].outcomes] if blocked_rows else [],
    }


__all__ = ["CLASSICAL", "SET_CLASSICAL", "SET_GRID", "Labelling", "check_held_out", "check_unseen_family", "compare_set",
           "labelling_report", "make_set_dataset", "make_set_library", "merge_datasets", "set_json", "set_scene_seed"]
