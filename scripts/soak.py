"""Soak: a long run of continuous slider changes with clients coming and going.

Run from the repository root (``bench`` is imported from there):

    python -m scripts.soak                      # 10 minutes, the real lab (LabServer + counts file)
    python -m scripts.soak --minutes 3
    python -m scripts.soak --target lab         # app.server.cli only: thread / connection counts instead

``--clients`` steady sessions change ``λ`` in a closed loop (send, wait for its
``Run`` marker, pause ``--interval``), each with its own λ values (a marker
with anyone else's value is an isolation violation).  Every ``--churn-every``
seconds one more client connects and leaves again, cycling through the leave
modes in ``--churn-modes``:

* ``close``: after its GUI arrived and a few changes, a clean websocket close;
* ``abort``: the same, but the TCP connection is dropped without a close
  handshake (a crashed tab);
* ``early``: closes right after registering, while the server is still
  building its session (a reload during page load).

Checks (exit 0 when all hold):

* server RSS at the end of the load (median of the last 10 % of the run) is
  less than 10 % above RSS after warm-up (median over the 10 s before the
  warm-up ends; warm-up = max(30 s, 10 % of the run));
* when every client has left, the server returns to its baseline: sessions
  (server-side counts, with ``--target lab-stats``: open sessions, and Session
  objects still in memory, i.e. closed ones not yet freed), its threads, its TCP
  connections, and what a fresh client is sent (GUI elements, scene nodes,
  replay size) -- within ``--settle`` seconds;
* no isolation violation, no steady client stalls (a marker not arriving in
  ``--marker-timeout`` s), the server stays up.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import functools
import json
import math
import random
import statistics
import sys
import time
from typing import Any

from bench.common import (
    ProcMonitor,
    add_server_args,
    count_established,
    distinct_values,
    finish,
    fmt_pcts,
    server_under_test,
    values_match,
)
from labharness.viser_ws import ViserClient, parse_run_marker, summarize_ms
from labharness.wait import wait_for_async

RSS_GROWTH_LIMIT = 0.10


async def probe(url: str, timeout: float = 60.0) -> dict[str, Any]:
    """What a fresh client is sent: replay size, GUI elements, scene nodes
    (once its per-client GUI is complete, i.e. the first Run marker)."""
    c = ViserClient(url, name="probe", replay_timeout=timeout)
    await c.connect(register=False)
    try:
        replay_bytes = c.n_bytes
        replay_gui = len(c.gui)
        replay_nodes = c.n_scene_nodes
        await c.register()
        await c.wait_for_gui("Run", timeout=timeout)
        with contextlib.suppress(TimeoutError):
            await c.wait_for_value("Run", lambda s: parse_run_marker(s) is not None, timeout=timeout)
        await asyncio.sleep(0.5)  # let the rest of the first run land
        return {
            "replay_bytes": replay_bytes,
            "replay_gui": replay_gui,
            "replay_nodes": replay_nodes,
            "gui": len(c.gui),
            "nodes": c.n_scene_nodes,
            "shared_nodes": sum(1 for (owner, _), v in c.scene.items() if owner == "" and not v.get("virtual")),
        }
    finally:
        await c.close()


def _is_marker_of(text: Any, *, v: float, after: int) -> bool:
    """``text`` is a ``Run`` marker newer than run ``after`` for the value ``v`` (printed with ``:g``)."""
    p = parse_run_marker(text)
    return p is not None and p[0] > after and values_match(p[1], v)


class Steady:
    def __init__(
        self,
        idx: int,
        url: str,
        values: list[float],
        owner_of: dict[float, int],
        interval: float,
        marker_timeout: float,
    ) -> None:
        self.idx, self.url, self.values, self.owner_of = idx, url, values, owner_of
        self.interval, self.marker_timeout = interval, marker_timeout
        self.lat: list[float] = []
        self.lat_t: list[float] = []
        self.stalls = 0
        self.cross = 0
        self.errors: list[str] = []
        self.changes = 0

    def on_value(self, label, el, ev) -> None:
        if label != "Run" or self.changes == 0:
            return
        p = parse_run_marker(ev.value)
        if p is None:
            return
        other = self.owner_of.get(p[1])
        if other is not None and other != self.idx:
            self.cross += 1

    async def run(self, stop: asyncio.Event) -> None:
        try:
            c = ViserClient(self.url, name=f"steady{self.idx}", replay_timeout=60, keep_frames=500)
            c.add_listener(self.on_value)
            await c.connect()
        except Exception as e:  # noqa: BLE001 - a failed connect is this client's error in the report
            self.errors.append(f"connect: {e!r}")
            return
        try:
            slider = await c.wait_for_gui("λ [1/s]", timeout=60)
            await c.wait_for_gui("Run", timeout=60)
            with contextlib.suppress(TimeoutError):
                await c.wait_for_value("Run", lambda s: parse_run_marker(s) is not None, timeout=60)
            k = 0
            while not stop.is_set():
                v = self.values[k % len(self.values)]
                k += 1
                last = parse_run_marker(c.value("Run"))
                last_n = last[0] if last else -1
                t0 = await c.set_value(slider.uuid, v)
                self.changes += 1
                try:
                    ev = await c.wait_for_value(
                        "Run", functools.partial(_is_marker_of, v=v, after=last_n), timeout=self.marker_timeout
                    )
                    self.lat.append(ev.t - t0)
                    self.lat_t.append(t0)
                except TimeoutError:
                    self.stalls += 1
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(stop.wait(), timeout=self.interval)
        except Exception as e:  # noqa: BLE001 - reported as this client's error; the soak fails on it
            self.errors.append(repr(e))
        finally:
            await c.close()


async def churn(
    url: str,
    stop: asyncio.Event,
    every: float,
    modes: list[str],
    values: list[float],
    counts: dict[str, int],
    errors: list[str],
    rng: random.Random,
) -> None:
    i = 0
    while not stop.is_set():
        mode = modes[i % len(modes)]
        i += 1
        c = ViserClient(url, name=f"churn{i}", replay_timeout=60, keep_frames=100)
        try:
            await c.connect()
            if mode != "early":
                slider = await c.wait_for_gui("λ [1/s]", timeout=60)
                with contextlib.suppress(TimeoutError):
                    await c.wait_for_value("Run", lambda s: parse_run_marker(s) is not None, timeout=30)
                for _ in range(rng.randint(1, 8)):
                    await c.set_value(slider.uuid, values[rng.randrange(len(values))])
                    await asyncio.sleep(0.05)
                # leave in the middle of the run those changes started
            if mode == "abort":
                await c.abort()
            else:
                await c.close()
            counts[mode] = counts.get(mode, 0) + 1
        except Exception as e:  # noqa: BLE001 - reported as a churn error; the soak fails on it
            errors.append(f"{mode}: {e!r}")
            await c.close()
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=every)


def median_rss(mon: ProcMonitor, t0: float, t1: float) -> float:
    w = mon.window(t0, t1)
    return statistics.median(s["rss"] for s in w) / 2**20 if w else math.nan


async def soak(a: argparse.Namespace, sut, mon: ProcMonitor) -> dict[str, Any]:
    url = sut.url
    base_stats = sut.wait_stats(lambda s: "sessions" in s, 10.0) if sut.stats_path else None
    await asyncio.sleep(1.0)
    threads0 = mon.threads()
    conns0 = count_established(sut.pid, sut.port)
    p0 = await probe(url)
    # The probe itself must go away again before the run.
    if sut.stats_path:
        await asyncio.get_running_loop().run_in_executor(
            None, lambda: sut.wait_stats(lambda s: s.get("sessions") == 0, a.settle)
        )
    duration = a.minutes * 60.0
    warmup = max(30.0, 0.1 * duration) if duration > 60 else max(10.0, duration / 3)
    # Each steady client cycles through its own 200 values; churn clients use a separate set.
    c0 = ViserClient(url, name="range", replay_timeout=60)
    await c0.connect()
    try:
        slider = await c0.wait_for_gui("λ [1/s]", timeout=60)
    finally:
        await c0.close()
    sets = distinct_values(slider, a.clients + 1, 210, seed=7)
    init = float(slider.value) if isinstance(slider.value, (int, float)) else None
    if init is not None:  # the start value is every session's first marker, and a no-op to send
        sets = [[v for v in s if abs(v - init) > 1e-4][:200] for s in sets]
    owner_of = {v: i for i, s in enumerate(sets[: a.clients]) for v in s}
    owner_of.update({v: -1 for v in sets[-1]})
    steady = [Steady(i, url, sets[i], owner_of, a.interval, a.marker_timeout) for i in range(a.clients)]
    stop = asyncio.Event()
    counts: dict[str, int] = {}
    churn_errors: list[str] = []
    rng = random.Random(a.seed)
    t_start = time.perf_counter()
    tasks = [asyncio.get_running_loop().create_task(s.run(stop)) for s in steady]
    tasks.append(
        asyncio.get_running_loop().create_task(
            churn(url, stop, a.churn_every, a.churn_modes, sets[-1], counts, churn_errors, rng)
        )
    )
    progress_every = max(10.0, duration / 10)
    next_report = t_start + progress_every
    while time.perf_counter() - t_start < duration:
        await asyncio.sleep(min(1.0, max(0.0, duration - (time.perf_counter() - t_start))))
        if not sut.alive():
            break
        if time.perf_counter() >= next_report and not a.quiet:
            next_report += progress_every
            st = sut.stats() or {}
            print(
                f"  [{time.perf_counter() - t_start:6.0f} s] rss {mon.rss_mb():.0f} MiB, "
                f"sessions {st.get('sessions', '?')}, threads {mon.threads()}, "
                f"changes {sum(s.changes for s in steady)}, churned {sum(counts.values())}",
                flush=True,
            )
    t_end = time.perf_counter()
    stop.set()
    await asyncio.wait_for(asyncio.gather(*tasks, return_exceptions=True), timeout=120)
    t_left = time.perf_counter()
    # Back to baseline?
    end_stats = None
    if sut.stats_path:
        end_stats = await asyncio.get_running_loop().run_in_executor(
            None,
            lambda: sut.wait_stats(
                lambda s: s.get("sessions") == 0 and s.get("viser_clients") == 0 and s.get("session_objects", 0) == 0,
                a.settle,
            ),
        )
    await wait_for_async(
        lambda: mon.threads() <= threads0 and count_established(sut.pid, sut.port) <= conns0,
        a.settle,
        "the threads and connections back at their baseline",
        0.2,
        fail=False,
    )
    threads1 = mon.threads()
    conns1 = count_established(sut.pid, sut.port)
    rss_left = mon.rss_mb()
    p1 = await probe(url) if sut.alive() else {}
    return {
        "duration": t_end - t_start,
        "warmup": warmup,
        "rss_warm": median_rss(mon, t_start + warmup - 10.0, t_start + warmup),
        "rss_end": median_rss(mon, t_end - max(10.0, 0.1 * duration), t_end),
        "rss_max": max((s["rss"] for s in mon.window(t_start, t_end)), default=math.nan) / 2**20,
        "rss_left": rss_left,
        "threads0": threads0,
        "threads1": threads1,
        "conns0": conns0,
        "conns1": conns1,
        "base_stats": base_stats,
        "end_stats": end_stats,
        "p0": p0,
        "p1": p1,
        "steady": steady,
        "churn": counts,
        "churn_errors": churn_errors,
        "left_in": t_left - t_end,
        "cpu": mon.summary(t_start, t_end),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.set_defaults(target="lab-stats")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=6, help="steady sessions (default 6)")
    ap.add_argument("--interval", type=float, default=0.05, help="pause after each steady change's marker")
    ap.add_argument("--churn-every", type=float, default=2.0, help="seconds between churn clients")
    ap.add_argument(
        "--churn-modes",
        default="close,abort,early",
        type=lambda s: [m for m in s.split(",") if m in ("close", "abort", "early")],
    )
    ap.add_argument("--marker-timeout", type=float, default=10.0)
    ap.add_argument("--settle", type=float, default=20.0, help="seconds allowed to return to baseline")
    ap.add_argument("--rss-limit", type=float, default=RSS_GROWTH_LIMIT, help="allowed RSS growth (0.10 = 10 %%)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    a.minutes = max(0.2, min(a.minutes, 24 * 60))
    a.clients = max(1, min(a.clients, 50))
    a.churn_every = max(0.2, a.churn_every)

    with server_under_test(a) as sut, ProcMonitor(sut.pid, interval=1.0) as mon:
        r = asyncio.run(asyncio.wait_for(soak(a, sut, mon), timeout=a.minutes * 60 + 600))
        alive = sut.alive()
        log_tail = sut.log_tail(60)
    steady: list[Steady] = r["steady"]
    lat = [x for s in steady for x in s.lat]
    growth = (r["rss_end"] - r["rss_warm"]) / r["rss_warm"] if r["rss_warm"] else math.nan
    ok_rss = growth < a.rss_limit
    p0, p1 = r["p0"], r["p1"]
    keys = ("replay_bytes", "replay_gui", "replay_nodes", "gui", "nodes", "shared_nodes")
    # Replay size: a leaked shared node or GUI element adds >= ~100 bytes; the
    # values of shared elements (and zstd) may move it by a few bytes.
    ok_probe = (
        bool(p1)
        and all(p0[k] == p1[k] for k in keys if k != "replay_bytes")
        and abs(p1["replay_bytes"] - p0["replay_bytes"]) <= 32
    )
    es, bs = r["end_stats"], r["base_stats"]
    # viser's callback pool (up to 32 threads) is created lazily and kept, so
    # the process's thread count alone may legitimately rise by up to 32; the
    # lab's own per-session threads are counted by name when stats exist.
    if es is not None and "sim_threads" in es:
        ok_threads = es.get("sim_threads", 0) == 0 and es.get("play_threads", 0) == 0
    else:
        ok_threads = r["threads1"] <= r["threads0"] + 32
    ok_threads = ok_threads and r["conns1"] <= r["conns0"]
    ok_sessions = True
    if es is not None:
        ok_sessions = (
            es.get("sessions") == 0
            and es.get("viser_clients") == 0
            and es.get("scene_nodes", 0) == 0
            and es.get("session_objects", 0) == 0
        )
        if bs is not None and "broadcast_buffer_msgs" in bs:
            ok_sessions = ok_sessions and es.get("broadcast_buffer_msgs") == bs.get("broadcast_buffer_msgs")
    stalls = sum(s.stalls for s in steady)
    cross = sum(s.cross for s in steady)
    errs = [e for s in steady for e in s.errors] + r["churn_errors"]
    ok_clients = stalls == 0 and cross == 0 and not errs
    ok = ok_rss and ok_probe and ok_threads and ok_sessions and ok_clients and alive
    st_keys = (
        "sessions",
        "viser_clients",
        "sessions_closed",
        "session_objects",
        "threads",
        "sim_threads",
        "play_threads",
        "scene_nodes",
        "broadcast_buffer_msgs",
    )
    rows = [
        ("server", f"{a.url or a.target} ({sut.url})"),
        (
            "run",
            f"{r['duration'] / 60:.1f} min, {a.clients} steady clients, churn every {a.churn_every:g} s "
            f"({json.dumps(r['churn'])})",
        ),
        ("steady changes", f"{sum(s.changes for s in steady)}, stalls {stalls}, foreign markers {cross}"),
        ("steady latency", fmt_pcts(summarize_ms(lat))),
        ("server CPU", f"mean {r['cpu'].get('cpu_mean', math.nan):.0f}%  max {r['cpu'].get('cpu_max', math.nan):.0f}%"),
        ("RSS after warm-up", f"{r['rss_warm']:.1f} MiB (warm-up {r['warmup']:.0f} s)"),
        ("RSS at the end", f"{r['rss_end']:.1f} MiB  (growth {100 * growth:+.1f} %, max {r['rss_max']:.1f} MiB)"),
        ("RSS after clients left", f"{r['rss_left']:.1f} MiB"),
        ("threads baseline/after", f"{r['threads0']} / {r['threads1']} (viser's pool of <= 32 is kept)"),
        ("TCP conns baseline/after", f"{r['conns0']} / {r['conns1']}"),
        ("fresh client before", json.dumps({k: p0.get(k) for k in keys})),
        ("fresh client after", json.dumps({k: p1.get(k) for k in keys})),
    ]
    if bs is not None or es is not None:
        rows.append(("server counts baseline", json.dumps({k: (bs or {}).get(k) for k in st_keys})))
        rows.append(("server counts after", json.dumps({k: (es or {}).get(k) for k in st_keys})))
    if errs:
        rows.append(("errors", f"{len(errs)}, e.g. {errs[:3]}"))
    rows += [
        (f"target RSS growth < {100 * a.rss_limit:.0f} %", "PASS" if ok_rss else "FAIL"),
        ("target sessions/nodes back to baseline", "PASS" if (ok_sessions and ok_probe and ok_threads) else "FAIL"),
        ("target clients served, isolated", "PASS" if ok_clients else "FAIL"),
    ]
    payload = {k: v for k, v in r.items() if k != "steady"}
    return finish(a, "soak", rows, payload, ok=ok, alive=alive, log_tail=log_tail)


if __name__ == "__main__":
    sys.exit(main())
