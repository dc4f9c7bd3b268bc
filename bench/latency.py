"""Slider-to-screen latency of the lab, end to end over a real websocket.

Starts the lab server (``python -m app.server.cli --port <free>``) in a subprocess,
connects one client speaking viser's protocol, then changes the ``λ`` slider
``--changes`` times (every value different) and times each change from the
moment its ``GuiUpdateMessage`` is sent to the arrival of the frame that
carries the ``Run`` marker ``#<n> λ=<value>`` for that value (the app updates
the marker after every other scene and plot message of the run).

    python -m bench.latency                 # the real lab, 100 changes
    python -m bench.latency --url ws://127.0.0.1:8080 --server-pid 1234

Target: p95 <= 20 ms, a lone tab as fast as in-process. Exit status 0 when met;
the earlier targets (p50 <= 50 ms, p95 <= 100 ms) are reported beside it.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import sys
import time
from typing import Any

from bench.common import (
    ProcMonitor,
    add_server_args,
    finish,
    fmt_pcts,
    grid_values,
    server_under_test,
    values_match,
)
from labharness.viser_ws import ViserClient, parse_run_marker, summarize_ms

TARGET_P95_MS = 20.0
#: the earlier targets, reported only
OLD_P50_MS = 50.0
OLD_P95_MS = 100.0


async def wait_first_run(c: ViserClient, timeout: float) -> Any:
    """The lab computes a run for the default scenario when a client
    connects; wait for its marker so it is not mistaken for ours."""
    try:
        return await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=timeout)
    except TimeoutError:
        return None


async def measure(
    url: str,
    *,
    changes: int,
    warmup: int,
    pause: float,
    timeout: float,
    slider_label: str = "λ [1/s]",
    run_label: str = "Run",
) -> dict[str, Any]:
    async with ViserClient(url, name="latency", replay_timeout=60) as c:
        t_conn = time.perf_counter()
        slider = await c.wait_for_gui(slider_label, timeout=60)
        await c.wait_for_gui(run_label, timeout=60)
        first = await wait_first_run(c, timeout=60)
        t_first = time.perf_counter() - t_conn
        cur = slider.value
        vals = [
            v
            for v in grid_values(slider, warmup + changes + 2)
            if not (isinstance(cur, (int, float)) and values_match(v, float(cur)))
        ]
        vals = vals[: warmup + changes]
        lat: list[float] = []
        server_part: list[float] = []
        wire_part: list[float] = []
        frames_per_run: list[int] = []
        bytes_per_run: list[int] = []
        types_per_run: collections.Counter = collections.Counter()
        timeouts = 0
        start = parse_run_marker(c.value(run_label))
        last_n = start[0] if start else -1
        for i, v in enumerate(vals):

            def matches(text: Any, v: float = v, after: int = last_n) -> bool:
                p = parse_run_marker(text)
                return p is not None and p[0] > after and values_match(p[1], v)

            t0 = await c.set_value(slider.uuid, v)
            try:
                ev = await c.wait_for_value(run_label, matches, timeout=timeout)
            except TimeoutError:
                timeouts += 1
                continue
            marker = parse_run_marker(ev.value)
            assert marker is not None  # matches() accepted it
            last_n = marker[0]
            if i >= warmup:
                lat.append(ev.t - t0)
                fr = [f for f in c.frames if t0 <= f.t_arrival <= ev.t]
                frames_per_run.append(len(fr))
                bytes_per_run.append(sum(f.nbytes for f in fr))
                for f in fr:
                    types_per_run.update(f.types)
                if fr:
                    marker_frame = fr[-1]
                    server_part.append(marker_frame.server_ts - t0)
                    wire_part.append(ev.t - marker_frame.server_ts)
            await asyncio.sleep(pause)
        n = max(1, len(lat))
        return {
            "first_run_s": t_first if first is not None else None,
            "lat": lat,
            "server_part": server_part,
            "wire_part": wire_part,
            "frames_per_run": sum(frames_per_run) / n,
            "bytes_per_run": sum(bytes_per_run) / n,
            "types_per_run": {k: round(v / n, 2) for k, v in types_per_run.most_common(8)},
            "timeouts": timeouts,
            "changes": len(vals) - warmup,
            "warmup": warmup,
            "slider": {k: slider.props.get(k) for k in ("min", "max", "step")},
        }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.add_argument("--changes", type=int, default=100, help="measured changes (default 100)")
    ap.add_argument("--warmup", type=int, default=5, help="unmeasured changes first (JIT, caches)")
    ap.add_argument("--pause", type=float, default=0.1, help="seconds between a marker and the next change")
    ap.add_argument("--timeout", type=float, default=10.0, help="per-change timeout (s)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    a = ap.parse_args(argv)
    a.changes = max(1, min(a.changes, 2000))

    with server_under_test(a) as sut, ProcMonitor(sut.pid) as mon:
        t0 = time.perf_counter()
        r = asyncio.run(
            asyncio.wait_for(
                measure(sut.url, changes=a.changes, warmup=a.warmup, pause=a.pause, timeout=a.timeout),
                timeout=120 + (a.changes + a.warmup) * (a.timeout + a.pause),
            )
        )
        t1 = time.perf_counter()
        alive = sut.alive()
        proc = mon.summary(t0, t1)
    s = summarize_ms(r["lat"])
    ok95 = s["p95"] <= TARGET_P95_MS
    ok = ok95 and r["timeouts"] == 0 and alive and s["n"] > 0
    rows = [
        ("server", f"{a.url or a.target} ({sut.url}), started in {sut.started_in:.1f} s"),
        ("slider λ", f"min {r['slider']['min']} max {r['slider']['max']} step {r['slider']['step']}"),
        ("first run after connect", f"{r['first_run_s']:.2f} s" if r["first_run_s"] else "no marker"),
        ("changes measured", f"{s['n']} (after {r['warmup']} warm-up), timeouts {r['timeouts']}"),
        ("slider-to-Run latency", fmt_pcts(s)),
        ("  server part", fmt_pcts(summarize_ms(r["server_part"])) + "  (send -> server encodes marker frame)"),
        ("  wire+decode part", fmt_pcts(summarize_ms(r["wire_part"]))),
        ("frames per run", f"{r['frames_per_run']:.1f}"),
        ("bytes per run", f"{r['bytes_per_run'] / 1024:.1f} KiB"),
        ("messages per run", json.dumps(r["types_per_run"], ensure_ascii=False)),
        (
            "server CPU",
            f"mean {proc.get('cpu_mean', float('nan')):.0f}%  max {proc.get('cpu_max', float('nan')):.0f}% (100% = one core)",
        ),
        ("server RSS", f"{proc.get('rss_last_mb', float('nan')):.0f} MiB"),
        ("target p95 <= 20 ms", "PASS" if ok95 else "FAIL"),
        ("earlier p50 <= 50 ms", "PASS" if s["p50"] <= OLD_P50_MS else "FAIL"),
        ("earlier p95 <= 100 ms", "PASS" if s["p95"] <= OLD_P95_MS else "FAIL"),
    ]
    payload = {"summary": s, **{k: v for k, v in r.items() if k not in ("lat", "server_part", "wire_part")}}
    return finish(a, "slider-to-screen latency, 1 client", rows, payload, ok=ok, alive=alive, log_tail=sut.log_tail())


if __name__ == "__main__":
    sys.exit(main())
