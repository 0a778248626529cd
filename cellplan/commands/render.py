"""Render a trajectory or a path to a video (MP4 or GIF), headless, with the flange trace drawn in;
optionally a contact sheet (PNG) of six frames, or real-time playback in a PyBullet GUI window.

    python scripts/render.py trajectory.csv|path.csv --scene S --out run.mp4|run.gif
        [--fps 30] [--size 640x480] [--camera yaw,pitch,dist[,tx,ty,tz]] [--robot irb140]
        [--speed 1.0] [--sheet sheet.png] [--gui]

A trajectory CSV (with a t column) plays in real time; a path CSV (q1..q6 only) plays at --speed rad/s
along its joint-space length. Nothing is left behind when the input is bad or rendering is interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cellplan.common import Parser, UserError, check_out_file, fail, prog

import scenes
from envs import Robot, World
from envs.show import playback
from envs.show.render import Camera


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("motion", help="trajectory CSV (t,q1..q6,...) or path CSV (q1..q6)")
    parser.add_argument("--scene", required=True, help="standard scene name or scene file")
    parser.add_argument("--out", help="video to write: .mp4 or .gif")
    parser.add_argument("--sheet", help="contact sheet to write: .png (six frames with time stamps)")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    parser.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels (default 640x480)")
    parser.add_argument("--camera", help="yaw,pitch,distance[,tx,ty,tz] in degrees and metres")
    parser.add_argument("--robot", default="irb140", help="robot name or TOML file (default irb140)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="joint-space speed (rad/s) at which a path without times is played (default 1)")
    parser.add_argument("--no-trace", action="store_true", help="do not draw the flange trace")
    parser.add_argument("--gui", action="store_true", help="play in a PyBullet GUI window (needs a display)")
    parser.add_argument("--loop", action="store_true", help="with --gui: play again until the window is closed")
    args = parser.parse_args(argv)

    if not (args.out or args.sheet or args.gui):
        fail("nothing to do: give --out VIDEO, --sheet PNG or --gui")
    if not (args.fps > 0 and args.fps <= 1000):
        fail(f"--fps must be between 0 and 1000, got {args.fps:g}")
    try:
        if args.gui:
            playback.require_display()
        size = playback.parse_size(args.size)
        camera = Camera.parse(args.camera) if args.camera else Camera()
        for option, path, example in (("--out", args.out, "run.mp4"), ("--sheet", args.sheet, "sheet.png")):
            if path:
                check_out_file(path, option, example)
        if args.out:
            playback.check_video_path(args.out, size)
        if args.sheet and Path(args.sheet).suffix.lower() != ".png":
            raise ValueError(f"--sheet {args.sheet!r}: must be a .png file")
        robot = Robot.load(args.robot)
        scene = scenes.load(args.scene)
        motion = playback.read_motion(args.motion, robot.dof, speed=args.speed, robot_name=robot.name)
    except (UserError, ValueError, OSError, playback.DisplayError) as exc:
        fail(str(exc))

    try:
        if args.out or args.sheet:
            with World(robot, scene) as world:
                result = playback.render_motion(
                    world, motion, out=args.out, sheet=args.sheet, fps=args.fps, size=size, camera=camera,
                    trace=not args.no_trace,
                )
            wrote = " and ".join(p for p in (result.out, result.sheet) if p)
            print(f"{wrote}: {result.frames} frames, {result.duration:.2f} s at {args.fps:g} fps; "
                  f"{result.rendered} frames rendered in {result.seconds:.1f} s "
                  f"({result.seconds / result.rendered * 1000:.0f} ms each)")
        if args.gui:
            playback.play_gui(robot, scene, motion, loop=args.loop, camera=camera)
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; no partial file was left", file=sys.stderr)
        return 130
    except (ValueError, OSError, playback.DisplayError) as exc:
        fail(str(exc))
    return 0

