"""A classroom on one server: N concurrent sessions on loopback.

Each session is a real websocket client speaking viser's protocol (one asyncio
process holds them all).  After all have connected and seen their first run,
every session changes ``λ`` every ``--interval`` s (default 50 ms, the
browser's drag rate; each session with its own random phase) for
``--seconds`` (default 30), using its own set of λ values, disjoint from every
other session's.  For every ``Run`` marker ``#<n> λ=<value>`` a session
receives:

* the value is matched to the send that carried it: latency = marker arrival
  - send time (a *completed* change);
* every earlier send of that session still unanswered is *dropped-stale*
  (superseded by a newer value before its marker arrived);
* a value from another session's set, or one this session never sent, is an
  isolation violation.

After the last change each session waits for the marker of its last value
(``drain``: a latest-wins server must always show the newest value).  Server
CPU% (100 % = one core) and RSS come from psutil on the server pid.

    python -m bench.load                       # the real lab, N=30, 30 s
    python -m bench.load --sessions 10 --seconds 10
    python -m bench.load --target lab-stats    # + server-side counts

Targets: pooled p95 send->marker <= 500 ms with N = 30; nothing
queues without bound (latency in the last third of the run not above
2x the first third + 100 ms; every session drains within 2 s; no change lost);
no session ever sees another's values.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import random
import sys
import time
from typing import Any

import psutil

from bench.common import (
    ProcMonitor,
    add_server_args,
    distinct_values,
    finish,
    fmt_pcts,
    server_under_test,
)
from labharness.viser_ws import ViserClient, parse_run_marker, percentile, summarize_ms

TARGET_P95_MS = 500.0
DRAIN_LIMIT_S = 2.0


def _lookup(d: dict[float, int], v: float) -> int | None:
    """d[v], tolerating the marker's float formatting (:g, 6 significant digits)."""
    k = d.get(v)
    if k is not None:
        return k
    tol = 5e-6 * max(1.0, abs(v))
    for x, i in d.items():
        if abs(x - v) <= tol:
            return i
    return None


class SessionDriver:
    """One session: sends its λ values and accounts for every Run marker."""

    def __init__(
        self,
        idx: int,
        url: str,
        values: list[float],
        owner_of: dict[float, int],
        *,
        slider_label: str = "λ [1/s]",
        run_label: str = "Run",
    ) -> None:
        self.idx = idx
        self.url = url
        self.values = values
        self.owner_of = owner_of
        self.slider_label = slider_label
        self.run_label = run_label
        self.client: ViserClient | None = None
        self.index_of = {v: i for i, v in enumerate(values)}
        self.t_send: list[float] = []  # per sent index
        self.status: list[str] = []  # "pending" | "done" | "stale"
        self.lat: list[float] = []  # completed: arrival - send
        self.lat_t: list[float] = []  # send time of each completed change
        self.fresh: list[float] = []  # every send: time to a marker at least as new
        self.cross: list[tuple] = []  # (value, other session)
        self.unknown: list[Any] = []
        self.out_of_order = 0
        self.markers = 0
        self.n_first: int | None = None
        self.n_last: int | None = None
        self.last_done = -1
        self.errors: list[str] = []
        self.t_connect = math.nan
        self.drain_s = math.nan
        self.collecting = False

    # Run marker listener (event loop; cheap).
    def on_value(self, label: str, el, ev) -> None:
        if label != self.run_label:
            return
        p = parse_run_marker(ev.value)
        if p is None:
            return
        n, v = p
        if self.n_first is None:
            self.n_first = n
        self.n_last = n
        if not self.collecting:
            return
        self.markers += 1
        k = _lookup(self.index_of, v)
        if k is None or k >= len(self.t_send):
            other = _lookup(self.owner_of, v)
            if other is not None and other != self.idx:
                self.cross.append((v, other))
            else:
                self.unknown.append(ev.value)
            return
        if k < self.last_done:
            self.out_of_order += 1
            return
        if self.status[k] == "pending":
            self.status[k] = "done"
            self.lat.append(ev.t - self.t_send[k])
            self.lat_t.append(self.t_send[k])
        for j in range(self.last_done + 1, k + 1):
            if self.status[j] == "pending":
                self.status[j] = "stale"
            # freshness: the screen now shows a result at least as new as j
            self.fresh.append(ev.t - self.t_send[j])
        self.last_done = max(self.last_done, k)

    async def connect(self, timeout: float) -> None:
        c = ViserClient(self.url, name=f"s{self.idx}", replay_timeout=timeout, keep_frames=2000, open_timeout=timeout)
        c.add_listener(self.on_value)
        t0 = time.perf_counter()
        await c.connect()
        self.client = c
        await c.wait_for_gui(self.slider_label, timeout=timeout)
        await c.wait_for_gui(self.run_label, timeout=timeout)
        with contextlib.suppress(TimeoutError):
            await c.wait_for_value(self.run_label, lambda s: parse_run_marker(s) is not None, timeout=timeout)
        self.t_connect = time.perf_counter() - t0

    async def drive(self, t_start: float, seconds: float, interval: float, phase: float) -> None:
        c = self.client
        assert c is not None
        slider = c.element(self.slider_label)
        self.collecting = True
        k = 0
        t_stop = t_start + seconds
        while k < len(self.values):
            t_next = t_start + phase + k * interval
            if t_next >= t_stop:
                break
            delay = t_next - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            if c.closed:
                self.errors.append(f"closed: {c.close_reason}")
                return
            self.t_send.append(math.nan)
            self.status.append("pending")
            try:
                self.t_send[k] = await c.set_value(slider.uuid, self.values[k])
            except Exception as e:  # noqa: BLE001 - counted as this change's error in the report
                self.errors.append(repr(e))
                self.status[k] = "error"
                return
            k += 1

    async def drain(self, timeout: float) -> None:
        c = self.client
        if c is None or not self.t_send:
            return
        last = len(self.t_send) - 1
        t_last = self.t_send[last]
        try:
            await c.wait_until(lambda: self.last_done >= last, timeout=timeout, what="last marker")
            self.drain_s = time.perf_counter() - t_last
        except (TimeoutError, ConnectionError) as e:
            self.errors.append(f"drain: {e}")

    async def close(self) -> None:
        if self.client is not None:
            await self.client.close()

    @property
    def sent(self) -> int:
        return len(self.t_send)

    @property
    def done(self) -> int:
        return self.status.count("done")

    @property
    def stale(self) -> int:
        return self.status.count("stale")

    @property
    def lost(self) -> int:
        return self.status.count("pending")


async def loop_lag_probe(samples: list[float], stop: asyncio.Event, period: float = 0.01) -> None:
    while not stop.is_set():
        t = time.perf_counter()
        await asyncio.sleep(period)
        samples.append(time.perf_counter() - t - period)


async def run_load(
    url: str, n: int, seconds: float, interval: float, connect_timeout: float, seed: int
) -> dict[str, Any]:
    rng = random.Random(seed)
    # Probe the slider's range with one client (then it stays as session 0).
    per_set = int(math.ceil(seconds / interval)) + 5
    probe = ViserClient(url, name="probe", replay_timeout=connect_timeout)
    await probe.connect()
    try:
        slider = await probe.wait_for_gui("λ [1/s]", timeout=connect_timeout)
        init = float(slider.value) if isinstance(slider.value, (int, float)) else None
    finally:
        await probe.close()
    sets = distinct_values(slider, n, per_set + 2, seed=seed)
    if init is not None:  # never send the initial value (a no-op for the server)
        sets = [[v for v in s if abs(v - init) > 1e-4][:per_set] for s in sets]
    owner_of = {v: i for i, s in enumerate(sets) for v in s}
    drivers = [SessionDriver(i, url, sets[i], owner_of) for i in range(n)]

    sem = asyncio.Semaphore(6)
    t_c0 = time.perf_counter()

    async def connect(d: SessionDriver) -> None:
        async with sem:
            try:
                await d.connect(connect_timeout)
            except Exception as e:  # noqa: BLE001 - a failed connect is this session's error in the report
                d.errors.append(f"connect: {e!r}")

    await asyncio.gather(*(connect(d) for d in drivers))
    connect_s = time.perf_counter() - t_c0
    live = [d for d in drivers if d.client is not None and not d.client.closed]
    lag: list[float] = []
    stop = asyncio.Event()
    lag_task = asyncio.get_running_loop().create_task(loop_lag_probe(lag, stop))
    me = psutil.Process(os.getpid())
    me.cpu_percent(None)
    t_start = time.perf_counter() + 0.2
    await asyncio.gather(*(d.drive(t_start, seconds, interval, rng.uniform(0, interval)) for d in live))
    t_end = time.perf_counter()
    await asyncio.gather(*(d.drain(10.0) for d in live))
    t_drained = time.perf_counter()
    gen_cpu = me.cpu_percent(None)
    stop.set()
    await lag_task
    await asyncio.gather(*(d.close() for d in drivers))
    return {
        "drivers": drivers,
        "live": len(live),
        "connect_s": connect_s,
        "t_start": t_start,
        "t_end": t_end,
        "t_drained": t_drained,
        "loop_lag": lag,
        "gen_cpu": gen_cpu,
        "per_set": per_set,
    }


def analyse(r: dict[str, Any], seconds: float) -> dict[str, Any]:
    ds: list[SessionDriver] = r["drivers"]
    pooled = [x for d in ds for x in d.lat]
    fresh = [x for d in ds for x in d.fresh]
    third = seconds / 3.0
    t0 = r["t_start"]
    early = [x for d in ds for x, ts in zip(d.lat, d.lat_t) if ts < t0 + third]
    late = [x for d in ds for x, ts in zip(d.lat, d.lat_t) if ts >= t0 + 2 * third]
    per_p95 = [percentile(d.lat, 95) * 1e3 for d in ds if d.lat]
    per_p50 = [percentile(d.lat, 50) * 1e3 for d in ds if d.lat]
    drains = [d.drain_s for d in ds if not math.isnan(d.drain_s)]
    runs_server = sum((d.n_last - d.n_first) for d in ds if d.n_first is not None and d.n_last is not None)
    return {
        "pooled": summarize_ms(pooled),
        "fresh": summarize_ms(fresh),
        "early": summarize_ms(early),
        "late": summarize_ms(late),
        "per_session_p50": (min(per_p50), percentile(per_p50, 50), max(per_p50)) if per_p50 else (math.nan,) * 3,
        "per_session_p95": (min(per_p95), percentile(per_p95, 50), max(per_p95)) if per_p95 else (math.nan,) * 3,
        "worst_session": max(ds, key=lambda d: percentile(d.lat, 95) if d.lat else math.inf).idx if ds else None,
        "sent": sum(d.sent for d in ds),
        "done": sum(d.done for d in ds),
        "stale": sum(d.stale for d in ds),
        "lost": sum(d.lost for d in ds),
        "markers": sum(d.markers for d in ds),
        "runs_server": runs_server,
        "cross": sum(len(d.cross) for d in ds),
        "cross_examples": [(d.idx, d.cross[:2]) for d in ds if d.cross][:3],
        "unknown": sum(len(d.unknown) for d in ds),
        "out_of_order": sum(d.out_of_order for d in ds),
        "errors": [(d.idx, d.errors[:2]) for d in ds if d.errors][:5],
        "n_errors": sum(1 for d in ds if d.errors),
        "drain_max": max(drains) if drains else math.nan,
        "drained": len(drains),
        "connect_max": max((d.t_connect for d in ds if not math.isnan(d.t_connect)), default=math.nan),
        "lag_p99_ms": percentile(r["loop_lag"], 99) * 1e3,
        "lag_max_ms": (max(r["loop_lag"]) * 1e3) if r["loop_lag"] else math.nan,
        "bytes_in": sum(d.client.n_bytes for d in ds if d.client),
        "frames_in": sum(d.client.n_frames for d in ds if d.client),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.add_argument("--sessions", "-n", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--interval", type=float, default=0.05, help="seconds between one session's changes")
    ap.add_argument("--connect-timeout", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    a.sessions = max(1, min(a.sessions, 200))
    a.seconds = max(1.0, min(a.seconds, 3600.0))
    a.interval = max(0.01, a.interval)

    with server_under_test(a) as sut, ProcMonitor(sut.pid, interval=0.5) as mon:
        rss0 = mon.rss_mb()
        stats0 = sut.wait_stats(lambda s: True, 5.0) if sut.stats_path else None
        r = asyncio.run(
            asyncio.wait_for(
                run_load(sut.url, a.sessions, a.seconds, a.interval, a.connect_timeout, a.seed),
                timeout=a.connect_timeout * 3 + a.seconds + 60,
            )
        )
        proc = mon.summary(r["t_start"], r["t_end"])
        stats_end = sut.wait_stats(lambda s: s.get("sessions") == 0, 10.0) if sut.stats_path else None
        rss_after = mon.rss_mb()
        alive = sut.alive()
    s = analyse(r, a.seconds)
    p95 = s["pooled"]["p95"]
    ok_p95 = p95 <= TARGET_P95_MS
    ok_bound = (
        s["lost"] == 0
        and s["drained"] == r["live"]
        and s["drain_max"] <= DRAIN_LIMIT_S
        and (math.isnan(s["late"]["p95"]) or s["late"]["p95"] <= 2 * s["early"]["p95"] + 100)
    )
    ok_iso = s["cross"] == 0 and s["unknown"] == 0
    ok = ok_p95 and ok_bound and ok_iso and alive and r["live"] == a.sessions and s["n_errors"] == 0

    def trip(x):
        return f"min {x[0]:.0f} / median {x[1]:.0f} / max {x[2]:.0f} ms"

    rows = [
        ("server", f"{a.url or a.target} ({sut.url})"),
        (
            "sessions",
            f"{r['live']}/{a.sessions} connected in {r['connect_s']:.1f} s (slowest {s['connect_max']:.1f} s)",
        ),
        ("load", f"λ change every {a.interval * 1e3:.0f} ms per session for {a.seconds:.0f} s"),
        ("changes sent", s["sent"]),
        ("  completed (own marker)", s["done"]),
        ("  dropped-stale", f"{s['stale']} ({100.0 * s['stale'] / max(1, s['sent']):.1f} %)"),
        ("  lost (never superseded)", s["lost"]),
        ("runs computed (server n)", f"{s['runs_server']}  (markers received {s['markers']})"),
        ("latency send->own marker", fmt_pcts(s["pooled"])),
        ("  per-session p50", trip(s["per_session_p50"])),
        ("  per-session p95", trip(s["per_session_p95"]) + f"  (worst: session {s['worst_session']})"),
        ("  first third", fmt_pcts(s["early"])),
        ("  last third", fmt_pcts(s["late"])),
        ("send->screen as new", fmt_pcts(s["fresh"]) + "  (incl. stale ones)"),
        ("drain after last change", f"max {s['drain_max']:.2f} s, {s['drained']}/{r['live']} drained"),
        ("isolation", f"{s['cross']} foreign markers, {s['unknown']} unknown, {s['out_of_order']} out of order"),
        (
            "server CPU",
            f"mean {proc.get('cpu_mean', math.nan):.0f}%  max {proc.get('cpu_max', math.nan):.0f}% (200% = both cores)",
        ),
        (
            "server RSS",
            f"{rss0:.0f} MiB before, max {proc.get('rss_max_mb', math.nan):.0f} MiB, {rss_after:.0f} MiB after",
        ),
        ("server threads", f"max {proc.get('threads_max', math.nan):.0f}"),
        (
            "traffic to clients",
            f"{s['bytes_in'] / 2**20:.1f} MiB in {s['frames_in']} frames "
            f"({s['bytes_in'] / 2**20 / max(1e-9, r['t_end'] - r['t_start']):.1f} MiB/s)",
        ),
        ("load generator", f"CPU {r['gen_cpu']:.0f}%, loop lag p99 {s['lag_p99_ms']:.1f} max {s['lag_max_ms']:.1f} ms"),
    ]
    if stats0 is not None or stats_end is not None:
        keys = ("sessions", "threads", "scene_nodes", "broadcast_buffer_msgs", "stale_dropped", "runs")
        rows.append(("server counts before", json.dumps({k: (stats0 or {}).get(k) for k in keys})))
        rows.append(("server counts after", json.dumps({k: (stats_end or {}).get(k) for k in keys})))
    if s["errors"]:
        rows.append(("errors", f"{s['n_errors']} sessions, e.g. {s['errors'][:2]}"))
    rows += [
        (f"target p95 <= {TARGET_P95_MS:.0f} ms", "PASS" if ok_p95 else "FAIL"),
        ("target no unbounded queue", "PASS" if ok_bound else "FAIL"),
        ("target isolation", "PASS" if ok_iso else "FAIL"),
    ]
    return finish(a, f"load: {a.sessions} sessions", rows, s, ok=ok, alive=alive, log_tail=sut.log_tail())


if __name__ == "__main__":
    sys.exit(main())
