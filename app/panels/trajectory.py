"""Trajectory folder: the `Trajectory` dropdown (line / circle / spline), each kind's parameters,
the run duration, and the spline's waypoints (dragged as gizmos in the 3D view, added/removed
with buttons here)."""

from __future__ import annotations

import math
from collections.abc import Callable

import viser

from ..form import TRAJECTORY_KINDS, ScenarioForm

MAX_WAYPOINTS = 24


class TrajectoryPanel:
    def __init__(self, gui: viser.GuiApi, form: ScenarioForm, guard, on_waypoints: Callable[[], None]) -> None:
        self._form = form
        self._on_waypoints = on_waypoints
        with gui.add_folder("Path"):  # not "Trajectory": that label belongs to the dropdown
            self.kind = gui.add_dropdown("Trajectory", options=TRAJECTORY_KINDS, initial_value=form.kind)
            self.duration = form.bind(
                gui.add_slider("Duration [s]", min=1.0, max=60.0, step=0.5, initial_value=20.0), "duration", guard=guard
            )
            self.folders: dict[str, viser.GuiFolderHandle] = {}
            with gui.add_folder("Line parameters") as f:
                self.folders["line"] = f
                self.v0 = form.bind(
                    gui.add_slider("Initial speed v0 [m/s]", min=0.0, max=5.0, step=0.05, initial_value=1.0),
                    "trajectory:line",
                    "v0",
                    guard=guard,
                )
                self.accel = form.bind(
                    gui.add_slider("Acceleration a [m/s²]", min=-1.0, max=2.0, step=0.05, initial_value=0.0),
                    "trajectory:line",
                    "accel",
                    guard=guard,
                )
                self.heading = form.bind(
                    gui.add_slider("Line heading [rad]", min=-math.pi, max=math.pi, step=0.01, initial_value=0.0),
                    "trajectory:line",
                    "heading",
                    guard=guard,
                )
            with gui.add_folder("Circle parameters") as f:
                self.folders["circle"] = f
                self.radius = form.bind(
                    gui.add_slider(
                        "Radius R [m]", min=0.1, max=10.0, step=0.05, initial_value=2.0, hint="R must exceed l_r"
                    ),
                    "trajectory:circle",
                    "radius",
                    guard=guard,
                )
                self.omega = form.bind(
                    gui.add_slider(
                        "Angular rate ω [rad/s]",
                        min=-3.0,
                        max=3.0,
                        step=0.05,
                        initial_value=1.0,
                        hint="> 0 clockwise (the paper's case), < 0 mirrored; 0 is invalid",
                    ),
                    "trajectory:circle",
                    "omega",
                    guard=guard,
                )
            with gui.add_folder("Spline parameters") as f:
                self.folders["spline"] = f
                self.speed = gui.add_slider(
                    "Spline speed [m/s]",
                    min=0.1,
                    max=3.0,
                    step=0.05,
                    initial_value=1.0,
                    hint="knot times from chord lengths / speed (replaces given knot times)",
                )
                self.waypoint_text = gui.add_markdown("")
                self.add_wp = gui.add_button("Add waypoint", icon=viser.Icon.PLUS)
                self.remove_wp = gui.add_button("Remove last waypoint", icon=viser.Icon.MINUS)
                gui.add_markdown("_Drag the gizmos in the 3D view to move waypoints._")

        @self.kind.on_update
        @guard
        def _(_event) -> None:
            if form.suppressed:
                return
            self._show_kind(self.kind.value)
            form.set_kind(self.kind.value)

        @self.speed.on_update
        @guard
        def _(_event) -> None:
            if form.suppressed:
                return
            form.set(("trajectory:spline", "times"), None, rerun=False)
            form.set(("trajectory:spline", "speed"), float(self.speed.value))

        @self.add_wp.on_click
        @guard
        def _(_event) -> None:
            self.add_waypoint()

        @self.remove_wp.on_click
        @guard
        def _(_event) -> None:
            self.remove_waypoint()

        form.load_hooks.append(self._after_load)
        self._after_load()

    # -- typed access ---------------------------------------------------------------------
    @property
    def waypoints(self) -> list[tuple[float, float]]:
        return [tuple(map(float, p)) for p in self._form.trajectories["spline"]["waypoints"]]

    def _spline(self) -> dict:
        return self._form.trajectories["spline"]

    def _show_kind(self, kind: str) -> None:
        for k, folder in self.folders.items():
            folder.visible = k == kind

    def _after_load(self) -> None:
        kind = self._form.kind
        self.kind.value = kind
        self._show_kind(kind)
        speed = self._spline().get("speed")
        if speed is not None:
            self.speed.value = float(min(max(speed, self.speed.min), self.speed.max))
        self._refresh_waypoint_text()
        self._on_waypoints()

    def _refresh_waypoint_text(self) -> None:
        pts = self.waypoints
        times = self._spline().get("times")
        rows = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in pts[:12]) + (" …" if len(pts) > 12 else "")
        mode = "given knot times" if times else f"speed {self._spline().get('speed') or 1.0:g} m/s"
        self.waypoint_text.content = f"**{len(pts)} waypoints** ({mode}): {rows}"

    # -- edits ----------------------------------------------------------------------------
    def move_waypoint(self, index: int, x: float, y: float) -> None:
        pts = self.waypoints
        if not (0 <= index < len(pts)) or not (math.isfinite(x) and math.isfinite(y)):
            return
        if abs(pts[index][0] - x) < 1e-9 and abs(pts[index][1] - y) < 1e-9:
            return
        pts[index] = (float(x), float(y))
        self._form.set(("trajectory:spline", "waypoints"), [list(p) for p in pts], rerun=self._form.kind == "spline")
        self._refresh_waypoint_text()

    def add_waypoint(self) -> None:
        pts = self.waypoints
        if len(pts) >= MAX_WAYPOINTS:
            raise ValueError(f"at most {MAX_WAYPOINTS} waypoints")
        if len(pts) >= 2:
            (x0, y0), (x1, y1) = pts[-2], pts[-1]
            pts.append((2 * x1 - x0, 2 * y1 - y0))
        else:
            x1, y1 = pts[-1] if pts else (0.0, 0.0)
            pts.append((x1 + 4.0, y1))
        self._set_points(pts)

    def remove_waypoint(self) -> None:
        pts = self.waypoints
        if len(pts) <= 2:
            raise ValueError("a spline needs at least 2 waypoints")
        self._set_points(pts[:-1])

    def _set_points(self, pts) -> None:
        spline = self._spline()
        times = spline.get("times")
        if times is not None:
            self._form.set(("trajectory:spline", "times"), None, rerun=False)
            if spline.get("speed") is None:
                self._form.set(("trajectory:spline", "speed"), float(self.speed.value), rerun=False)
        self._form.set(("trajectory:spline", "waypoints"), [list(p) for p in pts], rerun=False)
        self._refresh_waypoint_text()
        self._on_waypoints()
        if self._form.kind == "spline":
            self._form.changed()
