"""Headless pictures of the MotionBenchMaker families with the IRB140 placed in them: problem 0 of
seed 0 of each family, the robot at its goal configuration. Writes OUT/mbm_<family>.png.

    python scripts/render_problem_sets.py --out docs/img [--size 480x360]
"""

from __future__ import annotations

from pathlib import Path

from cellplan.common import Parser, fail, out_dir_or_fail

import numpy as np

from envs import Robot, World
from envs.show.render import Camera, render
from planners.problem_sets import ProblemSpec, generate
from scenes import mbm


def camera_for(scene) -> Camera:
    """A camera aimed at the middle of the robot and the scene's objects (the floor and pedestal left out)."""
    boxes = [o.aabb() for o in scene.objects if o.role != "floor"]
    lo = np.min([b[0] for b in boxes] + [np.array([-0.2, -0.2, 0.0])], axis=0)
    hi = np.max([b[1] for b in boxes] + [np.array([0.2, 0.2, 1.0])], axis=0)
    centre = (lo + hi) / 2
    return Camera(target=tuple(float(v) for v in centre), distance=float(1.3 * np.linalg.norm(hi - lo)) + 0.5,
                  yaw=-50.0, pitch=-25.0)


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/img")
    parser.add_argument("--size", default="480x360")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        fail(f"--size {args.size!r} must be WIDTHxHEIGHT, e.g. 480x360")
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        fail(f"--size {args.size!r}: width and height must be 16..4096 pixels")
    out_dir_or_fail(args.out, "--out")
    from PIL import Image

    from cellio import atomic_path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = Robot.load()
    with World(robot) as world:
        for family in mbm.FAMILIES:
            problems, _ = generate(ProblemSpec.for_family(family), robot, world, 3, seed=0)
            problem = problems[0]
            world.set_scene(problem.scene)
            image = render(world, problem.goal, width, height, camera_for(problem.scene))
            target = out / f"mbm_{family}.png"
            with atomic_path(target) as tmp:
                Image.fromarray(image).save(tmp, format="PNG", optimize=True)
            print(f"wrote {target} (problem {problem.index}, {problem.tag})")
    return 0

