"""A top-down animation of a run: GIF (Pillow) or MP4 (the ffmpeg binary of imageio-ffmpeg, the ``media`` extra).

The picture, in the lab's colours (:mod:`app.views.colors`): the ground grid, the desired path r_d(t)
(near-black, dashed) and the pinned runs' paths (each in its hue, thinner) are drawn once; the
driven path of c (the run's hue) grows on a trail layer, one segment per frame; each frame copies
the trail and draws the tricycle (body, steered front wheel, rear wheels), the error segment from c
to r_d(t), a dot where each pinned run's c is at that time, a stamp with the time and λ, and a
legend band at the bottom naming every colour (the pinned runs by what differs, "pinned: λ = 0.5").
Frames are drawn in a fixed palette ("P" mode), so the GIF needs no quantising and the MP4 gets
each frame as RGB through a pipe.
"""

from __future__ import annotations

import importlib.util
import io
import math
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from wmr_core import SimulationResult

from ..views.colors import DESIRED, ERROR, RUN_HUES
from .hints import media_hint
from .pins import ExportPin

__all__ = [
    "VideoSpec",
    "LegendEntry",
    "mp4_available",
    "frame_times",
    "legend_entries",
    "render_frames",
    "render_video",
    "encode_gif",
    "encode_mp4",
]

# Palette indices; the colours are the 3D view's (app/views/colors.py, app/scene/view.py).
_PALETTE = {
    "bg": (250, 250, 250),
    "grid": (225, 225, 225),
    "axis": (190, 190, 190),
    "desired": DESIRED,
    "actual": RUN_HUES[0],
    "body": (90, 95, 110),
    "wheel": (40, 40, 40),
    "error": ERROR,
    "text": (20, 20, 20),
    "band": (255, 255, 255),
    "frame": (200, 200, 200),
    **{f"pin{slot}": RUN_HUES[slot] for slot in range(1, len(RUN_HUES))},
}
_IDX = {name: i for i, name in enumerate(_PALETTE)}
_COLOR_IDX = {rgb: i for i, rgb in reversed(list(enumerate(_PALETTE.values())))}
_PALETTE_BYTES = [c for rgb in _PALETTE.values() for c in rgb] + [0] * (768 - 3 * len(_PALETTE))


@dataclass(frozen=True)
class VideoSpec:
    """Frame size [px] and rate [1/s]; ``fps=None``: 15 for GIF (size), 30 for MP4."""

    width: int = 640
    height: int = 480
    fps: float | None = None


@dataclass(frozen=True)
class LegendEntry:
    """One entry of the video's legend: its swatch's colour, whether it is dashed, and its text."""

    color: tuple[int, int, int]
    dashed: bool
    text: str


def _slot(pin: ExportPin) -> int:
    """A pinned run's hue slot, 1..4 (never the run on screen's 0)."""
    return (pin.slot - 1) % (len(RUN_HUES) - 1) + 1


def legend_entries(result: SimulationResult, pins: Sequence[ExportPin] = ()) -> tuple[LegendEntry, ...]:
    """What the video's legend says, in order: the desired path, this run's path (with its λ), the
    error segment, then each pinned run in its hue, as the 3D view's legend names them."""
    lam = result.scenario.controller.ideal_lambda()
    this = "this run" + (f", λ = {float(lam):g}" if lam is not None else "")
    out = [
        LegendEntry(DESIRED, True, "desired path r_d(t)"),
        LegendEntry(RUN_HUES[0], False, f"path of c(t): {this}"),
        LegendEntry(ERROR, False, "error e = r_d − c"),
    ]
    out += [LegendEntry(RUN_HUES[_slot(p)], False, f"pinned: {p.label}") for p in pins]
    return tuple(out)


def mp4_available() -> bool:
    """True when imageio-ffmpeg (the ``media`` extra, which ships an ffmpeg binary) is installed."""
    return importlib.util.find_spec("imageio_ffmpeg") is not None


def frame_times(t_end: float, fps: float) -> np.ndarray:
    """Frame times from 0 to the end of the run (the last frame shows the end)."""
    n = max(int(math.floor(t_end * fps)) + 1, 2)
    return np.minimum(np.arange(n) / fps, t_end)


class _View:
    """World [m] -> pixel map framing both paths with a margin in a ``width`` x ``height`` area
    ``top`` pixels below the frame's top (y up on screen)."""

    def __init__(self, xy: np.ndarray, width: int, height: int, margin: float, top: int = 0) -> None:
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        lo, hi = (xy.min(axis=0), xy.max(axis=0)) if len(xy) else (np.zeros(2), np.ones(2))
        lo, hi = lo - margin, hi + margin
        self.scale = min(width / max(hi[0] - lo[0], 1e-6), height / max(hi[1] - lo[1], 1e-6))
        self.cx, self.cy = (lo + hi) / 2
        self.w2, self.h2 = width / 2, top + height / 2

    def px(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points -> (..., 2) pixels."""
        out = np.empty(np.shape(xy), dtype=np.float64)
        out[..., 0] = self.w2 + (xy[..., 0] - self.cx) * self.scale
        out[..., 1] = self.h2 - (xy[..., 1] - self.cy) * self.scale
        return out


def _polyline(draw: ImageDraw.ImageDraw, pts: np.ndarray, fill: int, width: int) -> None:
    ok = np.all(np.isfinite(pts), axis=1)
    if ok.sum() >= 2:
        draw.line([tuple(p) for p in pts[ok]], fill=fill, width=width)


def _dashed(
    draw: ImageDraw.ImageDraw, pts: np.ndarray, fill: int, width: int, on: float = 12.0, off: float = 8.0
) -> None:
    """A dashed polyline through the pixels ``pts``: dashes of ``on`` px and gaps of ``off`` px along
    its length (a NaN point ends a piece), as the lab draws what is asked for."""
    pts = np.asarray(pts, dtype=np.float64)
    for piece in np.split(pts, np.flatnonzero(~np.all(np.isfinite(pts), axis=1))):
        piece = piece[np.all(np.isfinite(piece), axis=1)]
        if len(piece) < 2:
            continue
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(piece, axis=0).T))])
        for start in np.arange(0.0, s[-1], on + off):
            stop = min(start + on, float(s[-1]))
            inside = (s > start) & (s < stop)
            xs = np.concatenate(
                [[np.interp(start, s, piece[:, 0])], piece[inside, 0], [np.interp(stop, s, piece[:, 0])]]
            )
            ys = np.concatenate(
                [[np.interp(start, s, piece[:, 1])], piece[inside, 1], [np.interp(stop, s, piece[:, 1])]]
            )
            draw.line(list(zip(xs.tolist(), ys.tolist())), fill=fill, width=width)


def _layout_legend(
    entries: Sequence[LegendEntry], font: ImageFont.FreeTypeFont | ImageFont.ImageFont, width: int
) -> tuple[list[tuple[int, int, LegendEntry]], int]:
    """Where each legend entry goes in the band (x, row) and the band's height [px]: entries in rows,
    left to right, wrapped at the frame's width."""
    line = _text_height(font) + 8
    placed, x, row = [], 10, 0
    for entry in entries:
        w = _SWATCH + 6 + int(math.ceil(font.getlength(entry.text))) + 18
        if x > 10 and x + w > width - 6:
            x, row = 10, row + 1
        placed.append((x, row, entry))
        x += w
    return placed, (row + 1) * line + 8


_SWATCH = 28  # the length of a legend entry's line [px]


def _text_height(font: ImageFont.FreeTypeFont | ImageFont.ImageFont) -> int:
    box = font.getbbox("Ayλ|")
    return int(box[3] - box[1])


def _legend_band(
    img: Image.Image,
    placed: list[tuple[int, int, LegendEntry]],
    top: int,
    font: ImageFont.FreeTypeFont | ImageFont.ImageFont,
) -> None:
    """Draw the legend band from ``top`` to the bottom of ``img``."""
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, top, img.width, img.height], fill=_IDX["band"])
    draw.line([(0, top), (img.width, top)], fill=_IDX["frame"], width=1)
    line = _text_height(font) + 8
    for x, row, entry in placed:
        y = top + 6 + row * line + line // 2
        color = _COLOR_IDX[entry.color]
        pts = np.array([[x, y], [x + _SWATCH, y]], dtype=np.float64)
        if entry.dashed:
            _dashed(draw, pts, color, 4, on=8.0, off=5.0)
        else:
            draw.line([(x, y), (x + _SWATCH, y)], fill=color, width=4)
        draw.text((x + _SWATCH + 6, y), entry.text, fill=_IDX["text"], font=font, anchor="lm")


def _background(
    view: _View, desired: np.ndarray, spec: VideoSpec, pins: Sequence[np.ndarray] = (), slots: Sequence[int] = ()
) -> Image.Image:
    """Grid (0.5 m, axes through the origin), the pinned runs' paths and the desired path."""
    img = Image.new("P", (spec.width, spec.height), _IDX["bg"])
    img.putpalette(_PALETTE_BYTES)
    draw = ImageDraw.Draw(img)
    step = 0.5
    x0 = view.cx - view.w2 / view.scale
    y0 = view.cy - view.h2 / view.scale
    for k in range(int(math.floor(x0 / step)), int(math.ceil((x0 + 2 * view.w2 / view.scale) / step)) + 1):
        x = view.px(np.array([k * step, 0.0]))[0]
        draw.line([(x, 0), (x, spec.height)], fill=_IDX["axis" if k == 0 else "grid"], width=1)
    for k in range(int(math.floor(y0 / step)), int(math.ceil((y0 + 2 * view.h2 / view.scale) / step)) + 1):
        y = view.px(np.array([0.0, k * step]))[1]
        draw.line([(0, y), (spec.width, y)], fill=_IDX["axis" if k == 0 else "grid"], width=1)
    for xy, slot in zip(pins, slots):
        _polyline(draw, view.px(xy), _IDX[f"pin{slot}"], 2)
    _dashed(draw, view.px(desired), _IDX["desired"], 3)
    return img


def _rect(cx: float, cy: float, length: float, width: float, angle: float) -> np.ndarray:
    """Corners of a rectangle centred at (cx, cy), its length along ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    hl, hw = length / 2, width / 2
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return np.column_stack([cx + local[:, 0] * c - local[:, 1] * s, cy + local[:, 0] * s + local[:, 1] * c])


def _tricycle(draw: ImageDraw.ImageDraw, view: _View, q: np.ndarray, geometry: tuple[float, ...]) -> None:
    """Body, rear wheels and the steered front wheel of the pose q = (x, y, theta, alpha, ...)."""
    x, y, theta, alpha = (float(v) for v in q[:4])
    if not all(math.isfinite(v) for v in (x, y, theta, alpha)):
        return
    r_f, r_w, l_f, l_r, d = geometry
    c, s = math.cos(theta), math.sin(theta)

    def at(fx: float, fy: float) -> tuple[float, float]:
        return x + fx * c - fy * s, y + fx * s + fy * c

    body = _rect(*at((l_f - l_r) / 2, 0.0), l_f + l_r + 0.2, max(2 * d - 0.12, 0.1), theta)
    draw.polygon([tuple(p) for p in view.px(body)], fill=_IDX["body"])
    for side in (-1.0, 1.0):
        wheel = _rect(*at(-l_r, side * d), 2 * r_w, 0.05, theta)
        draw.polygon([tuple(p) for p in view.px(wheel)], fill=_IDX["wheel"])
    front = _rect(*at(l_f, 0.0), 2 * r_f, 0.05, theta + alpha)
    draw.polygon([tuple(p) for p in view.px(front)], fill=_IDX["wheel"])
    cx, cy = view.px(np.array([x, y]))
    draw.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], fill=_IDX["actual"])


def _font(size: int) -> tuple[ImageFont.FreeTypeFont | ImageFont.ImageFont, bool]:
    """A font for the stamp and whether it has the Greek λ (DejaVu Sans: the system's or matplotlib's)."""
    candidates = ["DejaVuSans.ttf"]
    spec = importlib.util.find_spec("matplotlib")
    if spec is not None and spec.origin:
        candidates.append(str(Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"))
    for name in candidates:
        try:
            return ImageFont.truetype(name, size), True
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size), False
    except (OSError, TypeError):  # Pillow without FreeType: the small bitmap font
        return ImageFont.load_default(), False


def render_frames(
    result: SimulationResult, spec: VideoSpec, fps: float, pins: Sequence[ExportPin] = ()
) -> Iterator[Image.Image]:
    """The animation's frames ("P" mode, the module's palette); each is a fresh image. ``pins``:
    the pinned runs drawn beside the run (their paths, where their c is at each frame's time) and
    named in the legend band (:func:`legend_entries`)."""
    t = np.asarray(result.t, dtype=np.float64)
    q = np.asarray(result.q, dtype=np.float64)
    r_d = np.asarray(result.r_d, dtype=np.float64)
    vehicle = result.scenario.vehicle
    geometry = (vehicle.r_f, vehicle.r_w, vehicle.l_f, vehicle.l_r, vehicle.d)
    margin = vehicle.l_f + vehicle.l_r + 0.3
    font, greek = _font(max(14, spec.height // 26))
    legend_font, _ = _font(max(11, spec.height // 32))
    entries = legend_entries(result, pins)
    if not greek:  # the bitmap font has no Greek letters
        entries = tuple(LegendEntry(e.color, e.dashed, e.text.replace("λ", "lambda")) for e in entries)
    placed, band = _layout_legend(entries, legend_font, spec.width)
    stamp = _text_height(font) + 16
    top = spec.height - band
    pin_t = [np.asarray(p.result.t, dtype=np.float64) for p in pins]
    pin_xy = [np.asarray(p.result.q, dtype=np.float64)[:, :2] for p in pins]
    slots = [_slot(p) for p in pins]
    # the paths fill the frame between the stamp and the legend band
    view = _View(np.concatenate([q[:, :2], r_d, *pin_xy]), spec.width, max(top - stamp, 32), margin, stamp)
    trail = _background(view, r_d, spec, pin_xy, slots)
    _legend_band(trail, placed, top, legend_font)
    trail_draw = ImageDraw.Draw(trail)
    actual_px = view.px(q[:, :2])
    lam = result.scenario.controller.ideal_lambda()
    lam_text = f"   {'λ' if greek else 'lambda'} = {lam:g} 1/s" if lam is not None else ""
    t_end = float(t[-1]) if len(t) else 0.0
    last = 0
    for tf in frame_times(t_end, fps):
        i = int(np.clip(np.searchsorted(t, tf), 0, len(t) - 1))
        if i > last:  # the driven path grows on the trail layer: one segment per frame
            _polyline(trail_draw, actual_px[last : i + 1], _IDX["actual"], 3)
            last = i
        frame = trail.copy()
        draw = ImageDraw.Draw(frame)
        if np.all(np.isfinite(r_d[i])) and np.all(np.isfinite(q[i, :2])):
            a, b = view.px(q[i, :2]), view.px(r_d[i])
            draw.line([tuple(a), tuple(b)], fill=_IDX["error"], width=2)
            draw.ellipse([b[0] - 4, b[1] - 4, b[0] + 4, b[1] + 4], fill=_IDX["desired"])
        _tricycle(draw, view, q[i], geometry)
        for pt, xy, slot in zip(pin_t, pin_xy, slots):  # where each pinned run's c is now, over the robot
            j = int(np.clip(np.searchsorted(pt, tf), 0, len(pt) - 1))
            if np.all(np.isfinite(xy[j])):
                c = view.px(xy[j])
                # ringed, so that the dot shows on its own path
                draw.ellipse([c[0] - 6, c[1] - 6, c[0] + 6, c[1] + 6], fill=_IDX[f"pin{slot}"], outline=_IDX["text"])
        draw.rectangle([0, top, spec.width, spec.height], fill=_IDX["band"])  # the robot passes under it
        _legend_band(frame, placed, top, legend_font)
        draw.text((10, 8), f"t = {tf:5.2f} s{lam_text}", fill=_IDX["text"], font=font)
        yield frame


def encode_gif(frames: Iterator[Image.Image], fps: float) -> bytes:
    """An endlessly looping GIF of the frames (palette images: no quantising)."""
    images = list(frames)
    buffer = io.BytesIO()
    duration = int(round(1000.0 / fps))
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    return buffer.getvalue()


def encode_mp4(frames: Iterator[Image.Image], spec: VideoSpec, fps: float) -> bytes:
    """H.264 MP4 (yuv420p, plays in browsers and slides) through imageio-ffmpeg's ffmpeg binary.

    Raises
    ------
    ValueError
        imageio-ffmpeg is not installed, or ffmpeg failed (its last line of output is given).
    """
    if not mp4_available():
        raise ValueError(f"MP4 needs imageio-ffmpeg: {media_hint()}")
    import tempfile

    import imageio_ffmpeg  # type: ignore[import-untyped]  # ships no type information

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    with tempfile.TemporaryDirectory() as tmp:
        out = f"{tmp}/run.mp4"
        cmd = [
            exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
            "-s", f"{spec.width}x{spec.height}", "-r", f"{fps:g}", "-i", "-",
            "-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p", "-movflags", "+faststart", out,
        ]  # fmt: skip
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        assert proc.stdin is not None
        try:
            for frame in frames:
                proc.stdin.write(frame.convert("RGB").tobytes())
        finally:
            proc.stdin.close()
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            proc.wait()
        if proc.returncode != 0:
            lines = err.strip().splitlines()
            raise ValueError(f"ffmpeg failed: {lines[-1] if lines else proc.returncode}")
        with open(out, "rb") as f:
            return f.read()


def render_video(
    result: SimulationResult, fmt: str = "gif", spec: VideoSpec | None = None, *, pins: Sequence[ExportPin] = ()
) -> bytes:
    """The run's animation as ``fmt`` (``"gif"`` or ``"mp4"``) bytes, the pinned runs ``pins`` beside it.

    Raises
    ------
    ValueError
        An unknown format, a frame size outside 64..4096 px, or MP4 without imageio-ffmpeg.
    """
    spec = spec or VideoSpec()
    if fmt not in ("gif", "mp4"):
        raise ValueError(f"video format must be gif or mp4, got {fmt!r}")
    for name, value in (("width", spec.width), ("height", spec.height)):
        if not 64 <= value <= 4096 or value % 2:
            raise ValueError(f"video.{name}: must be an even number of pixels in 64..4096, got {value}")
    fps = spec.fps if spec.fps is not None else (15.0 if fmt == "gif" else 30.0)
    if not 1.0 <= fps <= 60.0:
        raise ValueError(f"video.fps: must be in 1..60 frames per second, got {fps:g}")
    frames = render_frames(result, spec, fps, pins)
    return encode_gif(frames, fps) if fmt == "gif" else encode_mp4(frames, spec, fps)
