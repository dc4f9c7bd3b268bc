"""The 3D scene of one client: ground grid, tricycle, desired and actual paths, ghost, markers,
spline waypoint gizmos.

World frame: x, y on the ground (the paper's plane), z up. The tricycle node sits at the frame
centre c with yaw theta; the steering node turns by alpha; every wheel node spins by its phi
about its axle (a spoke makes the spin visible). Geometry is rebuilt only when the vehicle's
dimensions change; a run updates two line nodes and the slide markers (one point cloud); a
playback frame updates a handful of poses.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TypeVar

import numpy as np
import viser

from wmr_core import VehicleParams

from .view import PathData, SlipMarkers

H = TypeVar("H", bound=viser.SceneNodeHandle)

__all__ = [
    "DESIRED_RGB",
    "ACTUAL_RGB",
    "GHOST_RGB",
    "SceneView",
    "quat_z",
    "tricycle_poses",
]

DESIRED_RGB = (30, 110, 255)  # blue: the desired path r_d(t)
ACTUAL_RGB = (255, 100, 0)  # orange: the path of c actually driven
GHOST_RGB = (120, 170, 255)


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


class SceneView:
    """Owns every scene node of one client (all under ``client.scene``), or of a shared scene
    drawn under ``root`` (a presenter's scene in ``server.scene`` under ``"/presenter"``).

    ``self.nodes`` is keyed by the node's name *relative* to ``root`` (``"/tricycle"``), so the
    same code drives a tab's own scene and a shared one; the scene name is ``root + name``.
    """

    def __init__(self, scene: viser.SceneApi, root: str = "") -> None:
        self.scene = scene
        self.root = root.rstrip("/")
        if self.root and not self.root.startswith("/"):
            raise ValueError(f"root: a scene node name starting with '/', got {root!r}")
        self.nodes: dict[str, viser.SceneNodeHandle] = {}
        self._root_node: viser.FrameHandle | None = None
        self._root_visible = True
        if self.root:
            self._root_node = scene.add_frame(self.root, show_axes=False)
        self._geometry: tuple[float, ...] | None = None
        self.waypoint_handles: list[viser.TransformControlsHandle] = []
        self._add(
            "/grid",
            scene.add_grid(
                self._n("/grid"), width=40.0, height=40.0, cell_size=0.5, section_size=2.0, position=(0.0, 0.0, -0.002)
            ),
        )
        seg = np.zeros((1, 2, 3), dtype=np.float32)
        self.desired = self._add(
            "/paths/desired",
            scene.add_line_segments(
                self._n("/paths/desired"), seg, DESIRED_RGB, thickness=6.0, thickness_units="screen"
            ),
        )
        self.actual = self._add(
            "/paths/actual",
            scene.add_line_segments(self._n("/paths/actual"), seg, ACTUAL_RGB, thickness=3.0, thickness_units="screen"),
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
        for name, node in self.nodes.items():  # no root node: every top-level node
            if name.count("/") == 1 or name.startswith("/paths/") or name.startswith("/markers/"):
                node.visible = visible
        for handle in self.waypoint_handles:
            handle.visible = visible

    def _add(self, name: str, handle: H) -> H:
        self.nodes[name] = handle
        return handle

    # -- tricycle geometry ----------------------------------------------------------------
    def ensure_vehicle(self, vehicle: VehicleParams) -> None:
        key = _geometry_key(vehicle)
        if key == self._geometry:
            return
        old = [n for n in self.nodes if n.startswith("/tricycle") or n.startswith("/ghost")]
        for name in sorted(old, key=len, reverse=True):  # children first
            self.nodes.pop(name).remove()
        self._geometry = key
        s = self.scene
        r_f, r_w, l_f, l_r, d = key
        body_len, body_w, body_h = l_f + l_r + 0.2, max(2 * d - 0.12, 0.1), 0.08
        z_body = max(r_f, r_w) + 0.06
        self._add("/tricycle", s.add_frame(self._n("/tricycle"), show_axes=False))
        self._add(
            "/tricycle/body",
            s.add_box(
                self._n("/tricycle/body"),
                dimensions=(body_len, body_w, body_h),
                color=(90, 95, 110),
                position=((l_f - l_r) / 2, 0.0, z_body),
            ),
        )
        self._add(
            "/tricycle/axle",
            s.add_box(
                self._n("/tricycle/axle"), dimensions=(0.04, 2 * d, 0.04), color=(60, 60, 60), position=(-l_r, 0.0, r_w)
            ),
        )
        self._add(
            "/tricycle/fork",
            s.add_box(
                self._n("/tricycle/fork"),
                dimensions=(0.04, 0.04, z_body - r_f + 0.02),
                color=(60, 60, 60),
                position=(l_f, 0.0, (z_body + r_f) / 2),
            ),
        )
        self._add(
            "/tricycle/c",
            s.add_icosphere(
                self._n("/tricycle/c"), radius=0.035, color=ACTUAL_RGB, position=(0.0, 0.0, z_body + body_h / 2 + 0.01)
            ),
        )
        self._add("/tricycle/steer", s.add_frame(self._n("/tricycle/steer"), show_axes=False, position=(l_f, 0.0, r_f)))
        self._wheel("/tricycle/steer/wheel", (0.0, 0.0, 0.0), r_f, (40, 40, 40))
        self._wheel("/tricycle/rear_right", (-l_r, -d, r_w), r_w, (40, 40, 40))
        self._wheel("/tricycle/rear_left", (-l_r, d, r_w), r_w, (40, 40, 40))
        # Ghost: the reference pose (desired position and heading), translucent.
        self._add("/ghost", s.add_frame(self._n("/ghost"), show_axes=False))
        self._add(
            "/ghost/body",
            s.add_box(
                self._n("/ghost/body"),
                dimensions=(body_len, body_w, body_h),
                color=GHOST_RGB,
                opacity=0.35,
                position=((l_f - l_r) / 2, 0.0, z_body),
            ),
        )
        self._add("/ghost/steer", s.add_frame(self._n("/ghost/steer"), show_axes=False, position=(l_f, 0.0, r_f)))
        self._add(
            "/ghost/steer/tire",
            s.add_cylinder(
                self._n("/ghost/steer/tire"), radius=r_f, height=0.04, color=GHOST_RGB, opacity=0.35, wxyz=_Q_AXLE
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
        self, name: str, position: tuple[float, float, float], radius: float, color: tuple[int, int, int]
    ) -> None:
        s = self.scene
        self._add(name, s.add_frame(self._n(name), show_axes=False, position=position))
        self._add(
            name + "/tire",
            s.add_cylinder(self._n(name + "/tire"), radius=radius, height=0.05, color=color, wxyz=_Q_AXLE),
        )
        self._add(
            name + "/spoke",
            s.add_box(self._n(name + "/spoke"), dimensions=(1.8 * radius, 0.056, 0.03), color=(230, 200, 40)),
        )

    # -- per run --------------------------------------------------------------------------
    def show_paths(self, paths: PathData) -> None:
        self.desired.points = paths.desired
        self.actual.points = paths.actual
        self.show_slips(paths.slips)

    def show_slips(self, slips: SlipMarkers | None) -> None:
        """Mark where each wheel slid (hidden for a run in which none did)."""
        if slips is None or slips.empty:
            if self.slips.visible:
                self.slips.visible = False
            return
        self.slips.points = slips.points
        self.slips.colors = slips.colors
        self.slips.visible = True

    def show_pose(self, q_row: np.ndarray, r_d_row: np.ndarray, ref_theta: float, ref_alpha: float) -> None:
        """One playback frame: 5 tricycle poses, the ghost, and the two path markers."""
        for name, (pos, wxyz) in tricycle_poses(q_row).items():
            node = self.pose_nodes.get(name)
            if node is None:
                continue
            if pos is not None:
                node.position = pos
            node.wxyz = wxyz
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
        self.actual_point.position = np.array([float(q_row[0]), float(q_row[1]), 0.06])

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
        if self._root_node is not None:
            try:
                self._root_node.remove()
            except Exception:  # noqa: BLE001 - already gone with the client
                pass
            self._root_node = None
