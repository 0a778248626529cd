#!/usr/bin/env python
"""The main job on the standard scenes: load each cell, report how many random configurations are
valid, and write a picture of the robot in each cell (PNG, rendered headless).

    python scripts/demo.py [--out out] [--samples 2000] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import fail, write_json  # noqa: E402

import scenes  # noqa: E402
from envs import Robot, World  # noqa: E402
from envs.render import render  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="out", help="output folder")
    parser.add_argument("--samples", type=int, default=2000, help="random configurations per scene")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.samples < 1:
        fail("--samples must be at least 1")
    os.makedirs(args.out, exist_ok=True)
    robot = Robot.load("irb140")
    q = np.random.default_rng(args.seed).uniform(robot.lower, robot.upper, size=(args.samples, robot.dof))
    rows = []
    print(f"{'scene':<12}{'objects':>8}{'valid':>14}{'checks/s':>11}  picture")
    for name in scenes.names():
        with World(robot, scenes.load(name)) as world:
            start = time.perf_counter()
            valid = sum(world.is_valid(row) for row in q)
            rate = args.samples / (time.perf_counter() - start)
            picture = os.path.join(args.out, f"scene_{name}.png")
            iio.imwrite(picture, render(world, robot.home, 640, 480))
        rows.append({"scene": name, "objects": len(world.scene), "valid": valid, "samples": args.samples})
        print(f"{name:<12}{len(world.scene):>8}{valid:>7}/{args.samples:<6}{rate:>11,.0f}  {picture}")
    write_json(os.path.join(args.out, "demo_summary.json"), {"scenes": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
