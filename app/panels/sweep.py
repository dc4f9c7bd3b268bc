"""Sweep folder: a λ fan or a Monte Carlo study of the tab's scenario, drawn in the 3D view and charted.

Choose a numeric field of the scenario (:func:`app.views.sweep.sweep_parameters`), its range and
the number of runs (a grid), or a seeded Monte Carlo over the payload and the lateral start
offset; ``Run sweep`` runs it on the server's sweep lane (:attr:`SweepHost.sweep_executor`), one
run at a time, ``Cancel sweep`` stops it (the finished runs are kept and drawn). The 3D view shows
the fan (one line-segments node per run under ``/sweep/``, coloured by the swept value, with a
colour bar and its ticks floating at the 3D view's bottom-left corner, beside the fan), the charts
each metric against the swept value (a Monte Carlo study's as a scatter), ``Load run`` puts a run's scenario
into the form (the tab's normal run path) and ``Download sweep CSV`` sends the table.

Bounded per tab: at most :data:`app.views.sweep.MAX_RUNS` runs, the fan within
:data:`app.views.sweep.FAN_BYTES`; a new sweep cancels the tab's running one.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Executor
from typing import Any, Literal, Protocol, cast

import numpy as np
import viser
import viser.uplot as uplot
from viser._gui_handles import GuiProgressBarHandle  # not re-exported by viser 1.1

from wmr_core import Scenario
from wmr_core.errors import ScenarioError, describe_error
from wmr_core.sweep import SweepProgress, SweepTable, sweep
from wmr_core.sweep.definition import point_data

from ..scene.overlay import OverlayPath, PathLayer
from ..views.charts import Y_INCRS
from ..views.colors import LIMIT_HEX, series_hex
from ..views.geometry import AXIS_LABEL_PX, CHART_FONT_PX, CHART_PADDING, X_AXIS_TICKS_PX, Y_AXIS_TICKS_PX
from ..views.sweep import (
    CHARTS,
    FAN_POINTS,
    MAX_RUNS,
    ChartData,
    SweepParameter,
    SweepView,
    prepare_sweep_view,
    sweep_parameters,
)
from .base import Panel, PanelContext
from .form import set_value

__all__ = ["SweepPanel", "SweepHost", "MODES", "NO_RUN", "PROGRESS_INTERVAL_S", "SWEEP_NICE"]

log = logging.getLogger(__name__)

#: The two kinds of study.
MODES = ("grid", "Monte Carlo")
#: The run chooser's first entry (no run chosen).
NO_RUN = "(choose a run)"
#: Seconds between progress-bar updates (bounds the messages a long sweep sends).
PROGRESS_INTERVAL_S = 0.1
#: How much lower a sweep's own thread runs when the host has no lane (Linux nice).
SWEEP_NICE = 10
#: The chart series' colours (app/views/colors.py): the metrics as the run on screen's series 0, 1, 2 (its
#: hue family; the later ones dashed too), the "⚠ tipping" marks its member 3, the reference curve
#: dashed in the limit's grey.
_SERIES_COLORS = tuple(series_hex(0, i) for i in range(3))
_TIPPING_COLOR = series_hex(0, 3)
_REFERENCE_COLOR = LIMIT_HEX
_DASHES = ((), (8.0, 5.0), (2.0, 4.0))
#: The colour bar's floating panel: width [CSS px] and gap from the 3D view's bottom-left corner.
COLORBAR_WIDTH = 300
COLORBAR_GAP = 12


def _set_progress(bar: GuiProgressBarHandle, percent: float) -> None:
    """Move the progress bar to ``percent`` (0-100)."""
    bar.value = percent  # type: ignore[misc]  # viser declares the setter on a base mypy does not see


class SweepHost(Protocol):
    """What the panel needs of its session beyond :class:`~app.panels.base.Actions`."""

    client: viser.ClientHandle
    sweep_executor: Executor | None

    def notify(self, title: str, body: str, color: Literal["red", "yellow", "green"] = "red") -> None: ...

    def sweep_shown(self, view: SweepView) -> None:
        """A sweep was drawn (a presenter's followers see it too)."""


def fan_paths(view: SweepView) -> list[OverlayPath]:
    """The fan of ``view``: one path per run, in its colour (a tab's own scene or the presenter's)."""
    return [OverlayPath(f"run_{path.index:04d}", path.segments, path.color, 2.0) for path in view.fan]


def _points(color: str, size: float, fill: str) -> uplot.Series_Points:
    return uplot.Series_Points(show=True, size=size, width=2, stroke=color, fill=fill)


def _chart_series(data: ChartData, x_label: str) -> tuple[uplot.Series, ...]:
    """The series of one chart: the metrics as lines through their points (a scatter's as points
    only), the tipping marks as open points only, the reference as a dashed line. A series of
    points only has a line width of 0: uPlot strokes no line then, and its legend marker takes
    the points' colour (NaN is no gap to uPlot, so gaps could not keep samples apart)."""
    out = [uplot.Series(label=x_label)]
    kinds = data.kinds or ("metric",) * len(data.labels)
    for i, (label, kind) in enumerate(zip(data.labels, kinds, strict=True)):
        if kind == "reference":
            entry = uplot.Series(label=label, stroke=_REFERENCE_COLOR, width=2, dash=(6.0, 4.0))
            entry["points"] = {"show": False}
        elif kind == "tipping":
            entry = uplot.Series(label=label, stroke=_TIPPING_COLOR, width=0)
            entry["points"] = _points(_TIPPING_COLOR, 11, "#ffffff")
        else:
            color = _SERIES_COLORS[i % 3]
            entry = uplot.Series(label=label, stroke=color, width=0 if data.scatter else 2)
            entry["points"] = _points(color, 8 if data.scatter else 5, color)
            if i % 3 and not data.scatter:
                entry["dash"] = _DASHES[i % 3]
        out.append(entry)
    return tuple(out)


def _axes(x_label: str, y_label: str) -> tuple[uplot.Axis, uplot.Axis]:
    """The swept value's axis and the metric's, labelled, at the charts' fonts and sizes (app/views/geometry.py)."""
    px = CHART_FONT_PX[False]
    font, label_font = f"{px}px system-ui, sans-serif", f"bold {px}px system-ui, sans-serif"
    size = AXIS_LABEL_PX[False]
    x = uplot.Axis(label=x_label, font=font, labelFont=label_font, labelSize=size, size=X_AXIS_TICKS_PX[False])
    y = uplot.Axis(label=y_label, font=font, labelFont=label_font, labelSize=size, size=Y_AXIS_TICKS_PX[False])
    y["incrs"] = Y_INCRS
    return x, y


class SweepPanel(Panel):
    """The Sweep folder of one tab, its fan in the 3D view and its background sweep."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard = ctx.gui, ctx.guard
        self.host = cast(SweepHost, ctx.actions)
        scenario = ctx.form.scenario_or_none() or Scenario()
        self.parameters: dict[str, SweepParameter] = sweep_parameters(scenario)
        self._lock = threading.Lock()
        self._cancel: threading.Event | None = None
        self._thread: threading.Thread | None = None
        self._last_progress = 0.0
        self.last_progress: SweepProgress | None = None  # the newest, unthrottled (tools, tests)
        self.table: SweepTable | None = None
        self.view: SweepView | None = None
        self.mirroring = False  # the charts show the presenter's sweep (this tab follows it)
        self.base: dict[str, Any] = {}
        # The fan draws through the lab's one overlay layer (app/scene/overlay.py): a re-run of the same
        # sweep sends only the paths that changed.
        self.fan = PathLayer(self.host.client.scene, "/sweep")
        # The colour bar floats over the 3D view beside the fan, in a panel of its own made with the
        # first fan (app/scene/legend.py floats the legend the same way at the top-right).
        self._gui = gui
        self.colorbar_panel: viser.PanelHandle | None = None
        self.colorbar: viser.GuiHtmlHandle | None = None
        self.closed = False
        first = self.parameters.get("controller.lam") or next(iter(self.parameters.values()))
        with gui.add_folder("Sweep", expand_by_default=False):
            self.mode = gui.add_dropdown("Sweep mode", MODES, initial_value=MODES[0])
            self.parameter = gui.add_dropdown(
                "Sweep parameter",
                tuple(p.option for p in self.parameters.values()),
                initial_value=first.option,
                hint="the numeric field of the scenario that each run varies",
            )
            self.low = gui.add_number("Sweep from", initial_value=first.low, step=0.01)
            self.high = gui.add_number("Sweep to", initial_value=first.high, step=0.01)
            self.payload_max = gui.add_number(
                "MC payload max [kg]", initial_value=10.0, min=0.0, max=1000.0, step=0.5, visible=False
            )
            self.lateral_std = gui.add_number(
                "MC lateral offset σ [m]", initial_value=0.05, min=0.0, max=2.0, step=0.01, visible=False
            )
            self.seed = gui.add_number("MC seed", initial_value=1, min=0, max=2**31 - 1, step=1, visible=False)
            self.runs = gui.add_slider(f"Sweep runs (≤ {MAX_RUNS})", min=2, max=MAX_RUNS, step=1, initial_value=20)
            self.run_button = gui.add_button("Run sweep", icon=viser.Icon.PLAYER_PLAY)
            self.cancel_button = gui.add_button("Cancel sweep", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self.progress = gui.add_progress_bar(0.0, animated=False)
            self.status = gui.add_markdown("_no sweep yet_")
            self.colorbar_text = gui.add_markdown("", visible=False)
            self.charts: dict[str, viser.GuiUplotHandle] = {}
            for spec in CHARTS:
                placeholder = ChartData(
                    (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in spec.metrics)), spec.metrics
                )
                self.charts[spec.key] = gui.add_uplot(
                    data=placeholder.arrays,
                    series=_chart_series(placeholder, first.title),
                    title=spec.title,
                    scales={"x": uplot.Scale(time=False, auto=True)},  # the swept value, not a date
                    axes=_axes(first.title, spec.y_label),
                    legend=uplot.Legend(show=True, live=False),
                    aspect=1.4,
                    padding=CHART_PADDING,  # room above the top tick's label
                    visible=False,
                )
            self.chooser = gui.add_dropdown("Load run", (NO_RUN,), initial_value=NO_RUN, disabled=True)
            self.csv_button = gui.add_button("Download sweep CSV", icon=viser.Icon.DOWNLOAD, disabled=True)

        self.parameter.on_update(guard(lambda _e: self._parameter_chosen()))
        self.mode.on_update(guard(lambda _e: self._mode_chosen()))
        self.run_button.on_click(guard(lambda _e: self.start()))
        self.cancel_button.on_click(guard(lambda _e: self.cancel()))
        self.chooser.on_update(guard(lambda _e: self._run_chosen()))
        self.csv_button.on_click(guard(lambda _e: self.download_csv()))

    # -- the form -------------------------------------------------------------------------
    @property
    def chosen(self) -> SweepParameter:
        path = str(self.parameter.value).split(":", 1)[0]
        try:
            return self.parameters[path]
        except KeyError:  # a value the dropdown never offered (a hand-made message): one clear line
            raise ScenarioError("Sweep parameter", f"choose one of {', '.join(self.parameters)}") from None

    def _parameter_chosen(self) -> None:
        try:
            p = self.chosen
        except ScenarioError:  # snap back to an offered parameter, then say why
            set_value(self.parameter, next(iter(self.parameters.values())).option)
            raise
        set_value(self.low, p.low)
        set_value(self.high, p.high)

    def _mode_chosen(self) -> None:
        grid = self.mode.value == MODES[0]
        for handle in (self.parameter, self.low, self.high):
            handle.visible = grid
        for mc in (self.payload_max, self.lateral_std, self.seed):
            mc.visible = not grid

    def show(self, view: Any) -> None:
        """A run was published: follow the scenario's kinds in the parameter list (quietly)."""
        found = sweep_parameters(view.scenario)  # the run's kinds (the form may be mid-edit)
        if tuple(found) == tuple(self.parameters):
            return
        path = str(self.parameter.value).split(":", 1)[0]  # may be a value never offered: never raise here
        current = path if path in found else next(iter(found))
        self.parameters = found
        self.parameter.options = tuple(p.option for p in found.values())
        set_value(self.parameter, found[current].option)

    def definition(self) -> tuple[dict[str, Any], str, str, float, float]:
        """``(grid_or_samples, colour column, its label, low, high)`` of the form; bad input raises
        :class:`ScenarioError` naming the control and its allowed range."""
        n = int(self.runs.value)
        if not 2 <= n <= MAX_RUNS:
            raise ScenarioError("Sweep runs", f"must be between 2 and {MAX_RUNS}, got {n}")
        if self.mode.value == MODES[0]:
            p = self.chosen
            lo, hi = float(self.low.value), float(self.high.value)
            for label, v in (("Sweep from", lo), ("Sweep to", hi)):
                if not p.minimum <= v <= p.maximum:
                    raise ScenarioError(
                        label, f"must be between {p.minimum:g} and {p.maximum:g} for {p.path}, got {v:g}"
                    )
            if not hi > lo:
                raise ScenarioError("Sweep to", f"must be greater than Sweep from ({lo:g}), got {hi:g}")
            return {p.path: {"start": lo, "stop": hi, "num": n}}, p.path, p.title, lo, hi
        top, std = float(self.payload_max.value), float(self.lateral_std.value)
        if not top > 0:
            raise ScenarioError("MC payload max [kg]", f"must be greater than 0 and at most 1000, got {top:g}")
        base = self.ctx.form.scenario()
        fields: dict[str, Any] = {"payload": {"kind": "uniform", "low": 0.0, "high": top}}
        if std > 0:
            fields["initial.lateral"] = {"kind": "normal", "mean": base.initial.lateral, "std": std}
        samples = {"n": n, "seed": int(self.seed.value), "fields": fields}
        return samples, "payload", "Payload [kg]", 0.0, top

    # -- running --------------------------------------------------------------------------
    def start(self) -> None:
        """Start a sweep of the form's scenario (cancelling this tab's running one)."""
        base = self.ctx.form.scenario()
        spec, color_by, label, lo, hi = self.definition()
        self.cancel(wait=True)
        cancel = threading.Event()
        kwargs: dict[str, Any] = dict(series=FAN_POINTS, max_concurrency=1, cancel=cancel, progress=self._progress)
        executor = self.host.sweep_executor
        if executor is not None:  # the server's low-priority lane, shared by every tab
            kwargs["executor"] = executor
        else:  # no server: one low-priority thread of the sweep's own
            kwargs.update(workers=1, nice=SWEEP_NICE)
        with self._lock:
            self._cancel = cancel
            self.base = base.model_dump()
            self._thread = threading.Thread(
                target=self._run,
                args=(base, spec, kwargs, color_by, label, lo, hi, self.mode.value != MODES[0]),
                name="wmr-sweep-tab",
                daemon=True,
            )
            _set_progress(self.progress, 0.0)
            self.status.content = f"running {int(self.runs.value)} runs of {label} …"
            self.run_button.disabled = True
            self.cancel_button.disabled = False
            self._thread.start()

    def _run(
        self,
        base: Scenario,
        spec: dict[str, Any],
        kwargs: dict[str, Any],
        color_by: str,
        label: str,
        lo: float,
        hi: float,
        scatter: bool = False,
    ) -> None:
        try:
            table = sweep(base, spec, **kwargs)
            view = prepare_sweep_view(table, color_by, label, lo, hi, scatter=scatter)
        except Exception as exc:  # reported to the tab; the sweep thread must end cleanly
            log.exception("sweep failed")
            self._finish(None, None)
            self.host.notify("Sweep failed", describe_error(exc))
            return
        self._finish(table, view)

    def _progress(self, p: SweepProgress) -> None:
        self.last_progress = p
        now = time.monotonic()
        if p.done < p.total and now - self._last_progress < PROGRESS_INTERVAL_S:
            return
        self._last_progress = now
        if not self.closed and not self.mirroring:
            eta = f", about {p.eta:.0f} s left" if p.eta is not None else ""
            _set_progress(self.progress, 100.0 * p.done / max(1, p.total))
            self.status.content = f"{p.done} of {p.total} runs{eta}"

    def cancel(self, wait: bool = False) -> None:
        """Stop this tab's sweep: no new run starts; the finished runs are drawn."""
        with self._lock:
            event, thread = self._cancel, self._thread
        if event is not None:
            event.set()
        if wait and thread is not None and thread is not threading.current_thread():
            thread.join(10.0)

    @property
    def running(self) -> bool:
        thread = self._thread
        return thread is not None and thread.is_alive()

    def wait(self, timeout: float = 30.0) -> bool:
        """Wait for the running sweep (and its drawing) to end; False on timeout."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout)
        return not self.running

    # -- drawing --------------------------------------------------------------------------
    def _finish(self, table: SweepTable | None, view: SweepView | None) -> None:
        client = self.host.client
        with self._lock:
            if self.closed:
                return
            with client.atomic():
                if table is not None and view is not None:
                    self.table, self.view = table, view
                    self._draw(view)
                    if not self.mirroring:
                        self.status.content = view.summary
                    _set_progress(self.progress, 100.0 * len(table) / max(1, table.total))
                self.run_button.disabled = False
                self.cancel_button.disabled = True
            client.flush()
        if view is not None:
            self.host.sweep_shown(view)

    def _draw(self, view: SweepView) -> None:
        self.fan.show(fan_paths(view))
        if not self.mirroring:
            self._draw_charts(view)
        self.chooser.options = (NO_RUN, *view.run_labels)
        set_value(self.chooser, NO_RUN)
        self.chooser.disabled = not view.run_labels
        self.csv_button.disabled = False

    def _draw_charts(self, view: SweepView | None) -> None:
        """The colour bar and the metric charts of ``view`` (None: hidden)."""
        if view is None:
            if self.colorbar is not None:
                self.colorbar.visible = False
            self.colorbar_text.visible = False
        else:
            self._show_colorbar(view)
            self.colorbar_text.visible = bool(view.fan)
            self.colorbar_text.content = f"{view.x_label}: **{view.low:.4g}** (dark) … **{view.high:.4g}** (green)"
        for spec in CHARTS:
            handle = self.charts[spec.key]
            if view is None:
                handle.visible = False
                continue
            data = view.charts[spec.key]
            handle.series = _chart_series(data, view.x_label)
            handle.axes = _axes(view.x_label, spec.y_label)
            handle.scales = {
                "x": uplot.Scale(time=False, auto=True),
                "y": uplot.Scale(auto=False, range=data.y_range),
            }
            handle.data = data.arrays if data.arrays[0].size else (np.zeros(0),) * len(data.arrays)
            handle.visible = bool(data.arrays[0].size)

    def mirror(self, view: SweepView | None) -> None:
        """Show the presenter's sweep ``view`` in this tab's charts and status (its fan is in the
        presenter's broadcast scene); this tab's own sweep keeps running and is kept."""
        with self._lock:
            if self.closed:
                return
            self.mirroring = True
            self._draw_charts(view)
            self.status.content = (
                f"The presenter's sweep: {view.summary}" if view is not None else "_the presenter has run no sweep_"
            )

    def end_mirror(self) -> None:
        """This tab's own sweep (or none) in the charts and status again."""
        with self._lock:
            if self.closed or not self.mirroring:
                return
            self.mirroring = False
            self._draw_charts(self.view)
            self.status.content = self.view.summary if self.view is not None else "_no sweep yet_"

    def _show_colorbar(self, view: SweepView) -> None:
        """The colour bar with its ticks in a floating panel at the 3D view's bottom-left corner."""
        if self.colorbar is None:
            self.colorbar_panel = self._gui.add_panel()
            with self.colorbar_panel.add_tab("Sweep colours"):
                self.colorbar = self._gui.add_html(view.colorbar)
            self.colorbar_panel.float(x=COLORBAR_GAP, y=-COLORBAR_GAP, width=COLORBAR_WIDTH)
        elif self.colorbar.content != view.colorbar:
            self.colorbar.content = view.colorbar
        self.colorbar.visible = bool(view.fan)

    @property
    def fan_nodes(self) -> dict[str, viser.LineSegmentsHandle]:
        """The fan's line-segment nodes by scene name (``/sweep/run_0003``), one per drawn run."""
        return {f"{self.fan.root}/{name}": node for name, node in self.fan.nodes.items()}

    def _clear_fan(self) -> None:
        self.fan.clear()
        panel, self.colorbar_panel, self.colorbar = self.colorbar_panel, None, None
        if panel is not None:
            panel.remove()

    # -- a run of the sweep, the table --------------------------------------------------------
    def scenario_of(self, index: int) -> Scenario:
        """The scenario of the sweep's run ``index`` (validated; an invalid point raises)."""
        table = self.table
        if table is None:
            raise ScenarioError("Load run", "no sweep has run yet")
        row = next((r for r in table.rows if r["index"] == index), None)
        if row is None:
            raise ScenarioError("Load run", f"no run #{index} in this sweep (it has {len(table)} runs)")
        return Scenario.model_validate(point_data(self.base, {p: row[p] for p in table.parameters}))

    def load_run(self, index: int) -> None:
        """Load run ``index`` into the form: the tab runs it through its normal path."""
        self.ctx.form.load(self.scenario_of(index))

    def _run_chosen(self) -> None:
        text = str(self.chooser.value)
        if text == NO_RUN or not text.startswith("#"):
            return
        self.load_run(int(text[1:].split(" ", 1)[0]))

    def download_csv(self) -> None:
        if self.table is None:
            raise ScenarioError("Download sweep CSV", "no sweep has run yet")
        self.host.client.send_file_download("wmr-sweep.csv", self.table.to_csv().encode("utf-8"), save_immediately=True)

    def close(self) -> None:
        """The tab left: stop the sweep, remove the fan."""
        self.cancel(wait=True)
        with self._lock:
            self.closed = True
            try:
                self._clear_fan()
            except Exception:  # the client is gone; nothing left to tidy on its side
                log.debug("sweep fan cleanup failed", exc_info=True)
