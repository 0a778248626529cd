"""Playing a path or a trajectory back: reading the CSV files, sampling frames in time, rendering them
headless to an MP4 or GIF (with the flange trace drawn in), a contact sheet of a few frames, and
real-time playback in a PyBullet GUI window on a desktop (``envs.show.gui``, re-exported here).

Files (radians, seconds):

* a *path* CSV has a header ``q1..qn`` and one row per state; it is played at a constant speed along
  its joint-space length (Euclidean norm of the joint displacement, rad/s);
* a *trajectory* CSV has a header with ``t`` and ``q1..qn`` (usually also ``qd*``, ``qdd*``, ``tau*``,
  which playback ignores); time must increase from row to row.

Between rows q is interpolated linearly in time. Frames are taken at ``k / fps`` for
``k = 0 .. floor(duration * fps)``, so a clip has ``floor(duration * fps) + 1`` frames.

Errors in files are ``MotionFileError`` (a ``ValueError``) with one sentence naming the file, the line
and the value; a missing file is ``MotionFileMissing`` (also a ``FileNotFoundError``).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np

from envs.show.gui import DisplayError, play_gui, require_display  # noqa: F401 (the GUI window, re-exported)
from envs.show.motion import Motion, MotionFileError, MotionFileMissing, frame_times, read_motion  # noqa: F401 (re-exported)
from envs.show.render import Camera, camera_matrices, render
from envs.collision.bullet.world import World
from cellio import atomic_path as _atomic_path

VIDEO_SUFFIXES = (".mp4", ".gif")

#: Colours (RGB 0..255) of the flange trace: the part already travelled and the whole path.
TRACE_DONE = (225, 20, 150)
TRACE_AHEAD = (150, 185, 255)


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480); width and height at least 16 pixels."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x480") from None
    if w < 16 or h < 16 or w > 8192 or h > 8192:
        raise ValueError(f"size {text!r}: width and height must be 16 to 8192 pixels")
    return w, h


# ---------------------------------------------------------------------------------------- sampling
def project(points: np.ndarray, camera: Camera, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (K, 2) (x right, y down, pixel centres at +0.5) of 3-D points (K, 3) in the
    base frame, and a mask (K,) of those in front of the camera."""
    view, proj = camera_matrices(camera, width, height)
    homog = np.hstack([np.asarray(points, float), np.ones((len(points), 1))])
    clip = homog @ (proj @ view).T
    front = clip[:, 3] > 1e-9
    w = np.where(front, clip[:, 3], 1.0)
    ndc = clip[:, :3] / w[:, None]
    px = np.stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height], axis=1)
    return px, front


def _polyline(draw, px: np.ndarray, front: np.ndarray, color, width: int) -> None:
    run: list[tuple[float, float]] = []
    for point, ok in zip(px, front):
        if ok:
            run.append((float(point[0]), float(point[1])))
            continue
        if len(run) > 1:
            draw.line(run, fill=color, width=width, joint="curve")
        run = []
    if len(run) > 1:
        draw.line(run, fill=color, width=width, joint="curve")


def _font(height: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=max(10, height // 20))
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()


def annotate(frame: np.ndarray, trace_px: np.ndarray | None = None, trace_front: np.ndarray | None = None,
             done: int = 0, label: str | None = None) -> np.ndarray:
    """A copy of ``frame`` (H, W, 3) with the flange trace (its first ``done`` points in the bold colour,
    the rest faint) and a text label in the top-left corner."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    h = frame.shape[0]
    line = max(1, round(h / 160))
    if trace_px is not None and len(trace_px) > 1:
        _polyline(draw, trace_px, trace_front, TRACE_AHEAD, line)
        if done > 1:
            _polyline(draw, trace_px[:done], trace_front[:done], TRACE_DONE, line + 1)
    if label:
        font = _font(h)
        margin = max(2, h // 60)
        box = draw.textbbox((margin, margin), label, font=font)
        draw.rectangle((box[0] - 2, box[1] - 2, box[2] + 2, box[3] + 2), fill=(255, 255, 255))
        draw.text((margin, margin), label, fill=(20, 20, 20), font=font)
    return np.asarray(image)


def _time_label(t: float, fps: float) -> str:
    digits = 2 if fps <= 50 else 3  # every frame's label differs, so GIF writers never merge frames
    return f"t = {t:.{digits}f} s"


# ---------------------------------------------------------------------------------------- rendering
@dataclass(frozen=True)
class RenderResult:
    """What ``render_motion`` wrote: ``frames`` in the clip, ``rendered`` (frames drawn: all of them
    for a video, only the sheet's without one), ``duration`` (s), ``seconds`` spent, and the paths
    (None where not asked for)."""

    frames: int
    rendered: int
    duration: float
    seconds: float
    out: str | None
    sheet: str | None


def render_motion(
    world: World,
    motion: Motion,
    out: str | os.PathLike | None = None,
    sheet: str | os.PathLike | None = None,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    camera: Camera | None = None,
    sheet_frames: int = 6,
    trace: bool = True,
    progress: bool = True,
) -> RenderResult:
    """Render ``motion`` in ``world`` to a video ``out`` (.mp4 or .gif; real time at ``fps``) and/or a
    contact sheet ``sheet`` (.png, ``sheet_frames`` frames evenly spread over the clip, in a grid of
    three columns, each stamped with its time).

    Each file is written to a temporary file next to it and renamed when complete, so an error or
    Ctrl-C leaves no partial file. ``size`` is (width, height) in pixels (even for MP4).
    """
    if out is None and sheet is None:
        raise ValueError("nothing to write: give a video path, a contact-sheet path, or both")
    width, height = size
    if out is not None:
        check_video_path(out, size)
    if sheet is not None and Path(sheet).suffix.lower() != ".png":
        raise ValueError(f"contact sheet {os.fspath(sheet)!r}: must be a .png file")
    if motion.dof != world.robot.dof:
        raise ValueError(f"{motion.source}: {motion.dof} joints, but the world's robot has {world.robot.dof}")
    if sheet_frames < 1:
        raise ValueError(f"sheet_frames must be at least 1, got {sheet_frames}")
    camera = camera or Camera()
    start = time.perf_counter()
    times = frame_times(motion.duration, fps)
    q = motion.at(times)
    wanted = sorted({int(round(k)) for k in np.linspace(0, len(times) - 1, sheet_frames)}) if sheet else []
    render_idx = range(len(times)) if out is not None else wanted

    # The flange trace: dense in time so that it is smooth even when frames are few.
    trace_t = np.unique(np.concatenate([times, motion.t, np.linspace(0, motion.duration, 400)]))
    trace_px = trace_front = None
    if trace:
        flange = world.robot.fk(motion.at(trace_t))[:, :3, 3]
        trace_px, trace_front = project(flange, camera, width, height)

    def frames() -> Iterator[tuple[int, np.ndarray]]:
        bar = _progress(len(render_idx), progress, "rendering")
        try:
            for k in render_idx:
                image = render(world, q[k], width, height, camera)
                done = int(np.searchsorted(trace_t, times[k], side="right"))
                yield k, annotate(image, trace_px, trace_front, done, _time_label(times[k], fps))
                bar.update(1)
        finally:
            bar.close()

    sheet_images: dict[int, np.ndarray] = {}

    def keep(stream: Iterable[tuple[int, np.ndarray]]) -> Iterator[np.ndarray]:
        for k, image in stream:
            if k in wanted:
                sheet_images[k] = image
            yield image

    with contextlib.ExitStack() as stack:
        # Both temporaries are renamed only when everything succeeded.
        tmp_out = stack.enter_context(_atomic(out)) if out is not None else None
        tmp_sheet = stack.enter_context(_atomic(sheet)) if sheet is not None else None
        if tmp_out is not None:
            write_video(tmp_out, keep(frames()), fps)
        else:
            for _ in keep(frames()):
                pass
        if tmp_sheet is not None:
            write_image(tmp_sheet, contact_sheet([sheet_images[k] for k in wanted]))
    return RenderResult(
        frames=len(times), rendered=len(render_idx), duration=motion.duration, seconds=time.perf_counter() - start,
        out=None if out is None else os.fspath(out), sheet=None if sheet is None else os.fspath(sheet),
    )


def check_video_path(path: str | os.PathLike, size: tuple[int, int]) -> None:
    """Refuse an output name that is not .mp4/.gif, or an odd size for MP4 (H.264 needs even sizes)."""
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"video {os.fspath(path)!r}: must end in .mp4 or .gif")
    if suffix == ".mp4" and (size[0] % 2 or size[1] % 2):
        raise ValueError(f"size {size[0]}x{size[1]}: MP4 (H.264) needs an even width and height")


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float) -> int:
    """Write frames (H, W, 3) uint8 to ``path`` (.mp4 through ffmpeg, H.264; .gif through Pillow,
    looping). Not atomic by itself (``render_motion`` writes to a temporary name). Returns the count."""
    import imageio.v2 as imageio

    name = os.fspath(path)
    if name.lower().endswith(".mp4"):
        writer = imageio.get_writer(name, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                    macro_block_size=1, pixelformat="yuv420p", ffmpeg_log_level="error")
    else:
        writer = imageio.get_writer(name, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
    count = 0
    try:
        for frame in frames:
            writer.append_data(frame)
            count += 1
    finally:
        writer.close()
    return count


def contact_sheet(frames: Sequence[np.ndarray], columns: int = 3, gap: int = 4) -> np.ndarray:
    """Frames (each (H, W, 3), same size) in a grid of ``columns``, separated by white gaps of ``gap``
    pixels: (rows*H + (rows-1)*gap, cols*W + (cols-1)*gap, 3) uint8."""
    if not frames:
        raise ValueError("a contact sheet needs at least one frame")
    h, w = frames[0].shape[:2]
    cols = min(columns, len(frames))
    rows = math.ceil(len(frames) / cols)
    sheet = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), 255, np.uint8)
    for k, frame in enumerate(frames):
        r, c = divmod(k, cols)
        sheet[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = frame
    return sheet


def write_image(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a PNG (not atomic by itself)."""
    import imageio.v3 as iio

    iio.imwrite(os.fspath(path), image, extension=".png")


@contextlib.contextmanager
def _atomic(target: str | os.PathLike) -> Iterator[str]:
    """``cellio.atomic_path`` (same suffix, so writers pick the same format; ``target`` replaced
    only when the block succeeds), creating the folder first."""
    os.makedirs(os.path.dirname(os.path.abspath(os.fspath(target))), exist_ok=True)
    with _atomic_path(target) as tmp:
        yield tmp


atomic_path = _atomic


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", disable=not enabled, file=sys.stderr, leave=False)
