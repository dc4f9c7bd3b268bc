"""Speed of every controller on the default scenario, in one run (docs/physics.md §12).

Times ``simulate`` of the default scenario (the 20 s circle, 1 kHz control, exact plant) with each
controller kind of :data:`wmr_core.compare.COMPARED` (the tracking law, the paper's open-loop route,
pure pursuit, Stanley), interleaved (one call of each per round, so a loaded machine disturbs them
alike), after ``warm_up()``; prints the median and best of each, each one's ratio to the tracking
law's time, and the time of one whole comparison (``wmr_core.compare.compare``: four runs and their
metrics). The geometric trackers run in the same compiled kernel as the tracking law, so they belong
to its speed class: a median within ``--max-ratio`` of the tracking law's is the check (the open-loop
route is printed, not checked: it plans its route before the loop).

Usage: ``python bench/bench_controllers.py [--repeats N] [--max-ratio R] [--no-check]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from wmr_core import Scenario, keep_freed_memory, simulate, warm_up
from wmr_core.compare import COMPARED, compare, scenario_for

#: A geometric tracker's median may cost at most this many times the tracking law's.
MAX_RATIO = 2.0
#: The kinds held to :data:`MAX_RATIO` (the open-loop route also plans its route in Python first).
CHECKED = ("pure_pursuit", "stanley")


def timings(repeats: int) -> dict[str, list[float]]:
    """Wall times [s] of ``repeats`` interleaved rounds: one run of each controller per round."""
    scenarios = {kind: scenario_for(Scenario(), kind) for kind in COMPARED}
    out: dict[str, list[float]] = {kind: [] for kind in COMPARED}
    for _ in range(repeats):
        for kind, scenario in scenarios.items():
            start = time.perf_counter()
            simulate(scenario)
            out[kind].append(time.perf_counter() - start)
    return out


def load_note() -> str:
    """A line on the machine's load: the figures of a loaded machine are upper bounds."""
    try:
        one, _, _ = os.getloadavg()
    except OSError:
        return "load average unknown"
    cores = os.cpu_count() or 1
    state = "under load" if one > 0.5 * cores else "lightly loaded"
    return f"{state}: load average {one:.2f} on {cores} cores"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15, help="interleaved rounds (default 15)")
    ap.add_argument("--max-ratio", type=float, default=MAX_RATIO, help="allowed median ratio to the tracking law")
    ap.add_argument("--no-check", action="store_true", help="print only; exit 0 whatever the figures")
    args = ap.parse_args()
    keep_freed_memory()  # as the lab server does
    warm_s = warm_up()
    print(f"warm_up: {warm_s:.2f} s; {load_note()}")
    times = timings(max(1, args.repeats))
    ref = statistics.median(times["tracking"])
    print(f"default scenario (20 s circle, 1 kHz), {args.repeats} interleaved rounds:")
    print(f"  {'controller':<14} {'median ms':>10} {'best ms':>9} {'/ tracking':>11}")
    failed = []
    for kind, t in times.items():
        med = statistics.median(t)
        ratio = med / ref
        print(f"  {kind:<14} {1e3 * med:>10.2f} {1e3 * min(t):>9.2f} {ratio:>10.2f}x")
        if kind in CHECKED and ratio > args.max_ratio:
            failed.append(f"{kind} costs {ratio:.2f}x the tracking law (allowed {args.max_ratio:g}x)")
    print(f"  reference: the tracking law alone, median {1e3 * ref:.2f} ms, best {1e3 * min(times['tracking']):.2f} ms")
    whole = []
    for _ in range(max(1, args.repeats // 3)):
        start = time.perf_counter()
        compare(Scenario())
        whole.append(time.perf_counter() - start)
    print(f"  one comparison (4 runs + metrics): median {1e3 * statistics.median(whole):.1f} ms")
    for line in failed:
        print(f"FAIL: {line}")
    return 1 if failed and not args.no_check else 0


if __name__ == "__main__":
    raise SystemExit(main())
