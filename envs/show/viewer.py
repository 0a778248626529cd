"""An interactive 3-D view of the cell in the browser (viser): the scene objects in their colours, one
robot "ghost" per trajectory (its collision shapes, in the trajectory's colour) with the flange trace,
play/pause, a time slider, a speed setting, per-trajectory visibility and the joint values.

    viewer = Viewer(scenes.load("table"), Robot.load("irb140"), port=0)
    viewer.add_motion("classical", playback.read_motion("traj.csv", 6))
    print(viewer.url)            # open in a browser; viser serves its own client (no internet needed)
    viewer.record("run.viser")   # + run.html: a self-contained page that plays it back without Python
    viewer.stop()

The server listens on loopback (127.0.0.1) unless told otherwise. ``port=0`` takes a free port from the
system; a given port that is busy falls back to the next free one (viser tries port, port + 1, ...):
``viewer.requested_port`` keeps the port asked for, ``viewer.port`` is the one listened on, and
``scripts/view.py`` says so on standard error when they differ.
"""

from __future__ import annotations

import base64
import contextlib
import io
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from envs.show.playback import Motion, atomic_path, camera_matrices, frame_times
from envs.show.render import Camera
from envs.robot import Robot
from scenes import Scene, SceneObject

#: Colours (RGB 0..255) given to trajectories in the order they are added.
PALETTE = (
    (230, 120, 20),   # ABB-ish orange
    (40, 120, 220),   # blue
    (40, 170, 80),    # green
    (200, 40, 160),   # magenta
    (120, 80, 200),   # violet
    (20, 170, 180),   # teal
)


def _wxyz(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a 3x3 rotation matrix (Shepperd's method)."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def object_mesh(obj: SceneObject):
    """A trimesh of a scene object in its own frame (box, cylinder along z, sphere, or its mesh)."""
    import trimesh

    if obj.type == "box":
        return trimesh.creation.box(extents=obj.size)
    if obj.type == "cylinder":
        return trimesh.creation.cylinder(radius=obj.size[0], height=obj.size[1], sections=48)
    if obj.type == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=obj.size[0])
    return trimesh.Trimesh(vertices=obj.mesh.vertices, faces=obj.mesh.faces, process=False)


def link_meshes(robot: Robot) -> list:
    """One trimesh per link (0 = base) of the robot's collision shapes in the URDF link frame (a URDF
    mesh as its convex hull, as the backends check it); None for a link without shapes."""
    import trimesh

    out = []
    for link in robot.links:
        parts = []
        for shape in link.shapes:
            if shape.kind == "box":
                mesh = trimesh.creation.box(extents=shape.dims)
            elif shape.kind == "capsule":
                mesh = trimesh.creation.capsule(height=shape.dims[1], radius=shape.dims[0], count=[24, 24])
            elif shape.kind == "cylinder":
                mesh = trimesh.creation.cylinder(radius=shape.dims[0], height=shape.dims[1], sections=32)
            elif shape.kind == "sphere":
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=shape.dims[0])
            else:  # a URDF mesh: its convex hull, the solid both backends check
                mesh = trimesh.convex.convex_hull(np.asarray(shape.vertices, dtype=float))
            mesh.apply_transform(np.asarray(shape.pose, dtype=float))
            parts.append(mesh)
        out.append(trimesh.util.concatenate(parts) if parts else None)
    return out


@dataclass(eq=False)
class _Ghost:
    name: str
    motion: Motion
    color: tuple[int, int, int]
    frames: list = field(default_factory=list)  # one viser frame per link
    nodes: list = field(default_factory=list)  # everything to show/hide
    checkbox: object = None


class Viewer:
    """The cell and robot ghosts in a viser server (started on construction; see the module docstring).

    ``scene``: the cell; ``robot``: the arm whose trajectories are shown; ``host``/``port``: where to
    listen (loopback by default; port 0 = any free port; a busy port falls back to the next free one);
    ``camera``: the initial view (the same orbit camera as the headless renderer by default).
    """

    def __init__(self, scene: Scene, robot: Robot, host: str = "127.0.0.1", port: int = 8080,
                 camera: Camera | None = None, label: str = "cellplan", verbose: bool = False):
        import viser

        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise ValueError(f"port must be 0..65535, got {port!r}")
        self.scene = scene
        self.robot = robot
        #: The port asked for (0: any); ``port`` is the one listened on.
        self.requested_port = port
        with contextlib.redirect_stdout(sys.stdout if verbose else io.StringIO()):  # viser's banner
            self._server = viser.ViserServer(host=host, port=port, label=label, verbose=verbose)
        self._lock = threading.RLock()
        self._ghosts: list[_Ghost] = []
        self._link_meshes = link_meshes(robot)
        self._time = 0.0
        self._playing = False
        self._from_code = False
        self._stopped = threading.Event()
        server = self._server
        server.scene.set_up_direction("+z")
        # viser's default environment map washes the role colours out; a sky/ground light keeps them
        server.scene.configure_environment_map(hdri=None)
        server.scene.add_light_hemisphere(
            "/light", sky_color=(255, 255, 255), ground_color=(90, 90, 90), intensity=1.2
        )
        cam = camera or Camera()
        view, _ = camera_matrices(cam, 4, 3)
        eye = -view[:3, :3].T @ view[:3, 3]
        server.initial_camera.position = tuple(eye)
        server.initial_camera.look_at = tuple(cam.target)
        server.initial_camera.fov = np.radians(cam.fov)
        for obj in scene.objects:
            self._add_object(obj)
        self._build_gui()
        self._thread = threading.Thread(target=self._run, name="cellplan-viewer", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ properties
    @property
    def host(self) -> str:
        return self._server.get_host()

    @property
    def port(self) -> int:
        """The port actually listened on."""
        return self._server.get_port()

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        host = self.host
        if host in ("0.0.0.0", "", "::"):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/"

    @property
    def server(self):
        """The underlying ``viser.ViserServer``."""
        return self._server

    @property
    def duration(self) -> float:
        """Seconds of the longest trajectory shown (0 without any)."""
        return max((g.motion.duration for g in self._ghosts), default=0.0)

    @property
    def names(self) -> list[str]:
        return [g.name for g in self._ghosts]

    @property
    def time(self) -> float:
        return self._time

    # ------------------------------------------------------------------ building
    def _add_object(self, obj: SceneObject) -> None:
        mesh = object_mesh(obj)
        r, g, b, a = obj.rgba
        x, y, z, w = obj.orientation
        self._server.scene.add_mesh_simple(
            f"/cell/{obj.name}", np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32),
            color=(int(r * 255), int(g * 255), int(b * 255)), opacity=None if a >= 1 else float(a),
            flat_shading=obj.type in ("box", "mesh"), side="double" if obj.type == "mesh" else "front",
            position=tuple(obj.position), wxyz=(w, x, y, z), cast_shadow=obj.role != "floor",
        )

    def _build_gui(self) -> None:
        gui = self._server.gui
        with gui.add_folder("Playback"):
            self._play = gui.add_button("Play")
            self._slider = gui.add_slider("time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
            self._speed = gui.add_slider("speed (x)", min=0.1, max=4.0, step=0.1, initial_value=1.0)
            self._loop = gui.add_checkbox("loop", initial_value=True)
        self._traj_folder = gui.add_folder("Trajectories")
        with gui.add_folder("Joints"):
            self._readout_for = gui.add_dropdown("of", options=("(none)",), initial_value="(none)")
            self._joint_text = [
                gui.add_text(f"q{i + 1}", initial_value="-", disabled=True) for i in range(self.robot.dof)
            ]

        @self._play.on_click
        def _(_event) -> None:
            self.pause() if self._playing else self.play()

        @self._slider.on_update
        def _(_event) -> None:
            if not self._from_code:
                self._show(float(self._slider.value))

        @self._readout_for.on_update
        def _(_event) -> None:
            self._show(self._time)

    def add_motion(self, name: str, motion: Motion, color: tuple[int, int, int] | None = None) -> None:
        """Show ``motion`` as a robot ghost called ``name`` (unique), in ``color`` (RGB 0..255; the next
        palette colour by default), with its flange trace and a visibility checkbox."""
        if motion.dof != self.robot.dof:
            raise ValueError(
                f"{motion.source or name}: {motion.dof} joints, but {self.robot.name} has {self.robot.dof}"
            )
        if name in self.names:
            raise ValueError(f"a trajectory named {name!r} is shown already")
        color = tuple(int(c) for c in (color or PALETTE[len(self._ghosts) % len(PALETTE)]))
        ghost = _Ghost(name, motion, color)
        scene = self._server.scene
        key = f"/robots/{len(self._ghosts)}"
        opacity = 1.0 if not self._ghosts else 0.85
        for i, mesh in enumerate(self._link_meshes):
            frame = scene.add_frame(f"{key}/link{i}", show_axes=False)
            ghost.frames.append(frame)
            ghost.nodes.append(frame)
            if mesh is not None:
                scene.add_mesh_simple(
                    f"{key}/link{i}/shape", np.asarray(mesh.vertices, np.float32),
                    np.asarray(mesh.faces, np.uint32), color=color, opacity=None if opacity >= 1 else opacity,
                )
        times = np.linspace(0.0, motion.duration, 300) if motion.duration > 0 else np.zeros(1)
        flange = self.robot.fk(motion.at(times))[:, :3, 3]
        if len(flange) > 1:
            segments = np.stack([flange[:-1], flange[1:]], axis=1).astype(np.float32)
            ghost.nodes.append(scene.add_line_segments(f"{key}_trace", segments, colors=color, thickness=0.006))
        with self._traj_folder:
            ghost.checkbox = self._server.gui.add_checkbox(name, initial_value=True, hint=motion.source or None)

        @ghost.checkbox.on_update
        def _(_event) -> None:
            for node in ghost.nodes:
                node.visible = bool(ghost.checkbox.value)

        with self._lock:
            self._ghosts.append(ghost)
            self._slider.max = max(self.duration, 0.01)
            self._readout_for.options = tuple(self.names)
            if len(self._ghosts) == 1:
                self._readout_for.value = name
        self._show(self._time)

    def add_trajectory(self, name: str, t, q, color: tuple[int, int, int] | None = None) -> None:
        """Show joint positions ``q`` (N, n) rad at times ``t`` (N,) s, increasing; see ``add_motion``."""
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or len(q) != len(t) or len(t) == 0:
            raise ValueError(f"{name}: need t (N,) and q (N, n) with N >= 1, got {t.shape} and {q.shape}")
        if np.any(np.diff(t) < 0) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise ValueError(f"{name}: times must be finite and non-decreasing, q finite")
        self.add_motion(name, Motion(t=t - t[0], q=q, source=name), color)

    # ------------------------------------------------------------------ playing
    def _pose(self, t: float) -> None:
        """Move every ghost to time ``t`` (s); each ghost holds its last state after its end."""
        with self._server.atomic():
            for ghost in self._ghosts:
                frames = self.robot.link_frames(ghost.motion.at(t))
                for handle, T in zip(ghost.frames, frames):
                    handle.position = T[:3, 3]
                    handle.wxyz = _wxyz(T[:3, :3])

    def _show(self, t: float) -> None:
        with self._lock:
            self._time = float(np.clip(t, 0.0, self.duration))
            self._pose(self._time)
            chosen = next((g for g in self._ghosts if g.name == self._readout_for.value), None)
            if chosen is not None:
                q = chosen.motion.at(self._time)
                for box, v in zip(self._joint_text, q):
                    box.value = f"{v:+.3f} rad ({np.degrees(v):+.1f} deg)"

    def set_time(self, t: float) -> None:
        """Show every ghost at time ``t`` (s, clamped to [0, duration]) and move the slider there."""
        with self._lock:
            t = float(np.clip(t, 0.0, self.duration))
            self._from_code = True  # the slider's callback is for the user's moves
            try:
                self._slider.value = t
            finally:
                self._from_code = False
            self._show(t)

    def play(self) -> None:
        with self._lock:
            if self._time >= self.duration:
                self.set_time(0.0)
            self._playing = True
            self._play.label = "Pause"

    def pause(self) -> None:
        with self._lock:
            self._playing = False
            self._play.label = "Play"

    @property
    def playing(self) -> bool:
        return self._playing

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stopped.wait(1.0 / 30.0):
            now = time.perf_counter()
            dt, last = now - last, now
            if not self._playing:
                continue
            with self._lock:
                t = self._time + dt * float(self._speed.value)
                if t >= self.duration:
                    if self._loop.value:
                        t = 0.0
                    else:
                        t = self.duration
                        self.pause()
                self.set_time(t)

    # ------------------------------------------------------------------ recording
    def record(self, path: str | os.PathLike, fps: float = 30.0, html: bool = True) -> list[str]:
        """Save the scene and every ghost playing once from 0 to the end, at ``fps`` frames per second,
        as a viser recording ``path`` (.viser). With ``html``, also write ``path`` with suffix .html:
        viser's client with the recording embedded, a single file any browser opens without Python or a
        server. Both are written atomically; returns the paths written."""
        path = Path(path)
        if path.suffix != ".viser":
            raise ValueError(f"recording {os.fspath(path)!r}: must end in .viser")
        was_playing = self._playing
        self.pause()
        with self._lock:
            serializer = self._server.get_scene_serializer()
            try:
                for t in frame_times(self.duration, fps):
                    self._pose(float(t))
                    serializer.insert_sleep(1.0 / fps)
            finally:
                data = serializer.serialize()
            self._pose(self._time)
        written = []
        with atomic_path(path) as tmp:
            Path(tmp).write_bytes(data)
        written.append(os.fspath(path))
        if html:
            page = path.with_suffix(".html")
            with atomic_path(page) as tmp:
                Path(tmp).write_text(embedded_html(data), encoding="utf-8")
            written.append(os.fspath(page))
        if was_playing:
            self.play()
        return written

    # ------------------------------------------------------------------ lifetime
    def stop(self) -> None:
        """Stop playback and the server (idempotent)."""
        if self._stopped.is_set():
            return
        self._stopped.set()
        self._thread.join(timeout=2.0)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
            self._server.stop()

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def client_index_html() -> Path:
    """viser's built client (one HTML file with the JavaScript inlined)."""
    import viser

    return Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


def embedded_html(recording: bytes, dark_mode: bool = False) -> str:
    """viser's client page with a recording embedded (what ``StateSerializer.as_html`` builds, from bytes
    already serialized): opens from disk in a browser, no server."""
    page = client_index_html().read_text(encoding="utf-8")
    data = base64.b64encode(recording).decode("ascii")
    inject = (
        f'<script>window.__VISER_EMBED_DATA__="{data}";'
        f"window.__VISER_EMBED_CONFIG__={{darkMode:{'true' if dark_mode else 'false'}}};</script>"
    )
    head_end = page.index("</head>")
    return page[:head_end] + inject + page[head_end:]
