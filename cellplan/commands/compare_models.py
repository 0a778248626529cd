"""Two collision models of one robot compared on MotionBenchMaker problems, both on the fast backend:
by default the Panda's meshes (``panda``, the convex hulls of its collision meshes) against VAMP's
59-sphere decomposition (``panda_spheres``). Per family: starts and goals one model alone calls valid;
uniform random configurations in each scene one model alone calls valid; paths planned with each model
(RRT-Connect) that the other rejects when re-checked at 0.2 degrees per joint.

    cellplan compare-models --mbm published [--robot panda] [--versus panda_spheres] [--limit N]
                            [--configs 100] [--time 1.0] [--seed 0] [--out out/models.json]
"""

from __future__ import annotations

import os
import time

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs import Robot
from envs.collision.benchmarks import machine_info
from planners import model_agreement
from planners.mbm_problems import MbmError, read_folder


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mbm", required=True, help="folder of request/scene pairs, an archive of them, or 'published'")
    parser.add_argument("--robot", default="panda", help="the first model: robot name or URDF path (default panda)")
    parser.add_argument("--versus", default="panda_spheres", help="the second model (default panda_spheres)")
    parser.add_argument("--limit", type=int, default=None, help="at most this many problems per family")
    parser.add_argument("--configs", type=int, default=100, help="uniform random configurations per scene")
    parser.add_argument("--time", type=float, default=1.0, help="planning time limit per problem and model (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/models.json", help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if (args.limit is not None and args.limit < 1) or args.configs < 0 or not 0 < args.time <= 3600:
        fail("--limit must be at least 1, --configs at least 0 and --time in (0, 3600] s")
    try:
        first, second = Robot.load(args.robot), Robot.load(args.versus)
        if first.joint_names != second.joint_names:
            fail(f"{args.robot} and {args.versus} move different joints ({', '.join(first.joint_names)} against "
                 f"{', '.join(second.joint_names)}): they are not two models of one robot")
        problems = read_folder(args.mbm, first, limit=args.limit)
    except (MbmError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    print(f"{len(problems)} problems from {args.mbm}: {first.name} against {second.name}, {args.configs} uniform "
          f"configurations per scene, RRTConnect {args.time:g} s per problem and model")
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    records = model_agreement.run(problems, first, second, args.configs, args.time, args.seed)
    wall = time.perf_counter() - t0
    summary = model_agreement.summarise(records)
    print(model_agreement.table(summary, first.name, second.name))
    print(f"whole run {wall:.1f} s; load average {load_before[0]:.1f} before, {os.getloadavg()[0]:.1f} after")
    write_json(args.out, {"machine": machine_info(), "first": first.name, "second": second.name, "configs": args.configs,
                          "time_limit": args.time, "seed": args.seed, "wall_seconds": wall,
                          "load_average": [load_before[0], os.getloadavg()[0]], "summary": summary, "problems": records})
    print(f"wrote {args.out}")
    return 0
