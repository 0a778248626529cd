"""Evaluating RL policies on the arm envs: deterministic episodes on held-out seeds (success, refused
share, mean return), the periodic evaluation callback of training (CSV, TensorBoard, best model,
curriculum), and the learning-curve picture.

Held-out seeds: training draws its episodes from the env's own generator seeded with the training
seed; evaluation resets episode ``i`` with ``seed + i`` (``EVAL_SEED`` = 1,000,000 by default), so the
two never share a problem by construction of the seeds.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from cellio import atomic_path, atomic_write_text

#: First reset seed of evaluation episodes (episode i uses EVAL_SEED + i).
EVAL_SEED = 1_000_000

#: Columns of ``evaluations.csv``.
EVAL_COLUMNS = ("steps", "success", "refused", "mean_return", "mean_length", "clipped", "episodes", "goal_radius", "seconds")


@dataclass(frozen=True)
class Evaluation:
    """What ``evaluate`` measured over ``episodes`` deterministic episodes: ``success`` (share of
    episodes whose last step succeeded), ``refused`` (share of steps refused for a collision),
    ``clipped`` (share of steps with a joint clipped at its limit), ``mean_return`` and
    ``mean_length`` (steps)."""

    success: float
    refused: float
    clipped: float
    mean_return: float
    mean_length: float
    episodes: int

    def as_dict(self) -> dict:
        return asdict(self)


def evaluate(predict: Callable[[Any], np.ndarray], env, episodes: int, seed: int = EVAL_SEED) -> Evaluation:
    """Run ``episodes`` episodes of ``env`` (a ``gym.make`` env, with its TimeLimit) choosing actions
    with ``predict(obs)``; episode ``i`` is reset with seed ``seed + i``."""
    if episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    successes = steps = refused = clipped = 0
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=int(seed) + i)
        total, done, info = 0.0, False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(predict(obs))
            total += float(reward)
            steps += 1
            refused += bool(info.get("refused", False))
            clipped += int(info.get("clipped", 0)) > 0
            done = terminated or truncated
        successes += bool(info.get("is_success", False))
        returns.append(total)
    return Evaluation(
        success=successes / episodes, refused=refused / max(steps, 1), clipped=clipped / max(steps, 1),
        mean_return=float(np.mean(returns)), mean_length=steps / episodes, episodes=episodes,
    )


def model_predictor(model, normalize: Callable[[Any], Any] | None = None) -> Callable[[Any], np.ndarray]:
    """``predict(obs)`` of an SB3 model, deterministic, on ``normalize(obs)`` when given."""
    if normalize is None:
        return lambda obs: model.predict(obs, deterministic=True)[0]
    return lambda obs: model.predict(normalize(obs), deterministic=True)[0]


def random_predictor(action_space, seed: int = 0) -> Callable[[Any], np.ndarray]:
    """``predict(obs)`` of a uniformly random policy (the baseline a learned policy must beat)."""
    action_space.seed(seed)
    return lambda obs: action_space.sample()


def straight_line_predictor(env) -> Callable[[Any], np.ndarray]:
    """``predict(obs)`` of the controller that moves the flange straight at the goal, ignoring obstacles:
    ``clip((desired - achieved) / cartesian_step, -1, 1)`` (an env with position goals and the Cartesian
    action; the baseline that shows what a learned policy adds by going around; with ``residual=True``
    the zero action, which is that command)."""
    actions = env.unwrapped.actions
    if getattr(actions, "dim", None) != 3 or not hasattr(actions, "step"):
        raise ValueError("the straight-line baseline needs the Cartesian action (action='cartesian')")
    if getattr(actions, "residual", False):  # the residual action's zero is the straight-line command
        return lambda obs: np.zeros(3, np.float32)
    step = float(actions.step)
    return lambda obs: np.clip((obs["desired_goal"].astype(np.float64) - obs["achieved_goal"]) / step, -1.0, 1.0)


#: The baselines ``evaluate-policy --baseline`` runs: name -> predictor factory of an env.
BASELINES = {"random": lambda env: random_predictor(env.action_space), "straight": straight_line_predictor}


def write_rows(path: Path, rows: list[dict]) -> None:
    """Write ``evaluations.csv`` (every row so far, atomically: an interrupted run leaves a whole file)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=EVAL_COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def plot_learning_curve(rows: list[dict], path: Path, title: str) -> None:
    """Success (and refused share) against environment steps, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["steps"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    ax.plot(steps, [r["success"] for r in rows], "o-", label="success (deterministic evaluation)")
    ax.plot(steps, [r["refused"] for r in rows], "s--", label="refused steps", alpha=0.7)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("share")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def make_evaluation_callback(eval_env, out: Path, every: int, episodes: int, seed: int, title: str,
                             curriculum: tuple[float, ...] = (), threshold: float = 0.8, normalizer=None):
    """An SB3 callback that evaluates the model every ``every`` environment steps (and at the end) on
    ``eval_env``: rows to ``out/evaluations.csv``, ``eval/*`` to the model's logger (progress.csv and
    TensorBoard), the best model to ``out/best_model.zip``, the curve to ``out/learning_curve.png``.
    With ``curriculum`` (goal radii, m), the training and evaluation envs start at the first radius and
    move to the next once evaluated success reaches ``threshold``. ``normalizer()``, when given,
    returns the training's current ``ObservationNormalizer`` (used to act, and saved with the best
    model as ``best_normalization.json``)."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    class EvaluationCallback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows: list[dict] = []
            self.best = -math.inf
            self.stage = 0
            self.next_at = every
            self.started = time.perf_counter()

        def _on_training_start(self) -> None:
            if curriculum:
                self._set_radius(curriculum[0])

        def _set_radius(self, radius: float) -> None:
            self.training_env.env_method("set_curriculum", goal_radius=radius)
            eval_env.unwrapped.set_curriculum(goal_radius=radius)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_at:
                self.next_at += every
                self.evaluate()
            return True

        def _on_training_end(self) -> None:
            if not self.rows or self.rows[-1]["steps"] != self.num_timesteps:
                self.evaluate()

        def evaluate(self) -> None:
            stats = normalizer() if normalizer is not None else None
            result = evaluate(model_predictor(self.model, stats and stats.normalize), eval_env, episodes, seed)
            radius = eval_env.unwrapped.task.goal_radius
            row = {"steps": self.num_timesteps, **result.as_dict(), "goal_radius": radius,
                   "seconds": round(time.perf_counter() - self.started, 2)}
            self.rows.append(row)
            for key in ("success", "refused", "mean_return", "clipped"):
                self.logger.record(f"eval/{key}", row[key])
            self.logger.dump(self.num_timesteps)
            write_rows(out / "evaluations.csv", self.rows)
            plot_learning_curve(self.rows, out / "learning_curve.png", title)
            final_stage = not curriculum or self.stage == len(curriculum) - 1
            if final_stage and result.success > self.best:
                self.best = result.success
                with atomic_path(out / "best_model.zip") as tmp:
                    self.model.save(tmp)
                if stats is not None:
                    stats.save(out / "best_normalization.json")
            if curriculum and not final_stage and result.success >= threshold:
                self.stage += 1
                self._set_radius(curriculum[self.stage])

    return EvaluationCallback()
