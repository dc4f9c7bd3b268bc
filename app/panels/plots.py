"""Plots panel: the uPlot charts of :data:`app.views.charts.PLOTS` in a column of their own.

The table, the series and the scales are the charts' view-model (app/views/charts.py) and their pixel
sizes the screen's geometry (app/views/geometry.py); this module draws them with viser. Each run sends a
simplified copy of its series (app/views/simplify.py). The playback time is shown by a separate, tiny
"playhead" chart with the same x range, so moving the marker sends 4 numbers and never resends the
data of the big charts.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser
import viser.uplot as uplot

from ..views import charts
from ..views.charts import (
    AUTO_WINDOW,
    DISPLAY_ORDER,
    PIN_SERIES,
    SYMLOG_CHARTS,
    TIME_LABEL,
    TIME_WINDOW_OPTIONS,
    Y_INCRS,
    Lifted,
    SeriesSpec,
    log_range,
    log_ticks,
    merge_on_union,
    shown_window,
    symlog_scale,
    union_range,
    y_range,
)
from ..views.geometry import (
    AXIS_LABEL_PX,
    CHART_FONT_PX,
    CHART_PADDING,
    PLAYHEAD_HEIGHT,
    X_AXIS_TICKS_PX,
    Y_AXIS_TICKS_PX,
    Geometry,
)
from ..views.run_table import run_table_markdown
from .base import Panel, PanelContext
from .form import set_value

if TYPE_CHECKING:
    from ..scene.overlay import PinnedRun
    from ..views.run import RunView

__all__ = ["PLAYHEAD_HEX", "LECTURE_CSS", "ChartView", "axes_for", "uplot_series", "PlotsPanel"]


@dataclass(frozen=True)
class ChartView:
    """How the charts are shown, besides their runs (:meth:`PlotsPanel.chart_view`)."""

    window: str  # one of TIME_WINDOW_OPTIONS
    log_error: bool
    top: tuple[str, ...]  # chart keys brought to the top


PLAYHEAD_HEX = "#e03131"
LECTURE_CSS = (
    "<style>.uplot .u-legend{font-size:19px !important;margin:0 !important}"
    ".uplot .u-title{font-size:21px !important}</style>"
)


def axes_for(y_label: str, lecture: bool, *, y_visible: bool = True) -> tuple[uplot.Axis, uplot.Axis]:
    """The time and y axes with their labels and units; fixed sizes (app/views/geometry.py) so the time
    axes of every chart and of the playhead strip line up; 18 px and more in the lecture layout."""
    px = CHART_FONT_PX[lecture]
    font = f"{px}px system-ui, sans-serif"
    label_font = f"bold {px}px system-ui, sans-serif"
    label_size = AXIS_LABEL_PX[lecture]
    x = uplot.Axis(
        label=TIME_LABEL, font=font, labelFont=label_font, labelSize=label_size, size=X_AXIS_TICKS_PX[lecture]
    )
    y = uplot.Axis(label=y_label, font=font, labelFont=label_font, labelSize=label_size, size=Y_AXIS_TICKS_PX[lecture])
    y["incrs"] = Y_INCRS
    if not y_visible:
        y["stroke"] = "rgba(0,0,0,0)"
        y["grid"] = {"show": False}
        y["ticks"] = {"show": False}
    return x, y


def uplot_series(specs: list[SeriesSpec] | tuple[SeriesSpec, ...]) -> tuple[uplot.Series, ...]:
    out = [uplot.Series(label=TIME_LABEL)]
    for s in specs:
        # no point markers: a simplified curve has few points, and markers would hide its shape
        entry = uplot.Series(label=s.label, stroke=s.color, width=s.width, points={"show": False})
        if s.dash:
            entry["dash"] = tuple(s.pattern)
        out.append(entry)
    return tuple(out)


def _digest(value: object) -> bytes:
    """A fingerprint of what a chart property would send (arrays by content)."""
    h = hashlib.blake2b(digest_size=16)
    if isinstance(value, tuple) and value and isinstance(value[0], np.ndarray):
        for a in value:
            a = np.ascontiguousarray(a, dtype=np.float64)
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
    else:
        h.update(repr(value).encode())
    return h.digest()


_EMPTY2 = (np.array([0.0, 1.0]),)


def _named(s: SeriesSpec, name: str) -> SeriesSpec:
    """``s`` labelled with its run's name: ``"τ_f λ = 0.5"`` (the label's first word, then the name)."""
    return SeriesSpec(f"{s.label.split(' ')[0]} {name}", s.unit, s.source, s.color, s.dash, s.pattern, s.width, s.style)


def _lift_marked(s: SeriesSpec, t: np.ndarray, y: np.ndarray) -> SeriesSpec:
    """A lifted wheel's series labelled with the time its load crosses zero ("⚠ right rear wheel
    lifted (load < 0) from 0.00 s"); any other series as it is."""
    if not isinstance(s.source, Lifted):
        return s
    off = np.isfinite(y)
    when = f" from {float(t[off][0]):.2f} s" if off.any() else ""
    return SeriesSpec(f"⚠ {s.label}{when}", s.unit, s.source, s.color, s.dash, s.pattern, s.width, s.style)


def _same_pins(a: tuple[PinnedRun, ...], b: tuple[PinnedRun, ...]) -> bool:
    """The same pinned runs, labels and colours (each run's view by identity: it never changes)."""
    return len(a) == len(b) and all(
        p.view is q.view and (p.label, p.slot, p.color) == (q.label, q.slot, q.color) for p, q in zip(a, b, strict=True)
    )


class PlotsPanel(Panel):
    """The charts of one client in a column of their own (a viser panel, tab "Plots"), sized by
    :class:`app.tab.layout.ScreenLayout`: one uPlot chart per entry of :data:`~app.views.charts.PLOTS`, a playhead strip
    on the charts' time axis, an enlarge button per chart, "Time window" and "symlog torque axis" above
    the charts, and under the first two "lock y-axes", "log error axis" and the table of the runs on
    screen."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        self.plots = charts.PLOTS  # read when built: the table as it is now
        self.specs = {spec.key: spec for spec in self.plots}
        order = [k for k in DISPLAY_ORDER if k in self.specs] + [k for k in self.specs if k not in DISPLAY_ORDER]
        self.lecture = False
        self.geometry: Geometry | None = None  # once laid out (app/tab/layout.py)
        self.enlarged: str | None = None
        self._view: RunView | None = None
        self._sizes: dict[str, tuple[int, int]] | None = None  # each chart's plot area [px], as drawn now
        self._pins: tuple[PinnedRun, ...] = ()
        self._current = ""  # the run on screen's name beside the pins (app/views/run_names.py)
        self._order = order
        self._top_orders: tuple[float, ...] | None = None  # the options' places above the charts
        self._chart_orders: dict[str, tuple[float, float]] | None = None  # each chart's and button's, as built
        self.top: tuple[str, ...] = ()  # the charts brought to the top (bring_to_top)
        self._locked: dict[str, tuple[float, float]] = {}
        self._sent: dict[tuple[str, str], bytes] = {}
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        self.enlarge_buttons: dict[str, viser.GuiButtonHandle] = {}
        self.covered = False  # another view (the controller comparison) has the column: see cover()
        self.window = gui.add_panel()
        self.tab = self.window.add_tab("Plots", viser.Icon.CHART_LINE)  # other views may add to the column
        with self.tab:
            self.lecture_css = gui.add_html(LECTURE_CSS, visible=False)
            # above the charts: how the two that carry the lesson are read, before the eye reaches them
            self.time_window = gui.add_dropdown(
                "Time window",
                TIME_WINDOW_OPTIONS,
                initial_value=AUTO_WINDOW,
                hint="the whole run, or its transient: the first 6/λ s (where the error decays); auto: the "
                "transient when it is under 15 % of the run",
            )
            self.time_window.on_update(self.ctx.guard(lambda _e: self._render()))
            self.symlog = gui.add_checkbox(
                "symlog torque axis",
                False,
                hint="a symmetric log torque axis: λ = 8's tens of N m and λ = 0.5's tenths both readable",
            )
            self.symlog.on_update(self.ctx.guard(lambda _e: self._render()))
            x_axis, y_axis = axes_for("", False, y_visible=False)
            self.playhead = gui.add_uplot(
                data=(np.array([0.0, 0.0]), np.array([0.0, 1.0])),
                series=(
                    uplot.Series(label=TIME_LABEL),
                    uplot.Series(label="playback time", stroke=PLAYHEAD_HEX, width=4),
                ),
                scales={
                    "x": uplot.Scale(time=False, auto=False, range=(0.0, 1.0)),
                    "y": uplot.Scale(auto=False, range=(0.0, 1.0)),
                },
                axes=(x_axis, y_axis),
                legend=uplot.Legend(show=False),
                height=PLAYHEAD_HEIGHT[False],
                padding=CHART_PADDING,
            )
            for n, key in enumerate(order):
                spec = self.specs[key]
                # An explicit x range (the run's time span), not an auto one: viser's client keeps an
                # auto x range *relative* to the data, and a chart re-created after a layout change
                # could keep showing the placeholder's [0, 1] window of a 20 s run.
                self.handles[key] = gui.add_uplot(
                    data=_EMPTY2 + tuple(np.zeros(2) for _ in spec.series),
                    series=uplot_series(spec.series),
                    title=spec.title,
                    scales=self._scales((0.0, 1.0), (0.0, max(spec.min_span, 1e-3))),
                    axes=axes_for(spec.y_label, False),
                    legend=uplot.Legend(show=True, live=False),
                    aspect=spec.aspect,
                    padding=CHART_PADDING,
                )
                button = gui.add_button(f"Enlarge {spec.short or spec.title}", icon=viser.Icon.MAXIMIZE, color="gray")
                button.on_click(ctx.guard(functools.partial(self._enlarge_clicked, key)))
                self.enlarge_buttons[key] = button
                if n == 1:  # under the two charts that carry the paper's message
                    self._add_options(gui)
            if len(order) < 2:
                self._add_options(gui)

    def _add_options(self, gui: viser.GuiApi) -> None:
        self.lock = gui.add_checkbox(
            "lock y-axes",
            False,
            hint="keep each chart's y range when a control changes (it only grows), so runs compare by eye",
        )
        self.lock.on_update(self.ctx.guard(lambda _e: self._lock_changed()))
        self.log_error = gui.add_checkbox(
            "log error axis",
            False,
            hint="draw the tracking error on a log axis: a floor of millimetres shows beside the metres of the start",
        )
        self.log_error.on_update(self.ctx.guard(lambda _e: self._log_changed()))
        self.table = gui.add_markdown("", visible=False)

    # -- scales -------------------------------------------------------------------------
    @staticmethod
    def _scales(
        x: tuple[float, float], y: tuple[float, float], *, log: bool = False, linear: float | None = None
    ) -> dict[str, uplot.Scale]:
        """The x and y scales; ``log``: a log10 y axis (the error chart's); ``linear``: a symmetric
        log (arcsinh) y axis, linear within ±linear (the torques')."""
        y_scale = uplot.Scale(auto=False, range=(float(y[0]), float(y[1])))
        if log:
            y_scale["distr"] = 3
            y_scale["log"] = 10
        elif linear is not None:
            y_scale["distr"] = 4
            y_scale["asinh"] = float(linear)
        return {"x": uplot.Scale(time=False, auto=False, range=(float(x[0]), float(x[1]))), "y": y_scale}

    def _error_axes(self, log: tuple[float, float] | None) -> tuple[uplot.Axis, uplot.Axis]:
        """The error chart's axes; on a log axis over ``log`` its y ticks are the decades, labelled."""
        x, y = axes_for(self.specs["error"].y_label, self.lecture)
        if log is not None:
            splits, labels = log_ticks(log)
            y["splits"] = splits
            y["values"] = labels
        return x, y

    def _log_changed(self) -> None:
        self._locked.pop("error", None)  # a locked linear range means nothing on a log axis
        self._render()

    def set_view(self, window: str, log_error: bool, top: Sequence[str] = ()) -> None:
        """Open the charts in the time window ``window`` (one of :data:`TIME_WINDOW_OPTIONS`), the error
        chart on a log axis when ``log_error``, the charts ``top`` (keys) first in the column, the
        others in their own order (a preset's own view, app/tab/session.py); each control's own
        callback redraws."""
        set_value(self.time_window, window)
        set_value(self.log_error, bool(log_error))
        self.bring_to_top(top)

    def bring_to_top(self, keys: Sequence[str]) -> None:
        """Put the charts ``keys`` (with their enlarge buttons) at the top of the column, in that order,
        above the first chart of :data:`DISPLAY_ORDER`; the rest keep their places (none: the column
        as it was built)."""
        if self._chart_orders is None:
            self._chart_orders = {
                k: (float(h.order), float(self.enlarge_buttons[k].order)) for k, h in self.handles.items()
            }
        first = self._chart_orders[self._order[0]][0]
        top = [k for k in keys if k in self.handles]
        self.top = tuple(top)
        for key, (chart, button) in self._chart_orders.items():
            if key in top:  # between the playhead strip and the first chart (orders are 1 apart)
                chart = first - 0.5 + 0.1 * top.index(key) / len(top)
                button = chart + 0.01
            for handle, order in ((self.handles[key], chart), (self.enlarge_buttons[key], button)):
                if handle.order != order:
                    handle.order = order
        self._apply_sizes()

    def _lock_changed(self) -> None:
        if not self.lock.value:
            self._locked.clear()
        self._render()

    # -- what the session calls -----------------------------------------------------------
    def close(self) -> None:
        """The tab closed: let go of the run and the pinned runs now (the session itself waits for
        the cyclic collector, app/server/trimmer.py)."""
        self._view = None
        self._pins = ()

    def show(self, view: RunView) -> None:
        self._view = view
        self._render()

    def show_pins(self, pins: Sequence[PinnedRun], current: str = "") -> None:
        """Draw each pinned run's curves (error, torques, steering) in its colour, labelled with its
        label, on the union of its and the current run's times; ``current``: the run on screen's
        name beside them (its curves carry it too)."""
        pins = tuple(pins)
        if _same_pins(pins, self._pins) and current == self._current:  # a publish asks every time
            return
        self._pins = pins
        self._current = current
        self._render()

    @property
    def time_window_value(self) -> str:
        """The ``Time window`` chosen (a follower shows the presenter's)."""
        return str(self.time_window.value)

    def chart_view(self) -> ChartView:
        """What a presenter's class must see as it does: the ``Time window``, the log error axis
        and the charts brought to the top (a preset's own view)."""
        return ChartView(self.time_window_value, bool(self.log_error.value), self.top)

    def set_chart_view(self, view: ChartView) -> None:
        """Show the charts as ``view`` says (a follower, and the follower given its own back)."""
        self.set_window(view.window)
        if bool(self.log_error.value) != view.log_error:
            set_value(self.log_error, view.log_error)
        if self.top != view.top:
            self.bring_to_top(view.top)

    def set_window(self, window: str) -> None:
        """Choose ``Time window`` ``window`` (one of its options); the charts are drawn again."""
        if window in TIME_WINDOW_OPTIONS and self.time_window.value != window:
            set_value(self.time_window, window)

    def set_time(self, t: float, *, scrubbed: bool = False) -> None:
        """Move the playback marker: a 2-point vertical line (4 floats on the wire)."""
        t = float(t)
        self.playhead.data = (np.array([t, t]), np.array([0.0, 1.0]))

    def set_lecture(self, on: bool) -> None:
        """Chart text at 18 px and more (axes on the canvas, legends and titles by CSS)."""
        self.lecture = bool(on)
        self.lecture_css.visible = self.lecture
        self._put_prop(self.playhead, "playhead", "axes", axes_for("", self.lecture, y_visible=False))
        self._put_prop(self.playhead, "playhead", "height", PLAYHEAD_HEIGHT[self.lecture])
        for key, handle in self.handles.items():
            self._put_prop(handle, key, "axes", axes_for(self.specs[key].y_label, self.lecture))
        self._render()  # a log axis keeps its decade ticks

    def apply_geometry(self, geometry: Geometry) -> None:
        """Size the charts for ``geometry`` (the layout docks the column, app/tab/layout.py)."""
        self.geometry = geometry
        self._place_options(geometry.landscape)
        self._apply_sizes()

    def _place_options(self, landscape: bool) -> None:
        """The options ("Time window", "symlog torque axis") above the charts, but under the error chart
        on a phone on its side: there the error chart's plot takes the column's height below the strip."""
        options = (self.time_window, self.symlog)
        if self._top_orders is None:
            self._top_orders = tuple(float(h.order) for h in options)
        under = float(self.enlarge_buttons[self._order[0]].order)
        for k, handle in enumerate(options):
            order = under + 1e-3 * (k + 1) if landscape else self._top_orders[k]
            if handle.order != order:
                handle.order = order

    def cover(self, on: bool) -> None:
        """Hide the run's charts and their options while another view (app/panels/compare.py) shows
        its own in this column (``on``), or show them again; the run's data keep being updated."""
        self.covered = bool(on)
        self.playhead.visible = self.lock.visible = self.time_window.visible = not self.covered
        self.symlog.visible = self.log_error.visible = not self.covered
        self._show_table()
        self._apply_sizes()

    # -- enlarge ----------------------------------------------------------------------------
    def _enlarge_clicked(self, key: str, _event: object) -> None:
        self._toggle_enlarge(key)

    def _toggle_enlarge(self, key: str) -> None:
        self.enlarged = None if self.enlarged == key else key
        self._apply_sizes()

    def plot_area(self, key: str) -> tuple[int, int]:
        """``(width, height)`` [px] chart ``key``'s curves are drawn in as laid out now (the charts
        brought to the top and the enlarged one drawn taller): what the run's charts are simplified
        for (the layout's ``chart_pixels``), and what :meth:`_apply_sizes` tells the session of."""
        g = self.geometry
        if g is None:
            raise RuntimeError("the plots panel is not laid out yet (app/tab/layout.py lays it out first)")
        return g.plot_area(key, self.top, self.enlarged)

    def _apply_sizes(self) -> None:
        g = self.geometry
        if g is None:
            return
        big = self.enlarged
        # The run on screen was simplified for the plot areas it was made for: a chart drawn taller
        # (enlarged, brought to the top, a bigger window) would show its curves off by more than the
        # half pixel the simplification promises, until the next run; the session simplifies it again.
        sizes = {key: self.plot_area(key) for key in self.handles}
        if sizes != self._sizes:
            resized = self._sizes is not None and self._view is not None
            self._sizes = sizes
            if resized:
                self.ctx.actions.charts_resized()
        for key, handle in self.handles.items():
            spec = self.specs[key]
            visible = (big is None or key == big) and not self.covered
            handle.visible = visible
            self._put_prop(handle, key, "height", g.drawn_height(key, self.top, big))
            label = "Show all charts" if big == key else f"Enlarge {spec.short or spec.title}"
            button = self.enlarge_buttons[key]
            button.visible = visible
            if button.label != label:
                button.label = label

    # -- the runs' table ------------------------------------------------------------------------
    def _show_table(self) -> None:
        """The table of the run on screen and its pins (app/views/run_table.py), while there are pins."""
        view = self._view
        rows = []
        if view is not None and view.row is not None:
            rows.append((f"{self._current or 'this run'} (on screen)", view.row))
            rows += [(p.label, p.view.row) for p in self._pins if p.view is not None and p.view.row is not None]
        table = run_table_markdown(rows) if len(rows) > 1 else ""
        content = f"**Runs on screen**\n\n{table}" if table else ""
        if self.table.content != content:
            self.table.content = content
        visible = bool(content) and not self.covered
        if self.table.visible != visible:
            self.table.visible = visible

    # -- drawing ------------------------------------------------------------------------------
    def _put_prop(self, handle: viser.GuiUplotHandle, key: str, prop: str, value: object) -> bool:
        """Assign ``handle.<prop> = value`` unless it equals what this chart last sent."""
        digest = _digest(value)
        if self._sent.get((key, prop)) == digest:
            return False
        self._sent[(key, prop)] = digest
        setattr(handle, prop, value)
        return True

    def _render(self) -> None:
        view = self._view
        if view is None:
            return
        data = view.plots
        pins = [p for p in self._pins if p.view is not None]
        duration = max([data.duration] + [p.view.plots.duration for p in pins])
        x = shown_window(self.time_window.value, data, duration, [p.view.plots for p in pins])
        self._show_table()
        for key, arrays in data.all().items():
            handle = self.handles.get(key)
            if handle is None:
                continue
            spec = self.specs[key]
            # a series that is one gap (the commanded torques without actuator limits) is left out,
            # so the legend names only what is drawn
            drawn = [i for i, y in enumerate(arrays[1:]) if np.isfinite(y).any()] or [0]
            wanted = PIN_SERIES.get(key, ())
            named = self._current if pins and wanted else ""
            specs = [
                _named(spec.series[i], named)
                if named and i in wanted
                else _lift_marked(spec.series[i], arrays[0], arrays[1 + i])
                for i in drawn
            ]
            runs = [(arrays[0],) + tuple(arrays[1 + i] for i in drawn)]
            for pin in pins if wanted else ():
                theirs = pin.view.plots.series.get(key)
                if theirs is None:
                    continue
                runs.append((theirs[0],) + tuple(theirs[1 + i] for i in wanted))
                specs += [_named(spec.series[i].styled(pin.slot), pin.label) for i in wanted]
            merged = merge_on_union(runs)
            log = key == "error" and bool(self.log_error.value)
            linear: float | None = None
            if log:
                y = log_range(merged[1:])
            elif key in SYMLOG_CHARTS and self.symlog.value:
                lo, hi, linear = symlog_scale(merged[1:])
                y = (lo, hi)
            else:
                y = y_range(merged[1:], spec.min_span, spec.nonneg)
            if self.lock.value:
                y = union_range(self._locked.get(key), y)
                self._locked[key] = y
                if linear is not None:  # the lock may have widened it: the same decades below its top
                    linear = symlog_scale([np.array(y)])[2]
            self._put_prop(handle, key, "series", uplot_series(specs))
            if key == "error":
                self._put_prop(handle, key, "axes", self._error_axes(y if log else None))
            self._put_prop(handle, key, "scales", self._scales(x, y, log=log, linear=linear))
            self._put_prop(handle, key, "data", merged)
        self._put_prop(
            self.playhead,
            "playhead",
            "scales",
            {"x": uplot.Scale(time=False, auto=False, range=x), "y": uplot.Scale(auto=False, range=(0.0, 1.0))},
        )
