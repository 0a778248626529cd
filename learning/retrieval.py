"""Experience retrieval: plan a new query by trying the paths of the most similar solved problems
(in the spirit of OMPL's Lightning/Thunder and of FIRE, Chamzas et al. 2022).

The library. One experience per solved training problem: its start and goal (dof,) rad, a scene
feature (the poses of the family's named objects, ``learning.encoding.object_pose_features``: x, y, z
and the heading's cosine and sine per object) and its solved path reduced to its corners (Douglas-
Peucker in joint space, ``CORNER_TOLERANCE`` rad), ends included.

The similarity. A query and an experience are compared on x = (start, goal, scene feature), each
component divided by its spread over the library: d(a, b) = sum_k w_k (x_ak - x_bk)^2. The weights
w >= 0 are fitted on the training problems themselves (``fit``): for each training problem the
experiences nearest to it (equal weights per group) and a few random ones are re-targeted to it and
checked in its scene, and the weights are chosen so that the nearest experiences are the ones whose
re-targeted path works (neighbourhood components analysis on those labels), then kept only if they
beat equal weights on held-out training problems. Dimensions that never change (a fixed start) get
no weight.

Re-targeting. An experience's interior corners p_1 .. p_{m-1} become two candidate chains from the new
start s to the new goal g: as they are, and shifted, p_k + (1 - t_k)(s - s_j) + t_k (g - g_j) (t_k the
share of the path's length up to p_k), which bends the whole path onto the new ends.

The planner (``RetrievalSampler`` with ``planners.plan``): the lazy roadmap (``planners.lazy_chain``)
tries the straight segment; only then are the k nearest experiences retrieved, and their chains
tried in turn (nodes, then segments), then the shortest mix of their states and edges, checked
lazily; then rounds of samples (half near the chains' states, half uniform) join the same roadmap;
then plain RRTConnect. Retrieval runs inside the timed query.

Several families (``build_library`` with ``source``; a library for a family it has never seen). The
families' objects differ, so there is then no scene feature (``scene_code`` "none": x = (start, goal);
a coarse occupancy grid was tried and retrieved no better on held-out families, at 0.5-1 ms a
query), and ``fit`` also fits a gate: each training problem is treated as if
its family were unseen (its nearest experiences taken from the other families only), and ``gate`` is
the largest nearest-experience distance up to which at least ``GATE_SHARE`` of such problems had a
valid re-targeted chain among those nearest. A query whose nearest experience lies beyond the gate
retrieves nothing and draws nothing: it falls back to plain RRTConnect at once (the cost of the
straight segment's check and the distances); one within it tries the retrieved chains only (no
rounds of samples), then plain RRTConnect.
"""

from __future__ import annotations

import json
import os
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cellio import atomic_path
from learning.encoding import object_pose_features
from planners.lazy_chain import segment_valid
from planners.resolutions import PLANNING_RESOLUTION

FORMAT = "cellplan-experience-library/1"
#: Corners of a stored path: Douglas-Peucker tolerance (rad, joint space).
CORNER_TOLERANCE = 0.1
#: Experiences retrieved per query.
NEAREST = 4
#: The gate's target: the share of would-be-unseen training problems with a valid chain among their
#: nearest other-family experiences, up to the gate distance.
GATE_SHARE = 0.5


class LibraryFileError(ValueError):
    """An experience-library file is missing, corrupt, or for another robot."""


def corners(path: np.ndarray, tolerance: float = CORNER_TOLERANCE) -> np.ndarray:
    """The states of ``path`` ((N, dof) rad) that Douglas-Peucker keeps at ``tolerance`` rad: the ends
    and every state farther than that from the chord of the states kept around it."""
    P = np.asarray(path, dtype=float)
    if len(P) <= 2:
        return P.copy()
    keep = np.zeros(len(P), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(P) - 1)]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        a, b = P[lo], P[hi]
        ab = b - a
        t = np.clip(((P[lo + 1:hi] - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        far = np.linalg.norm(P[lo + 1:hi] - (a + t[:, None] * ab), axis=1)
        k = int(np.argmax(far))
        if far[k] > tolerance:
            mid = lo + 1 + k
            keep[mid] = True
            stack += [(lo, mid), (mid, hi)]
    return P[keep]


def retarget(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
    """Interior states of ``path`` ((m, dof) rad, its own ends first and last) as two seed chains for
    the query ``start`` -> ``goal``: as they are, and shifted onto the new ends (module docstring).
    A path of two states (a straight segment) gives no chain."""
    P = np.asarray(path, dtype=float)
    if len(P) <= 2:
        return []
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    t = np.cumsum(steps)[:-1] / max(float(steps.sum()), 1e-12)  # at the interior states
    shifted = P[1:-1] + (1 - t)[:, None] * (start - P[0]) + t[:, None] * (goal - P[-1])
    return [P[1:-1].copy(), shifted]


def chain_valid(checker, start: np.ndarray, chain: np.ndarray, goal: np.ndarray,
                resolution: float = PLANNING_RESOLUTION) -> bool:
    """Whether start -> chain's states -> goal is valid in the checker's scene: every state, then every
    segment at ``resolution`` (the lazy roadmap's edge check)."""
    states = np.vstack([start, chain, goal])
    if not all(checker.is_valid(q) for q in states[1:-1]):
        return False
    return all(segment_valid(checker, a, b, resolution) for a, b in zip(states[:-1], states[1:]))


@dataclass
class ExperienceLibrary:
    """Solved problems and the fitted similarity over them (see the module docstring).

    ``starts``, ``goals``: (N, dof) rad; ``scene``: (N, F) scene features of ``object_names``; ``paths``:
    N arrays (m_i, dof) rad of corners; ``scale``: (2 dof + F,) spread of each feature; ``weights``:
    (2 dof + F,) >= 0; ``train_scene_seeds``: the half-open range of
    the training problems' scene seeds (held-out checks); ``fit_report``: what ``fit`` measured;
    ``family``: the family, or several joined by "+"; ``source``: (N,) each experience's index into
    ``families``; ``scene_code``: "objects" (poses of ``object_names``) or "none" (several families);
    ``gate``: the nearest-experience distance beyond which a query retrieves nothing (inf: none)."""

    robot: str
    family: str
    object_names: tuple[str, ...]
    starts: np.ndarray
    goals: np.ndarray
    scene: np.ndarray
    paths: list[np.ndarray]
    scale: np.ndarray
    weights: np.ndarray
    train_scene_seeds: tuple[int, int] = (0, 0)
    fit_report: dict = field(default_factory=dict)
    source: np.ndarray | None = None
    scene_code: str = "objects"
    gate: float = float("inf")

    def __post_init__(self):
        if self.source is None:
            self.source = np.zeros(len(self.starts), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.starts)

    @property
    def families(self) -> tuple[str, ...]:
        """The families the experiences come from."""
        return tuple(self.family.split("+"))

    @property
    def features(self) -> np.ndarray:
        """(N, 2 dof + F) the experiences' x = (start, goal, scene feature)."""
        return np.hstack([self.starts, self.goals, self.scene])

    def query(self, start, goal, scene) -> np.ndarray:
        """x of a query (2 dof + F,): ``scene`` a ``scenes.Scene``."""
        return np.concatenate([np.asarray(start, float), np.asarray(goal, float),
                               scene_feature(scene, self.scene_code, self.object_names)])

    def distances(self, x: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """(N,) weighted squared distances of x to every experience."""
        if weights is None:  # the query's case: only the weighted columns, scaled once per library
            cols, scaled = self._scaled()
            return ((scaled - x[cols] / self.scale[cols]) ** 2) @ self.weights[cols]
        return (((self.features - x) / self.scale) ** 2) @ weights

    def _scaled(self) -> tuple[np.ndarray, np.ndarray]:
        """The columns with weight and the experiences' features there divided by their spread (cached
        against the weights they were made for)."""
        cached = self.__dict__.get("_scaled_cache")
        if cached is None or cached[0] is not self.weights:
            cols = np.flatnonzero(self.weights > 0)
            cached = (self.weights, cols, self.features[:, cols] / self.scale[cols])
            self.__dict__["_scaled_cache"] = cached
        return cached[1], cached[2]

    def nearest(self, start, goal, scene, k: int = NEAREST) -> np.ndarray:
        """Indices of the ``k`` most similar experiences, most similar first; none when even the
        nearest lies beyond ``gate``."""
        d = self.distances(self.query(start, goal, scene))
        k = min(k, len(d))
        idx = np.argpartition(d, k - 1)[:k]
        idx = idx[np.argsort(d[idx], kind="stable")]
        return idx if d[idx[0]] <= self.gate else idx[:0]

    def chains(self, indices, start, goal) -> list[np.ndarray]:
        """The re-targeted chains of the experiences ``indices`` for start -> goal."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        return [c for j in indices for c in retarget(self.paths[j], start, goal)]

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> None:
        """One ``.npz`` (written atomically): the arrays and a JSON header."""
        lengths = np.array([len(p) for p in self.paths], dtype=np.int64)
        meta = {"format": FORMAT, "robot": self.robot, "family": self.family, "object_names": list(self.object_names),
                "train_scene_seeds": list(self.train_scene_seeds), "fit": self.fit_report,
                "scene_code": self.scene_code, "gate": None if np.isinf(self.gate) else float(self.gate)}
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), starts=self.starts, goals=self.goals, scene=self.scene,
                     path_states=np.vstack(self.paths), path_lengths=lengths, scale=self.scale, weights=self.weights,
                     source=self.source)

    @classmethod
    def load(cls, path: str | os.PathLike, robot=None) -> "ExperienceLibrary":
        """Read a library file; ``LibraryFileError`` (one sentence) when it is missing, corrupt, not a
        library, or for another robot than ``robot`` (a ``Robot``; None: any)."""
        path = Path(path)
        try:
            with np.load(path) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in ("starts", "goals", "scene", "path_states", "path_lengths", "scale",
                                               "weights")}
                source = data["source"] if "source" in data.files else None
        except FileNotFoundError:
            raise LibraryFileError(f"{path}: no such experience library (make one with train-retrieval)") from None
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise LibraryFileError(f"{path}: not an experience library ({exc})") from None
        if meta.get("format") != FORMAT:
            raise LibraryFileError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
        if robot is not None and meta["robot"] != robot.name:
            raise LibraryFileError(f"{path}: the library is for robot {meta['robot']!r}, not {robot.name!r}")
        numbers = [v for k, v in arrays.items() if k != "path_lengths"]
        if not all(np.isfinite(v).all() for v in numbers) or np.any(arrays["weights"] < 0):
            raise LibraryFileError(f"{path}: the library holds NaN, infinite or negative weights")
        bounds = np.cumsum(arrays["path_lengths"])[:-1]
        gate = meta.get("gate")
        return cls(meta["robot"], meta["family"], tuple(meta["object_names"]), arrays["starts"], arrays["goals"],
                   arrays["scene"], np.split(arrays["path_states"], bounds), arrays["scale"], arrays["weights"],
                   tuple(meta["train_scene_seeds"]), meta.get("fit", {}), source,
                   meta.get("scene_code", "objects"), float("inf") if gate is None else float(gate))


def scene_feature(scene, code: str, names=()) -> np.ndarray:
    """A scene's feature in a library: the poses of the objects ``names`` ("objects"), or nothing
    ("none": a library of several families), float (F,)."""
    if code == "none":
        return np.zeros(0)
    return object_pose_features(scene, names).astype(float)


def build_library(robot: str, family: str, problems: list, paths: list[np.ndarray], object_names,
                  train_scene_seeds: tuple[int, int] = (0, 0), source=None) -> ExperienceLibrary:
    """An unfitted library (equal weight per group: start, goal, scene) of ``problems`` (objects with
    ``scene``, ``start``, ``goal``) solved by ``paths`` ((N_i, dof) rad each). ``source``: (N,) each
    problem's index into ``family.split("+")`` when the problems come from several families; they
    then have no scene feature (``object_names`` unused)."""
    if not problems:
        raise ValueError("no solved problems to build an experience library from")
    source = np.zeros(len(problems), dtype=np.int64) if source is None else np.asarray(source, dtype=np.int64)
    code = "none" if len(family.split("+")) > 1 else "objects"
    names = tuple(object_names) if code == "objects" else ()
    starts = np.array([p.start for p in problems], dtype=float)
    goals = np.array([p.goal for p in problems], dtype=float)
    scene = np.array([scene_feature(p.scene, code, names) for p in problems], dtype=float).reshape(len(problems), -1) \
        if code == "objects" else np.zeros((len(problems), 0))
    x = np.hstack([starts, goals, scene])
    spread = x.std(axis=0)
    scale = np.where(spread > 1e-9, spread, 1.0)
    dof = starts.shape[1]
    weights = np.concatenate([_group(spread[:dof]), _group(spread[dof:2 * dof]), _group(spread[2 * dof:])])
    return ExperienceLibrary(robot, family, names, starts, goals, scene, [corners(p) for p in paths], scale, weights,
                             tuple(train_scene_seeds), source=source, scene_code=code)


def _group(spread: np.ndarray) -> np.ndarray:
    """Equal weights over a group's varying dimensions, summing to 1 (zeros where nothing varies)."""
    varies = spread > 1e-9
    return varies / max(int(varies.sum()), 1)


def fit(library: ExperienceLibrary, problems: list, checker, near: int = 24, random: int = 8, seed: int = 0,
        holdout: float = 0.25, progress: bool = False) -> ExperienceLibrary:
    """Fit ``library.weights`` (in place; returned) on its own problems (``problems[i]`` is experience
    i's problem: ``scene``, ``start``, ``goal``).

    Labels: each problem is paired with its ``near`` nearest other experiences (equal weights) and
    ``random`` random ones; a pair is valid when the experience's re-targeted chains (either) are valid
    in the problem's scene. Fit: neighbourhood components analysis on those labels (Goldberger et al.
    2004): with p_ij = softmax over i's candidates of -d(i, j), maximise the log of the share of p on
    the valid ones, over w >= 0 (one weight per start joint, one per goal joint, one shared by the
    scene features; L-BFGS-B, a small L2 penalty), on the problems outside a random
    ``holdout`` share. Selection: on the held-out problems, the share with a valid chain among their
    ``NEAREST`` nearest other experiences (what the planner tries), under the fitted and the equal
    weights; the better one is kept. ``fit_report``
    records the pairs, the share valid, both held-out shares, which was kept, and the seconds."""
    from scipy.optimize import minimize
    from tqdm import tqdm

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    X = library.features
    n = len(library)
    equal = library.weights.copy()
    cache: dict[tuple[int, int], bool] = {}

    def works(i: int, j: int) -> bool:
        if (i, j) not in cache:
            p = problems[i]
            cache[(i, j)] = any(chain_valid(checker, p.start, c, p.goal) for c in library.chains([j], p.start, p.goal))
        return cache[(i, j)]

    candidates: list[np.ndarray] = []
    for i in tqdm(range(n), desc="fit retrieval", unit="problem", disable=not progress):
        checker.set_scene(problems[i].scene)
        d = library.distances(X[i], equal)
        d[i] = np.inf
        order = np.argsort(d, kind="stable")[:min(near, n - 1)]
        others = np.setdiff1d(np.arange(n), np.r_[order, i])
        extra = rng.choice(others, size=min(random, len(others)), replace=False) if len(others) else np.zeros(0, int)
        candidates.append(np.r_[order, extra].astype(int))
        for j in candidates[-1]:
            works(i, int(j))
    labels = [np.array([cache[(i, int(j))] for j in candidates[i]]) for i in range(n)]
    report = {"pairs": len(cache), "valid_share": float(np.mean(list(cache.values()))) if cache else 0.0}
    held = rng.random(n) < holdout
    informative = [i for i in range(n) if not held[i] and labels[i].any() and not labels[i].all()]
    if len(informative) < 2 or not held.any() or not equal.any():
        library.fit_report = {**report, "fitted": False, "kept": "equal"}
        _fit_gate(library, works, checker, problems)
        library.fit_report["seconds"] = time.perf_counter() - t0
        return library
    # parameters: one weight per start joint, one per goal joint, one shared by the scene features
    # (the scene has tens of dimensions and a library a few hundred problems: one each would overfit)
    dof = library.starts.shape[1]
    tie = np.zeros((X.shape[1], 2 * dof + 1))
    tie[np.arange(2 * dof), np.arange(2 * dof)] = 1.0
    tie[2 * dof:, 2 * dof] = 1.0
    tie *= (equal > 0)[:, None]
    phis = [(((X[candidates[i]] - X[i]) / library.scale) ** 2) @ tie for i in informative]
    valid = [labels[i] for i in informative]
    theta0 = np.array([*equal[:2 * dof], equal[2 * dof:].max(initial=0.0)])

    def loss(theta):
        total, grad = 1e-3 * theta @ theta, 2e-3 * theta
        for phi, y in zip(phis, valid):
            z = -(phi @ theta)
            z -= z.max()
            e = np.exp(z)
            q = e * y
            total += (np.log(e.sum()) - np.log(q.sum())) / len(phis)
            grad += ((q / q.sum()) @ phi - (e / e.sum()) @ phi) / len(phis)
        return total, grad

    result = minimize(loss, theta0, jac=True, method="L-BFGS-B", bounds=[(0, None)] * len(theta0))
    fitted = tie @ result.x
    checked = np.flatnonzero(held)
    share_equal = _nearest_works(library, equal, works, checker, problems, checked)
    share_fitted = _nearest_works(library, fitted, works, checker, problems, checked) if fitted.any() else 0.0
    kept = "fitted" if share_fitted >= share_equal else "equal"
    library.weights = fitted if kept == "fitted" else equal
    library.fit_report = {
        **report, "fitted": True, "kept": kept, "loss": float(result.fun), "held_out": int(len(checked)),
        "nearest_valid_equal_weights": share_equal, "nearest_valid_fitted": share_fitted,
    }
    _fit_gate(library, works, checker, problems)
    library.fit_report["seconds"] = time.perf_counter() - t0
    return library


def _fit_gate(library: ExperienceLibrary, works, checker, problems, k: int = NEAREST) -> None:
    """Set ``library.gate`` (module docstring) for a library of several families, with a report in
    ``fit_report["gate"]``; a one-family library keeps no gate (inf). Each problem i is retrieved for
    as if its family were unseen: its ``k`` nearest experiences of the other families (the kept
    weights), a hit when one's re-targeted chain is valid in its scene (``works``)."""
    source = library.source
    if len(np.unique(source)) < 2:
        library.gate = float("inf")
        return
    X = library.features
    nearest, hit = np.zeros(len(library)), np.zeros(len(library), dtype=bool)
    for i in range(len(library)):
        d = library.distances(X[i])
        d[source == source[i]] = np.inf
        order = np.argsort(d, kind="stable")[:k]
        nearest[i] = d[order[0]]
        checker.set_scene(problems[i].scene)
        hit[i] = any(works(i, int(j)) for j in order)
    order = np.argsort(nearest, kind="stable")
    share = np.cumsum(hit[order]) / np.arange(1, len(order) + 1)
    good = np.flatnonzero(share >= GATE_SHARE)
    library.gate = float(nearest[order[good[-1]]]) if len(good) else 0.0
    under = nearest <= library.gate
    library.fit_report["gate"] = {
        "distance": library.gate, "other_family_hit_share": float(hit.mean()),
        "under_gate_share": float(under.mean()), "under_gate_hit_share": float(hit[under].mean()) if under.any() else 0.0,
    }


def _nearest_works(library, weights, works, checker, problems, which, k: int = NEAREST) -> float:
    """The share of experiences ``which`` with a re-targeted chain valid in their scene among their
    ``k`` nearest other experiences under ``weights`` (leave-one-out; what the planner tries)."""
    X = library.features
    hits = 0
    for i in which:
        d = library.distances(X[i], weights)
        d[i] = np.inf
        checker.set_scene(problems[i].scene)
        hits += any(works(int(i), int(j)) for j in np.argsort(d, kind="stable")[:k])
    return hits / max(len(which), 1)


class FixedChains:
    """A sampler for ``planners.plan``'s lazy-roadmap route that holds seed ``chains`` and draws
    nothing (the roadmap tries the chains, then plain planning follows)."""

    def __init__(self, chains: list[np.ndarray], dof: int):
        self.chains, self.dof = list(chains), dof

    def draw(self, n: int) -> np.ndarray:
        """(0, dof): nothing."""
        return np.zeros((0, self.dof))


class RetrievalSampler:
    """The sampler of one query for ``planners.plan`` (the lazy-roadmap route): ``chains`` holds the
    re-targeted chains of the ``k`` nearest experiences (retrieved when first asked for: inside the
    timed query); ``draw(n)`` serves the roadmap's later rounds: a share ``local`` of the draws near the
    chains' states (Gaussian, ``spread`` rad per joint, clipped to the limits: repairs of a chain that
    is blocked somewhere), the rest uniform in the joint limits (which keeps the roadmap complete)."""

    def __init__(self, library: ExperienceLibrary, robot, start, goal, scene, k: int = NEAREST, seed: int = 0,
                 local: float = 0.5, spread: float = 0.25):
        self.robot, self.rng = robot, np.random.default_rng(seed)
        self.local, self.spread = local, spread
        self._query = (library, np.asarray(start, float), np.asarray(goal, float), scene, k)
        self.retrieved: np.ndarray | None = None  # the experiences' indices, once retrieved
        self._chains: list[np.ndarray] | None = None
        self._states = np.zeros((0, robot.dof))

    @property
    def chains(self) -> list[np.ndarray]:
        """The re-targeted chains of the nearest experiences, retrieved on first use (the lazy roadmap
        asks only once the straight segment is blocked)."""
        if self._chains is None:
            library, start, goal, scene, k = self._query
            self.retrieved = library.nearest(start, goal, scene, k)
            self._chains = library.chains(self.retrieved, start, goal)
            self._states = np.vstack(self._chains) if self._chains else self._states
        return self._chains

    @property
    def gated(self) -> bool:
        """Whether the query retrieved nothing because its nearest experience lies beyond the gate."""
        return self.retrieved is not None and len(self.retrieved) == 0

    def draw(self, n: int) -> np.ndarray:
        """(n, dof) rad inside the joint limits; none when the gate closed or the library holds other
        families (``scene_code`` "none": the roadmap then tries the retrieved chains only, and plain
        RRTConnect plans at once when none works: sampling near states of other scenes is a guess, and
        the roadmap's rounds cost more clock than RRTConnect on these families)."""
        if self.gated or self._query[0].scene_code == "none":
            return np.zeros((0, self.robot.dof))
        out = self.rng.uniform(self.robot.lower, self.robot.upper, size=(n, self.robot.dof))
        if len(self._states):
            near = self.rng.random(n) < self.local
            picks = self._states[self.rng.integers(len(self._states), size=int(near.sum()))]
            jitter = self.rng.normal(0.0, self.spread, size=picks.shape)
            out[near] = np.clip(picks + jitter, self.robot.lower, self.robot.upper)
        return out


__all__ = ["CORNER_TOLERANCE", "ExperienceLibrary", "FixedChains", "GATE_SHARE", "LibraryFileError", "NEAREST", "RetrievalSampler",
           "build_library", "chain_valid", "corners", "fit", "retarget", "scene_feature"]
