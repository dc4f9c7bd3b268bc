"""Where one tab's camera looks: pure framing math, and a per-client director that applies it.

The paper's problem is planar (docs/physics.md §1: the mass centre c moves on the ground plane,
z up), so the camera frames a box on the ground. :func:`frame_box` places a pinhole camera with
the viewport's aspect and vertical field of view so that every corner of the box (and the height
of the tricycle above it) falls inside the image with a margin: the oblique "3D" view looks from
the south (-y) down at :data:`ELEVATION`, the "Plan view" straight down (errors at true scale).

:class:`CameraDirector` owns one client's camera: it frames each run whose extent changes
markedly (:func:`needs_reframe`), frames again on "Frame path", reframes when the canvas changes
size while nobody has moved the camera (the docked panels land after the page connects), and in
"Follow robot" mode follows the tricycle during playback at most :data:`FOLLOW_HZ` times a second
(each move is one small camera message).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..views.columns import column_bounds, finite_rows

__all__ = [
    "ELEVATION",
    "FOLLOW_HZ",
    "FOLLOW_DISTANCE",
    "PHONE_VISIBLE_TOP",
    "Box",
    "CameraPose",
    "frame_box",
    "into_top",
    "follow_pose",
    "needs_reframe",
    "project",
    "CameraDirector",
]

#: Elevation of the oblique view above the ground plane [rad] (looking down at 50°).
ELEVATION = math.radians(50.0)
#: Most camera moves per second in Follow robot mode.
FOLLOW_HZ = 30.0
#: Distance of the camera from the robot in Follow robot mode [m]: the 0.9 m tricycle then spans
#: about a fifth of a 1080 px high view.
FOLLOW_DISTANCE = 3.2
#: Most ground points a :class:`Box` keeps for framing.
FRAME_POINTS = 240
#: The tricycle's reach around c [m] (its rear axle is l_r + 0.1 behind c, its nose ahead).
VEHICLE_PAD = 0.5
#: On a phone, the part of the canvas above the controls' bottom sheet (the sheet is at most 58 %
#: of the screen high: app/tab/layout.py PHONE_CSS).
PHONE_VISIBLE_TOP = 0.42
#: After a move of ours, camera messages are not taken as the user's for this long [s].
SETTLE_S = 1.5
#: Headroom above the ground that must stay in view [m] (the tricycle's height).
HEADROOM = 0.35


@dataclass(frozen=True)
class Box:
    """An axis-aligned box on the ground [m]; ``points`` (optional, at most :data:`FRAME_POINTS`)
    are the ground points it was made around, which :func:`frame_box` frames instead of the
    box's corners when given (a circle's box corners lie well outside the circle)."""

    xmin: float
    xmax: float
    ymin: float
    ymax: float
    points: np.ndarray | None = field(default=None, compare=False, repr=False)

    @classmethod
    def around(cls, points: np.ndarray) -> Box:
        """The box of the finite points ``(N, >=2)`` (a 1 m box at the origin when there are none)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])[:, :2]
        p = p[finite_rows(p)]
        if len(p) == 0:
            return cls(-0.5, 0.5, -0.5, 0.5)
        lo, hi = column_bounds(p)
        if len(p) > FRAME_POINTS:
            p = p[np.linspace(0, len(p) - 1, FRAME_POINTS).astype(np.intp)]
        return cls(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), p)

    @property
    def center(self) -> tuple[float, float]:
        return ((self.xmin + self.xmax) / 2, (self.ymin + self.ymax) / 2)

    @property
    def size(self) -> float:
        """The longer side [m]."""
        return max(self.xmax - self.xmin, self.ymax - self.ymin)

    def grown(self, d: float) -> Box:
        """The box grown by ``d`` on every side (its points are kept)."""
        return Box(self.xmin - d, self.xmax + d, self.ymin - d, self.ymax + d, self.points)

    def padded(self, minimum: float) -> Box:
        """The box grown about its centre to at least ``minimum`` on each side."""
        cx, cy = self.center
        hx = max(self.xmax - self.xmin, minimum) / 2
        hy = max(self.ymax - self.ymin, minimum) / 2
        return Box(cx - hx, cx + hx, cy - hy, cy + hy, self.points)


@dataclass(frozen=True)
class CameraPose:
    """A camera: its position, the point it looks at and its up direction (world frame)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


def _basis(pose: CameraPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) unit vectors of ``pose``."""
    f = np.subtract(pose.look_at, pose.position).astype(np.float64)
    f /= np.linalg.norm(f)
    up = np.asarray(pose.up, dtype=np.float64)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:  # looking along up (plan view): +x is right
        r = np.array([1.0, 0.0, 0.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return r, u, f


def project(pose: CameraPose, points: np.ndarray, aspect: float, fov_y: float) -> np.ndarray:
    """Normalised image coordinates ``(N, 2)`` of world points: x right, y up, each in [-1, 1] when
    the point is inside the image (a pinhole camera of vertical field of view ``fov_y`` [rad])."""
    r, u, f = _basis(pose)
    d = np.asarray(points, dtype=np.float64) - np.asarray(pose.position)
    depth = d @ f
    t = math.tan(fov_y / 2)
    return np.column_stack(((d @ r) / (depth * t * aspect), (d @ u) / (depth * t)))


def _corners(box: Box, headroom: float, reach: float = 0.0) -> np.ndarray:
    """What must be in view: the box's corners, or (when it has them) its points, each with the
    tricycle's ``reach`` around it, on the ground and at ``headroom``."""
    if box.points is None or len(box.points) == 0:
        xs, ys, zs = (box.xmin, box.xmax), (box.ymin, box.ymax), (0.0, headroom)
        return np.array([(x, y, z) for x in xs for y in ys for z in zs])
    p = np.asarray(box.points, dtype=np.float64)[:, :2]
    offsets = np.array([(reach, 0.0), (-reach, 0.0), (0.0, reach), (0.0, -reach)])
    ground = (p[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    return np.concatenate(
        [np.column_stack([ground, np.zeros(len(ground))]), np.column_stack([ground, np.full(len(ground), headroom)])]
    )


def frame_box(
    box: Box,
    aspect: float,
    fov_y: float,
    *,
    plan: bool = False,
    margin: float = 1.12,
    minimum: float = 1.5,
    headroom: float = HEADROOM,
    vehicle: float = VEHICLE_PAD,
    visible: float = 1.0,
) -> CameraPose:
    """The camera that shows all of ``box`` (each side at least ``minimum`` m) in a viewport of
    ``aspect`` = width / height, with ``margin`` (>1) around it, grown by ``vehicle`` [m] so the
    tricycle at either end of the path is in view too. ``visible`` is the fraction of the canvas's
    height, from its top, that is not covered (a phone's bottom sheet covers the rest): the box is
    framed into that part (:func:`into_top`).

    The camera looks from the south (or, when that frames the box markedly larger, from the west:
    :func:`_views`). For each corner p at offset (x_r, y_u, z_f) from the box's centre in the camera's (right, up,
    forward) frame, the camera at distance D from the centre sees it inside the image when
    |x_r| <= (D + z_f)·tan(fov_y/2)·aspect/margin and |y_u| <= (D + z_f)·tan(fov_y/2)/margin: the
    smallest D meeting all corners is the answer (exact for a pinhole camera).
    """
    if not (aspect > 0 and math.isfinite(aspect)):
        aspect = 16 / 9
    if not (0 < fov_y < math.pi):
        fov_y = math.radians(50.0)
    visible = min(max(float(visible), 0.2), 1.0) if math.isfinite(visible) else 1.0
    if visible < 1.0:  # frame for the uncovered part, then aim so that it lands there
        # Pitching spreads what lands high in the image sideways: widen the margin until the
        # pitched view holds every point again (a few rounds).
        what = _corners(box.grown(vehicle), headroom) if box.points is None else _corners(box, headroom, vehicle)
        m = margin
        for _ in range(6):
            pose = frame_box(
                box,
                aspect / visible,
                2 * math.atan(visible * math.tan(fov_y / 2)),
                plan=plan,
                margin=m,
                minimum=minimum,
                headroom=headroom,
                vehicle=vehicle,
            )
            pose = into_top(pose, visible, fov_y)
            spread = float(np.abs(project(pose, what, aspect, fov_y)[:, 0]).max())
            if spread <= 1.0 / margin * 1.02:
                break
            m *= spread * margin
        return pose
    framed = box.grown(vehicle).padded(minimum)
    cx, cy = framed.center
    centre = np.array([cx, cy, 0.0])
    rel = (_corners(framed, headroom) if box.points is None else _corners(box, headroom, vehicle)) - centre
    t = math.tan(fov_y / 2)
    best: tuple[float, np.ndarray, tuple[float, float, float]] | None = None
    for direction, up in _views(plan):
        px, py, pz = (float(v) for v in centre + direction)
        r, u, f = _basis(CameraPose((px, py, pz), (cx, cy, 0.0), up))
        need = np.maximum(
            np.abs(rel @ r) * margin / (t * aspect) - rel @ f,
            np.abs(rel @ u) * margin / t - rel @ f,
        )
        dist = float(max(need.max(), 0.5))
        # The first view (from the south, north up) unless another is markedly closer: a long path
        # runs along the canvas's long side (a 20 m line in a portrait canvas runs up the screen).
        if best is None or dist < 0.85 * best[0]:
            best = (dist, direction, up)
    assert best is not None
    dist, direction, up = best
    pos = centre + dist * direction
    return CameraPose((float(pos[0]), float(pos[1]), float(pos[2])), (cx, cy, 0.0), up)


def into_top(pose: CameraPose, visible: float, fov_y: float) -> CameraPose:
    """``pose`` aimed so that what it shows in the middle of the image appears in the middle of
    the canvas's top ``visible`` fraction instead: the point it looked at then lies at
    v_c = 1 − visible (image coordinates, up positive). A camera looking down obliquely pitches
    down by δ = atan(v_c·tan(fov_y/2)) about its right axis, its look-at moved to where the new
    axis meets the ground; a camera looking straight down (plan view) slides by
    v_c·height·tan(fov_y/2) against its screen-up direction instead (it cannot pitch past vertical)."""
    v_c = 1.0 - visible
    if v_c <= 0:
        return pose
    t = math.tan(fov_y / 2)
    r, u, f = _basis(pose)
    pos = np.asarray(pose.position, dtype=np.float64)
    look = np.asarray(pose.look_at, dtype=np.float64)
    if f[2] < -0.999:  # straight down
        d = v_c * float(pos[2] - look[2]) * t
        shift = d * u
        p2, l2 = pos - shift, look - shift
    else:
        delta = math.atan(v_c * t)
        f2 = math.cos(delta) * f - math.sin(delta) * u
        if f2[2] >= -1e-6:
            return pose
        p2 = pos
        l2 = pos + (-pos[2] / f2[2]) * f2
    return CameraPose((float(p2[0]), float(p2[1]), float(p2[2])), (float(l2[0]), float(l2[1]), float(l2[2])), pose.up)


def _views(plan: bool) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """(direction from the framed centre to the camera, up) of the views :func:`frame_box` tries:
    from the south, then from the west (oblique, at :data:`ELEVATION`); in plan view north up,
    then east up."""
    if plan:
        down = np.array([0.0, 0.0, 1.0])
        return [(down, (0.0, 1.0, 0.0)), (down, (1.0, 0.0, 0.0))]
    ce, se = math.cos(ELEVATION), math.sin(ELEVATION)
    return [(np.array([0.0, -ce, se]), (0.0, 0.0, 1.0)), (np.array([-ce, 0.0, se]), (0.0, 0.0, 1.0))]


def follow_pose(x: float, y: float, *, plan: bool = False, distance: float = FOLLOW_DISTANCE) -> CameraPose:
    """A camera that keeps the robot at (x, y) in the middle of the view at ``distance``: from the
    south at :data:`ELEVATION` (or straight down in plan view). It translates with the robot and
    never turns, so a projected room is not made seasick."""
    if plan:
        return CameraPose((x, y, distance * 1.3), (x, y, 0.0), (0.0, 1.0, 0.0))
    return CameraPose(
        (x, y - distance * math.cos(ELEVATION), distance * math.sin(ELEVATION)), (x, y, 0.0), (0.0, 0.0, 1.0)
    )


def needs_reframe(framed: Box | None, new: Box, *, grow: float = 0.08, shrink: float = 0.45) -> bool:
    """Whether a run's box ``new`` differs markedly from the box last framed: it leaves the framed
    box by more than ``grow`` of its size, or it fills less than ``shrink`` of its size."""
    if framed is None:
        return True
    s = max(framed.size, 1e-9)
    pad = grow * s
    outside = (
        new.xmin < framed.xmin - pad
        or new.xmax > framed.xmax + pad
        or new.ymin < framed.ymin - pad
        or new.ymax > framed.ymax + pad
    )
    return outside or new.size < shrink * s


class _Camera(Protocol):
    """What the director uses of ``viser.CameraHandle``."""

    position: np.ndarray
    look_at: np.ndarray
    up_direction: np.ndarray

    @property
    def fov(self) -> float: ...

    @property
    def image_width(self) -> int: ...

    @property
    def image_height(self) -> int: ...

    @property
    def update_timestamp(self) -> float: ...


class CameraDirector:
    """One tab's camera: frame runs, "Frame path", "Plan view", "Follow robot"."""

    def __init__(self, camera: _Camera, visible_top: Callable[[], float] | None = None) -> None:
        self.camera = camera
        #: The fraction of the canvas's height, from its top, not covered by panels (a phone's
        #: bottom sheet covers the rest); the session sets it from its layout.
        self.visible_top: Callable[[], float] = visible_top or (lambda: 1.0)
        self._set_visible = 1.0
        self.plan = False
        self.follow = False
        self.framed: Box | None = None  # the box last framed
        self.box: Box | None = None  # the run on screen's box
        self._lock = threading.Lock()
        self._set_pose: CameraPose | None = None  # what we set last (to tell whether the user moved it)
        self._set_size: tuple[int, int] | None = None
        self._last_follow = 0.0
        self._set_at = -math.inf  # when we last moved the camera (time.monotonic)
        self.moves = 0  # camera moves sent
        self.frames = 0  # framings (a run, Frame path, Plan view): a presenter's followers frame with it

    # -- reading the client's camera ---------------------------------------------------
    def _viewport(self) -> tuple[float, float, tuple[int, int]]:
        cam = self.camera
        try:
            w, h = int(cam.image_width), int(cam.image_height)
            fov = float(cam.fov)
        except (AssertionError, AttributeError, TypeError, ValueError):  # no camera message yet
            w, h, fov = 1600, 900, math.radians(50.0)
        if w <= 0 or h <= 0:
            w, h = 1600, 900
        return w / h, fov, (w, h)

    def _apply(self, pose: CameraPose, size: tuple[int, int] | None = None) -> None:
        cam = self.camera
        cam.up_direction = np.asarray(pose.up)
        cam.position = np.asarray(pose.position)
        cam.look_at = np.asarray(pose.look_at)  # after the position: viser keeps the offset otherwise
        self._set_pose = pose
        self._set_at = time.monotonic()
        if size is not None:
            self._set_size = size
        self.moves += 1

    def _user_moved(self) -> bool:
        """Whether the camera is no longer where we put it (the user orbited or zoomed). Within
        :data:`SETTLE_S` of our own move it is not: a camera message the client sent before our
        move reached it still carries its old position."""
        pose = self._set_pose
        if pose is None or time.monotonic() - self._set_at < SETTLE_S:
            return False
        try:
            pos, look = np.asarray(self.camera.position), np.asarray(self.camera.look_at)
        except (AssertionError, AttributeError):
            return False
        scale = max(float(np.linalg.norm(np.subtract(pose.position, pose.look_at))), 1e-6)
        return bool(
            np.linalg.norm(pos - pose.position) > 0.02 * scale or np.linalg.norm(look - pose.look_at) > 0.02 * scale
        )

    # -- framing ------------------------------------------------------------------------
    def frame(self, box: Box | None = None) -> CameraPose:
        """Frame ``box`` (default: the run on screen) now, for the viewport's current aspect."""
        with self._lock:
            if box is not None:
                self.box = box
            target = self.box or Box(-1.0, 1.0, -1.0, 1.0)
            aspect, fov, size = self._viewport()
            visible = self._visible()
            pose = frame_box(target, aspect, fov, plan=self.plan, visible=visible)
            self._set_visible = visible
            self.framed = target
            self._apply(pose, size)
            self.frames += 1
            return pose

    def show_run(self, box: Box) -> bool:
        """A run was published: frame it when its extent differs markedly from what is framed
        (not in Follow robot mode, which keeps the robot in view). Returns whether it reframed."""
        self.box = box
        if self.follow or not needs_reframe(self.framed, box):
            return False
        self.frame(box)
        return True

    def viewport_changed(self) -> bool:
        """The client sent a camera message: when the canvas changed size and nobody moved the
        camera since we set it, frame again for the new aspect. Returns whether it reframed."""
        aspect, fov, size = self._viewport()
        same = size == self._set_size and abs(self._visible() - self._set_visible) < 0.02
        if self.follow or self._set_size is None or same or self.box is None:
            return False
        if self._user_moved():
            self._set_size = size  # the user's view wins; remember the size
            return False
        self.frame()
        return True

    def _visible(self) -> float:
        try:
            v = float(self.visible_top())
        except Exception:  # noqa: BLE001 - a layout not built yet: the whole canvas
            return 1.0
        return v if 0.2 <= v <= 1.0 else 1.0

    def set_follow(self, on: bool) -> None:
        self.follow = bool(on)
        if not self.follow:
            self.frame()

    def robot_at(self, x: float, y: float, *, force: bool = False) -> bool:
        """A playback frame drew the robot at (x, y): in Follow robot mode move the camera, at most
        :data:`FOLLOW_HZ` times a second. Returns whether the camera moved."""
        if not self.follow or not (math.isfinite(x) and math.isfinite(y)):
            return False
        now = time.monotonic()
        if not force and now - self._last_follow < 1.0 / FOLLOW_HZ:
            return False
        with self._lock:
            self._last_follow = now
            _, fov, _ = self._viewport()
            self._apply(into_top(follow_pose(x, y, plan=self.plan), self._visible(), fov))
        return True
