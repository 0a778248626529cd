"""Datasets of solved planning problems in random scenes, for training learned samplers.

Layout of a dataset folder::

    dataset.json            what was asked (family, seed, problem count, planner and its budget,
                            grid, robot), the scene-seed range of the training split, and, once
                            complete, the SHA-256 of the problem files ("hash") and of each one
                            ("files": {name: SHA-256})
    problems/p000123.npz    one problem: scene_seed (int), start, goal (6,) rad, found (bool: a blocked
                            query exists in the scene), solved, exact (bool), path (N, 6) rad (the
                            simplified, interpolated solution; (0, 6) when unsolved), planning_time
                            (s), checks (int), occupancy (grid cells, uint8 0/1)

Generation is resumable (problem files that exist are kept; each is written atomically; a kept file
must still match the hash the manifest recorded for it, or nothing is resumed) and runs in
worker processes on one machine, or on a Ray cluster (``ray_address``): workers return arrays and the
driver writes the files, so cluster nodes need no shared disk.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
from tqdm import tqdm

import scenes
from envs import BACKENDS, CollisionChecker, Robot, make_checker
from learning.encoding import DEFAULT_GRID, GridSpec, occupancy
from cellio import atomic_path, read_manifest
from cellio.tempfiles import remove_temp_folder
from learning.problems import LABEL_PLANNER, LABEL_TIME, QUERY_KINDS, make_problem, scene_seed

FORMAT = "cellplan-dataset/1"


class DatasetError(ValueError):
    """A dataset folder is missing, corrupt, or was made with other settings."""


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset holds. ``problems`` problems of the training split, scene seeds
    ``scene_seed(seed, 'train', 0..problems-1)``, queries of kind ``queries`` (``QUERY_KINDS``); each
    labelled by ``planner`` within ``time_limit`` s, with collision checks by ``checker`` ("fast": the
    compiled backend, the default; "bullet": PyBullet). The labels are training data, not executed
    paths, so they are verified with the labelling checker itself (at 0.2 deg, as ``plan`` verifies),
    not re-checked by PyBullet."""

    family: str
    problems: int
    seed: int = 0
    queries: str = "blocked"
    planner: str = LABEL_PLANNER
    time_limit: float = LABEL_TIME
    robot: str = "irb140"
    grid: dict = field(default_factory=DEFAULT_GRID.to_dict)
    checker: str = "fast"

    def __post_init__(self) -> None:
        if self.checker not in BACKENDS:
            raise ValueError(f"checker must be one of {', '.join(BACKENDS)}, got {self.checker!r}")
        if self.family not in scenes.families():
            raise ValueError(f"unknown scene family {self.family!r}; families: {', '.join(scenes.families())}")
        if not (isinstance(self.problems, int) and self.problems >= 1):
            raise ValueError(f"problems must be a positive integer, got {self.problems!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.queries not in QUERY_KINDS:
            raise ValueError(f"queries must be one of {', '.join(QUERY_KINDS)}, got {self.queries!r}")
        if self.queries == "reach-in" and self.family != "shelf":
            raise ValueError(f"reach-in queries need the shelf family, not {self.family!r}")
        if not self.time_limit > 0:
            raise ValueError(f"time_limit must be positive, got {self.time_limit!r}")

    @property
    def train_seeds(self) -> tuple[int, int]:
        """Half-open range of the training split's scene seeds."""
        return scene_seed(self.seed, "train", 0), scene_seed(self.seed, "train", self.problems)


def _atomic_save(target: Path, arrays: dict) -> None:
    with atomic_path(target) as tmp:
        np.savez(tmp, **arrays)


def _atomic_json(target: Path, data: dict) -> None:
    with atomic_path(target) as tmp, open(tmp, "w") as fh:
        json.dump(data, fh, indent=2)


# ---------------------------------------------------------------------- labelling (runs in workers)
_WORKER: dict = {}


def _worker_world(robot_name: str, backend: str) -> CollisionChecker:
    world = _WORKER.get((robot_name, backend))
    if world is None:
        world = _WORKER[(robot_name, backend)] = make_checker(Robot.load(robot_name), backend=backend)
    return world


def label(config: dict, indices: list[int]) -> list[dict]:
    """Make and solve problems ``indices`` of the training split; returns one record per index."""
    from planners import plan  # planners needs OMPL; imported in the worker

    cfg = DatasetConfig(**config)
    grid = GridSpec(**{k: tuple(v) for k, v in cfg.grid.items()})
    world = _worker_world(cfg.robot, cfg.checker)
    records = []
    for index in indices:
        seed = scene_seed(cfg.seed, "train", index)
        problem = make_problem(cfg.family, seed, world, kind=cfg.queries)
        record = {
            "index": index, "scene_seed": seed, "found": problem is not None, "solved": False, "exact": False,
            "start": np.full(6, np.nan), "goal": np.full(6, np.nan), "path": np.zeros((0, 6)),
            "planning_time": 0.0, "checks": 0,
            "occupancy": occupancy(world.scene, grid).astype(np.uint8),
        }
        if problem is not None:
            result = plan(world, problem.start, problem.goal, planner=cfg.planner, time_limit=cfg.time_limit, seed=seed,
                          verifier=world)
            record.update(
                start=problem.start, goal=problem.goal, solved=bool(result.solved and result.exact),
                exact=bool(result.exact), planning_time=float(result.planning_time), checks=int(result.checks),
                path=np.asarray(result.path) if result.solved and result.exact else np.zeros((0, 6)),
            )
        records.append(record)
    return records


def _label_in_process(args: tuple[dict, list[int]]) -> list[dict]:
    return label(*args)


# ---------------------------------------------------------------------- the driver
def make_dataset(
    out: str | os.PathLike,
    config: DatasetConfig,
    workers: int | None = None,
    ray_address: str | None = None,
    chunk: int = 4,
    progress: bool = True,
) -> Path:
    """Generate (or resume) the dataset in folder ``out``. ``workers`` processes on this machine
    (default: the number of cores), or the Ray cluster at ``ray_address`` ("local" starts a local
    Ray). Returns the folder. Raises ``DatasetError`` when ``out`` holds a dataset of other settings, or
    a problem file whose arrays no longer match the hash recorded for it (``_check_recorded``)."""
    out = Path(out)
    manifest_path = out / "dataset.json"
    wanted = {"format": FORMAT, "config": asdict(config), "train_scene_seeds": list(config.train_seeds)}
    have = _read_manifest(out) if manifest_path.exists() else {}
    if have:
        if {k: have.get(k) for k in wanted} != wanted:
            raise DatasetError(f"{out}: holds a dataset made with other settings ({settings_differ(have, wanted)}); "
                               "use another folder or the same settings")
        _check_recorded(out, have)  # resuming must not re-bless edited problem files with a fresh hash
    started = time.perf_counter()
    with ray_session(ray_address) as ray:  # connected before anything is written
        (out / "problems").mkdir(parents=True, exist_ok=True)
        recorded = {"files": have["files"]} if "files" in have else {}
        _atomic_json(manifest_path, {**wanted, "complete": False, **recorded})
        todo = [i for i in range(config.problems) if not (out / "problems" / f"p{i:06d}.npz").exists()]
        chunks = [todo[k : k + chunk] for k in range(0, len(todo), chunk)]
        bar = tqdm(total=config.problems, initial=config.problems - len(todo), desc=f"dataset {config.family}",
                   unit="problem", disable=not progress)
        for records in _run(asdict(config), chunks, workers, ray):
            for record in records:
                _atomic_save(out / "problems" / f"p{record['index']:06d}.npz", record)
            bar.update(len(records))
        bar.close()
    digest, files = _digests(out)
    solved = sum(1 for r in iter_problems(out) if r["solved"])
    _atomic_json(manifest_path, {
        **wanted, "complete": True, "hash": digest, "solved": solved,
        "seconds": time.perf_counter() - started, "files": files,
    })
    return out


def settings_differ(have: dict, wanted: dict) -> str:
    """The settings that differ between a folder's manifest ``have`` and the ``wanted`` one, as
    "key: FOLDER in the folder, ASKED asked" items (config keys by name, grid fields as grid.FIELD)."""
    items = []
    have_config, want_config = have.get("config") or {}, wanted["config"]
    for key in want_config.keys() | have_config.keys():
        a, b = have_config.get(key), want_config.get(key)
        if key == "grid" and isinstance(a, dict) and isinstance(b, dict):
            items += [(f"grid.{k}", a.get(k), b.get(k)) for k in sorted(a.keys() | b.keys()) if a.get(k) != b.get(k)]
        elif a != b:
            items.append((key, a, b))
    for key in ("format", "train_scene_seeds"):
        if have.get(key) != wanted[key] and not items:
            items.append((key, have.get(key), wanted[key]))
    return "; ".join(f"{k}: {a!r} in the folder, {b!r} asked" for k, a, b in sorted(items, key=lambda t: t[0]))


#: Seconds ``check_ray_address`` waits for a TCP connection to a Ray head.
RAY_CONNECT_TIMEOUT = 5.0


def check_ray_address(address: str, timeout: float = RAY_CONNECT_TIMEOUT) -> None:
    """``DatasetError`` (one sentence naming ``address``) when the Ray head at ``address`` ("HOST:PORT"
    or "ray://HOST:PORT"; "local" and "auto" are left to Ray) does not accept a TCP connection within
    ``timeout`` s, instead of Ray's own 20-second wait and traceback. For an address on this machine
    it says how to start a head on loopback."""
    import socket

    if address in ("local", "auto"):
        return
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, sep, port_text = hostport.rpartition(":")
    if not sep or not host or not port_text.isdigit():
        raise DatasetError(f"--ray {address!r}: give a Ray head as HOST:PORT (e.g. 127.0.0.1:6379), or no address "
                           "for a local Ray")
    try:
        with socket.create_connection((host.strip("[]"), int(port_text)), timeout=timeout):
            return
    except OSError as exc:
        why = "no answer" if isinstance(exc, socket.timeout) else (exc.strerror or type(exc).__name__).lower()
    local = host in ("127.0.0.1", "localhost", "::1", "[::1]", socket.gethostname())
    hint = (f"; start a head on this machine with `ray start --head --node-ip-address 127.0.0.1 --port {port_text}`"
            if local else "; check the address and that the cluster is running")
    raise DatasetError(f"cannot reach a Ray cluster at {address} ({why} within {timeout:g} s){hint}")


def _run(config: dict, chunks: list[list[int]], workers: int | None, ray) -> Iterator[list[dict]]:
    if not chunks:
        return
    if ray is not None:
        yield from _run_ray(ray, config, chunks)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for indices in chunks:
            yield label(config, indices)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_start)
    try:
        yield from pool.map(_label_in_process, [(config, c) for c in chunks])
    except BaseException:
        # Ctrl-C, SIGTERM (turned into an interrupt by the command) or an error: stop the workers now
        # rather than wait for every queued chunk, and leave none behind (Python 3.11's pool has no
        # public call that ends its processes).
        for process in list((pool._processes or {}).values()):
            process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _worker_start() -> None:
    """In each pool worker: SIGTERM (sent by ``_run`` to stop the pool) ends the worker at once, with its
    temporary folder removed (a worker inherits the command's SIGTERM handler, which would only
    interrupt the current chunk and let it take the next)."""
    signal.signal(signal.SIGTERM, _worker_stop)


def _worker_stop(signum, frame) -> None:  # noqa: ARG001 - signal API
    remove_temp_folder()
    os._exit(128 + signum)


def _run_ray(ray, config: dict, chunks: list[list[int]]) -> Iterator[list[dict]]:
    task = ray.remote(label)
    pending = [task.remote(config, c) for c in chunks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


#: Seconds Ray may try to reach the cluster's GCS (``RAY_gcs_server_port_wait_time_s``, about one
#: attempt a second; Ray's own default is 20) unless the environment sets it.
RAY_GCS_WAIT = 5


@contextlib.contextmanager
def _stderr_held():
    """Hold what is written to file descriptor 2 (C++ logs included) during the block; replay it
    only if the block succeeds (a failure is reported by one sentence instead)."""
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        text = held.read()
        if text:
            sys.stderr.write(text.decode(errors="replace"))


@contextlib.contextmanager
def ray_session(address: str | None):
    """Yield the ``ray`` module connected to ``address`` ("local": a Ray started here; None: no Ray,
    yields None), shut down afterwards if it was started here. An unreachable cluster is one
    ``DatasetError`` naming the address within about ``RAY_GCS_WAIT`` s (``check_ray_address`` first)."""
    if address is None:
        yield None
        return
    check_ray_address(address)
    overrides = {"RAY_gcs_server_port_wait_time_s": str(RAY_GCS_WAIT), "RAY_BACKEND_LOG_LEVEL": "error"}
    saved = {k: os.environ.get(k) for k in overrides}
    os.environ.update({k: v for k, v in overrides.items() if saved[k] is None})
    try:
        try:
            import ray
        except ImportError:
            raise DatasetError("--ray needs Ray: pip install 'cellplan[ray]'") from None
        started_here = not ray.is_initialized()
        if started_here:
            try:
                with _stderr_held():  # Ray's C++ client logs a warning per failed attempt
                    ray.init(address=None if address == "local" else address, include_dashboard=False,
                             log_to_driver=False, configure_logging=False)
            except (ConnectionError, RuntimeError, TimeoutError) as exc:
                raise DatasetError(f"cannot connect to a Ray cluster at {address} within {RAY_GCS_WAIT} s "
                                   f"({' '.join(str(exc).split())[:200]}); check the address and that the "
                                   "cluster runs") from None
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


# ---------------------------------------------------------------------- reading
def _read_manifest(folder: Path) -> dict:
    return read_manifest(folder, "dataset.json", FORMAT, DatasetError, "not a dataset")


def iter_problems(folder: str | os.PathLike) -> Iterable[dict]:
    """The problem records of a dataset folder, in index order."""
    for path in sorted((Path(folder) / "problems").glob("p*.npz")):
        try:
            with np.load(path) as data:
                yield {k: data[k] for k in data.files}
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise DatasetError(f"{path}: corrupt problem file ({exc})") from None


def dataset_hash(folder: str | os.PathLike) -> str:
    """SHA-256 over the problem files' arrays (names, dtypes, shapes and bytes), in index order. Wall
    clock (``planning_time``) and zip timestamps do not count, so regenerating a problem with the
    same seeds gives the same hash."""
    return _digests(folder)[0]


def _digests(folder: str | os.PathLike) -> tuple[str, dict[str, str]]:
    """(``dataset_hash``, {problem file name: SHA-256 of its arrays alone}) in one pass."""
    digest, files = hashlib.sha256(), {}
    for path in sorted((Path(folder) / "problems").glob("p*.npz")):
        digest.update(path.name.encode())
        one = hashlib.sha256()
        try:
            with np.load(path) as data:
                for key in sorted(k for k in data.files if k != "planning_time"):
                    value = np.ascontiguousarray(data[key])
                    for part in (f"{key}:{value.dtype.str}:{value.shape}".encode(), value.tobytes()):
                        digest.update(part)
                        one.update(part)
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise DatasetError(f"{path}: corrupt problem file ({exc})") from None
        files[path.name] = one.hexdigest()
    return digest.hexdigest(), files


def _check_recorded(folder: Path, manifest: dict) -> None:
    """Before resuming: ``DatasetError`` naming the first problem file whose arrays no longer match the
    hash the manifest recorded for it ("files", written when the dataset was completed; a file missing
    is fine, it is made again). A complete manifest without "files" (older datasets) must match its
    "hash" as a whole. Files written after the last completion are not recorded and not checked."""
    if "files" not in manifest:
        if manifest.get("complete") and dataset_hash(folder) != manifest.get("hash"):
            raise DatasetError(f"{folder}: problem files do not match the manifest's hash (changed, missing or "
                               "corrupt)")
        return
    recorded = manifest["files"]
    for name, sha in _digests(folder)[1].items():
        if name in recorded and recorded[name] != sha:
            raise DatasetError(f"{folder / 'problems' / name}: does not match the hash the manifest recorded "
                               "for it (changed or corrupt); remove it to make it again")


@dataclass(frozen=True)
class Dataset:
    """A loaded dataset: per solved problem its start, goal (P, 6) and scene features (P, G): the
    occupancy grid, followed by the object-pose features when the dataset has them; the training
    states (M, 6) of all solved paths with ``owner`` (M,) the index of their problem."""

    manifest: dict
    starts: np.ndarray
    goals: np.ndarray
    occupancy: np.ndarray
    states: np.ndarray
    owner: np.ndarray
    scene_seeds: np.ndarray

    @property
    def hash(self) -> str:
        """The dataset's SHA-256 (from its manifest)."""
        return self.manifest["hash"]


def load_dataset(folder: str | os.PathLike) -> Dataset:
    """Load a complete dataset folder (``DatasetError`` if incomplete, corrupt or empty)."""
    folder = Path(folder)
    manifest = _read_manifest(folder)
    if not manifest.get("complete"):
        raise DatasetError(f"{folder}: dataset is incomplete; run make_dataset again to finish it")
    if dataset_hash(folder) != manifest["hash"]:
        raise DatasetError(f"{folder}: problem files do not match the manifest's hash (changed or corrupt)")
    starts, goals, occ, states, owner, seeds = [], [], [], [], [], []
    for record in iter_problems(folder):
        if not bool(record["solved"]):
            continue
        k = len(starts)
        starts.append(record["start"])
        goals.append(record["goal"])
        features = record["occupancy"].astype(np.float32)
        if "object_features" in record:  # problem-set datasets may add object poses (learning.encoding)
            features = np.concatenate([features, record["object_features"].astype(np.float32)])
        occ.append(features)
        seeds.append(int(record["scene_seed"]))
        states.append(record["path"])
        owner.append(np.full(len(record["path"]), k))
    if not starts:
        raise DatasetError(f"{folder}: no solved problems to learn from")
    return Dataset(
        manifest=manifest, starts=np.array(starts), goals=np.array(goals), occupancy=np.array(occ),
        states=np.concatenate(states), owner=np.concatenate(owner), scene_seeds=np.array(seeds),
    )
