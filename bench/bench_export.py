"""Export times of a run, and the slider latency of the lab while exports run back to back.

1. **Export times** (in this process): the default 20 s run exported as an HTML replay, a GIF
   (15 fps), an MP4 (30 fps, 640x480; target < 3 s) and the charts as PNG and SVG, each the median
   of ``--repeats`` runs after one unmeasured warm-up (imports, fonts, the throwaway viser server).
2. **Slider latency beside exports**: the real lab (``python -m app.server.cli``, started on a free port
   by :func:`bench.common.server_under_test`, or ``--url``) with two websocket tabs speaking viser's
   protocol (:mod:`labharness.viser_ws`). The first tab drags ``λ [1/s]`` every 100 ms for about
   ``--drag-seconds`` and times each change to its ``Run`` marker (:func:`bench.latency.measure`);
   the second presses the Export folder's buttons (replay, GIF, MP4, PNG, SVG in turn) back to back,
   each press waiting for its file to arrive, so the lab's export queue is never idle. The slider
   is measured on its own first, for comparison. Target: p95 <= 100 ms beside the exports.

The figures depend on this machine and its load (cores, other processes): run it on a quiet
machine to compare with another run.

    python -m bench.bench_export                 # both parts; exit 1 when a target is missed
    python -m bench.bench_export --no-check      # report only
    python -m bench.bench_export --skip-lab      # export times only
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bench.common import ProcMonitor, add_server_args, finish, fmt_pcts, server_under_test
from labharness.viser_ws import FrameInfo, ViserClient, parse_run_marker, summarize_ms

#: MP4 of the 20 s run at 30 fps and 640x480 must take less than this [s].
MP4_TARGET_S = 3.0
#: Slider-to-Run latency p95 beside the exports must be at most this [ms].
LATENCY_P95_TARGET_MS = 100.0
#: The heavy exports, in the order the export tab presses them.
FORMATS = ("html", "gif", "mp4", "png", "svg")
#: Seconds between one λ change's marker and the next change (as bench/latency.py).
DRAG_PAUSE_S = 0.1
#: Seconds one export may take in the lab before the benchmark counts it as lost.
EXPORT_TIMEOUT_S = 120.0


# -- 1. export times ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ExportTime:
    """The median and spread of one format's export times, and its file size."""

    what: str
    median_s: float
    min_s: float
    max_s: float
    size_bytes: int


def time_exports(repeats: int, formats: tuple[str, ...] = FORMATS) -> tuple[list[ExportTime], dict[str, str]]:
    """Each format of the default run exported ``repeats`` times after a warm-up.

    Returns
    -------
    times : list of ExportTime
        One per format that can be made here.
    skipped : dict
        Format -> what to install, for the formats whose extra is missing.
    """
    from app.exports import export_run, missing_extra
    from wmr_core import Scenario, simulate

    result = simulate(Scenario())  # the default 20 s run; also compiles the kernel
    times: list[ExportTime] = []
    skipped: dict[str, str] = {}
    for what in formats:
        missing = missing_extra(what)
        if missing:
            skipped[what] = missing
            continue
        size = len(export_run(what, result, 1).data)  # warm-up: imports, fonts, viser's client page
        runs: list[float] = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            export_run(what, result, 1)
            runs.append(time.perf_counter() - t0)
        times.append(ExportTime(what, statistics.median(runs), min(runs), max(runs), size))
    return times, skipped


# -- 2. the slider beside exports -----------------------------------------------------------------
@dataclass
class ExportLoad:
    """What the export tab did: its presses, the files that came back and how long each took."""

    presses: int = 0
    files: int = 0
    failed: int = 0
    lost: int = 0
    busy_s: float = 0.0
    by_format: dict[str, list[float]] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)


def _button_labels() -> dict[str, str]:
    """Export -> its button's label (app/panels/export.py DOWNLOADS, the labels the GUI shows)."""
    from app.panels.export import DOWNLOADS

    return {what: label for label, what, _icon in DOWNLOADS if what in FORMATS}


async def _keep_exporting(url: str, stop: asyncio.Event, started: asyncio.Event, load: ExportLoad) -> None:
    """A second tab pressing the export buttons in turn, each press waiting for its file (or its
    failure notification), until ``stop``; a button whose extra is missing is left out."""
    async with ViserClient(url, name="exporter", replay_timeout=60) as c:
        await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=120)  # its first run
        downloads = [0]

        def on_frame(info: FrameInfo, _messages: list[dict]) -> None:
            downloads[0] += info.types.count("FileTransferStartDownload")

        c.add_frame_listener(on_frame)

        def _came_back(files: int, notes: int) -> Callable[[], bool]:
            """True once a file more than ``files`` arrived, or a notification more than ``notes``."""
            return lambda: downloads[0] > files or len(c.notifications) > notes

        labels = {}
        for what, label in _button_labels().items():
            if c.find(label, type="GuiButtonMessage"):
                labels[what] = label
            else:  # the label says what to install instead
                load.skipped.append(what)
        if not labels:
            started.set()
            return
        t_busy = time.perf_counter()
        while not stop.is_set():
            for what, label in labels.items():
                if stop.is_set():
                    break
                files, notes = downloads[0], len(c.notifications)
                t0 = await c.click(label)
                load.presses += 1
                started.set()
                try:
                    await c.wait_until(_came_back(files, notes), EXPORT_TIMEOUT_S, f"the {what} export")
                except TimeoutError:
                    load.lost += 1
                    continue
                if downloads[0] > files:
                    load.files += 1
                    load.by_format.setdefault(what, []).append(time.perf_counter() - t0)
                else:
                    load.failed += 1
        load.busy_s = time.perf_counter() - t_busy


async def _latency_beside_exports(
    url: str, alone_changes: int, drag_changes: int
) -> tuple[dict[str, Any], dict[str, Any], ExportLoad]:
    from bench.latency import measure

    alone = await measure(url, changes=alone_changes, warmup=5, pause=DRAG_PAUSE_S, timeout=10.0)
    stop, started = asyncio.Event(), asyncio.Event()
    load = ExportLoad()
    exporter = asyncio.create_task(_keep_exporting(url, stop, started, load))
    try:
        await asyncio.wait_for(started.wait(), 180)  # the export tab connected and pressed its first button
        beside = await measure(url, changes=drag_changes, warmup=5, pause=DRAG_PAUSE_S, timeout=10.0)
    finally:
        stop.set()
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(asyncio.shield(exporter), EXPORT_TIMEOUT_S)  # the export under way ends
        exporter.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await exporter
    return alone, beside, load


# -- report ---------------------------------------------------------------------------------------
def _export_rows(times: list[ExportTime], skipped: dict[str, str], repeats: int) -> tuple[list[tuple], bool]:
    rows: list[tuple] = []
    ok = True
    for t in times:
        text = f"median {t.median_s:.2f} s (min {t.min_s:.2f}, max {t.max_s:.2f}; {repeats} runs)  {t.size_bytes / 1e6:.2f} MB"
        if t.what == "mp4":
            met = t.median_s < MP4_TARGET_S
            ok = ok and met
            text += f"  target < {MP4_TARGET_S:g} s: {'PASS' if met else 'FAIL'}"
        rows.append((f"export {t.what}", text))
    for what, missing in skipped.items():
        rows.append((f"export {what}", f"skipped: {missing}"))
        if what == "mp4":
            ok = False  # the MP4 target cannot be checked without the extra
    return rows, ok


def _load_rows(load: ExportLoad) -> list[tuple]:
    per = "  ".join(f"{what} {statistics.median(v):.2f} s x{len(v)}" for what, v in sorted(load.by_format.items()) if v)
    rows = [
        (
            "exports beside the slider",
            f"{load.files} files back to back in {load.busy_s:.1f} s ({load.presses} presses, "
            f"{load.failed} failed, {load.lost} lost)",
        ),
        ("  click-to-file (median)", per or "none"),
    ]
    if load.skipped:
        rows.append(("  left out (extra missing)", ", ".join(load.skipped)))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per format (default 3; the median is shown)")
    ap.add_argument("--drag-seconds", type=float, default=20.0, help="how long the slider is dragged beside exports")
    ap.add_argument("--alone-changes", type=int, default=50, help="λ changes measured with no export running")
    ap.add_argument("--skip-lab", action="store_true", help="export times only, no lab")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    a = ap.parse_args(argv)
    repeats = max(1, min(a.repeats, 20))
    drag_changes = max(10, int(a.drag_seconds / DRAG_PAUSE_S))

    rows: list[tuple] = [
        ("note", f"the figures depend on this machine and its load ({os.cpu_count()} cores, other processes)")
    ]
    times, skipped = time_exports(repeats)
    export_rows, ok = _export_rows(times, skipped, repeats)
    rows += export_rows
    payload: dict[str, Any] = {"exports": [t.__dict__ for t in times], "skipped": skipped}
    alive, log_tail = True, ""
    if not a.skip_lab:
        with server_under_test(a) as sut, ProcMonitor(sut.pid) as mon:
            t0 = time.perf_counter()
            alone, beside, load = asyncio.run(_latency_beside_exports(sut.url, a.alone_changes, drag_changes))
            proc = mon.summary(t0, time.perf_counter())
            alive, log_tail = sut.alive(), sut.log_tail()
        s_alone, s_beside = summarize_ms(alone["lat"]), summarize_ms(beside["lat"])
        met = (
            s_beside["n"] > 0
            and s_beside["p95"] <= LATENCY_P95_TARGET_MS
            and beside["timeouts"] == 0
            and load.files > 0
            and load.failed == 0
            and load.lost == 0
        )
        ok = ok and met and alive
        rows += [
            ("server", f"{a.url or a.target} ({sut.url})"),
            ("slider-to-Run alone", f"{fmt_pcts(s_alone)}  timeouts {alone['timeouts']}"),
            ("slider-to-Run beside exports", f"{fmt_pcts(s_beside)}  timeouts {beside['timeouts']}"),
            *_load_rows(load),
            (
                "server CPU",
                f"mean {proc.get('cpu_mean', float('nan')):.0f}%  max {proc.get('cpu_max', float('nan')):.0f}% "
                "(100% = one core)",
            ),
            (f"target p95 <= {LATENCY_P95_TARGET_MS:g} ms beside exports", "PASS" if met else "FAIL"),
        ]
        payload.update(
            alone=s_alone,
            beside=s_beside,
            beside_timeouts=beside["timeouts"],
            exports_beside={
                "files": load.files,
                "presses": load.presses,
                "failed": load.failed,
                "lost": load.lost,
                "busy_s": load.busy_s,
                "click_to_file_s": load.by_format,
                "skipped": load.skipped,
            },
        )
    return finish(a, "export times and the slider beside exports", rows, payload, ok=ok, alive=alive, log_tail=log_tail)


if __name__ == "__main__":
    sys.exit(main())
