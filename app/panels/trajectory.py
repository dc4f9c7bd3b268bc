"""Path folder: the `Trajectory` dropdown (the kinds of :data:`wmr_core.trajectories.TRAJECTORIES`),
the run duration, each kind's parameters (built from its class's fields) and the spline's
waypoints (dragged as gizmos in the 3D view, added/removed with buttons here)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import viser

from wmr_core import Scenario
from wmr_core.fields import field_spec
from wmr_core.trajectories import TRAJECTORIES

from .base import Panel, PanelContext
from .form import Handle, add_field_control, set_value, trajectory_kinds

if TYPE_CHECKING:
    from ..views.run import RunView

#: A GUI limit (the model takes up to wmr_core.trajectories.MAX_WAYPOINTS): gizmos stay usable.
GUI_MAX_WAYPOINTS = 24

#: Values shown for fields whose default is None (computed by the model): the spline's 1 m/s.
INITIAL = {"spline": {"speed": 1.0}}
#: Keys set together with a field: a spline speed replaces given knot times.
ALSO = {"spline": {"speed": {"times": None}}}


class TrajectoryPanel(Panel):
    """The trajectory kind, the duration, one parameters folder per kind, and the waypoints."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        self._form = form
        self._on_waypoints = ctx.actions.sync_waypoints
        self.folders: dict[str, viser.GuiFolderHandle] = {}
        self.params: dict[str, dict[str, Handle]] = {}
        with gui.add_folder("Path"):  # not "Trajectory": that label belongs to the dropdown
            self.kind = gui.add_dropdown("Trajectory", options=trajectory_kinds(), initial_value=form.kind)
            # "Duration [s]", 1-60 s in 0.5 s steps: the field's declaration (wmr_core.scenario.Scenario.duration)
            self.duration = form.bind(add_field_control(gui, field_spec(Scenario, "duration")), "duration", guard=guard)
            for kind in trajectory_kinds():
                with gui.add_folder(f"{kind.capitalize()} parameters") as f:
                    self.folders[kind] = f
                    self.params[kind] = form.bind_fields(
                        gui,
                        TRAJECTORIES.get(kind),
                        f"trajectory:{kind}",
                        guard,
                        initial=INITIAL.get(kind),
                        also=ALSO.get(kind),
                    )
                    if kind == "spline":
                        self._add_waypoint_controls(gui)

        @self.kind.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if form.suppressed:
                return
            self._show_kind(self.kind.value)
            form.set_kind(self.kind.value)

        @self.add_wp.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            self.add_waypoint()

        @self.remove_wp.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            self.remove_waypoint()

        form.load_hooks.append(self._after_load)
        self._after_load(notify=False)  # the session shows the gizmos once it is built

    def _add_waypoint_controls(self, gui: viser.GuiApi) -> None:
        self.waypoint_text = gui.add_markdown("")
        self.add_wp = gui.add_button("Add waypoint", icon=viser.Icon.PLUS)
        self.remove_wp = gui.add_button("Remove last waypoint", icon=viser.Icon.MINUS)
        gui.add_markdown("_Drag the gizmos in the 3D view to move waypoints._")

    # -- typed access ---------------------------------------------------------------------
    @property
    def waypoints(self) -> list[tuple[float, float]]:
        return [(float(p[0]), float(p[1])) for p in self._form.trajectories["spline"]["waypoints"]]

    def param(self, kind: str, name: str) -> Handle:
        """The control of ``kind``'s field ``name`` (``param("circle", "radius")``)."""
        return self.params[kind][name]

    def _spline(self) -> dict[str, Any]:
        return self._form.trajectories["spline"]

    def _show_kind(self, kind: str) -> None:
        for k, folder in self.folders.items():
            folder.visible = k == kind

    def _after_load(self, notify: bool = True) -> None:
        kind = self._form.kind
        set_value(self.kind, kind)
        self._show_kind(kind)
        self._refresh_waypoint_text()
        if notify:
            self._on_waypoints()

    def _refresh_waypoint_text(self) -> None:
        pts = self.waypoints
        times = self._spline().get("times")
        rows = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in pts[:12]) + (" …" if len(pts) > 12 else "")
        mode = "given knot times" if times else f"speed {self._spline().get('speed') or 1.0:g} m/s"
        self.waypoint_text.content = f"**{len(pts)} waypoints** ({mode}): {rows}"

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps the trajectory kind and its parameters; the duration and the
        waypoint buttons are hidden (the gizmos in the 3D view still move the waypoints)."""
        for handle in (self.duration, self.add_wp, self.remove_wp):
            handle.visible = not on

    # -- constraints ------------------------------------------------------------------------
    def show(self, view: RunView) -> None:
        """R's slider starts above the vehicle's l_r (a circle needs R > l_r, docs/physics.md §5b)."""
        self.follow_l_r(float(view.scenario.vehicle.l_r))

    def follow_l_r(self, l_r: float) -> None:
        """Set the circle radius slider's minimum to the first step above ``l_r`` [m]."""
        radius = self.param("circle", "radius")
        if not isinstance(radius, (viser.GuiSliderHandle, viser.GuiNumberHandle)):
            return
        spec = field_spec(TRAJECTORIES.get("circle"), "radius")
        step = spec.step or 0.05
        lo = max(spec.gui_min, round(math.floor(l_r / step + 1e-9) * step + step, 10))
        if radius.min is not None and abs(radius.min - lo) > 1e-12 and lo <= float(radius.value):
            radius.min = lo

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
        if len(pts) >= GUI_MAX_WAYPOINTS:
            raise ValueError(f"at most {GUI_MAX_WAYPOINTS} waypoints in the lab")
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

    def _set_points(self, pts: list[tuple[float, float]]) -> None:
        spline = self._spline()
        times = spline.get("times")
        if times is not None:
            self._form.set(("trajectory:spline", "times"), None, rerun=False)
            if spline.get("speed") is None:
                self._form.set(("trajectory:spline", "speed"), float(self.param("spline", "speed").value), rerun=False)
        self._form.set(("trajectory:spline", "waypoints"), [list(p) for p in pts], rerun=False)
        self._refresh_waypoint_text()
        self._on_waypoints()
        if self._form.kind == "spline":
            self._form.changed()
