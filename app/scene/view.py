"""The 3D scene of one client: ground grid, tricycle, desired and actual paths, ghost, markers,
pinned runs, playback aids, spline waypoint gizmos.

World frame: x, y on the ground (the paper's plane, docs/physics.md §1), z up. The tricycle node
sits at the frame centre c with yaw θ; the steering node turns by α; every wheel node spins by
its φ about its axle (a spoke makes the spin visible). Geometry is rebuilt only when the vehicle's
dimensions change; a run updates a few line nodes and labels; a playback frame updates a handful
of poses, the error segment c(t)→r_d(t), and (a few times a second) its label and the trail.

Colours follow :mod:`app.views.colors`: what is asked for (r_d(t), the reference pose) is
:data:`~app.views.colors.DESIRED` and dashed, the run on screen is ``RUN_HUES[0]``, each pinned run its
own hue. The desired path is drawn wide and low, the actual one thin on top, so where they
coincide both stay visible (the dashes show on both sides of the actual line).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, TypeVar

import numpy as np
import viser

from wmr_core import VehicleParams
from wmr_core.contact import WHEELS

if TYPE_CHECKING:
    from wmr_core import SimulationResult

from ..views import colors
from ..views.charts import FORCE_SIGNS
from ..views.columns import column_bounds, finite_rows
from ..views.run import PathData, PlaybackTrack, SlipMarkers, StopMark
from .overlay import PathLayer, PinnedRun, pin_paths

H = TypeVar("H", bound=viser.SceneNodeHandle)

__all__ = [
    "DESIRED_RGB",
    "ACTUAL_RGB",
    "GHOST_RGB",
    "BODY_RGB",
    "FRONT_WHEEL_RGB",
    "ERROR_RGB",
    "STOP_RGB",
    "STOP_Z",
    "SceneView",
    "dash_segments",
    "payload_side",
    "quat_z",
    "tricycle_poses",
    "TRAIL_POINTS",
    "light_scene",
]

DESIRED_RGB = colors.DESIRED  # the desired path r_d(t), dashed
ACTUAL_RGB = colors.RUN_HUES[0]  # the path of c actually driven (the run on screen)
GHOST_RGB = colors.DESIRED  # the reference pose: the desired colour, translucent
BODY_RGB = (90, 95, 110)  # the tricycle's frame (slate: no path or gizmo uses it)
FRONT_WHEEL_RGB = (245, 159, 0)  # amber: the steered, driven front wheel
TYRE_RGB = (72, 72, 76)  # rear tyres and axle: dark, yet apart from the near-black desired colour
AXIS_RGB = (70, 70, 70)  # the frame's axis ahead of the front wheel (α is measured from it)
NOSE_RGB = (250, 250, 250)  # the heading arrow on the frame
PAYLOAD_RGB = (196, 160, 110)  # the payload's crate
ERROR_RGB = colors.ERROR  # the error segments c -> r_d (start error, playback)
STOP_RGB = (201, 42, 42)  # where a run that ended early stopped
STOP_Z = 0.5  # its marker's height [m]: above the tricycle standing there
#: The actual path's node is lifted this far [m] above the data's own z (desired 0.004, actual
#: 0.012), so the depth test never lets the wide desired line cover the thin actual one.
ACTUAL_LIFT = 0.012
#: Force arrows: the drive torque τ_f (along the front wheel's heading) and the steering torque
#: τ_α (a sideways push ahead of the steering axis), each at most this long [m] at the run's peak.
FORCE_ARROW_M = 0.6
TAU_F_RGB = colors.TAU_F
TAU_ALPHA_RGB = colors.TAU_ALPHA
#: The ground's forces on the wheels (the contact forces of the multipliers, docs/physics.md §2
#: "Signs of the multipliers"), each arrow at most :data:`FORCE_ARROW_M` at the run's peak force.
CONTACT_RGB = colors.CONTACT  # plum: no path's, gizmo's or torque's hue, apart from the frame
#: Arrow node -> (its parent frame, the columns of the signed forces it draws (along x, along y)).
CONTACT_ARROWS = {
    "/tricycle/steer/f_front": (0, 1),  # traction −λ1 along e_w, lateral λ2 along e_wn
    "/tricycle/f_rear_right": (2, None),  # rolling −λ3 along e_t
    "/tricycle/f_rear_left": (3, None),  # rolling −λ4 along e_t
    "/tricycle/f_rear_lateral": (None, 4),  # the axle's lateral −λ5 along e_n
}
#: Most points of the playback trail, drawn in chunks of :data:`TRAIL_CHUNK` points: a frame that
#: gains a point resends only the chunk it grows (at most TRAIL_CHUNK segments).
TRAIL_POINTS = 200
TRAIL_CHUNK = 20
#: Dashes across the framed extent of the desired path.
DASHES_PER_EXTENT = 36
#: Payload density for its drawn size [kg/m³] (water: 10 kg is a 0.22 m crate).
PAYLOAD_DENSITY = 1000.0
#: The sky light of :func:`light_scene`: white from above, this grey from below, this strong. With
#: viser's sun it lights the frame's top about as the default environment map did (slate
#: (150, 156, 180) on screen with the map, (156, 162, 180) with this light).
SKY_GROUND_RGB = (100, 100, 100)
SKY_INTENSITY = 5.0


def light_scene(scene: viser.SceneApi) -> viser.HemisphereLightHandle:
    """Light a tab's scene with viser's sun without shadows and a sky light, instead of viser's
    default environment map and sun casting shadows in three cascades.

    Without a GPU (software WebGL: a laptop whose browser has no hardware acceleration, the test
    browser's SwiftShader) the default costs the page one task of seconds, the first frame drawn
    with the map (prefiltering it, and the shaders that sample it), and then about twice the cost
    of every frame (three shadow passes, the map's lookups) and more shader programs to compile
    (docs/performance-history.md, "The browser tests"). The lab's shapes are matte
    blocks over a flat grid; the shadow under the tricycle is all that is lost."""
    scene.configure_environment_map(None)
    scene.configure_default_lights(True, cast_shadow=False)
    return scene.add_light_hemisphere(
        "/lights/sky",
        sky_color=(255, 255, 255),
        ground_color=SKY_GROUND_RGB,
        intensity=SKY_INTENSITY,
        position=(0.0, 0.0, 1.0),  # the sky is up (+z); at the origin the light would come from nowhere
    )


def dash_segments(segments: np.ndarray, dash: float, most: int = 600) -> np.ndarray:
    """Dashes of ``dash`` metres (gaps as long) along the polyline of contiguous ``(K, 2, 3)``
    segments: the line is resampled at a quarter dash (its own vertices kept) and every other
    dash is dropped. At most ``most`` dashes (longer dashes on a long path)."""
    segs = np.asarray(segments, dtype=np.float64)
    if len(segs) == 0 or not dash > 0:
        return np.asarray(segments, dtype=np.float32)
    if len(segs) > 1 and not np.allclose(segs[1:, 0], segs[:-1, 1]):  # not one polyline: every other segment
        return np.ascontiguousarray(segs[::2], dtype=np.float32)
    pts = np.concatenate([segs[:, 0], segs[-1:, 1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1))])
    total = float(s[-1])
    if total <= 0 or not math.isfinite(total):
        return np.asarray(segments, dtype=np.float32)
    dash = max(dash, total / (2 * most))
    grid = np.union1d(np.arange(0.0, total, dash / 4), np.r_[s, total])
    p = np.column_stack([np.interp(grid, s, pts[:, k]) for k in range(3)])
    mid = (grid[:-1] + grid[1:]) / 2
    dash_id = np.floor(mid / dash).astype(np.int64)
    keep = (dash_id % 2) == 0
    # A path that passes again where it has been (a circle's second lap) would fill the gaps with
    # dashes of another phase and look solid: a piece over ground an earlier dash or gap covered
    # is dropped (cells of a third of a dash).
    centre = (p[:-1, :2] + p[1:, :2]) / 2
    cells = np.floor(centre / (dash / 3)).astype(np.int64)
    seen: dict[tuple[int, int], int] = {}
    for i, (cx, cy) in enumerate(cells.tolist()):
        first = seen.setdefault((cx, cy), int(dash_id[i]))
        if first != dash_id[i] and abs(first - int(dash_id[i])) > 1:
            keep[i] = False
    out = np.stack([p[:-1], p[1:]], axis=1)[keep]
    return np.ascontiguousarray(out if len(out) else segs[:1], dtype=np.float32)


def payload_side(mass: float) -> float:
    """Edge of the payload's crate [m]: a cube of :data:`PAYLOAD_DENSITY` (0 for no payload)."""
    return (mass / PAYLOAD_DENSITY) ** (1 / 3) if mass > 0 and math.isfinite(mass) else 0.0


def quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def quat_y(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0])


_Q_AXLE = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])  # cylinder z -> -y


def tricycle_poses(q_row: np.ndarray) -> dict[str, tuple[np.ndarray | None, np.ndarray]]:
    """Node name -> (position or None, wxyz) for one sample q = (x, y, theta, alpha, phi_f, phi_r, phi_l)."""
    x, y, theta, alpha, phi_f, phi_r, phi_l = (float(v) for v in q_row[:7])
    return {
        "/tricycle": (np.array([x, y, 0.0]), quat_z(theta)),
        "/tricycle/steer": (None, quat_z(alpha)),
        "/tricycle/steer/wheel": (None, quat_y(phi_f)),
        "/tricycle/rear_right": (None, quat_y(phi_r)),
        "/tricycle/rear_left": (None, quat_y(phi_l)),
    }


def _report_drag(i: int, on_moved: Callable[[int, float, float], None], event: viser.TransformControlsEvent) -> None:
    pos = event.target.position
    on_moved(i, float(pos[0]), float(pos[1]))


def _geometry_key(vehicle: VehicleParams) -> tuple[float, ...]:
    return (vehicle.r_f, vehicle.r_w, vehicle.l_f, vehicle.l_r, vehicle.d)


def spread_indices(n: int, k: int) -> np.ndarray:
    """``k`` sample indices spread evenly over ``n > k`` samples, first and last included, increasing:
    ``np.unique`` of the floored ``linspace`` without its sort (floored steps of more than 1 never repeat)."""
    return np.linspace(0, n - 1, k).astype(np.intp)


class SceneView:
    """Owns every scene node of one client (all under ``client.scene``), or of a shared scene
    drawn under ``root`` (a presenter's scene in ``server.scene`` under ``"/presenter"``).

    ``self.nodes`` is keyed by the node's name *relative* to ``root`` (``"/tricycle"``), so the
    same code drives a tab's own scene and a shared one; the scene name is ``root + name``.
    """

    def __init__(self, scene: viser.SceneApi, root: str = "") -> None:
        self.scene = scene
        self._desired_drawn: tuple[np.ndarray, float] | None = None  # r_d's segments and dash, as last sent
        self.root = root.rstrip("/")
        if self.root and not self.root.startswith("/"):
            raise ValueError(f"root: a scene node name starting with '/', got {root!r}")
        self.nodes: dict[str, viser.SceneNodeHandle] = {}
        self._root_node: viser.FrameHandle | None = None
        self._root_visible = True
        if self.root:
            self._root_node = scene.add_frame(self.root, show_axes=False)
        self._geometry: tuple[float, ...] | None = None
        self._lift_shown: tuple[bool, ...] = (False, False, False)  # the wheels drawn lifted (show_lift)
        self.waypoint_handles: list[viser.TransformControlsHandle] = []
        # A tab's (or a whole server's) lighting; a shared tree under a root uses the tab's. Not in
        # self.nodes: hiding this tree while a tab follows a presenter leaves the light on.
        self.light = None if self.root else light_scene(scene)
        self._add(
            "/grid",
            scene.add_grid(
                self._n("/grid"),
                width=120.0,
                height=120.0,
                cell_size=0.5,
                section_size=2.0,
                position=(0.0, 0.0, -0.002),
            ),
        )
        seg = np.zeros((1, 2, 3), dtype=np.float32)
        self.desired = self._add(
            "/paths/desired",
            scene.add_line_segments(
                self._n("/paths/desired"), seg, DESIRED_RGB, thickness=7.0, thickness_units="screen"
            ),
        )
        self.actual = self._add(
            "/paths/actual",
            scene.add_line_segments(
                self._n("/paths/actual"),
                seg,
                ACTUAL_RGB,
                thickness=3.5,
                thickness_units="screen",
                position=(0.0, 0.0, ACTUAL_LIFT),
            ),
        )
        self.desired_point = self._add(
            "/markers/desired", scene.add_icosphere(self._n("/markers/desired"), radius=0.06, color=DESIRED_RGB)
        )
        self.actual_point = self._add(
            "/markers/actual", scene.add_icosphere(self._n("/markers/actual"), radius=0.06, color=ACTUAL_RGB)
        )
        # Where the wheels slide: one point cloud, at most MAX_SLIP_MARKERS points, hidden when none.
        self.slips = self._add(
            "/slips",
            scene.add_point_cloud(
                self._n("/slips"),
                np.zeros((1, 3), np.float32),
                (0, 0, 0),
                point_size=0.05,
                point_shape="circle",
                visible=False,
            ),
        )
        self.pose_nodes: dict[str, viser.SceneNodeHandle] = {}
        # Pinned runs (app/scene/overlay.py): each one's actual path in its own hue.
        self.pins = PathLayer(scene, self._n("/pins"))
        # The start error c(0) -> r_d(0), labelled "e0 = 0.3 m".
        self.start_error = self._add(
            "/aids/start_error",
            scene.add_line_segments(
                self._n("/aids/start_error"), seg, ERROR_RGB, thickness=4.0, thickness_units="screen", visible=False
            ),
        )
        self.start_label = self._add(
            "/aids/start_label",
            scene.add_label(
                self._n("/aids/start_label"), "", anchor="center-center", font_screen_scale=1.3, visible=False
            ),
        )
        # Playback: the error segment c(t) -> r_d(t) labelled with |e|, and the trail of c up to t.
        self.error_segment = self._add(
            "/aids/error",
            scene.add_line_segments(
                self._n("/aids/error"), seg, ERROR_RGB, thickness=3.0, thickness_units="screen", visible=False
            ),
        )
        self.error_label = self._add(
            "/aids/error_label",
            scene.add_label(
                self._n("/aids/error_label"), "", anchor="bottom-left", font_screen_scale=1.2, visible=False
            ),
        )
        self.trail_chunks: list[viser.LineSegmentsHandle] = []
        self._chunk_shown: list[int] = []  # points each chunk shows (0: hidden)
        # Where a run that ended early stopped, and why.
        self.stop_marker = self._add(
            "/aids/stop", scene.add_icosphere(self._n("/aids/stop"), radius=0.09, color=STOP_RGB, visible=False)
        )
        self.stop_label = self._add(
            "/aids/stop_label",
            scene.add_label(
                self._n("/aids/stop_label"), "", anchor="bottom-center", font_screen_scale=1.3, visible=False
            ),
        )
        self._trail_t = np.zeros(0)
        self._trail_xy = np.zeros((0, 2))
        self._trail_shown = -1
        self._error_text = ""
        self.force_arrows = False
        self._tau_t = np.zeros(0)
        self._tau = np.zeros((0, 2))
        self._tau_peak = (1.0, 1.0)
        self._force_run: SimulationResult | None = None  # the run whose contact forces the arrows draw
        self._forces: np.ndarray | None = None  # (K, 5) signed contact forces at self._tau_t, on demand
        self._tau_idx = np.zeros(0, dtype=np.intp)
        self._alpha_text = ""

    def _n(self, name: str) -> str:
        """The scene name of node ``name`` (relative to the root)."""
        return self.root + name

    @property
    def root_visible(self) -> bool:
        """Whether the whole tree is shown (hidden: a presenter's scene while a tab has its own)."""
        return self._root_visible

    @root_visible.setter
    def root_visible(self, visible: bool) -> None:
        visible = bool(visible)
        if visible == self._root_visible:
            return
        self._root_visible = visible
        if self._root_node is not None:
            self._root_node.visible = visible
            return
        for name, node in self.nodes.items():  # no root node: every node whose parent is not ours
            parent = name.rsplit("/", 1)[0]
            if parent not in self.nodes:
                node.visible = visible
        for node in self.pins.nodes.values():
            node.visible = visible
        for handle in self.waypoint_handles:
            handle.visible = visible

    def _add(self, name: str, handle: H) -> H:
        self.nodes[name] = handle
        return handle

    # -- tricycle geometry ----------------------------------------------------------------
    def ensure_vehicle(self, vehicle: VehicleParams, payload: float = 0.0) -> None:
        """Build the tricycle for ``vehicle`` (only when its dimensions or ``payload`` [kg] change).

        The frame is a slate box with a white heading arrow on top (front and back are obvious);
        the steered, driven front wheel is amber, with a short amber line along its heading beside
        the frame's own axis, so the steering angle α is the angle between them (labelled
        "α = …°"); a payload the controller does not know about is a crate on the frame at c,
        sized by its mass (:func:`payload_side`), labelled with the mass."""
        key = (*_geometry_key(vehicle), float(payload))
        if key == self._geometry:
            return
        old = [n for n in self.nodes if n.startswith("/tricycle") or n.startswith("/ghost")]
        for name in sorted(old, key=len, reverse=True):  # children first
            self.nodes.pop(name).remove()
        self._geometry = key
        self._alpha_text = ""
        s = self.scene
        r_f, r_w, l_f, l_r, d, mass = key
        # The frame runs from 0.1 m behind the rear axle to just short of the front wheel, so the
        # steered, driven (amber) wheel shows in front of it from above.
        front = max(l_f - r_f - 0.02, 0.05)
        body_len, body_w, body_h = front + l_r + 0.1, max(2 * d - 0.12, 0.1), 0.08
        body_x = (front - l_r - 0.1) / 2
        z_body = max(r_f, r_w) + 0.06
        z_top = z_body + body_h / 2
        self._add("/tricycle", s.add_frame(self._n("/tricycle"), show_axes=False))
        self._add(
            "/tricycle/body",
            s.add_box(
                self._n("/tricycle/body"),
                dimensions=(body_len, body_w, body_h),
                color=BODY_RGB,
                position=(body_x, 0.0, z_body),
            ),
        )
        # The heading arrow: a flat white arrow on the frame's top, pointing forward (+x).
        a_len, a_w = min(0.45 * body_len, 0.5), 0.7 * body_w
        x0 = body_x + body_len / 2 - a_len - 0.03
        verts = np.array(
            [
                (x0, -0.18 * a_w, 0.0),
                (x0 + 0.55 * a_len, -0.18 * a_w, 0.0),
                (x0 + 0.55 * a_len, -0.5 * a_w, 0.0),
                (x0 + a_len, 0.0, 0.0),
                (x0 + 0.55 * a_len, 0.5 * a_w, 0.0),
                (x0 + 0.55 * a_len, 0.18 * a_w, 0.0),
                (x0, 0.18 * a_w, 0.0),
            ],
            dtype=np.float32,
        )
        faces = np.array([(0, 1, 5), (0, 5, 6), (2, 3, 4)], dtype=np.uint32)
        self._add(
            "/tricycle/nose",
            s.add_mesh_simple(
                self._n("/tricycle/nose"),
                verts,
                faces,
                color=NOSE_RGB,
                side="double",
                cast_shadow=False,
                receive_shadow=False,
                position=(0.0, 0.0, z_top + 0.003),
            ),
        )
        self._add(
            "/tricycle/axle",
            s.add_box(
                self._n("/tricycle/axle"), dimensions=(0.04, 2 * d, 0.04), color=TYRE_RGB, position=(-l_r, 0.0, r_w)
            ),
        )
        self._add(
            "/tricycle/fork",
            s.add_box(
                self._n("/tricycle/fork"),
                dimensions=(0.04, 0.04, z_body - r_f + 0.02),
                color=FRONT_WHEEL_RGB,
                position=(l_f, 0.0, (z_body + r_f) / 2),
            ),
        )
        self._add(
            "/tricycle/c",
            s.add_icosphere(self._n("/tricycle/c"), radius=0.035, color=ACTUAL_RGB, position=(0.0, 0.0, z_top + 0.01)),
        )
        # The frame's axis ahead of the front wheel: α is the angle between it and the wheel's line.
        ahead = 0.45
        self._add(
            "/tricycle/axis",
            s.add_line_segments(
                self._n("/tricycle/axis"),
                np.array([[[l_f, 0.0, 0.02], [l_f + ahead, 0.0, 0.02]]], np.float32),
                AXIS_RGB,
                thickness=2.0,
                thickness_units="screen",
            ),
        )
        self._add("/tricycle/steer", s.add_frame(self._n("/tricycle/steer"), show_axes=False, position=(l_f, 0.0, r_f)))
        self._add(
            "/tricycle/steer/heading",
            s.add_line_segments(
                self._n("/tricycle/steer/heading"),
                np.array([[[0.0, 0.0, 0.02 - r_f], [ahead, 0.0, 0.02 - r_f]]], np.float32),
                FRONT_WHEEL_RGB,
                thickness=4.0,
                thickness_units="screen",
            ),
        )
        self._add(
            "/tricycle/steer/alpha",
            s.add_label(
                self._n("/tricycle/steer/alpha"),
                "α = 0°",
                position=(ahead, 0.0, 0.05 - r_f),
                anchor="center-left",
                font_screen_scale=1.0,
            ),
        )
        self._wheel("/tricycle/steer/wheel", (0.0, 0.0, 0.0), r_f, FRONT_WHEEL_RGB, width=0.07)
        for name, rgb in (("/tricycle/steer/tau_f", TAU_F_RGB), ("/tricycle/steer/tau_alpha", TAU_ALPHA_RGB)):
            self._add(
                name,
                s.add_line_segments(
                    self._n(name),
                    np.zeros((1, 2, 3), np.float32),
                    rgb,
                    thickness=6.0,
                    thickness_units="screen",
                    visible=self.force_arrows,
                ),
            )
        self._wheel("/tricycle/rear_right", (-l_r, -d, r_w), r_w, TYRE_RGB)
        self._wheel("/tricycle/rear_left", (-l_r, d, r_w), r_w, TYRE_RGB)
        # A wheel off the ground (the tricycle tips, docs/physics.md §10): its tyre in its wheel's
        # slide colour, and a label saying so, shown only while it is lifted (show_lift).
        lift_wheels = (
            ("/tricycle/steer/wheel", "/tricycle/steer", (0.0, 0.0, 0.0), r_f, 0.07),
            ("/tricycle/rear_right", "/tricycle", (-l_r, -d, r_w), r_w, 0.05),
            ("/tricycle/rear_left", "/tricycle", (-l_r, d, r_w), r_w, 0.05),
        )
        for w, (wheel, parent, (x, y, z), radius, width) in enumerate(lift_wheels):
            self._add(
                f"{wheel}/lifted",
                s.add_cylinder(
                    self._n(f"{wheel}/lifted"),
                    radius=radius * 1.08,
                    height=width * 1.4,
                    color=colors.SLIP[w],
                    wxyz=_Q_AXLE,
                    visible=False,
                ),
            )
            self._add(
                f"{parent}/lift_label_{w}",
                s.add_label(
                    self._n(f"{parent}/lift_label_{w}"),
                    f"{WHEELS[w]} wheel lifted",
                    position=(x, y, z + radius + 0.12),
                    anchor="bottom-center",
                    font_screen_scale=1.2,
                    visible=False,
                ),
            )
        self._lift_shown = (False, False, False)
        for name in CONTACT_ARROWS:
            self._add(
                name,
                s.add_line_segments(
                    self._n(name),
                    np.zeros((1, 2, 3), np.float32),
                    CONTACT_RGB,
                    thickness=5.0,
                    thickness_units="screen",
                    visible=self.force_arrows,
                ),
            )
        side = payload_side(mass)
        if side > 0:
            self._add(
                "/tricycle/payload",
                s.add_box(
                    self._n("/tricycle/payload"),
                    dimensions=(side, side, side),
                    color=PAYLOAD_RGB,
                    position=(0.0, 0.0, z_top + side / 2),
                ),
            )
            self._add(
                "/tricycle/payload_label",
                s.add_label(
                    self._n("/tricycle/payload_label"),
                    f"payload {mass:.3g} kg",
                    position=(0.0, 0.0, z_top + side + 0.05),
                    anchor="bottom-center",
                    font_screen_scale=1.0,
                ),
            )
        # Ghost: the reference pose (desired position and heading), translucent, in the desired colour.
        self._add("/ghost", s.add_frame(self._n("/ghost"), show_axes=False))
        self._add(
            "/ghost/body",
            s.add_box(
                self._n("/ghost/body"),
                dimensions=(body_len, body_w, body_h),
                color=GHOST_RGB,
                opacity=0.25,
                position=(body_x, 0.0, z_body),
            ),
        )
        self._add("/ghost/steer", s.add_frame(self._n("/ghost/steer"), show_axes=False, position=(l_f, 0.0, r_f)))
        self._add(
            "/ghost/steer/tire",
            s.add_cylinder(
                self._n("/ghost/steer/tire"), radius=r_f, height=0.04, color=GHOST_RGB, opacity=0.25, wxyz=_Q_AXLE
            ),
        )
        self.pose_nodes = {
            n: self.nodes[n]
            for n in (
                "/tricycle",
                "/tricycle/steer",
                "/tricycle/steer/wheel",
                "/tricycle/rear_right",
                "/tricycle/rear_left",
            )
        }

    def _wheel(
        self,
        name: str,
        position: tuple[float, float, float],
        radius: float,
        color: tuple[int, int, int],
        width: float = 0.05,
    ) -> None:
        s = self.scene
        self._add(name, s.add_frame(self._n(name), show_axes=False, position=position))
        self._add(
            name + "/tire",
            s.add_cylinder(self._n(name + "/tire"), radius=radius, height=width, color=color, wxyz=_Q_AXLE),
        )
        self._add(
            name + "/spoke",
            s.add_box(self._n(name + "/spoke"), dimensions=(1.8 * radius, 0.056, 0.03), color=(230, 200, 40)),
        )

    # -- per run --------------------------------------------------------------------------
    def show_paths(self, paths: PathData) -> None:
        """The run's paths: r_d(t) dashed (its whole duration, also after an early end), c(t) on
        top, the labelled start error, the slide markers, and where an early end stopped."""
        # A λ change leaves r_d(t) as it was: neither dashed again nor resent (the dashing's
        # time and the path's bytes, every run).
        if len(paths.desired):
            lo, hi = column_bounds(paths.desired[:, :, :2].reshape(-1, 2))
            span = hi - lo
        else:
            span = np.zeros(2)
        dash = max(float(span.max()), 1.0) / DASHES_PER_EXTENT  # of r_d alone: the same for every λ
        last = self._desired_drawn
        if last is None or last[1] != dash or not (last[0] is paths.desired or np.array_equal(last[0], paths.desired)):
            self.desired.points = dash_segments(paths.desired, dash)
            self._desired_drawn = (paths.desired, dash)
        self.actual.points = paths.actual
        self.show_slips(paths.slips)
        self._show_start_error(paths)
        self._show_stop(paths.stop)

    def _show_start_error(self, paths: PathData) -> None:
        """The segment c(0) -> r_d(0) labelled "e0 = 0.3 m" (hidden below 1 mm)."""
        c0 = np.asarray(paths.actual[0, 0, :2], dtype=np.float64)
        r0 = np.asarray(paths.desired[0, 0, :2], dtype=np.float64)
        e0 = float(np.linalg.norm(c0 - r0))
        shown = math.isfinite(e0) and e0 >= 1e-3
        if shown:
            z = 0.03
            self.start_error.points = np.array([[[*c0, z], [*r0, z]]], dtype=np.float32)
            # Beyond r_d(0), away from the tricycle at c(0), so the label never covers it.
            beyond = r0 + 0.3 * (r0 - c0) / e0
            self.start_label.position = np.array([beyond[0], beyond[1], 0.05])
            self.start_label.text = f"e0 = {e0:.3g} m"
        for node in (self.start_error, self.start_label):
            if node.visible != shown:
                node.visible = shown

    def _show_stop(self, stop: StopMark | None) -> None:
        shown = stop is not None
        if stop is not None:
            self.stop_marker.position = np.array([stop.x, stop.y, STOP_Z])
            self.stop_label.position = np.array([stop.x, stop.y, STOP_Z + 0.15])
            self.stop_label.text = stop.text
        for node in (self.stop_marker, self.stop_label):
            if node.visible != shown:
                node.visible = shown

    def show_track(self, track: PlaybackTrack) -> None:
        """The run's playback track: keep at most :data:`TRAIL_POINTS` of its positions of c for
        the trail (drawn from the next frame on)."""
        t, xy = np.asarray(track.t), np.asarray(track.q)[:, :2]
        ok = finite_rows(xy) & np.isfinite(t)
        t, xy = t[ok], xy[ok]
        if len(t) > TRAIL_POINTS:
            idx = spread_indices(len(t), TRAIL_POINTS)
            t, xy = t[idx], xy[idx]
        self._trail_t, self._trail_xy = t, xy
        self._trail_shown = -1

    def show_torques(
        self,
        t: np.ndarray,
        tau: np.ndarray,
        result: SimulationResult | None = None,
        *,
        idx: np.ndarray | None = None,
        forces: np.ndarray | None = None,
    ) -> None:
        """The run's applied torques ``tau`` (N, 2: τ_f, τ_α) [N m] at times ``t`` [s], for the
        force arrows (kept at most :data:`TRAIL_POINTS` × 8 samples); ``result``: the run, whose
        contact forces the arrows draw too (derived at those samples, once the arrows are on).
        ``idx``: the run's samples ``t`` and ``tau`` are at, already spread
        (:class:`~app.views.run.ArrowSamples`); ``forces``: the multipliers λ1..λ5 at those samples
        (a run prepared in the worker, whose view does not carry the run)."""
        t, tau = np.asarray(t, dtype=np.float64), np.asarray(tau, dtype=np.float64).reshape(len(t), -1)[:, :2]
        if idx is None:
            idx = np.arange(len(t))
            if len(t) > 8 * TRAIL_POINTS:
                idx = spread_indices(len(t), 8 * TRAIL_POINTS)
                t, tau = t[idx], tau[idx]
        self._tau_idx = idx
        self._force_run = result
        self._forces = None if forces is None else np.asarray(forces, dtype=np.float64) * FORCE_SIGNS
        self._tau_t, self._tau = t, tau
        finite = np.where(np.isfinite(tau), np.abs(tau), 0.0)
        peak = column_bounds(finite)[1] if len(finite) else np.ones(2)
        self._tau_peak = (max(float(peak[0]), 1e-9), max(float(peak[1]), 1e-9))

    def set_force_arrows(self, on: bool) -> None:
        """Show (or hide) the arrows of τ_f and τ_α on the front wheel and of the ground's contact
        forces on each wheel ("Force arrows")."""
        self.force_arrows = bool(on)
        for name in ("/tricycle/steer/tau_f", "/tricycle/steer/tau_alpha", *CONTACT_ARROWS):
            node = self.nodes.get(name)
            if node is not None and node.visible != self.force_arrows:
                node.visible = self.force_arrows

    def _show_torques(self, t: float) -> None:
        if not self.force_arrows or len(self._tau_t) == 0:
            return
        i = int(np.clip(np.searchsorted(self._tau_t, t), 0, len(self._tau_t) - 1))
        tau_f, tau_a = (float(v) if math.isfinite(v) else 0.0 for v in self._tau[i])
        geometry = self._geometry
        r_f = geometry[0] if geometry is not None else 0.1
        z = 0.12  # above the front axle (the steer frame sits at the axle, r_f above the ground)
        lf = FORCE_ARROW_M * tau_f / self._tau_peak[0]
        la = FORCE_ARROW_M * tau_a / self._tau_peak[1]
        arrows = {
            "/tricycle/steer/tau_f": np.array([[[0.0, 0.0, z], [lf, 0.0, z]]], np.float32),
            "/tricycle/steer/tau_alpha": np.array([[[r_f + 0.05, 0.0, z], [r_f + 0.05, la, z]]], np.float32),
        }
        arrows.update(self._contact_arrows(i))
        for name, pts in arrows.items():
            node = self.nodes.get(name)
            if isinstance(node, viser.LineSegmentsHandle):
                node.points = pts

    def _contact_arrows(self, i: int) -> dict[str, np.ndarray]:
        """The contact-force arrows at sample ``i`` of the torque samples, each in its wheel's frame."""
        if self._forces is None and self._force_run is not None:
            try:
                sub = self._force_run.subsample(self._tau_idx)
                self._forces = np.asarray(sub.multipliers, dtype=np.float64) * FORCE_SIGNS
            except Exception:  # noqa: BLE001 - no arrows rather than a broken frame
                self._forces = np.zeros((len(self._tau_t), 5))
        if self._forces is None or len(self._forces) == 0:
            return {}
        finite = np.where(np.isfinite(self._forces), np.abs(self._forces), 0.0)
        scale = FORCE_ARROW_M / max(float(finite.max()), 1e-9)
        f = np.where(np.isfinite(self._forces[i]), self._forces[i], 0.0) * scale
        geometry = self._geometry
        r_f, l_r, d = (geometry[0], geometry[3], geometry[4]) if geometry is not None else (0.1, 0.3, 0.2)
        bases = {  # where each arrow starts, in its parent's frame
            "/tricycle/steer/f_front": (0.0, 0.0),
            "/tricycle/f_rear_right": (-l_r, -d),
            "/tricycle/f_rear_left": (-l_r, d),
            "/tricycle/f_rear_lateral": (-l_r, 0.0),
        }
        out = {}
        for name, (cx, cy) in CONTACT_ARROWS.items():
            bx, by = bases[name]
            dx = float(f[cx]) if cx is not None else 0.0
            dy = float(f[cy]) if cy is not None else 0.0
            # at the ground, just above it (the steer frame sits at the front axle, r_f up)
            zz = 0.02 - r_f if name.startswith("/tricycle/steer") else 0.02
            out[name] = np.array([[[bx, by, zz], [bx + dx, by + dy, zz]]], np.float32)
        return out

    def show_pins(self, pins: Sequence[PinnedRun]) -> None:
        """Draw the pinned runs' actual paths, each in its own hue (app/scene/overlay.py)."""
        self.pins.show(pin_paths(pins))

    def show_lift(self, lifted: Sequence[bool]) -> None:
        """Draw each wheel that is off the ground now (front, right rear, left rear) lifted: its tyre
        in its slide colour with a label; only a change is sent."""
        shown = tuple(bool(x) for x in lifted)
        if shown == self._lift_shown:
            return
        parents = ("/tricycle/steer", "/tricycle", "/tricycle")
        wheels = ("/tricycle/steer/wheel", "/tricycle/rear_right", "/tricycle/rear_left")
        for w, on in enumerate(shown):
            if on == self._lift_shown[w]:
                continue
            for name in (f"{wheels[w]}/lifted", f"{parents[w]}/lift_label_{w}"):
                node = self.nodes.get(name)
                if node is not None:
                    node.visible = on
        self._lift_shown = shown

    def show_slips(self, slips: SlipMarkers | None) -> None:
        """Mark where each wheel slid (hidden for a run in which none did)."""
        if slips is None or slips.empty:
            if self.slips.visible:
                self.slips.visible = False
            return
        self.slips.points = slips.points
        self.slips.colors = slips.colors
        self.slips.visible = True

    def show_pose(
        self,
        q_row: np.ndarray,
        r_d_row: np.ndarray,
        ref_theta: float,
        ref_alpha: float,
        t: float | None = None,
        *,
        slow: bool = True,
    ) -> None:
        """One playback frame: 5 tricycle poses, the ghost, the two path markers; with the time
        ``t`` also the error segment c(t) -> r_d(t), and when ``slow`` (a few times a second) its
        |e| label, the α label and the trail up to t."""
        for name, (pos, wxyz) in tricycle_poses(q_row).items():
            node = self.pose_nodes.get(name)
            if node is None:
                continue
            if pos is not None:
                node.position = pos
            node.wxyz = wxyz
        cx, cy = float(q_row[0]), float(q_row[1])
        gx, gy = float(r_d_row[0]), float(r_d_row[1])
        if math.isfinite(gx) and math.isfinite(gy):
            ghost = self.nodes.get("/ghost")
            if ghost is not None:
                ghost.position = np.array([gx, gy, 0.0])
                if math.isfinite(ref_theta):
                    ghost.wxyz = quat_z(ref_theta)
                gs = self.nodes.get("/ghost/steer")
                if gs is not None and math.isfinite(ref_alpha):
                    gs.wxyz = quat_z(ref_alpha)
            self.desired_point.position = np.array([gx, gy, 0.06])
        self.actual_point.position = np.array([cx, cy, 0.06])
        if slow:
            self._show_alpha(float(q_row[3]))
        if t is not None:
            self._show_torques(t)
            self._show_error(cx, cy, gx, gy, t, slow)
            if slow:
                self._show_trail(t)

    def _show_alpha(self, alpha: float) -> None:
        label = self.nodes.get("/tricycle/steer/alpha")
        if label is None or not math.isfinite(alpha):
            return
        text = f"α = {math.degrees(alpha):.0f}°"
        if text != self._alpha_text:
            assert isinstance(label, viser.LabelHandle)
            label.text = text
            self._alpha_text = text

    def _show_error(self, cx: float, cy: float, gx: float, gy: float, t: float, slow: bool) -> None:
        """The segment c(t) -> r_d(t) and its |e| label (hidden at t = 0: the start error shows it)."""
        e = math.hypot(gx - cx, gy - cy)
        shown = t > 0 and math.isfinite(e) and e >= 1e-4
        if shown:
            z = 0.035
            self.error_segment.points = np.array([[[cx, cy, z], [gx, gy, z]]], dtype=np.float32)
            if slow or not self.error_label.visible:
                self.error_label.position = np.array([(cx + gx) / 2, (cy + gy) / 2, 0.1])
                text = f"|e| = {e:.3f} m" if e < 10 else f"|e| = {e:.1f} m"
                if text != self._error_text:
                    self.error_label.text = text
                    self._error_text = text
        for node in (self.error_segment, self.error_label):
            if node.visible != shown:
                node.visible = shown

    def _show_trail(self, t: float) -> None:
        """The trail of c up to ``t``: chunk j draws points j·C .. (j+1)·C (C = TRAIL_CHUNK, one
        point shared with the next chunk); only a chunk whose share changed is resent."""
        k = int(np.searchsorted(self._trail_t, t, side="right")) if t > 0 else 0
        if k == self._trail_shown:
            return
        self._trail_shown = k
        c = TRAIL_CHUNK
        n_chunks = max((len(self._trail_t) + c - 2) // c, 0)
        for j in range(n_chunks):
            lo = j * c
            n = min(max(k - lo, 0), c + 1)  # points of this chunk up to t
            if j >= len(self.trail_chunks):
                if n < 2:
                    break
                self._add_trail_chunk()
            if n == self._chunk_shown[j]:
                continue
            node = self.trail_chunks[j]
            if n >= 2:
                xy = self._trail_xy[lo : lo + n]
                p = np.column_stack([xy, np.full(n, 0.02)]).astype(np.float32)
                node.points = np.stack([p[:-1], p[1:]], axis=1)
            if node.visible != (n >= 2):
                node.visible = n >= 2
            self._chunk_shown[j] = n if n >= 2 else 0
        for j in range(n_chunks, len(self.trail_chunks)):  # a shorter run's leftovers
            if self._chunk_shown[j]:
                self.trail_chunks[j].visible = False
                self._chunk_shown[j] = 0

    def _add_trail_chunk(self) -> None:
        j = len(self.trail_chunks)
        name = f"/aids/trail/{j}"
        node = self._add(
            name,
            self.scene.add_line_segments(
                self._n(name), np.zeros((1, 2, 3), np.float32), ACTUAL_RGB, thickness=6.0, thickness_units="screen"
            ),
        )
        self.trail_chunks.append(node)
        self._chunk_shown.append(-1)

    # -- spline waypoints -----------------------------------------------------------------
    def set_waypoints(
        self,
        points: list[tuple[float, float]],
        on_moved: Callable[[int, float, float], None],
    ) -> None:
        """Show one translate-only gizmo per waypoint (recreated when their count changes);
        ``on_moved(i, x, y)`` is told where waypoint ``i`` was dragged."""
        if len(points) != len(self.waypoint_handles):
            self.clear_waypoints()
            for i, (x, y) in enumerate(points):
                handle = self.scene.add_transform_controls(
                    self._n(f"/waypoints/wp{i}"),
                    scale=0.6,
                    disable_rotations=True,
                    active_axes=(True, True, False),
                    position=(x, y, 0.0),
                    depth_test=False,
                )
                handle.on_update(functools.partial(_report_drag, i, on_moved))
                self.waypoint_handles.append(handle)
        else:
            for handle, (x, y) in zip(self.waypoint_handles, points):
                pos = handle.position
                if abs(pos[0] - x) > 1e-9 or abs(pos[1] - y) > 1e-9:
                    handle.position = (x, y, 0.0)

    def clear_waypoints(self) -> None:
        for handle in self.waypoint_handles:
            handle.remove()
        self.waypoint_handles = []

    def remove_all(self) -> None:
        self.clear_waypoints()
        for name in sorted(self.nodes, key=len, reverse=True):
            try:
                self.nodes[name].remove()
            except Exception:  # noqa: BLE001 - already gone with the client
                pass
        self.nodes.clear()
        self.pose_nodes = {}
        self._force_run, self._forces = None, None  # the run goes with the tab (app/tab/session.py close)
        self.trail_chunks, self._chunk_shown = [], []
        self.pins.clear()
        if self._root_node is not None:
            try:
                self._root_node.remove()
            except Exception:  # noqa: BLE001 - already gone with the client
                pass
            self._root_node = None
