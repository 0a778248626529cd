"""Where an arm env's scenes come from: one fixed cell (``FixedCell``) or a new random cell of a
family at every reset (``RandomCells``). ``ArmEnv`` asks its source for the first scene (the checker is
built in it) and, at each reset, for the scene of the next episode."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

import scenes
from scenes import Scene


@runtime_checkable
class SceneSource(Protocol):
    """``first``: the scene a checker starts in; ``next(rng, current)``: the scene of the next episode
    (drawn with ``rng``), or None to keep ``current``."""

    first: Scene

    def next(self, rng: np.random.Generator, current: Scene) -> Scene | None: ...


class FixedCell:
    """The same scene every episode (back to it after a ``reset(options={"scene": ...})`` episode)."""

    def __init__(self, scene: Scene):
        self.first = scene

    def next(self, rng: np.random.Generator, current: Scene) -> Scene | None:
        return None if current is self.first else self.first


class RandomCells:
    """A new ``scenes.random_scene(family, seed, keep_out)`` every episode, its seed drawn from the env's
    ``np_random`` (one integer per reset); the first scene is seed 0's. ``family`` may change between
    episodes; ``keep_out``: (lower, upper) boxes (m) the scenes keep clear of."""

    def __init__(self, family: str, keep_out):
        if family not in scenes.families():
            raise ValueError(f"unknown scene family {family!r}; families: {', '.join(scenes.families())}")
        self.family = family
        self.keep_out = keep_out
        self.first = scenes.random_scene(family, 0, keep_out=keep_out)

    def next(self, rng: np.random.Generator, current: Scene) -> Scene | None:
        seed = int(rng.integers(0, 2**31 - 1))
        return scenes.random_scene(self.family, seed, keep_out=self.keep_out)


def scene_source(scene: str | Scene, family: str, keep_out) -> FixedCell | RandomCells:
    """The source the env keywords name: ``scene="random"`` (cells of ``family``), ``"empty"`` (the
    floor only), a scene name or path, or a ``Scene``. ``family`` is checked even when unused, so that
    a typo never goes unseen."""
    if family not in scenes.families():
        raise ValueError(f"unknown scene family {family!r}; families: {', '.join(scenes.families())}")
    if isinstance(scene, str) and scene == "random":
        return RandomCells(family, keep_out)
    if isinstance(scene, str) and scene == "empty":
        return FixedCell(Scene("empty", (scenes.floor(),), description="an empty cell: the floor only"))
    first = scenes.load(scene) if isinstance(scene, str) else scene
    if not isinstance(first, Scene):
        raise ValueError(f"scene must be 'random', a scene name or path, or a Scene; got {scene!r}")
    return FixedCell(first)
