"""Sharing a run: a standalone HTML replay, GIF and MP4, chart images, and the exports' file names.

* :mod:`.replay`: one ``.html`` that plays the run offline (viser's embedded player) with the charts
  (uPlot, vendored: no extra needed).
* :mod:`.video`: a top-down animation as GIF (Pillow) or MP4 (imageio-ffmpeg's ffmpeg, the ``media`` extra).
* :mod:`.charts`: the charts of :data:`app.views.charts.PLOTS` as PNG or SVG (matplotlib, the ``media`` extra).
* :mod:`.names`: file names that say what the run is.
* :mod:`.pins`: the pinned runs an export draws beside the run (:class:`ExportPin`).
* :mod:`.queue`: the server's one export thread, at a low priority, outside the simulation pool.

:func:`export_run` turns a request (``"csv"``, ``"html"``, ``"gif"``, ...) into a file name and bytes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass

from wmr_core import Scenario, SimulationResult
from wmr_core import io as wio

from ..views.charts import plotted_series_csv
from .hints import media_hint
from .names import run_file_name, run_stem
from .pins import ExportPin, export_pins

__all__ = [
    "MEDIA_HINT",
    "ExportFile",
    "ExportPin",
    "export_pins",
    "HEAVY",
    "export_run",
    "deliver",
    "missing_extra",
    "MediaExports",
    "run_file_name",
    "run_stem",
]

#: What to install for the formats of the ``media`` extra, for this install (:mod:`.hints`).
MEDIA_HINT = media_hint()

#: Exports that take long enough to run on the export queue, never on a GUI callback.
HEAVY = frozenset({"html", "gif", "mp4", "png", "svg"})


@dataclass(frozen=True)
class ExportFile:
    """One file to hand over: its name and its bytes."""

    name: str
    data: bytes


class MediaExports:
    """The exports as the command line's media writer (:class:`wmr_core.cli.MediaWriter`), which
    ``wmr-lab`` registers: ``simulate --out run.html`` and the other media formats."""

    def missing(self, fmt: str) -> str | None:
        return missing_extra(fmt)

    def write(self, fmt: str, result: SimulationResult) -> bytes:
        return export_run(fmt, result, None).data


def missing_extra(what: str) -> str | None:
    """None when the export ``what`` can be made here, else what to install for it (one line)."""
    if what in ("png", "svg"):
        from .charts import available

        # the HTML replay's charts (uPlot, vendored) need nothing beyond the base install
        return None if available() else f"PNG/SVG charts need matplotlib: {MEDIA_HINT}; the HTML replay's charts do not"
    if what == "mp4":
        from .video import mp4_available

        return None if mp4_available() else f"MP4 needs imageio-ffmpeg: {MEDIA_HINT}"
    return None


def export_run(
    what: str,
    result: SimulationResult,
    run: int | None,
    scenario: Scenario | None = None,
    *,
    tab: int | None = None,
    pins: Sequence[ExportPin] = (),
) -> ExportFile:
    """The file of export ``what`` for ``result`` (run number ``run`` of tab ``tab``, both in its name).

    ``what`` is one of ``csv``, ``json``, ``plots`` (plotted series CSV), ``scenario`` (``scenario``
    or else the run's own), ``html``, ``gif``, ``mp4``, ``png``, ``svg``. The replay, the videos
    and the chart images draw the pinned runs ``pins`` beside the run, as the lab does.

    Raises
    ------
    ValueError
        An unknown export, or one whose extra is missing (the message says what to install).
    """
    missing = missing_extra(what)
    if missing:
        raise ValueError(missing)
    sc = result.scenario
    if what == "csv":
        return ExportFile(run_file_name(sc, run, ".csv", tab), wio.result_to_csv(result).encode())
    if what == "json":
        return ExportFile(run_file_name(sc, run, ".json", tab), wio.result_to_json(result).encode())
    if what == "plots":
        return ExportFile(run_file_name(sc, run, "-plots.csv", tab), plotted_series_csv(result).encode())
    if what == "scenario":
        chosen = scenario if scenario is not None else sc
        return ExportFile(run_file_name(chosen, None, "-scenario.json", tab), wio.scenario_to_json(chosen).encode())
    if what == "html":
        from .replay import replay_html

        return ExportFile(run_file_name(sc, run, ".html", tab), replay_html(result, pins=pins, run=run).encode())
    if what in ("gif", "mp4"):
        from .video import render_video

        return ExportFile(run_file_name(sc, run, f".{what}", tab), render_video(result, what, pins=pins))
    if what in ("png", "svg"):
        from .charts import render_charts

        return ExportFile(run_file_name(sc, run, f"-plots.{what}", tab), render_charts(result, what, pins=pins))
    raise ValueError(f"unknown export {what!r}")


def deliver(
    what: str,
    result: SimulationResult,
    run: int | None,
    scenario: Scenario | None,
    send: Callable[[ExportFile], None],
    failed: Callable[[BaseException], None],
    *,
    tab: int | None = None,
    pins: Sequence[ExportPin] = (),
) -> Future[ExportFile] | None:
    """Make export ``what`` and hand it to ``send``; a failure goes to ``failed``. ``pins``: the
    pinned runs drawn beside the run (:func:`export_pins` of the session's pins).

    CSV, JSON and the scenario are made at once (milliseconds). The heavy ones (:data:`HEAVY`)
    go to the server's export queue (:func:`app.exports.queue.export_queue`): one at a time, in a
    low-priority worker process, off the GUI thread, the simulation pool and the server's GIL;
    their future is returned.

    Raises
    ------
    ValueError
        At once, for an unknown export or one whose extra is missing (the message says what to install).
    """
    missing = missing_extra(what)
    if missing:
        raise ValueError(missing)
    if what not in HEAVY:
        send(export_run(what, result, run, scenario, tab=tab, pins=pins))
        return None
    from .queue import export_queue

    future = export_queue().submit(
        export_run, what, result, run, scenario, tab=tab, pins=tuple(pins)
    )  # pickled to its process

    def _done(f: Future[ExportFile]) -> None:
        exc = f.exception()
        if exc is not None:
            failed(exc)
        else:
            send(f.result())

    future.add_done_callback(_done)
    return future
