"""A conditional VAE sampler (Ichter, Harrison, Pavone, ICRA 2018): configurations near solution paths,
conditioned on the start, the goal and the scene's occupancy grid.

Configurations are normalised joint vectors in [-1, 1] (``2 (q - lower) / (upper - lower) - 1``). The
decoder ends in tanh, so every sample lies strictly inside the joint limits without clipping. Planning
stays probabilistically complete by mixing: a fraction ``lam`` of samples comes from the model, the
rest is uniform (``MixedSampler``).
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from cellio import atomic_path
from envs import Robot
from learning.dataset import Dataset
from learning.encoding import POSE_FEATURES, GridSpec, object_pose_features, occupancy
from scenes import Scene

FORMAT = "cellplan-sampler/1"
ENCODING = "occupancy-grid"


class SamplerFileError(ValueError):
    """A sampler model file is corrupt, or was trained for another robot or scene encoding."""


@dataclass(frozen=True)
class CVAEConfig:
    """Model size: latent dimension, hidden width, scene-code width; KL weight ``beta``."""

    latent: int = 4
    hidden: int = 256
    scene_code: int = 64
    beta: float = 0.05


class CVAE(nn.Module):
    """Encoder q(z | x, c) and decoder p(x | z, c) with c = (start, goal, scene code); x, start and goal
    normalised, (B, dof); occupancy (B, cells)."""

    def __init__(self, dof: int, cells: int, config: CVAEConfig = CVAEConfig()):
        super().__init__()
        self.dof, self.cells, self.config = dof, cells, config
        h = config.hidden
        self.scene = nn.Sequential(nn.Linear(cells, 256), nn.ReLU(), nn.Linear(256, config.scene_code), nn.ReLU())
        cond = 2 * dof + config.scene_code
        self.encoder = nn.Sequential(nn.Linear(dof + cond, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, 2 * config.latent))
        self.decoder = nn.Sequential(nn.Linear(config.latent + cond, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, dof), nn.Tanh())

    def condition(self, start: torch.Tensor, goal: torch.Tensor, occ: torch.Tensor) -> torch.Tensor:
        return torch.cat([start, goal, self.scene(occ)], dim=-1)

    def forward(self, x, start, goal, occ):
        c = self.condition(start, goal, occ)
        mu, logvar = self.encoder(torch.cat([x, c], dim=-1)).chunk(2, dim=-1)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return self.decoder(torch.cat([z, c], dim=-1)), mu, logvar

    def decode(self, z: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return self.decoder(torch.cat([z, c], dim=-1))


def normalise(q: np.ndarray, robot: Robot) -> np.ndarray:
    return 2.0 * (q - robot.lower) / (robot.upper - robot.lower) - 1.0


def denormalise(x: np.ndarray, robot: Robot) -> np.ndarray:
    return robot.lower + (x + 1.0) * 0.5 * (robot.upper - robot.lower)


# ---------------------------------------------------------------------- training
@dataclass
class TrainResult:
    """A trained model and its loss per epoch."""

    sampler: "LearnedSampler"
    losses: list[float]
    seconds: float


def train(
    dataset: Dataset,
    robot: Robot,
    epochs: int = 30,
    batch: int = 256,
    lr: float = 1e-3,
    config: CVAEConfig = CVAEConfig(),
    seed: int = 0,
    log_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> TrainResult:
    """Fit a CVAE to the dataset's path states; the same seed gives the same weights. Logs the loss to
    TensorBoard in ``log_dir`` when given."""
    if epochs < 1 or batch < 1 or not lr > 0:
        raise ValueError("epochs and batch must be positive integers and lr a positive number")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    x = torch.tensor(normalise(dataset.states, robot), dtype=torch.float32)
    starts = torch.tensor(normalise(dataset.starts, robot), dtype=torch.float32)
    goals = torch.tensor(normalise(dataset.goals, robot), dtype=torch.float32)
    occ = torch.tensor(dataset.occupancy, dtype=torch.float32)
    owner = torch.tensor(dataset.owner, dtype=torch.long)
    model = CVAE(robot.dof, occ.shape[1], config)
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    writer = None
    if log_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(log_dir))
    losses = []
    started = time.perf_counter()
    bar = tqdm(range(epochs), desc="train CVAE", unit="epoch", disable=not progress)
    for epoch in bar:
        order = torch.tensor(rng.permutation(len(x)))
        total = 0.0
        for k in range(0, len(x), batch):
            idx = order[k : k + batch]
            o = owner[idx]
            recon, mu, logvar = model(x[idx], starts[o], goals[o], occ[o])
            rec = ((recon - x[idx]) ** 2).sum(dim=-1).mean()
            kl = (-0.5 * (1 + logvar - mu**2 - logvar.exp()).sum(dim=-1)).mean()
            loss = rec + config.beta * kl
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
        bar.set_postfix(loss=f"{losses[-1]:.4f}")
        if writer is not None:
            writer.add_scalar("loss/train", losses[-1], epoch)
    if writer is not None:
        writer.close()
    model.eval()
    config_ = dataset.manifest["config"]
    sampler = LearnedSampler(model, robot, GridSpec(**{k: tuple(v) for k, v in config_["grid"].items()}),
                             dataset_hash=dataset.hash, train_scene_seeds=tuple(dataset.manifest["train_scene_seeds"]),
                             family=config_.get("family"), queries=config_.get("queries", "blocked"),
                             object_names=tuple(config_.get("object_names", ())))
    return TrainResult(sampler, losses, time.perf_counter() - started)


# ---------------------------------------------------------------------- sampling
class LearnedSampler:
    """A trained CVAE with what it was trained for: robot limits, grid, the objects whose poses it
    reads beside the grid (none: the grid alone), dataset hash, the training split's scene seeds, and
    the scene ``family`` and query kind (``queries``; "problem-set" for a problem set) of its dataset
    (None for files written before they were recorded)."""

    def __init__(self, model: CVAE, robot: Robot, grid: GridSpec, dataset_hash: str = "",
                 train_scene_seeds: tuple[int, int] = (0, 0), family: str | None = None,
                 queries: str | None = None, object_names: tuple[str, ...] = ()):
        self.model, self.robot, self.grid = model, robot, grid
        self.object_names = tuple(object_names)
        self.dataset_hash, self.train_scene_seeds = dataset_hash, tuple(train_scene_seeds)
        self.family, self.queries = family, queries

    def mismatch(self, family: str, queries: str) -> str | None:
        """One sentence when this sampler was trained on another scene family or query kind than
        ``family``/``queries`` (or does not record them), else None."""
        if self.family is None or self.queries is None:
            return ("the sampler does not record the scene family and query kind it was trained on "
                    "(written before they were recorded)")
        if (self.family, self.queries) != (family, queries):
            return (f"the sampler was trained on {self.queries!r} queries in {self.family!r} scenes, "
                    f"not {queries!r} queries in {family!r} scenes")
        return None

    @property
    def features(self) -> int:
        """Length of the scene encoding: grid cells plus the object-pose features."""
        return self.grid.size + POSE_FEATURES * len(self.object_names)

    def encode(self, scene: Scene) -> np.ndarray:
        """The scene in this model's encoding: the occupancy grid, then the named objects' poses."""
        grid = occupancy(scene, self.grid)
        if not self.object_names:
            return grid
        return np.concatenate([grid, object_pose_features(scene, self.object_names)])

    @torch.no_grad()
    def sample(self, n: int, start, goal, scene: Scene | np.ndarray, generator: torch.Generator | None = None) -> np.ndarray:
        """``n`` configurations (n, dof) rad, strictly inside the joint limits, for this query.
        ``scene`` is a Scene or its occupancy grid from ``encode``."""
        occ = self.encode(scene) if isinstance(scene, Scene) else np.asarray(scene, dtype=np.float32)
        if occ.shape != (self.features,):
            raise ValueError(f"scene encoding has {occ.shape} values, the model expects ({self.features},)")
        s = torch.tensor(normalise(np.asarray(start, float), self.robot), dtype=torch.float32)[None]
        g = torch.tensor(normalise(np.asarray(goal, float), self.robot), dtype=torch.float32)[None]
        # one condition (the scene code is the costly part), shared by the whole batch
        c = self.model.condition(s, g, torch.tensor(occ, dtype=torch.float32)[None]).expand(n, -1)
        z = torch.randn(n, self.model.config.latent, generator=generator)
        return denormalise(self.model.decode(z, c).double().numpy(), self.robot)

    # -------------------------------------------------------------- files
    def save(self, path: str | os.PathLike) -> None:
        """Write the model with its config, robot, encoding, dataset hash, training split and the family
        and query kind it was trained on (atomically)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "model": asdict(self.model.config),
            "robot": {"name": self.robot.name, "lower": self.robot.lower.tolist(), "upper": self.robot.upper.tolist()},
            "encoding": {"kind": ENCODING, **self.grid.to_dict(), "object_names": list(self.object_names)},
            "dataset_hash": self.dataset_hash,
            "train_scene_seeds": list(self.train_scene_seeds),
            "trained_on": {"family": self.family, "queries": self.queries},
            "state_dict": self.model.state_dict(),
        }
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)

    @classmethod
    def load(cls, path: str | os.PathLike, robot: Robot) -> "LearnedSampler":
        """Read a model file for ``robot``; ``SamplerFileError`` names the file and what is wrong."""
        path = Path(path)
        if not path.is_file():
            raise SamplerFileError(f"{path}: sampler model file does not exist")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many kinds for a broken file
            raise SamplerFileError(f"{path}: not a readable model file ({type(exc).__name__})") from None
        if not isinstance(payload, dict) or payload.get("format") != FORMAT:
            raise SamplerFileError(f"{path}: not a cellplan sampler (format {FORMAT!r} expected)")
        try:
            model, grid, names = _rebuild(payload, robot, path)
        except SamplerFileError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:  # a field missing or of the wrong kind
            raise SamplerFileError(f"{path}: not a cellplan sampler ({type(exc).__name__}: {exc})") from None
        model.eval()
        trained_on = payload.get("trained_on") or {}
        sampler = cls(model, robot, grid, payload.get("dataset_hash", ""), tuple(payload.get("train_scene_seeds", (0, 0))),
                      family=trained_on.get("family"), queries=trained_on.get("queries"), object_names=names)
        sampler.sample(1, robot.home, robot.home, np.zeros(sampler.features, np.float32))  # warm-up: torch's first call is slow
        return sampler


def _rebuild(payload: dict, robot: Robot, path: Path) -> tuple["CVAE", GridSpec, tuple[str, ...]]:
    """The network of a sampler file's ``payload`` (weights loaded, checked finite), its grid and
    object names; ``SamplerFileError`` when it was made for another robot or encoding."""
    saved = payload["robot"]
    if saved["name"] != robot.name:
        raise SamplerFileError(f"{path}: trained for robot {saved['name']!r}, not {robot.name!r}")
    if not (np.allclose(saved["lower"], robot.lower) and np.allclose(saved["upper"], robot.upper)):
        raise SamplerFileError(f"{path}: trained for {robot.name!r} with other joint limits (lower "
                               f"{np.round(saved['lower'], 4).tolist()}, upper {np.round(saved['upper'], 4).tolist()} rad)")
    encoding = payload["encoding"]
    if encoding.get("kind") != ENCODING:
        raise SamplerFileError(f"{path}: scene encoding {encoding.get('kind')!r}, expected {ENCODING!r}")
    grid = GridSpec(tuple(encoding["lower"]), tuple(encoding["upper"]), tuple(int(v) for v in encoding["shape"]))
    names = tuple(str(n) for n in encoding.get("object_names", ()))
    model = CVAE(robot.dof, grid.size + POSE_FEATURES * len(names), CVAEConfig(**payload["model"]))
    weights = payload["state_dict"]
    try:
        model.load_state_dict(weights)
    except RuntimeError:
        raise SamplerFileError(f"{path}: weights do not match the model's encoding ({grid.size} grid cells, "
                               f"{len(names)} object poses)") from None
    bad = [name for name, value in weights.items() if not bool(torch.isfinite(value).all())]
    if bad:
        raise SamplerFileError(f"{path}: non-finite (NaN or infinite) weights in {', '.join(bad[:3])}"
                               f"{' and more' if len(bad) > 3 else ''}")
    return model, grid, names


class MixedSampler:
    """Draws configurations for one query: with probability ``lam`` from the learned model, else
    uniformly in the joint limits (probabilistic completeness). Model samples are drawn in batches of
    ``batch`` (one network call serves many OMPL requests). ``calls`` counts network calls, ``drawn``
    the configurations handed out, ``learned_drawn`` how many of those came from the model."""

    def __init__(self, learned: LearnedSampler, start, goal, scene: Scene, lam: float = 0.5, seed: int = 0, batch: int = 256):
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lambda must lie in [0, 1], got {lam!r}")
        self.learned, self.lam, self.batch = learned, float(lam), int(batch)
        self.start, self.goal = np.asarray(start, float), np.asarray(goal, float)
        self.occ = learned.encode(scene)
        self.rng = np.random.default_rng(seed)
        self.torch_rng = torch.Generator().manual_seed(int(seed))
        self._buffer = np.empty((0, learned.robot.dof))
        self.calls = self.drawn = self.learned_drawn = 0

    def __call__(self) -> np.ndarray:
        """One configuration (dof,) rad."""
        self.drawn += 1
        robot = self.learned.robot
        if self.rng.random() >= self.lam:
            return self.rng.uniform(robot.lower, robot.upper)
        if len(self._buffer) == 0:
            self._buffer = self.learned.sample(self.batch, self.start, self.goal, self.occ, self.torch_rng)
            self.calls += 1
        q, self._buffer = self._buffer[0], self._buffer[1:]
        self.learned_drawn += 1
        return q

    def draw(self, n: int) -> np.ndarray:
        """``n`` configurations (n, dof)."""
        return np.array([self() for _ in range(n)])
