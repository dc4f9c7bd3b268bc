"""Bytes on the wire per run: what viser really sends one tab after a λ change, by message kind.

A real websocket client (:mod:`labharness.viser_ws`) connects to a real lab (``app.server.lab.LabServer``,
started in this process on a free port, or ``--url`` of a running one), waits for its first run,
then changes the ``λ [1/s]`` slider ``--changes`` times. For each change it adds up every frame
that arrives after the change was sent, up to and including the frame carrying that run's ``Run``
marker (``#<n> λ=<value>``, which the session sets after everything else of the run), as sent:
the zstd-compressed msgpack part and the raw numpy buffers after it. Each frame's bytes are split
among its messages (:func:`labharness.viser_ws.frame_breakdown`: a buffer is charged to the message that
references it, the compressed part by msgpack size) and the messages are grouped by kind
(:func:`message_kind`: uPlot data, line segments, ...).

``--pins N`` presses "Pin run" N times first (with a different λ each time), so the figure covers
N pinned runs too; a lab without that button says so and measures without.

    python -m bench.bench_wire                  # a default run's update, 5 changes
    python -m bench.bench_wire --pins 2 --json

Targets (a class over one room's network): a default run's update at most 40 KiB with no pinned run, at most 10 KiB more
per pinned run. Exit status 0 when met (``--no-check``: always).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import dataclasses
import json
import sys
import time
from typing import Any

from labharness.viser_ws import SCENE_CREATE_TYPES, ViserClient, frame_breakdown, parse_run_marker

__all__ = [
    "TARGET_KIB",
    "TARGET_PER_PIN_KIB",
    "LAM_LABEL",
    "RunBytes",
    "message_kind",
    "wait_first_run",
    "bytes_until_marker",
    "measure",
    "main",
]

TARGET_KIB = 40.0
TARGET_PER_PIN_KIB = 10.0
LAM_LABEL = "λ [1/s]"
PIN_LABEL = "Pin run"


def message_kind(m: dict[str, Any], gui_types: dict[str, str], scene_types: dict[str, str]) -> str:
    """A short name for what one server->client message carries.

    ``gui_types``: GUI uuid -> its creation message type; ``scene_types``: scene node name -> its
    creation message type (the client's model, :class:`labharness.viser_ws.ViserClient`).
    """
    typ = str(m.get("type", "?"))
    if typ == "GuiUpdateMessage":
        updates = m.get("updates") or {}
        if gui_types.get(str(m.get("uuid"))) == "GuiUplotMessage":
            return "uPlot data" if "data" in updates else "uPlot options"
        return "GUI values"
    if typ == "SceneNodeUpdateMessage" or typ in SCENE_CREATE_TYPES:
        node = typ if typ in SCENE_CREATE_TYPES else scene_types.get(str(m.get("name")), "?")
        updates = m.get("updates") or {}
        if node == "LineSegmentsMessage" and (typ != "SceneNodeUpdateMessage" or "points" in updates):
            return "line segments"
        if node == "PointCloudMessage" and (typ != "SceneNodeUpdateMessage" or "points" in updates):
            return "point cloud"
        return "scene nodes" if typ in SCENE_CREATE_TYPES else "scene updates"
    if typ in ("SetPositionMessage", "SetOrientationMessage"):
        return "scene poses"
    if typ.startswith("Gui"):
        return "GUI elements"
    return typ


@dataclasses.dataclass
class RunBytes:
    """The wire bytes of one run's update, by kind (message kind -> bytes)."""

    lam: float
    frames: int
    total: int
    by_kind: dict[str, int]
    messages: dict[str, int]
    by_chart: dict[str, int] = dataclasses.field(default_factory=dict)  # uPlot data per chart title
    by_node: dict[str, int] = dataclasses.field(default_factory=dict)  # line segments per scene node

    @property
    def kib(self) -> float:
        return self.total / 1024.0


async def wait_first_run(c: ViserClient, timeout: float = 60.0) -> tuple[int, float]:
    """The tab's first run (computed on connect): its marker, so that it is not mistaken for ours."""
    ev = await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=timeout)
    marker = parse_run_marker(ev.value)
    assert marker is not None
    return marker


def _models(c: ViserClient) -> tuple[dict[str, str], dict[str, str]]:
    gui_types = {uuid: el.type for uuid, el in c.gui.items()}
    scene_types = {name: node["type"] for (_, name), node in c.scene.items()}
    return gui_types, scene_types


async def bytes_until_marker(
    c: ViserClient, label: str, value: Any, want_lam: float, *, timeout: float = 60.0, click: bool = False
) -> RunBytes:
    """Send ``label := value`` (or press ``label``), then add up the frames until the ``Run`` marker
    shows a new run with λ = ``want_lam``; returns their bytes by kind."""
    frames: list[tuple[bytes, float]] = []
    before = parse_run_marker(c.value("Run"))
    n_before = before[0] if before else 0

    def record(data: bytes, t: float) -> None:
        frames.append((data, t))

    c.add_raw_listener(record)
    try:
        t0 = await (c.click(label) if click else c.set_value(label, value))

        def arrived(v: Any) -> bool:
            marker = parse_run_marker(v)
            return (
                marker is not None and marker[0] > n_before and abs(marker[1] - want_lam) <= 1e-9 + 1e-6 * abs(want_lam)
            )

        ev = await c.wait_for_value("Run", arrived, timeout=timeout)
    finally:
        c.remove_raw_listener(record)
    gui_types, scene_types = _models(c)
    by_kind: collections.Counter[str] = collections.Counter()
    counts: collections.Counter[str] = collections.Counter()
    by_chart: collections.Counter[str] = collections.Counter()
    by_node: collections.Counter[str] = collections.Counter()
    mine = [(d, t) for d, t in frames if t0 <= t <= ev.t]
    for data, _ in mine:
        for part in frame_breakdown(data):
            kind = message_kind(part.message, gui_types, scene_types)
            by_kind[kind] += part.nbytes
            counts[kind] += 1
            if kind == "uPlot data":
                el = c.gui.get(str(part.message.get("uuid")))
                by_chart[str(el.props.get("title") if el is not None else "?")] += part.nbytes
            elif kind == "line segments":
                by_node[str(part.message.get("name"))] += part.nbytes
    total = sum(len(d) for d, _ in mine)
    return RunBytes(want_lam, len(mine), total, dict(by_kind), dict(counts), dict(by_chart), dict(by_node))


def _lams(el_value: float, count: int) -> list[float]:
    """``count`` λ values, none equal to the current one (a value equal to it would send nothing)."""
    grid = [1.5, 2.5, 3.0, 4.0, 1.25, 3.5, 2.25, 5.0, 1.75, 2.75, 6.0, 4.5]
    return [v for v in grid if abs(v - el_value) > 1e-9][:count]


async def measure(url: str, *, changes: int = 5, pins: int = 0, timeout: float = 60.0) -> dict[str, Any]:
    """Connect one client to ``url``, pin ``pins`` runs, then time ``changes`` λ changes' bytes."""
    async with ViserClient(url, name="wire", replay_timeout=60) as c:
        await c.wait_for_gui(LAM_LABEL, timeout=timeout)
        await wait_first_run(c, timeout)
        lam0 = float(c.value(LAM_LABEL))
        values = _lams(lam0, changes + pins + 2)
        pinned = 0
        pin_note = None
        if pins:
            if not c.find(PIN_LABEL, type="GuiButtonMessage"):
                pin_note = f"no {PIN_LABEL!r} button in this lab: measured without pinned runs"
            else:
                for _ in range(pins):
                    v = values.pop()
                    await bytes_until_marker(c, LAM_LABEL, v, v, timeout=timeout)
                    await c.click(PIN_LABEL)
                    pinned += 1
                # What pinning sends (the pin's overlay) is queued before this run's update and
                # arrives with it at the latest: not counted.
                v = values.pop()
                await bytes_until_marker(c, LAM_LABEL, v, v, timeout=timeout)
        runs = [await bytes_until_marker(c, LAM_LABEL, v, v, timeout=timeout) for v in values[:changes]]
    kinds = sorted({k for r in runs for k in r.by_kind}, key=lambda k: -max(r.by_kind.get(k, 0) for r in runs))
    return {
        "url": url,
        "pins": pinned,
        "pin_note": pin_note,
        "runs": [dataclasses.asdict(r) for r in runs],
        "max_total_bytes": max(r.total for r in runs),
        "kinds": {k: max(r.by_kind.get(k, 0) for r in runs) for k in kinds},
    }


def _print(report: dict[str, Any]) -> None:
    print(f"bytes on the wire per run's update ({report['url']}, {report['pins']} pinned run(s))")
    if report["pin_note"]:
        print(f"  note: {report['pin_note']}")
    for r in report["runs"]:
        print(f"  λ={r['lam']:g}: {r['total'] / 1024:7.1f} KiB in {r['frames']} frame(s)")
    for field, what in (("by_chart", "uPlot data per chart"), ("by_node", "line segments per scene node")):
        parts: dict[str, int] = {}
        for r in report["runs"]:
            for k, v in r[field].items():
                parts[k] = max(parts.get(k, 0), v)
        print(f"  {what} (largest of the runs):")
        for k, v in sorted(parts.items(), key=lambda kv: -kv[1]):
            print(f"    {v / 1024:6.1f} KiB  {k}")
    print("  by kind (largest of the runs):")
    for k, v in report["kinds"].items():
        print(f"    {k:<16} {v / 1024:8.1f} KiB")
    print(f"  max {report['max_total_bytes'] / 1024:.1f} KiB")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", default=None, help="a running lab (ws://127.0.0.1:PORT); default: start one here")
    ap.add_argument("--changes", type=int, default=5)
    ap.add_argument("--pins", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    ap.add_argument("--no-check", action="store_true", help="report the figures only; always exit 0")
    a = ap.parse_args(argv)
    lab = None
    url = a.url
    if url is None:
        from app.server.lab import LabServer

        lab = LabServer("127.0.0.1", 0, verbose=False)
        url = lab.url.replace("http://", "ws://")
    try:
        t0 = time.perf_counter()
        report = asyncio.run(measure(url, changes=a.changes, pins=a.pins))
        report["seconds"] = time.perf_counter() - t0
    finally:
        if lab is not None:
            lab.stop()
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report)
    target = (TARGET_KIB + TARGET_PER_PIN_KIB * report["pins"]) * 1024
    ok = report["max_total_bytes"] <= target
    print(f"target: at most {target / 1024:.0f} KiB: {'met' if ok else 'MISSED'}")
    return 0 if ok or a.no_check else 1


if __name__ == "__main__":
    sys.exit(main())
