"""The default run beside the same loop hand-written in C (bench/c_reference/wmr_loop.c).

Compiles the C loop with the machine's gcc (the exact command is printed), checks that it records
the same states, torques and accelerations as the numba kernel on the inputs ``simulate`` prepares
(the default scenario: 20 s on the circle R = 2 m, 1 kHz control, λ = 2, k_s = 30, ε = 1e-3,
exact plant, RK4 at 1 ms, zero-order hold; docs/physics.md §9), then times, interleaved in one
process after a warm-up:

* ``simulate(Scenario())``, the whole call the lab makes;
* ``simulate`` on a path no earlier call had (a circle a nanometre wider each call): the call
  when the library's cache of the last sampled paths misses;
* the compiled numba loop alone (``run_loop`` on the prepared inputs);
* the C loop alone (the same inputs, through ctypes; a call costs a few microseconds).

It times them twice, each time interleaved with the two loops: first the plain call, as a library
user makes it (the process has not touched its allocator; glibc's defaults), then after opting in
with ``wmr_core.keep_freed_memory()`` as the lab server runs (the opt-in cannot be undone in a
process, so the plain call comes first; each ratio is against the C loop timed in the same phase).
Prints medians, best times and the ratios simulate/C and loop/C of both phases, and whether the
plain call meets its target (median at most 1.3x the C loop). The exit status is 1 only
when the C loop disagrees with the kernel (the speed is reported, not enforced: a shared machine's
noise would make it flaky).

``--pause S``: the machine idles S seconds before each timed call (not timed), as the 0.1 s between
``bench.latency``'s changes leaves it: on the 2-core virtual machine of docs/performance.md the C
loop itself is slower after such an idle, which no code of the lab's can change.

Usage: ``python -m bench.bench_c_reference [--repeats N] [--pause S] [--json FILE]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

from bench.c_reference import (
    CompileError,
    CReferenceLoop,
    compile_library,
    gcc_path,
    max_relative_difference,
    prepare,
    run_numba,
)
from bench.common import finish
from wmr_core import Scenario, keep_freed_memory, simulate, warm_up

#: The plain call's target: its median at most this many times the C loop's (docs/performance.md).
PLAIN_TARGET = 1.3
#: Largest accepted difference of the recorded state, per column relative to max(1, its magnitude).
MATCH_TOLERANCE = 1e-9


def _gcc_version(gcc: str) -> str:
    done = subprocess.run([gcc, "--version"], capture_output=True, text=True)
    return done.stdout.splitlines()[0] if done.returncode == 0 and done.stdout else gcc


def _interleaved(fns: dict[str, Callable[[], object]], repeats: int, pause: float = 0.0) -> dict[str, list[float]]:
    """``repeats`` timed calls of each function, one of each per round, in a rotating order, each
    after ``pause`` idle seconds (not timed).

    Interleaving spreads the VM's slow spells over all three instead of one.
    """
    names = list(fns)
    times: dict[str, list[float]] = {name: [] for name in names}
    for i in range(repeats):
        for name in names[i % len(names) :] + names[: i % len(names)]:
            if pause > 0:
                time.sleep(pause)
            start = time.perf_counter()
            fns[name]()
            times[name].append(time.perf_counter() - start)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200, help="timed calls of each (default 200)")
    parser.add_argument("--warm-up", type=int, default=20, help="untimed calls of each first (default 20)")
    parser.add_argument(
        "--pause", type=float, default=0.0, help="idle seconds before each timed call (default 0: back to back)"
    )
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    parser.add_argument("--no-check", action="store_true", help="report only, exit 0")
    args = parser.parse_args()

    gcc = gcc_path()
    if gcc is None:
        print(
            "bench_c_reference: gcc not found on PATH; install a C compiler (e.g. apt-get install gcc) to build the C loop",
            file=sys.stderr,
        )
        return 0 if args.no_check else 1
    try:
        library, command = compile_library(gcc, force=True)
    except CompileError as exc:
        print(f"bench_c_reference: {exc}", file=sys.stderr)
        return 1
    print(f"compiler: {_gcc_version(gcc)}")
    print("compiled: " + " ".join(command or []))  # into a temporary name, then renamed atomically
    print(f"library: {library}")

    compile_s = warm_up()  # warm_up leaves the allocator alone: the plain call is timed first
    c_loop = CReferenceLoop(library)
    scenario = Scenario()
    inputs = prepare(scenario)

    # the same loop? compare the records of one run from fresh arrays
    numba_out, c_out = inputs.outputs(), inputs.outputs()
    numba_run = run_numba(inputs, numba_out)
    c_run = c_loop.run(inputs, c_out)
    diffs = [max_relative_difference(a, b) for a, b in zip(numba_out, c_out)]
    same = numba_run == c_run and diffs[0] <= MATCH_TOLERANCE
    print(f"rows and status: numba {numba_run}, C {c_run}")
    print(
        f"max difference, C against numba (relative per column): state {diffs[0]:.3g}, "
        f"torques {diffs[1]:.3g}, nu_dot {diffs[2]:.3g}  (tolerance {MATCH_TOLERANCE:g} on the state)"
    )

    loop_out, c_loop_out = inputs.outputs(), inputs.outputs()
    # a path no earlier call had: what a call pays when wmr_core's cache of the last paths misses
    fresh_paths = iter(
        Scenario(trajectory={"kind": "circle", "radius": 2.0 + 1e-9 * (i + 1)})
        for i in range(2 * (args.warm_up + args.repeats))
    )
    fns = {
        "simulate": lambda: simulate(scenario),
        "simulate, new path": lambda: simulate(next(fresh_paths)),
        "loop": lambda: run_numba(inputs, loop_out),
        "C": lambda: c_loop.run(inputs, c_loop_out),
    }
    phases: dict[str, dict[str, list[float]]] = {}
    for phase in ("plain", "opt-in"):
        if phase == "opt-in":
            kept = keep_freed_memory()  # as the lab server runs
        _interleaved(fns, args.warm_up)
        phases[phase] = _interleaved(fns, args.repeats, args.pause)
    med = {p: {k: statistics.median(v) * 1e3 for k, v in times.items()} for p, times in phases.items()}
    best = {p: {k: min(v) * 1e3 for k, v in times.items()} for p, times in phases.items()}
    ratio_med = {p: {f"{k}/C": v / m["C"] for k, v in m.items() if k != "C"} for p, m in med.items()}
    ratio_best = {p: {f"{k}/C": v / b["C"] for k, v in b.items() if k != "C"} for p, b in best.items()}
    plain_met = ratio_med["plain"]["simulate/C"] <= PLAIN_TARGET

    def timing(phase: str, name: str) -> str:
        return f"median {med[phase][name]:7.3f} ms   best {best[phase][name]:7.3f} ms"

    def ratios(phase: str, name: str) -> str:
        return f"median {ratio_med[phase][name]:.2f}x   best {ratio_best[phase][name]:.2f}x"

    rows = [
        ("scenario", "Scenario(): 20 s circle R = 2 m, 1 kHz, exact plant, RK4 at 1 ms"),
        ("compile or cache load (warm_up)", f"{compile_s:.3f} s"),
        ("C matches numba (state)", f"{'yes' if same else 'NO'}, max relative difference {diffs[0]:.3g}"),
        ("plain call (glibc defaults)", ""),
        ("  simulate(Scenario())", timing("plain", "simulate")),
        ("  simulate, a new path each call", timing("plain", "simulate, new path")),
        ("  numba loop alone", timing("plain", "loop")),
        ("  C loop (gcc -O2)", timing("plain", "C")),
        ("  simulate / C", ratios("plain", "simulate/C")),
        ("  simulate, new path / C", ratios("plain", "simulate, new path/C")),
        ("  numba loop / C", ratios("plain", "loop/C")),
        (f"  target simulate / C <= {PLAIN_TARGET}x", "met" if plain_met else "NOT met"),
        (f"opt-in (keep_freed_memory: {kept})", ""),
        ("  simulate(Scenario())", timing("opt-in", "simulate")),
        ("  simulate, a new path each call", timing("opt-in", "simulate, new path")),
        ("  numba loop alone", timing("opt-in", "loop")),
        ("  C loop (gcc -O2)", timing("opt-in", "C")),
        ("  simulate / C", ratios("opt-in", "simulate/C")),
        ("  simulate, new path / C", ratios("opt-in", "simulate, new path/C")),
        ("  numba loop / C", ratios("opt-in", "loop/C")),
        ("calls each (interleaved, per phase)", str(args.repeats)),
        ("idle before each timed call", f"{args.pause:g} s"),
    ]
    payload = {
        "gcc": _gcc_version(gcc),
        "command": command,
        "library": str(library),
        "repeats": args.repeats,
        "pause_s": args.pause,
        "match": {"same": same, "state": diffs[0], "torques": diffs[1], "nu_dot": diffs[2]},
        "freed_memory_kept": kept,
        "plain_target": PLAIN_TARGET,
        "plain_target_met": plain_met,
        # the opt-in phase under the keys the earlier single-phase output used
        "median_ms": med["opt-in"],
        "best_ms": best["opt-in"],
        "ratio_median": ratio_med["opt-in"],
        "ratio_best": ratio_best["opt-in"],
        "phases": {
            p: {"median_ms": med[p], "best_ms": best[p], "ratio_median": ratio_med[p], "ratio_best": ratio_best[p]}
            for p in phases
        },
    }
    return finish(args, "simulate beside the C reference loop", rows, payload, ok=same, alive=True, log_tail="")


if __name__ == "__main__":
    raise SystemExit(main())
