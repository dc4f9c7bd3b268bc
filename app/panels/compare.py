"""Compare controllers folder: the four controllers on the tab's scenario, overlaid (docs/physics.md §12).

``Compare controllers`` runs :func:`wmr_core.compare.compare` (the tracking law, the paper's open-loop
route, pure pursuit and Stanley) on the form's scenario as one job, off the GUI thread: on the server's
pool through the session's :meth:`~app.session.Session.job_slot` (a newer press replaces a pending
one). The result is drawn from :func:`app.compare_view.prepare_compare_view`: each controller's path of
c under ``/compare/<kind>`` in its own hue, the points each regulates at the end as small spheres
(children of the path node), a legend, the error and torque charts (one series per controller, same
hues), the metrics table; ``Download comparison (CSV)`` sends :func:`wmr_core.compare.table_csv` of it
and ``Clear comparison`` removes the overlay.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any, Literal, Protocol, cast

import numpy as np
import viser
import viser.uplot as uplot

from wmr_core import Scenario
from wmr_core import compare as wcompare
from wmr_core.errors import ScenarioError, describe_error

from ..compare_view import CHARTS, CompareChart, CompareView, prepare_compare_view
from ..worker import SessionSlot
from .base import Panel, PanelContext

__all__ = ["CompareControllersPanel", "CompareHost", "CSV_NAME", "ROOT"]

log = logging.getLogger(__name__)

#: The downloaded table's file name.
CSV_NAME = "wmr-compare.csv"
#: The overlay's root node in the 3D view.
ROOT = "/compare"


class CompareHost(Protocol):
    """What the panel needs of its session beyond :class:`~app.panels.base.Actions`."""

    client: viser.ClientHandle

    def notify(self, title: str, body: str, color: Literal["red", "yellow", "green"] = "red") -> None: ...

    def job_slot(self, handler: Any, on_error: Any, name: str) -> SessionSlot: ...


@dataclass(frozen=True)
class _Job:
    """One comparison: the scenario as it was when Compare was pressed."""

    scenario: Scenario
    number: int


def _series(chart: CompareChart) -> tuple[uplot.Series, ...]:
    return (
        uplot.Series(label="t [s]"),
        *(uplot.Series(label=label, stroke=color, width=2) for label, color in zip(chart.labels, chart.colors)),
    )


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
            self.legend = gui.add_markdown("", visible=False)
            self.charts: dict[str, viser.GuiUplotHandle] = {}
            for spec in CHARTS:
                self.charts[spec.key] = gui.add_uplot(
                    data=(np.array([0.0, 1.0]), np.full(2, np.nan)),
                    series=(uplot.Series(label="t [s]"), uplot.Series(label="-")),
                    title=spec.title,
                    legend=uplot.Legend(show=True),
                    scales={"x": uplot.Scale(time=False, auto=True)},  # seconds, not a date
                    aspect=1.6,
                    visible=False,
                )
            self.table = gui.add_markdown("", visible=False)
            self.csv_button = gui.add_button("Download comparison (CSV)", icon=viser.Icon.DOWNLOAD, disabled=True)
            self.clear_button = gui.add_button("Clear comparison", icon=viser.Icon.TRASH, disabled=True)
        self.compare_button.on_click(guard(lambda _e: self.start()))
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
            client.flush()

    def _draw(self, view: CompareView) -> None:
        scene = self.host.client.scene
        # an explicit root: viser would otherwise anchor the paths on a "/compare" node of its own
        self.nodes[ROOT] = scene.add_frame(ROOT, show_axes=False)
        for path in view.paths:
            self.nodes[path.node] = scene.add_line_segments(
                path.node, path.segments, path.color, thickness=3.0, thickness_units="screen"
            )
            for marker in path.markers:
                name = f"{path.node}/{marker.name}"
                self.nodes[name] = scene.add_icosphere(
                    name, radius=marker.radius, color=path.color, position=marker.position
                )
        self.legend.content = view.legend
        self.legend.visible = True
        for chart in view.charts:
            handle = self.charts[chart.key]
            handle.series = _series(chart)
            handle.data = chart.arrays
            handle.visible = True
        self.table.content = view.table
        self.table.visible = True

    def _remove_nodes(self) -> None:
        for name in sorted(self.nodes, key=len, reverse=True):  # the markers before their path
            self.nodes.pop(name).remove()

    def clear(self) -> None:
        """Remove the overlay, the legend, the charts and the table."""
        client = self.host.client
        with self._lock:
            with client.atomic():
                self._remove_nodes()
                self.view = None
                self.legend.visible = self.table.visible = False
                for handle in self.charts.values():
                    handle.visible = False
                self.status.content = "_no comparison shown_"
                self.csv_button.disabled = self.clear_button.disabled = True
            client.flush()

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
