"""An interactive 3-D view of a cell and trajectories in the browser (viser; works offline).

    python scripts/view.py --scene S [trajectory.csv|path.csv ...] [--port 8080] [--host 127.0.0.1]
        [--robot irb140] [--speed 1.0] [--record out.viser] [--gui]

Each file becomes a robot "ghost" in its own colour, with its flange trace and a checkbox to hide it;
play/pause, a time slider and the joint values are in the panel. The server listens on loopback; a busy
port falls back to the next free one, and a line on standard error says so (--port 0: any free port);
the URL is printed. Ctrl-C stops it.

--record out.viser writes a recording of every trajectory played once, plus out.html, a single page with
the recording embedded that any browser opens from disk (no Python, no server), and exits.
--gui plays the first file in a PyBullet GUI window instead (needs a display).
"""

from __future__ import annotations

import signal
import socket
import sys
import time
from pathlib import Path

from cellplan.common import Parser, fail, out_file_or_fail

import scenes
from envs import Robot
from envs.show import playback


def check_listen_address(host: str) -> None:
    """One sentence (exit 1) unless this machine can listen on ``host``: it must resolve and be one of
    the machine's own addresses (a test bind to a free port), checked before viser starts, whose server
    thread would otherwise fail and leave the command waiting for good."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        fail(f"cannot listen on {host}: not a host name or address ({getattr(exc, 'strerror', None) or exc})")
    family, kind, proto, _, address = infos[0]
    try:
        with socket.socket(family, kind, proto) as probe:
            probe.bind(address)
    except OSError as exc:
        fail(f"cannot listen on {host}: {exc.strerror or exc} (an address of this machine, e.g. 127.0.0.1, is needed)")


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("motions", nargs="*", help="trajectory CSVs (t,q1..q6,...) or path CSVs (q1..q6)")
    parser.add_argument("--scene", required=True, help="standard scene name or scene file")
    parser.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 = any free port)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, loopback)")
    parser.add_argument("--robot", default="irb140", help="robot name or TOML file (default irb140)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="joint-space speed (rad/s) at which a path without times is played (default 1)")
    parser.add_argument("--record", help="write a recording (.viser, and a self-contained .html) and exit")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second of a recording (default 30)")
    parser.add_argument("--gui", action="store_true", help="play in a PyBullet GUI window (needs a display)")
    args = parser.parse_args(argv)

    if not 0 <= args.port <= 65535:
        fail(f"--port must be 0..65535, got {args.port}")
    check_listen_address(args.host)
    if args.record and not args.record.endswith(".viser"):
        fail(f"--record {args.record!r}: must end in .viser")
    if args.record:
        out_file_or_fail(args.record, "--record", "run.viser")
    if not (0 < args.fps <= 240):
        fail(f"--fps must be between 0 and 240, got {args.fps:g}")
    try:
        if args.gui:
            playback.require_display()
            if not args.motions:
                raise ValueError("--gui needs a trajectory or path file to play")
        robot = Robot.load(args.robot)
        scene = scenes.load(args.scene)
        motions = [playback.read_motion(m, robot.dof, speed=args.speed, robot_name=robot.name)
                   for m in args.motions]
    except (ValueError, OSError, playback.DisplayError) as exc:
        fail(str(exc))

    if args.gui:
        try:
            playback.play_gui(robot, scene, motions[0], loop=True)
        except KeyboardInterrupt:
            pass
        except (ValueError, playback.DisplayError) as exc:
            fail(str(exc))
        return 0

    from envs.show.viewer import Viewer

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)  # stop cleanly on kill as on Ctrl-C
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # started in the background by a shell
        signal.signal(signal.SIGINT, interrupt)

    try:
        viewer = Viewer(scene, robot, host=args.host, port=0 if args.record else args.port)
    except OSError as exc:
        fail(f"cannot listen on {args.host}:{args.port} ({exc})")
    try:
        names: set[str] = set()
        for path, motion in zip(args.motions, motions):
            name = Path(path).stem
            while name in names:
                name += "'"
            names.add(name)
            viewer.add_motion(name, motion)
        if args.record:
            written = viewer.record(args.record, fps=args.fps)
            print(f"wrote {written[0]} ({Path(written[0]).stat().st_size:,} bytes) and {written[1]} "
                  f"(open it in a browser; no server needed)")
            return 0
        if args.port and viewer.port != args.port:
            print(f"view.py: port {args.port} on {args.host} is busy; listening on port {viewer.port} instead "
                  "(--port 0 takes any free port)", file=sys.stderr)
        print(f"cellplan viewer: {viewer.url}  ({len(motions)} trajectories, {viewer.duration:.2f} s; Ctrl-C stops)")
        sys.stdout.flush()
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 0
    except (ValueError, OSError) as exc:
        fail(str(exc))
    finally:
        viewer.stop()

