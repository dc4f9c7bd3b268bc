"""A class on one shared link: the lab and N students' clients behind a rate-limited loopback.

The benchmark makes a network namespace of its own (``labharness/netns.py``), whose loopback runs
at MTU 1500 behind a token-bucket qdisc (``tc qdisc ... tbf rate R burst 256kb latency 1s``),
and re-runs itself inside it. For each rate (uncapped, 100, 50 and 20 Mbit/s by default) it
starts a fresh lab (``python -m app.server.cli``, what ``wmr-lab`` serves) on 127.0.0.1 inside the
namespace and connects ``--sessions`` real websocket clients (``labharness/viser_ws.py``). All of
them cross the one bucket, in both directions, as a classroom's Wi-Fi carries its students.

Each client drags λ as a student does, for ``--seconds``: a *drag* is a run of changes every
``--interval`` s (50 ms, the browser's drag rate) lasting 1-2.5 s; at its release the student
waits for the answer (the ``Run`` marker ``#<n> λ=<value>`` of the drag's last value) or gives
up after ``--answer-timeout`` s (5 s: *unanswered*), looks for 0.2-0.6 s, and drags again.
Every client uses its own λ values, disjoint from the others', so an answer is matched to its
send and a foreign value is an isolation failure.

Figures per rate: the p50/p95/max from a drag's last change to its run on screen, the drags
answered and unanswered, clients disconnected (client side: the socket closed; server side: the
lab's session count), the bytes the link carried per run delivered (``lo``'s transmit counter:
headers and acknowledgements included) and the websocket bytes per run, the server's CPU and
RSS, and the qdisc's drops. Before the load, one quiet client measures a default run's update
(the websocket frames from a λ change up to its ``Run`` marker), capped at 40 KiB.

After the rates, a crowd of ``--crowd`` clients (60) on the uncapped loopback: there the server,
not the link, sets the latency. Every case prints the process CPU (the lab and its run worker
together) per run delivered, i.e. per ``Run`` marker a client received, and the server's part of
it by what its threads do (app/server/thread_cpu.py: the event loop, the run pool, the process
pool's I/O threads, the rest), from the lab's stats before and after the load.

Targets: at 50 Mbit/s the p95 from a drag's last change to its run on screen
≤ 150 ms, no drag unanswered and ≤ 15 ms of process CPU per run delivered; at 20 Mbit/s nobody
disconnected and p95 ≤ 1.5 s; the crowd's p95 ≤ 500 ms; in every case every client connects.
The uncapped and 100 Mbit/s figures of the class are reported only.

    sudo python -m bench.bench_shared_link              # 30 clients, 30 s, four rates, the crowd
    python -m bench.bench_shared_link --sessions 5 --seconds 5 --rates 20 --no-check

Exit status: 0 when every target held (or ``--no-check``); 1 when one was missed; 3 when it
cannot run here (not root, no ``ip``/``tc``, namespaces refused), said in one line on stderr,
and 0 for that case too with ``--no-check`` (then it measured nothing and checks nothing).
The namespace is always removed, also on Ctrl+C (then the status is 130).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import psutil

from bench.common import REPO, ProcMonitor, distinct_values, fmt_block, server_under_test, values_match
from bench.load import _lookup
from labharness.netns import (
    NetNamespace,
    lo_counters_here,
    netns_exec_prefix,
    qdisc_drops_here,
    set_rate_here,
    unavailable,
)
from labharness.viser_ws import ViserClient, parse_run_marker, percentile
from labharness.wait import wait_for_async

EXIT_CANNOT_RUN = 3
SLIDER = "λ [1/s]"
RUN = "Run"


@dataclasses.dataclass(frozen=True)
class Target:
    p95_ms: float | None  # the p95 limit, ms (None: none)
    all_answered: bool  # unanswered drags must be 0
    nobody_disconnected: bool
    cpu_ms_per_run: float | None = None  # process CPU per run delivered, ms (None: reported only)


#: rate (Mbit/s; None: uncapped) -> the class's target there
TARGETS: dict[float | None, Target] = {
    50.0: Target(150.0, True, True, cpu_ms_per_run=15.0),
    20.0: Target(1500.0, False, True),
}
#: the crowd's (``--crowd`` clients on the uncapped loopback)
CROWD_TARGET = Target(500.0, False, False)


@dataclasses.dataclass
class Drag:
    """One drag: its changes' value indices and the time its last change was sent."""

    first: int
    last: int
    t_last: float = math.nan
    t_answer: float = math.nan  # arrival of the frame with the last value's Run marker

    @property
    def answered(self) -> bool:
        return not math.isnan(self.t_answer)

    @property
    def latency(self) -> float:
        return self.t_answer - self.t_last


def _answered(drag: Drag) -> Callable[[], bool]:
    return lambda: drag.answered


def _marker_of(value: float) -> Callable[[Any], bool]:
    """A predicate: the Run field shows this value's run."""

    def pred(text: Any) -> bool:
        p = parse_run_marker(text)
        return p is not None and values_match(p[1], value)

    return pred


class Student:
    """One client: drags λ through its own values and accounts for every Run marker."""

    def __init__(self, idx: int, url: str, values: list[float], owner_of: dict[float, int], seed: int) -> None:
        self.idx = idx
        self.url = url
        self.values = values
        self.owner_of = owner_of
        self.index_of = {v: i for i, v in enumerate(values)}
        self.rng = random.Random(seed)
        self.client: ViserClient | None = None
        self.t_send: list[float] = []
        self.drags: list[Drag] = []
        self.newest_shown = -1  # highest value index whose marker arrived
        self.fresh: list[float] = []  # every change: send -> a marker at least as new
        self.cross = 0
        self.unknown = 0
        self.markers = 0
        self.collecting = False
        self.errors: list[str] = []
        self.disconnected = False

    def on_value(self, label: str, _el: Any, ev: Any) -> None:
        if label != RUN or not self.collecting:
            return
        p = parse_run_marker(ev.value)
        if p is None:
            return
        self.markers += 1
        k = _lookup(self.index_of, p[1])
        if k is None or k >= len(self.t_send):
            other = _lookup(self.owner_of, p[1])
            if other is not None and other != self.idx:
                self.cross += 1
            else:
                self.unknown += 1
            return
        for j in range(self.newest_shown + 1, k + 1):
            self.fresh.append(ev.t - self.t_send[j])
        self.newest_shown = max(self.newest_shown, k)
        if self.drags and self.drags[-1].last == k and not self.drags[-1].answered:
            self.drags[-1].t_answer = ev.t

    async def connect(self, timeout: float) -> None:
        c = ViserClient(self.url, name=f"s{self.idx}", replay_timeout=timeout, open_timeout=timeout, keep_frames=50)
        c.add_listener(self.on_value)
        await c.connect()
        self.client = c
        await c.wait_for_gui(SLIDER, timeout=timeout)
        await c.wait_for_value(RUN, lambda v: parse_run_marker(v) is not None, timeout=timeout)

    async def drive(self, t_start: float, seconds: float, interval: float, answer_timeout: float, a: Any) -> None:
        c = self.client
        assert c is not None
        slider = c.element(SLIDER)
        self.collecting = True
        t_stop = t_start + seconds
        await asyncio.sleep(max(0.0, t_start - time.perf_counter()) + self.rng.uniform(0, a.pause_max))
        while time.perf_counter() < t_stop:
            n = max(1, round(self.rng.uniform(a.drag_min, a.drag_max) / interval))
            first = len(self.t_send)
            if first + n > len(self.values):
                break
            drag = Drag(first, first + n - 1)
            t0 = time.perf_counter()
            for j in range(n):
                delay = t0 + j * interval - time.perf_counter()
                if delay > 0:
                    await asyncio.sleep(delay)
                if c.closed:
                    self.disconnected = True
                    self.errors.append(f"closed: {c.close_reason}")
                    return
                self.t_send.append(math.nan)
                try:
                    self.t_send[-1] = await c.set_value(slider.uuid, self.values[first + j])
                except Exception as e:  # noqa: BLE001 - this client's error in the report
                    self.disconnected = self.disconnected or c.closed
                    self.errors.append(repr(e))
                    return
            drag.t_last = self.t_send[-1]
            self.drags.append(drag)
            try:
                await c.wait_until(_answered(drag), timeout=answer_timeout, what="the drag's answer")
            except TimeoutError:
                pass  # unanswered: counted from the drag
            except ConnectionError as e:
                self.disconnected = True
                self.errors.append(str(e))
                return
            await asyncio.sleep(self.rng.uniform(a.pause_min, a.pause_max))
        if c.closed:
            self.disconnected = True
            self.errors.append(f"closed: {c.close_reason}")

    async def close(self) -> None:
        if self.client is not None:
            await self.client.close()


async def quiet_update_bytes(url: str, changes: int, timeout: float) -> dict[str, Any]:
    """One client alone: the websocket bytes and frames from a λ change up to its Run marker,
    and what ``lo`` carried meanwhile (headers and acknowledgements too)."""
    async with ViserClient(url, name="quiet", replay_timeout=timeout, open_timeout=timeout) as c:
        slider = await c.wait_for_gui(SLIDER, timeout=timeout)
        await c.wait_for_value(RUN, lambda v: parse_run_marker(v) is not None, timeout=timeout)
        cur = float(slider.value) if isinstance(slider.value, (int, float)) else math.nan
        lo_, hi = float(slider.props.get("min", 0.5)), float(slider.props.get("max", 10.0))
        vals = [round(lo_ + (hi - lo_) * (0.2 + 0.6 * i / max(1, changes - 1)), 3) for i in range(changes)]
        vals = [v for v in vals if not values_match(v, cur)]
        ws_bytes: list[int] = []
        wire_bytes: list[int] = []
        lat: list[float] = []
        for v in vals:
            await asyncio.sleep(0.3)  # let the previous run's last frames go by
            b0, _ = lo_counters_here()
            t0 = await c.set_value(slider.uuid, v)
            ev = await c.wait_for_value(RUN, _marker_of(v), timeout=timeout)
            b1, _ = lo_counters_here()
            ws_bytes.append(sum(f.nbytes for f in c.frames if t0 <= f.t_arrival <= ev.t))
            wire_bytes.append(b1 - b0)
            lat.append(ev.t - t0)
        return {
            "changes": len(vals),
            "ws_bytes_median": percentile([float(x) for x in ws_bytes], 50),
            "wire_bytes_median": percentile([float(x) for x in wire_bytes], 50),
            "latency_ms_median": percentile(lat, 50) * 1e3,
        }


async def _sessions_closed_when(stats_fn: Any, n_open: int, timeout: float = 10.0) -> int | None:
    """The lab's count of closed sessions once exactly ``n_open`` are open (the probe's and the
    quiet client's sessions closed), so a session closed later is one the load lost."""

    def settled() -> dict[str, Any] | None:
        st = stats_fn() or {}
        return st if st.get("sessions") == n_open and st.get("sessions_closing") == 0 else None

    st = await wait_for_async(settled, timeout, "the probe's sessions closed", 0.1, fail=False) or stats_fn() or {}
    v = st.get("sessions_closed")
    return v if isinstance(v, int) else None


async def class_on_link(url: str, a: Any, seed: int, stats_fn: Any) -> dict[str, Any]:
    probe = ViserClient(url, name="probe", replay_timeout=a.connect_timeout, open_timeout=a.connect_timeout)
    await probe.connect()
    try:
        slider = await probe.wait_for_gui(SLIDER, timeout=a.connect_timeout)
        init = float(slider.value) if isinstance(slider.value, (int, float)) else None
    finally:
        await probe.close()
    per_set = int(a.seconds / a.interval) + 10
    sets = distinct_values(slider, a.sessions, per_set + 2, seed=seed)
    if init is not None:
        sets = [[v for v in s if abs(v - init) > 1e-4][:per_set] for s in sets]
    owner_of = {v: i for i, s in enumerate(sets) for v in s}
    students = [Student(i, url, sets[i], owner_of, seed * 1000 + i) for i in range(a.sessions)]
    sem = asyncio.Semaphore(6)

    async def connect(s: Student) -> None:
        async with sem:
            try:
                await s.connect(a.connect_timeout)
            except Exception as e:  # noqa: BLE001 - a failed connect is this client's error in the report
                s.errors.append(f"connect: {e!r}")

    t_c0 = time.perf_counter()
    await asyncio.gather(*(connect(s) for s in students))
    connect_s = time.perf_counter() - t_c0
    live = [s for s in students if s.client is not None and not s.client.closed]
    closed_before = await _sessions_closed_when(stats_fn, len(live))
    before = stats_fn() or {}
    runs_before = before.get("runs")
    me = psutil.Process()
    cpu0 = sum(me.cpu_times()[:2])
    b0, p0 = lo_counters_here()
    t_start = time.perf_counter() + 0.3
    await asyncio.gather(*(s.drive(t_start, a.seconds, a.interval, a.answer_timeout, a) for s in live))
    t_end = time.perf_counter()
    b1, p1 = lo_counters_here()
    gen_cpu = (sum(me.cpu_times()[:2]) - cpu0) / max(1e-9, t_end - t_start + 0.3) * 100.0
    after = stats_fn() or {}
    runs_after = after.get("runs")
    still_open = sum(1 for s in live if s.client is not None and not s.client.closed)
    return {
        "students": students,
        "live": len(live),
        "still_open": still_open,
        "connect_s": connect_s,
        "t_start": t_start,
        "t_end": t_end,
        "lo_bytes": b1 - b0,
        "lo_packets": p1 - p0,
        "closed_before": closed_before,
        "runs_computed": (runs_after - runs_before)
        if isinstance(runs_after, int) and isinstance(runs_before, int)
        else None,
        "generator_cpu": gen_cpu,
        "thread_cpu_s": _difference(before.get("thread_cpu_s"), after.get("thread_cpu_s")),
    }


def _difference(before: dict[str, float] | None, after: dict[str, float] | None) -> dict[str, float] | None:
    """The server's CPU by thread role (LabServer.stats) used between two snapshots [s]."""
    if not before or not after:
        return None
    return {role: after[role] - before.get(role, 0.0) for role in after}


def summarize(r: dict[str, Any], a: Any) -> dict[str, Any]:
    ss: list[Student] = r["students"]
    drags = [d for s in ss for d in s.drags]
    lat = [d.latency for d in drags if d.answered]
    fresh = [x for s in ss for x in s.fresh]
    markers = sum(s.markers for s in ss)
    ws_bytes = sum(s.client.n_bytes for s in ss if s.client is not None)
    elapsed = max(1e-9, r["t_end"] - r["t_start"])
    return {
        "clients": a.sessions,
        "connected": r["live"],
        "connect_s": r["connect_s"],
        "drags": len(drags),
        "answered": len(lat),
        "unanswered": len(drags) - len(lat),
        "changes": sum(len(s.t_send) for s in ss),
        "p50_ms": percentile(lat, 50) * 1e3,
        "p95_ms": percentile(lat, 95) * 1e3,
        "max_ms": (max(lat) * 1e3) if lat else math.nan,
        "fresh_p95_ms": percentile(fresh, 95) * 1e3,
        "disconnected_clients": sum(1 for s in ss if s.disconnected) + (r["live"] - r["still_open"]),
        "cross": sum(s.cross for s in ss),
        "unknown": sum(s.unknown for s in ss),
        "markers": markers,
        "lo_mbit_s": r["lo_bytes"] * 8 / elapsed / 1e6,
        "wire_kib_per_run": r["lo_bytes"] / max(1, markers) / 1024,
        "ws_kib_per_run": ws_bytes / max(1, markers) / 1024,
        "errors": [(s.idx, s.errors[:1]) for s in ss if s.errors][:3],
    }


def _ms_per_run(s: dict[str, Any], runs_key: str = "runs_computed") -> float:
    """The process CPU time (the lab and its run worker) per run computed during the load, or
    per run delivered (``runs_key="markers"``: the ``Run`` markers the clients received)."""
    runs = s.get(runs_key)
    if not isinstance(runs, int) or runs <= 0:
        return math.nan
    return float(s["cpu_mean"]) / 100.0 * float(s["seconds"]) / runs * 1e3


def rate_name(rate: float | None) -> str:
    return "uncapped" if rate is None else f"{rate:g} Mbit/s"


def parse_rates(text: str) -> list[float | None]:
    out: list[float | None] = []
    for part in text.split(","):
        part = part.strip().lower()
        if part in ("none", "uncapped", "0", "inf"):
            out.append(None)
            continue
        try:
            v = float(part)
        except ValueError:
            raise SystemExit(f"--rates: {part!r} is not a rate; allowed: numbers > 0 (Mbit/s) or 'none'") from None
        if not (0 < v <= 10_000):
            raise SystemExit(f"--rates: {v:g}; allowed: 0 < rate <= 10000 Mbit/s, or 'none'")
        out.append(v)
    return out


def crowd_name(n: int) -> str:
    return f"uncapped, {n} clients"


def check(name: str, t: Target | None, s: dict[str, Any]) -> list[str]:
    """The targets the case ``name`` missed (one line each); every case needs every client connected."""
    missed = []
    if s["connected"] < s["clients"]:
        missed.append(f"{name}: {s['connected']}/{s['clients']} clients connected")
    if t is None:
        return missed
    if t.p95_ms is not None and not (s["p95_ms"] <= t.p95_ms):
        missed.append(f"{name}: p95 {s['p95_ms']:.0f} ms > {t.p95_ms:.0f} ms")
    if t.all_answered and s["unanswered"] > 0:
        missed.append(f"{name}: {s['unanswered']} drags unanswered after {s['answer_timeout']:g} s")
    if t.nobody_disconnected and s["disconnected_clients"] > 0:
        missed.append(f"{name}: {s['disconnected_clients']} clients disconnected")
    if t.cpu_ms_per_run is not None and not (_ms_per_run(s, "markers") <= t.cpu_ms_per_run):
        missed.append(f"{name}: {_ms_per_run(s, 'markers'):.1f} ms of CPU per run delivered > {t.cpu_ms_per_run:g} ms")
    return missed


def measure_rate(rate: float | None, a: Any, seed: int, quiet: bool) -> dict[str, Any]:
    set_rate_here(rate)
    srv = argparse.Namespace(
        url=None, target="lab", server_arg=list(a.server_arg), start_timeout=a.start_timeout, no_check=True
    )
    d0 = qdisc_drops_here()
    with server_under_test(srv) as sut, ProcMonitor(sut.pid, interval=0.5) as mon:
        rss0 = mon.rss_mb()
        q = asyncio.run(quiet_update_bytes(sut.url, 8, a.connect_timeout)) if quiet else None

        async def bounded() -> dict[str, Any]:
            return await asyncio.wait_for(
                class_on_link(sut.url, a, seed, sut.stats), a.connect_timeout * 3 + a.seconds + a.answer_timeout + 60
            )

        r = asyncio.run(bounded())
        stats = sut.stats() or {}
        closed_before = r.get("closed_before")
        proc = mon.summary(r["t_start"], r["t_end"])
        alive = sut.alive()
        asyncio.run(_close_all(r["students"]))
    s = summarize(r, a)
    s.update(
        rate=rate_name(rate) if a.sessions == a.class_sessions else crowd_name(a.sessions),
        seconds=r["t_end"] - r["t_start"],
        answer_timeout=a.answer_timeout,
        server_sessions=stats.get("sessions"),
        server_sessions_closed=stats.get("sessions_closed"),
        server_alive=alive,
        cpu_mean=proc.get("cpu_mean", math.nan),
        runs_computed=r["runs_computed"],
        generator_cpu=r["generator_cpu"],
        rss_before_mb=rss0,
        rss_max_mb=proc.get("rss_max_mb", math.nan),
        qdisc_drops=qdisc_drops_here() - d0,
        runs_in_worker=stats.get("runs_in_worker"),
        runs_idle_in_server=stats.get("runs_idle_in_server"),
        run_worker_hops_ms=stats.get("run_worker_hops_ms"),
        thread_cpu_s=r.get("thread_cpu_s"),
        quiet=q,
        load1=os.getloadavg()[0],
    )
    # A session the server closed during the load is a disconnected student too.
    closed = s["server_sessions_closed"]
    if isinstance(closed, int) and isinstance(closed_before, int):
        s["server_sessions_closed"] = closed - closed_before
        s["disconnected_clients"] = max(s["disconnected_clients"], closed - closed_before)
    if not alive:
        s["disconnected_clients"] = s["clients"]
    return s


async def _close_all(students: list[Student]) -> None:
    await asyncio.gather(*(s.close() for s in students), return_exceptions=True)


def report(results: list[dict[str, Any]], a: Any) -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = [
        (
            "load",
            f"{a.sessions} clients, drags of {a.drag_min:g}-{a.drag_max:g} s at one λ change per "
            f"{a.interval * 1e3:.0f} ms for {a.seconds:g} s; answer awaited {a.answer_timeout:g} s",
        ),
        ("link", "lo at MTU 1500, tbf burst 256kb latency 1s, shared by every client both ways"),
    ]
    for s in results:
        if s.get("quiet"):
            q = s["quiet"]
            rows.append(
                (
                    "default run's update",
                    f"{q['ws_bytes_median'] / 1024:.1f} KiB of websocket frames, {q['wire_bytes_median'] / 1024:.1f} KiB "
                    f"on lo (median of {q['changes']} quiet changes, {q['latency_ms_median']:.0f} ms each)",
                )
            )
    for s in results:
        rows += [
            (
                f"{s['rate']}",
                f"p50 {s['p50_ms']:.0f}  p95 {s['p95_ms']:.0f}  max {s['max_ms']:.0f} ms last change -> run",
            ),
            (
                "  drags",
                f"{s['answered']}/{s['drags']} answered, {s['unanswered']} unanswered after {s['answer_timeout']:g} s "
                f"({s['changes']} changes; every change to a newer run p95 {s['fresh_p95_ms']:.0f} ms)",
            ),
            (
                "  clients",
                f"{s['connected']}/{s['clients']} connected in {s['connect_s']:.1f} s, "
                f"{s['disconnected_clients']} disconnected (server: {s['server_sessions']} sessions, "
                f"{s['server_sessions_closed']} closed during the load)",
            ),
            (
                "  link",
                f"{s['lo_mbit_s']:.1f} Mbit/s carried, {s['wire_kib_per_run']:.1f} KiB per run on lo, "
                f"{s['ws_kib_per_run']:.1f} KiB websocket, {s['markers']} runs delivered, "
                f"{s['qdisc_drops']} packets dropped",
            ),
            (
                "  server",
                f"CPU {s['cpu_mean']:.0f}% (200% = both cores) for {s['runs_computed']} runs computed "
                f"({_ms_per_run(s):.0f} ms of CPU each, {_ms_per_run(s, 'markers'):.1f} ms per run delivered; "
                f"the clients' process {s['generator_cpu']:.0f}%), RSS {s['rss_before_mb']:.0f} -> max "
                f"{s['rss_max_mb']:.0f} MiB; isolation {s['cross']} foreign / {s['unknown']} unknown markers; "
                f"load average {s['load1']:.1f}",
            ),
        ]
        if s.get("run_worker_hops_ms"):
            rows.append(
                (
                    "  run worker",
                    f"{s['runs_in_worker']} runs in the worker, {s['runs_idle_in_server']} in the idle server; "
                    "ms per run " + ", ".join(f"{k} {v:.1f}" for k, v in s["run_worker_hops_ms"].items()),
                )
            )
        roles, delivered = s.get("thread_cpu_s"), s.get("markers")
        if roles and delivered:
            rows.append(
                (
                    "  server threads",
                    "ms of CPU per run delivered: "
                    + ", ".join(
                        f"{role.replace('_', ' ')} {seconds * 1e3 / delivered:.1f}" for role, seconds in roles.items()
                    ),
                )
            )
        if s["errors"]:
            rows.append(("  errors", str(s["errors"])))
    return rows


def inside(a: Any) -> int:
    """The benchmark proper, run inside the namespace (``--inside``)."""
    rates = parse_rates(a.rates)
    if a.sysctl_notsent_lowat is not None:  # namespace-local: /proc/sys/net belongs to this netns
        Path("/proc/sys/net/ipv4/tcp_notsent_lowat").write_text(f"{a.sysctl_notsent_lowat}\n")
        print(f"bench_shared_link: net.ipv4.tcp_notsent_lowat = {a.sysctl_notsent_lowat} in the namespace")
    results = []
    missed: list[str] = []
    a.class_sessions = a.sessions
    cases: list[tuple[str, float | None, int, Target | None]] = [
        (rate_name(rate), rate, a.sessions, TARGETS.get(rate)) for rate in rates
    ]
    if a.crowd > 0:
        cases.append((crowd_name(a.crowd), None, a.crowd, CROWD_TARGET))
    for i, (name, rate, sessions, target) in enumerate(cases):
        print(f"bench_shared_link: {name} ...", flush=True)
        s = measure_rate(rate, argparse.Namespace(**{**vars(a), "sessions": sessions}), a.seed + i, quiet=(i == 0))
        results.append(s)
        missed += check(name, target, s)
        print(fmt_block(f"shared link: {name}", report([s], a)[2:]), flush=True)
    set_rate_here(None)
    rows = report(results, a)
    for name, _rate, _n, t in cases:
        if t is None:
            continue
        rmiss = [m for m in missed if m.startswith(name + ":")]
        rows.append((f"target at {name}", "PASS" if not rmiss else "FAIL: " + "; ".join(rmiss)))
    other = [m for m in missed if not any(m.startswith(c[0] + ":") for c in cases if c[3] is not None)]
    if other:
        rows.append(("target every client connects", "FAIL: " + "; ".join(other)))
    print(fmt_block(f"shared link: {a.sessions} clients", rows), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"results": results, "missed": missed}, indent=2, default=str))
    return 0 if (not missed or a.no_check) else 1


def outside(a: Any, argv: list[str]) -> int:
    """Make the namespace, run this script inside it, always remove the namespace."""
    why = unavailable()
    if why is not None:
        print(f"bench_shared_link: cannot run here: {why}", file=sys.stderr)
        return 0 if a.no_check else EXIT_CANNOT_RUN
    ns = NetNamespace()
    try:
        with ns:
            cmd = [*netns_exec_prefix(ns.name), sys.executable, "-m", "bench.bench_shared_link", "--inside", *argv]
            proc = subprocess.Popen(cmd, cwd=REPO, env=dict(os.environ, PYTHONUNBUFFERED="1"))
            try:
                return proc.wait()
            except KeyboardInterrupt:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGINT)
                with contextlib.suppress(subprocess.TimeoutExpired, KeyboardInterrupt):
                    proc.wait(timeout=15)
                print("bench_shared_link: interrupted; namespace removed", file=sys.stderr)
                return 130
    except RuntimeError as e:  # ip netns add refused (a container without CAP_SYS_ADMIN, ...)
        print(f"bench_shared_link: cannot run here: {e}", file=sys.stderr)
        return 0 if a.no_check else EXIT_CANNOT_RUN


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sessions", "-n", type=int, default=30, help="clients (default 30)")
    ap.add_argument("--seconds", type=float, default=30.0, help="dragging time per rate (default 30)")
    ap.add_argument("--interval", type=float, default=0.05, help="seconds between a drag's changes (default 0.05)")
    ap.add_argument("--rates", default="none,100,50,20", help="Mbit/s, comma-separated; 'none' is uncapped")
    ap.add_argument("--crowd", type=int, default=60, help="then this many clients uncapped (default 60; 0: skip)")
    ap.add_argument("--drag-min", type=float, default=1.0, help="shortest drag, s")
    ap.add_argument("--drag-max", type=float, default=2.5, help="longest drag, s")
    ap.add_argument("--pause-min", type=float, default=0.2, help="shortest look between drags, s")
    ap.add_argument("--pause-max", type=float, default=0.6, help="longest look between drags, s")
    ap.add_argument("--answer-timeout", type=float, default=5.0, help="a drag unanswered this long is unanswered")
    ap.add_argument("--connect-timeout", type=float, default=90.0)
    ap.add_argument("--start-timeout", type=float, default=90.0, help="seconds for the lab to listen")
    ap.add_argument("--server-arg", action="append", default=[], help="extra argument for the lab (repeatable)")
    ap.add_argument(
        "--sysctl-notsent-lowat",
        type=int,
        default=None,
        help="A/B only: set the namespace's net.ipv4.tcp_notsent_lowat (bytes) for every socket in it",
    )
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    ap.add_argument("--no-check", action="store_true", help="report the figures only; always exit 0")
    ap.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    return ap


def validate(a: Any) -> None:
    def need(ok: bool, msg: str) -> None:
        if not ok:
            raise SystemExit(f"bench_shared_link: {msg}")

    need(1 <= a.sessions <= 200, f"--sessions {a.sessions}; allowed: 1..200")
    need(0 <= a.crowd <= 200, f"--crowd {a.crowd}; allowed: 0..200")
    need(1.0 <= a.seconds <= 600.0, f"--seconds {a.seconds:g}; allowed: 1..600")
    need(0.01 <= a.interval <= 1.0, f"--interval {a.interval:g}; allowed: 0.01..1 s")
    need(0 < a.drag_min <= a.drag_max <= 30, "--drag-min/--drag-max: allowed 0 < min <= max <= 30 s")
    need(0 <= a.pause_min <= a.pause_max <= 30, "--pause-min/--pause-max: allowed 0 <= min <= max <= 30 s")
    need(0.5 <= a.answer_timeout <= 60, f"--answer-timeout {a.answer_timeout:g}; allowed: 0.5..60 s")
    parse_rates(a.rates)


def main(argv: list[str] | None = None) -> int:
    # Ctrl+C works also when started with SIGINT ignored (a background job of a non-interactive
    # shell), as it does for the lab (app/server/cli.py).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    validate(a)
    if a.inside:
        try:
            return inside(a)
        except KeyboardInterrupt:
            print("bench_shared_link: interrupted", file=sys.stderr)
            return 130
    return outside(a, argv)


if __name__ == "__main__":
    sys.exit(main())
