"""Compare controllers folder: the four controllers on the tab's scenario, overlaid (docs/physics.md §12).

``Compare controllers`` runs :func:`wmr_core.compare.compare` (the tracking law, the paper's open-loop
route, pure pursuit and Stanley) on the form's scenario as one job, off the GUI thread: on the server's
pool through the session's :meth:`~app.tab.session.Session.job_slot` (a newer press replaces a pending
one). The result is drawn from :func:`app.views.compare.prepare_compare_view`: each controller's path of
c under ``/compare/<kind>`` in its own hue, the points each regulates at the end as small spheres
(children of the path node) and a legend, in the 3D view and this folder; in the charts column
(app/tab/layout.py), in place of the run's charts (:meth:`app.panels.plots.PlotsPanel.cover`) until
``Show the run's charts`` (``Show the comparison`` brings it back): a checkbox per controller (its
path and its series), the ``y scale`` (auto: log where one controller's error dwarfs the others'),
the error and torque charts (one series per controller, same hues, ticks and labels sized by
:func:`app.views.compare.y_scale`) and the metrics table in the Numbers table's formatting, a ⚠ on a
run that stopped or that the ground cannot carry. ``Download comparison (CSV)`` sends
:func:`wmr_core.compare.table_csv` of it and ``Clear comparison`` removes it all.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any, Literal, Protocol, cast

import viser
import viser.uplot as uplot

from wmr_core import Scenario
from wmr_core import compare as wcompare
from wmr_core.errors import ScenarioError, describe_error

from ..server.worker import SessionSlot
from ..views.charts import TIME_LABEL
from ..views.compare import LABELS, SCALES, CompareChart, CompareView, YScale, hex_color, prepare_compare_view, y_scale
from ..views.geometry import CHART_PADDING
from .base import Panel, PanelContext
from .form import QuietSetter, set_value
from .plots import PlotsPanel, axes_for

__all__ = ["CompareControllersPanel", "CompareHost", "CSV_NAME", "MIRROR_HINT", "ROOT"]

log = logging.getLogger(__name__)

#: The column's words on a follower's greyed controller boxes.
MIRROR_HINT = "the presenter ticks which are shown: stop following to compare your own"
#: The downloaded table's file name.
CSV_NAME = "wmr-compare.csv"
#: The overlay's root node in the 3D view.
ROOT = "/compare"


class CompareHost(Protocol):
    """What the panel needs of its session beyond :class:`~app.panels.base.Actions`."""

    client: viser.ClientHandle

    def notify(self, title: str, body: str, color: Literal["red", "yellow", "green"] = "red") -> None: ...

    def job_slot(self, handler: Any, on_error: Any, name: str) -> SessionSlot: ...

    def panel(self, cls: type[PlotsPanel]) -> PlotsPanel: ...

    def compare_shown(self, view: CompareView | None, shown: dict[str, bool]) -> None:
        """The comparison on screen changed (None: cleared); a presenter's followers see it too."""


#: The comparison's charts in the charts column: width over height (the column's width sets both);
#: taller on a phone, where the column is narrow, so the y axis's label fits beside the plot.
CHART_ASPECT = 2.2
PHONE_ASPECT = 1.5
#: The charts' legends (viser's default is 10.4 px) and titles: 13 and 14 px, 19 and 21 px in the lecture
#: layout (as the run's charts there, app/panels/plots.py), by CSS scoped to this column's part: the
#: elements between its first element (the mark) and its last (the end mark).
_SCOPE = "div:has(> .wmr-compare-mark) ~ div:has(~ div > .wmr-compare-end) .uplot"
TEXT_PX = {False: (13, 14), True: (19, 21)}


def column_css(lecture: bool) -> str:
    """The style of the comparison's charts (legend and title sizes) and the mark that scopes it."""
    legend, title = TEXT_PX[lecture]
    return (
        f"<style>{_SCOPE} .u-legend{{font-size:{legend}px !important}}"
        f"{_SCOPE} .u-title{{font-size:{title}px !important}}</style><span class='wmr-compare-mark'></span>"
    )


COLUMN_END = "<span class='wmr-compare-end'></span>"


@dataclass(frozen=True)
class _Job:
    """One comparison: the scenario as it was when Compare was pressed."""

    scenario: Scenario
    number: int


def chart_props(chart: CompareChart, shown: tuple[bool, ...], scale: YScale, lecture: bool) -> dict[str, Any]:
    """The uPlot properties of one comparison chart: its series (a controller unticked is hidden, its
    legend entry kept), its scales (the y axis from ``scale``: linear, or asinh for the log scale) and
    its axes with labels and units, the y ticks and labels of ``scale`` on an axis wide enough for them."""
    series = [uplot.Series(label=TIME_LABEL)]
    for label, color, on in zip(chart.labels, chart.colors, shown, strict=True):
        series.append(uplot.Series(label=label, stroke=color, width=2.5, show=bool(on), points={"show": False}))
    y_range = uplot.Scale(auto=False, range=(scale.lo, scale.hi))
    if scale.log:
        y_range["distr"] = 4
        y_range["asinh"] = scale.threshold
    t = chart.arrays[0]
    t_end = float(t[-1]) if t.size and float(t[-1]) > float(t[0]) else float(t[0]) + 1.0 if t.size else 1.0
    x_axis, y_axis = axes_for(chart.y_label + (" (log)" if scale.log else ""), lecture)
    y_axis["size"] = scale.size(lecture)
    y_axis["splits"] = scale.ticks
    y_axis["values"] = scale.labels
    y_axis.pop("incrs", None)
    return {
        "series": tuple(series),
        "scales": {
            "x": uplot.Scale(time=False, auto=False, range=(float(t[0]) if t.size else 0.0, t_end)),
            "y": y_range,
        },
        "axes": (x_axis, y_axis),
    }


class CompareControllersPanel(Panel):
    """The Compare controllers folder of one tab and its overlay in the 3D view."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard = ctx.gui, ctx.guard
        self.host = cast(CompareHost, ctx.actions)
        self._lock = threading.Lock()
        self._slot: SessionSlot | None = None
        self._pressed = 0  # comparisons asked for
        self.done = 0  # comparisons drawn (or failed)
        self.last_thread: str | None = None  # the thread the last comparison ran on (tools, tests)
        self.view: CompareView | None = None
        self.nodes: dict[str, viser.SceneNodeHandle] = {}
        self.closed = False
        with gui.add_folder("Compare controllers", expand_by_default=False):
            self.compare_button = gui.add_button(
                "Compare controllers",
                icon=viser.Icon.CHART_LINE,
                hint="run the tracking law, the open-loop route, pure pursuit and Stanley on this scenario",
            )
            self.status = gui.add_markdown("_no comparison yet_")
            self.show_button = gui.add_button(
                "Show the comparison",
                icon=viser.Icon.CHART_LINE,
                visible=False,
                hint="the comparison's charts and table in the charts column, in place of the run's",
            )
            self.legend = gui.add_markdown("", visible=False)
            self.csv_button = gui.add_button("Download comparison (CSV)", icon=viser.Icon.DOWNLOAD, disabled=True)
            self.clear_button = gui.add_button("Clear comparison", icon=viser.Icon.TRASH, disabled=True)
        # The charts column's part (built on the first comparison, in the Plots panel's tab)
        self.lecture = False
        self.in_column = False  # the comparison has the charts column
        self.shown: dict[str, bool] = {}  # each controller ticked
        # a follower of a presenter (app/tab/presenter.py): the presenter's comparison on screen
        self.mirroring = False
        self.mirrored: CompareView | None = None
        self._mirror_shown: dict[str, bool] = {}
        self._mirror_column = True
        self.charts: dict[str, viser.GuiUplotHandle] = {}
        self.toggles: dict[str, viser.GuiCheckboxHandle] = {}
        self._toggle_hints: dict[str, str] = {}  # each box's own hint (a follower's say whose they are)
        self._syncing = QuietSetter()  # sets the boxes to what is drawn (:meth:`_sync_toggles`)
        self.scales: dict[str, YScale] = {}  # each chart's y axis as last sent (tests, tools)
        self._column: list[Any] = []  # every element of the column's part
        self.header: viser.GuiMarkdownHandle | None = None
        self.css: viser.GuiHtmlHandle | None = None
        self.table: viser.GuiMarkdownHandle | None = None
        self.back_button: viser.GuiButtonHandle | None = None
        self.scale_dropdown: viser.GuiDropdownHandle | None = None
        self.compare_button.on_click(guard(lambda _e: self.start()))
        self.show_button.on_click(guard(lambda _e: self.show_in_column(True)))
        self.csv_button.on_click(guard(lambda _e: self.download_csv()))
        self.clear_button.on_click(guard(lambda _e: self.clear()))

    # -- running ------------------------------------------------------------------------------
    def start(self) -> None:
        """Submit a comparison of the form's scenario (an invalid form raises, naming the field)."""
        scenario = self.ctx.form.scenario()
        with self._lock:
            if self.closed:
                return
            if self._slot is None:
                self._slot = self.host.job_slot(self._run, self._crashed, name="wmr-compare")
            self._pressed += 1
            job = _Job(scenario, self._pressed)
            self.status.content = "comparing 4 controllers …"
            self._slot.submit(job)

    def _run(self, job: _Job) -> None:
        """The slot's step (a pool thread): four runs, their view, then draw."""
        if self.closed:
            return
        self.last_thread = threading.current_thread().name
        started = time.perf_counter()
        try:
            comparisons = wcompare.compare(job.scenario)
        except ValueError as exc:  # an impossible scenario for one of the controllers
            self._failed(describe_error(exc))
            return
        view = prepare_compare_view(comparisons, time.perf_counter() - started)
        del comparisons  # the full runs are not kept: the view holds what is drawn
        self._finish(view)

    def _crashed(self, job: _Job, exc: BaseException) -> None:
        self._failed(f"{type(exc).__name__}: {describe_error(exc)}")

    def _failed(self, reason: str) -> None:
        with self._lock:
            self.done += 1
            if self.closed:
                return
            self.status.content = "comparison failed (the last one stays on screen)"
        self.host.notify("Comparison failed", reason)

    def wait(self, timeout: float = 60.0) -> bool:
        """Wait until every comparison asked for is drawn (or failed); False on timeout."""
        slot = self._slot
        return True if slot is None else slot.wait_idle(timeout)

    # -- drawing ------------------------------------------------------------------------------
    def _finish(self, view: CompareView) -> None:
        client = self.host.client
        with self._lock:
            self.done += 1
            if self.closed:
                return
            with client.atomic():
                self._remove_nodes()
                self._draw(view)
                self.view = view
                self.status.content = view.summary
                self.csv_button.disabled = False
                self.clear_button.disabled = False
                if self.mirroring:  # a follower's own comparison waits behind the presenter's
                    self._show_mirror()
                else:
                    self._put_in_column(True)
            client.flush()
        self.host.compare_shown(view, dict(self.shown))

    def _draw(self, view: CompareView) -> None:
        scene = self.host.client.scene
        # an explicit root: viser would otherwise anchor the paths on a "/compare" node of its own
        self.nodes[ROOT] = scene.add_frame(ROOT, show_axes=False)
        self._build_column(view)
        for path in view.paths:
            self.shown.setdefault(path.kind, True)
            self.nodes[path.node] = scene.add_line_segments(
                path.node,
                path.segments,
                path.color,
                thickness=3.0,
                thickness_units="screen",
                visible=self.shown[path.kind],
            )
            for marker in path.markers:
                name = f"{path.node}/{marker.name}"
                self.nodes[name] = scene.add_icosphere(
                    name, radius=marker.radius, color=path.color, position=marker.position
                )
        self.legend.content = view.legend
        self.legend.visible = True
        for chart in view.charts:
            self.charts[chart.key].data = chart.arrays
        self._render_charts(view)
        assert self.table is not None
        self.table.content = view.table

    def _build_column(self, view: CompareView) -> None:
        """The comparison's part of the charts column, once: above the run's charts, hidden with them."""
        kinds = [p.kind for p in view.paths]
        missing = [k for k in kinds if k not in self.toggles]
        if self._column and not missing and all(c.key in self.charts for c in view.charts):
            return
        plots = self.host.panel(PlotsPanel)
        gui = self.host.client.gui
        order = float(plots.lecture_css.order) - 1.0  # first in the column
        step = 1e-3

        def at() -> float:
            nonlocal order
            order += step
            return order

        guard = self.ctx.guard
        with plots.tab:
            if self.header is None:
                self.css = gui.add_html(column_css(self.lecture), order=at())
                self._column.append(self.css)
                self.header = gui.add_markdown("", order=at())
                self.back_button = gui.add_button(
                    "Show the run's charts",
                    icon=viser.Icon.ARROW_BACK_UP,
                    order=at(),
                    hint="the run's own charts back in this column (Show the comparison brings this back)",
                )
                self.back_button.on_click(guard(lambda _e: self.show_in_column(False)))
                self.scale_dropdown = gui.add_dropdown(
                    "y scale",
                    SCALES,
                    initial_value=SCALES[0],
                    order=at(),
                    hint="auto: log where one controller's values are more than 10x every other's",
                )
                self.scale_dropdown.on_update(guard(lambda _e: self._rerender()))
                self._column += [self.header, self.back_button, self.scale_dropdown]
            order = max(float(h.order) for h in self._column)
            for kind in missing:
                hint = f"show this controller's series and path (its colour {hex_color(view.paths[kinds.index(kind)].color)})"
                self._toggle_hints[kind] = hint
                box = gui.add_checkbox(LABELS.get(kind, kind), True, order=at(), hint=hint)
                box.on_update(guard(lambda _e, k=kind, b=box: self._box_changed(k, bool(b.value))))
                self.toggles[kind] = box
                self._column.append(box)
            for chart in view.charts:
                if chart.key in self.charts:
                    continue
                handle = gui.add_uplot(
                    data=chart.arrays,
                    title=chart.title,
                    legend=uplot.Legend(show=True, live=False),  # names, not "--" values
                    aspect=self._aspect(),
                    padding=CHART_PADDING,
                    order=at(),
                    visible=False,
                    **chart_props(chart, (True,) * len(chart.labels), y_scale(chart), self.lecture),
                )
                self.charts[chart.key] = handle
                self._column.append(handle)
            if self.table is None:
                self.table = gui.add_markdown("", order=at())
                self._column += [self.table, gui.add_html(COLUMN_END, order=at())]
            for element in self._column:
                element.visible = self.in_column

    def _render_charts(self, view: CompareView, ticked: dict[str, bool] | None = None) -> None:
        """Draw ``view``'s charts, each controller shown as ``ticked`` says (default: this tab's boxes)."""
        ticked = self.shown if ticked is None else ticked
        mode = str(self.scale_dropdown.value) if self.scale_dropdown is not None else SCALES[0]
        for chart in view.charts:
            shown = tuple(ticked.get(k, True) for k in chart.kinds) if chart.kinds else (True,) * len(chart.labels)
            scale = y_scale(chart, shown, mode)
            self.scales[chart.key] = scale
            handle = self.charts[chart.key]
            for prop, value in chart_props(chart, shown, scale, self.lecture).items():
                setattr(handle, prop, value)
            aspect = self._aspect()
            if handle.aspect != aspect:
                handle.aspect = aspect
        self._sync_toggles(ticked)
        if self.header is not None:
            hidden = [LABELS.get(k, k) for k, on in ticked.items() if not on]
            if self.mirroring:  # the boxes are the presenter's, greyed (:meth:`_sync_toggles`)
                lead = f"**The presenter's comparison** ({len(view.paths)} controllers; {MIRROR_HINT}"
            else:
                lead = f"**Compare controllers** ({len(view.paths)} controllers; untick one to hide it"
            self.header.content = (
                lead + ", the table is below the charts)" + (f". Hidden: {', '.join(hidden)}." if hidden else "")
            )

    def _sync_toggles(self, ticked: dict[str, bool]) -> None:
        """The controllers' boxes say what is drawn: a follower's show the presenter's ticks, disabled
        (the paths are in the presenter's broadcast scene, shared by every follower: a box could hide a
        follower's series but never its path); this tab's own ticks and live boxes when it leads."""
        for kind, box in self.toggles.items():
            on = bool(ticked.get(kind, True))
            if bool(box.value) != on:
                # viser calls the box's callback in this thread, which holds self._lock: it must not
                # take the tick for this tab's own (:meth:`_box_changed`)
                self._syncing.set(box, on)
            if bool(box.disabled) != self.mirroring:
                box.disabled = self.mirroring
                box.hint = f"the presenter's comparison: {MIRROR_HINT}" if self.mirroring else self._toggle_hints[kind]

    def _aspect(self) -> float:
        geometry = getattr(self.host.panel(PlotsPanel), "geometry", None)
        return PHONE_ASPECT if getattr(geometry, "phone", False) else CHART_ASPECT

    def _rerender(self) -> None:
        with self._lock:
            if self.closed:
                return
            if self.mirroring:
                if self.mirrored is not None:
                    self._render_charts(self.mirrored, self._mirror_shown)
            elif self.view is not None:
                self._render_charts(self.view)

    def _box_changed(self, kind: str, on: bool) -> None:
        """A controller's box changed: this tab's own tick, unless the box is being set to what a
        mirror draws (then this runs inside :meth:`_sync_toggles`, under the lock)."""
        if not self._syncing.active:
            self.set_shown(kind, on)

    def set_shown(self, kind: str, on: bool) -> None:
        """Show (``on``) or hide one controller: its series in every chart (the y axes refit) and its path."""
        box = self.toggles.get(kind)
        if box is not None and bool(box.value) != bool(on):  # a tool's call: the checkbox follows
            set_value(box, bool(on))
        with self._lock:
            self.shown[kind] = bool(on)
            node = self.nodes.get(f"/compare/{kind}")
            if node is not None:
                node.visible = bool(on)
            if self.view is not None and not self.closed and not self.mirroring:
                self._render_charts(self.view)
            view, shown = self.view, dict(self.shown)
        self.host.compare_shown(view, shown)

    def _show_legend(self, text: str | None) -> None:
        self.legend.content = text or ""
        self.legend.visible = bool(text)

    def mirror(self, view: CompareView | None, shown: dict[str, bool], in_column: bool = True) -> None:
        """A follower: show the presenter's comparison ``view`` (None: it shows none), each controller
        as the presenter ticked it (``shown``): its legend, and its charts and table in this tab's
        charts column while the presenter has them there (``in_column``); its paths are in the
        presenter's broadcast scene. This tab's own comparison is kept (:meth:`end_mirror`)."""
        with self._lock:
            if self.closed:
                return
            self.mirroring = True
            self.mirrored = view
            self._mirror_shown = dict(shown)
            self._mirror_column = bool(in_column)
            self._show_mirror()

    def _show_mirror(self) -> None:
        view = self.mirrored
        self._show_legend(view.legend if view is not None else None)
        if view is None:
            self._put_in_column(False)
            return
        self._fill(view, self._mirror_shown)
        self._put_in_column(self._mirror_column)
        self.show_button.visible = False  # the presenter decides what the column shows

    def _fill(self, view: CompareView, ticked: dict[str, bool] | None = None) -> None:
        """``view``'s charts and table in the column's part (built for it if need be)."""
        self._build_column(view)
        for chart in view.charts:
            self.charts[chart.key].data = chart.arrays
        self._render_charts(view, ticked)
        assert self.table is not None
        self.table.content = view.table

    def end_mirror(self) -> None:
        """This tab's own comparison (or none) in the legend, charts and table again."""
        with self._lock:
            if self.closed or not self.mirroring:
                return
            self.mirroring = False
            self.mirrored = None
            self._sync_toggles(self.shown)  # its own ticks, live again
            own = self.view
            self._show_legend(own.legend if own is not None else None)
            if own is not None:
                self._fill(own)
            self._put_in_column(own is not None)

    def show_in_column(self, on: bool) -> None:
        """The comparison in the charts column (``on``) in place of the run's charts, or the run's back
        (a presenter's followers follow)."""
        with self._lock:
            if self.closed or self.mirroring:
                return
            self._put_in_column(bool(on) and self.view is not None)
            view, shown = self.view, dict(self.shown)
        self.host.compare_shown(view, shown)

    def _put_in_column(self, on: bool) -> None:
        self.in_column = on
        for element in self._column:
            element.visible = on
        self.show_button.visible = self.view is not None and not on
        self.host.panel(PlotsPanel).cover(on)

    def set_lecture(self, on: bool) -> None:
        """The lecture layout: the charts' axis text at 18 px, its axes widened to hold the labels."""
        with self._lock:
            self.lecture = bool(on)
            if self.css is not None:
                self.css.content = column_css(self.lecture)
        self._rerender()

    def _remove_nodes(self) -> None:
        for name in sorted(self.nodes, key=len, reverse=True):  # the markers before their path
            self.nodes.pop(name).remove()

    def clear(self) -> None:
        """Remove the overlay, the legend, the charts and the table; the run's charts come back."""
        client = self.host.client
        with self._lock:
            with client.atomic():
                self._remove_nodes()
                self.view = None
                self.legend.visible = False
                if self.mirroring:  # the presenter's stays
                    self._show_mirror()
                else:
                    self._put_in_column(False)
                self.status.content = "_no comparison shown_"
                self.csv_button.disabled = self.clear_button.disabled = True
            client.flush()
        self.host.compare_shown(None, {})

    def download_csv(self) -> None:
        view = self.view
        if view is None:
            raise ScenarioError("Download comparison (CSV)", "no comparison on screen yet: press Compare controllers")
        self.host.client.send_file_download(CSV_NAME, view.csv.encode("utf-8"), save_immediately=True)

    def close(self) -> None:
        """The tab left: stop the slot, remove the overlay."""
        with self._lock:
            self.closed = True
            slot = self._slot
        if slot is not None:
            slot.stop()
        with self._lock:
            try:
                self._remove_nodes()
            except Exception:
                log.debug("comparison overlay cleanup failed", exc_info=True)
