"""Shared fixtures: the default robot, and worlds that are closed after each test."""

from __future__ import annotations

import numpy as np
import pytest

import scenes
from envs import Robot, World


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The default IRB140 model."""
    return Robot.load("irb140")


@pytest.fixture
def make_world(robot):
    """Factory ``make_world(scene_name_or_Scene, **kw) -> World``; every world is closed afterwards."""
    made: list[World] = []

    def factory(scene="table", **kw) -> World:
        world = World(robot, scenes.load(scene) if isinstance(scene, str) else scene, **kw)
        made.append(world)
        return world

    yield factory
    for world in made:
        world.close()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so failures reproduce."""
    return np.random.default_rng(12345)
