"""Sweep throughput: 1000 distinct seeded scenarios, serial against threads against Dask, in one run.

The scenarios are the default run with λ, the payload and the lateral start offset drawn from a
seeded ``Samples`` (no two alike, so nothing can be cached). The same points run:

* ``serial``: one loop (the yardstick);
* ``threads``: the sweep's default engine, one thread per core;
* ``dask 1`` and ``dask 2``: a ``LocalCluster`` of 1 and 2 single-threaded worker processes,
  started and warmed before timing (start-up is printed apart), batches of at least 25 runs.

It also measures how much of one run holds the GIL: the share of a row's wall time outside the
compiled loop (which releases it). With a share ``g`` held, ``N`` threads cannot beat
``1 / (g + (1 - g) / N)`` times serial (Amdahl), which is why threads stop short of the cores.

Targets on 2 cores: threads >= 1.5x serial, Dask with 2 processes >= 1.7x serial.

``--lab-latency``: the slider latency of :mod:`bench.latency` (a real websocket client moving λ
in one tab of a lab started in a subprocess) first on its own, then while a second websocket tab
keeps the lab's Sweep folder busy (sweeps of 200 runs of 60 s, restarted back to back for the whole
measurement). Target: p95 <= 100 ms under load.

Usage: ``python bench/bench_sweep.py [--runs 1000] [--no-dask] [--no-check]``; ``python -m bench.bench_sweep --lab-latency [--changes 100]``
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import sys
import time
from typing import Any

import wmr_core
from wmr_core import Scenario, simulation
from wmr_core.sweep import METRICS, Samples, sweep
from wmr_core.sweep import engines as sweep_engines
from wmr_core.sweep.definition import point_data

THREADS_TARGET = 1.5
DASK2_TARGET = 1.7
#: The compiled loop's name in wmr_core.simulation (``run_loop`` since the controller registry).
KERNEL_NAMES = ("run_loop", "run_closed_loop")


def samples(n: int, seed: int = 1) -> Samples:
    """``n`` seeded points of λ, payload and lateral offset around the default run."""
    return Samples.model_validate(
        {
            "n": n,
            "seed": seed,
            "fields": {
                "controller.lam": {"kind": "uniform", "low": 0.5, "high": 10.0},
                "payload": {"kind": "uniform", "low": 0.0, "high": 10.0},
                "initial.lateral": {"kind": "uniform", "low": -0.5, "high": 0.5},
            },
        }
    )


def gil_share(points: list[Any], base: dict[str, Any]) -> tuple[float, float]:
    """``(share, ms per row)``: the fraction of a row's wall time outside the compiled loop."""
    name = next(n for n in KERNEL_NAMES if hasattr(simulation, n))
    kernel = getattr(simulation, name)
    inside = [0.0]

    def timed(*args: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return kernel(*args)
        finally:
            inside[0] += time.perf_counter() - t0

    metrics = METRICS.select(None)
    setattr(simulation, name, timed)
    try:
        t0 = time.perf_counter()
        for point in points:
            sweep_engines.run_point(base, point, metrics)
        total = time.perf_counter() - t0
    finally:
        setattr(simulation, name, kernel)
    return 1.0 - inside[0] / total, 1e3 * total / len(points)


def _time_sweep(spec: Samples, **kw: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    table = sweep(Scenario(), spec, **kw)
    return time.perf_counter() - t0, table


LATENCY_P95_TARGET_MS = 100.0
#: The sweeping tab's study: the most runs of the longest runs its folder allows.
SWEEP_RUNS = 200
SWEEP_DURATION_S = 60.0


async def _keep_sweeping(url: str, stop: asyncio.Event, started: asyncio.Event, counts: dict[str, float]) -> None:
    """A second tab that restarts a 200-run λ sweep of 60 s runs whenever the last one ends."""
    from labharness.viser_ws import ViserClient

    async with ViserClient(url, name="sweeper", replay_timeout=60) as c:
        await c.wait_for_gui("Run sweep", timeout=60)
        await c.set_value("Duration [s]", SWEEP_DURATION_S)
        runs = next(label for label in c.labels() if label.startswith("Sweep runs"))
        await c.set_value(runs, SWEEP_RUNS)

        def running() -> bool:  # the Cancel button is enabled until the sweep's fan is drawn
            return c.element("Cancel sweep").props.get("disabled") is False

        t_busy = time.perf_counter()
        while not stop.is_set():
            await c.click("Run sweep")
            counts["sweeps"] += 1
            await c.wait_until(running, 30, "the sweep to start")
            started.set()
            # Its progress bar updates ten times a second, so this predicate is re-checked often.
            await c.wait_until(lambda: stop.is_set() or not running(), 600, "the sweep to end")
        counts["busy_s"] += time.perf_counter() - t_busy
        with contextlib.suppress(Exception):
            await c.click("Cancel sweep")


async def _latency_with_sweeps(url: str, changes: int) -> tuple[dict[str, Any], dict[str, Any], dict[str, float]]:
    from bench.latency import measure

    alone = await measure(url, changes=changes, warmup=5, pause=0.1, timeout=10.0)
    stop, started = asyncio.Event(), asyncio.Event()
    counts = {"sweeps": 0.0, "busy_s": 0.0}
    sweeper = asyncio.create_task(_keep_sweeping(url, stop, started, counts))
    await asyncio.wait_for(started.wait(), 120)  # the sweeper's tab connected and its first sweep runs
    loaded = await measure(url, changes=changes, warmup=5, pause=0.1, timeout=10.0)
    stop.set()
    await sweeper
    return alone, loaded, counts


def lab_latency(changes: int, no_check: bool) -> int:
    """Slider latency p50/p95 of a lab alone and while another tab sweeps; 0 when p95 <= 100 ms under load."""
    from bench.common import fmt_pcts, server_under_test
    from labharness.viser_ws import summarize_ms

    args = argparse.Namespace(target="lab", url=None, server_pid=None, server_arg=[], start_timeout=90.0)
    with server_under_test(args) as sut:
        alone, loaded, counts = asyncio.run(_latency_with_sweeps(sut.url, changes))
    s_alone, s_loaded = summarize_ms(alone["lat"]), summarize_ms(loaded["lat"])
    print(f"slider latency, {changes} λ changes over a real websocket ({os.cpu_count()} cores):")
    print(f"  alone:              {fmt_pcts(s_alone)}  timeouts {alone['timeouts']}")
    print(f"  while sweeping:     {fmt_pcts(s_loaded)}  timeouts {loaded['timeouts']}")
    print(
        f"  the other tab ran {counts['sweeps']:.0f} sweep(s) of {SWEEP_RUNS} x {SWEEP_DURATION_S:g} s runs"
        f" back to back for {counts['busy_s']:.1f} s"
    )
    ok = s_loaded["p95"] <= LATENCY_P95_TARGET_MS and loaded["timeouts"] == 0
    print(
        ("PASS: " if ok else "FAIL: ")
        + f"p95 under load {s_loaded['p95']:.1f} ms (target <= {LATENCY_P95_TARGET_MS:g} ms)"
    )
    return 0 if ok or no_check else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask engine")
    ap.add_argument("--no-check", action="store_true", help="report the figures only; always exit 0")
    ap.add_argument("--lab-latency", action="store_true", help="the slider latency while a tab sweeps, instead")
    ap.add_argument("--changes", type=int, default=100, help="--lab-latency: measured λ changes")
    args = ap.parse_args(argv)
    if args.lab_latency:
        return lab_latency(max(1, args.changes), args.no_check)

    spec = samples(args.runs)
    points = spec.points()
    keys = {tuple(v.values()) for _, v in points}
    assert len(keys) == len(points), "two scenarios alike"
    wmr_core.keep_freed_memory()  # as the lab and the Dask workers run: every engine on equal terms
    sweep_engines.ensure_warm()
    base = Scenario().model_dump()
    assert all(point_data(base, v) for _, v in points[:1])
    cores = os.cpu_count() or 1
    share, ms = gil_share(points[:100], base)
    print(
        f"{args.runs} distinct scenarios on {cores} cores; one row {ms:.2f} ms, {100 * share:.0f} % of it holds the GIL"
    )
    print(f"  Amdahl limit of {cores} threads at that share: {1 / (share + (1 - share) / cores):.2f}x serial")

    results: dict[str, float] = {}
    serial_s, serial = _time_sweep(spec, engine="serial")
    results["serial"] = serial_s
    threads_s, threads = _time_sweep(spec, engine="threads")
    results["threads"] = threads_s
    assert threads.to_csv() == serial.to_csv(), "threads rows differ from serial rows"

    if not args.no_dask:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            print('  dask: skipped, the distributed extra is not installed (pip install -e ".[distributed]")')
        else:
            for n in (1, 2):
                t0 = time.perf_counter()
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
                client = Client(cluster)
                sweep_engines.warm_workers(client)
                start_s = time.perf_counter() - t0
                try:
                    dask_s, table = _time_sweep(spec, engine="dask", client=client)
                finally:
                    client.close()
                    cluster.close()
                assert table.to_csv() == serial.to_csv(), f"dask {n} rows differ from serial rows"
                results[f"dask {n}"] = dask_s
                print(f"  dask {n}: cluster start and warm-up {start_s:.1f} s (not in the figures below)")

    print(f"{'engine':<10}{'s':>8}{'runs/s':>10}{'x serial':>10}")
    for name, seconds in results.items():
        print(f"{name:<10}{seconds:>8.2f}{args.runs / seconds:>10.0f}{serial_s / seconds:>10.2f}")
    ok = serial_s / threads_s >= THREADS_TARGET
    verdict = [f"threads {serial_s / threads_s:.2f}x (target >= {THREADS_TARGET}x)"]
    if "dask 2" in results:
        ratio = serial_s / results["dask 2"]
        ok = ok and ratio >= DASK2_TARGET
        verdict.append(f"dask 2 {ratio:.2f}x (target >= {DASK2_TARGET}x)")
    print(("PASS: " if ok else "FAIL: ") + "; ".join(verdict))
    return 0 if ok or args.no_check else 1


if __name__ == "__main__":  # the guard a process LocalCluster needs: its workers import this module
    sys.exit(main())
