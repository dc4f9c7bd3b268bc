"""The default run beside the same loop hand-written in C (bench/c_reference/wmr_loop.c).

Compiles the C loop with the machine's gcc (the exact command is printed), checks that it records
the same states, torques and accelerations as the numba kernel on the inputs ``simulate`` prepares
(the default scenario: 20 s on the circle R = 2 m, 1 kHz control, λ = 2, k_s = 30, ε = 1e-3,
exact plant, RK4 at 1 ms, zero-order hold; docs/physics.md §9), then times, interleaved in one
process after a warm-up:

* ``simulate(Scenario())``, the whole call the lab makes;
* the compiled numba loop alone (``run_loop`` on the prepared inputs);
* the C loop alone (the same inputs, through ctypes; a call costs a few microseconds).

The loops write into preallocated records; freed memory is kept for reuse as the lab server runs
(the process opts in with ``wmr_core.keep_freed_memory()``). Prints medians, best times and the ratios simulate/C and
loop/C. The exit status is 1 only when the C loop disagrees with the kernel (there is no speed
target here: ``bench/bench_simulate.py`` has it).

Usage: ``python -m bench.bench_c_reference [--repeats N] [--json FILE]``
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

#: Largest accepted difference of the recorded state, per column relative to max(1, its magnitude).
MATCH_TOLERANCE = 1e-9


def _gcc_version(gcc: str) -> str:
    done = subprocess.run([gcc, "--version"], capture_output=True, text=True)
    return done.stdout.splitlines()[0] if done.returncode == 0 and done.stdout else gcc


def _interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """``repeats`` timed calls of each function, one of each per round, in a rotating order.

    Interleaving spreads the VM's slow spells over all three instead of one.
    """
    names = list(fns)
    times: dict[str, list[float]] = {name: [] for name in names}
    for i in range(repeats):
        for name in names[i % len(names) :] + names[: i % len(names)]:
            start = time.perf_counter()
            fns[name]()
            times[name].append(time.perf_counter() - start)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200, help="timed calls of each (default 200)")
    parser.add_argument("--warm-up", type=int, default=20, help="untimed calls of each first (default 20)")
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

    compile_s = warm_up()
    kept = keep_freed_memory()  # as the lab server runs (warm_up leaves the allocator alone)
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
    fns = {
        "simulate": lambda: simulate(scenario),
        "loop": lambda: run_numba(inputs, loop_out),
        "C": lambda: c_loop.run(inputs, c_loop_out),
    }
    _interleaved(fns, args.warm_up)
    times = _interleaved(fns, args.repeats)
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    best = {k: min(v) * 1e3 for k, v in times.items()}

    rows = [
        ("scenario", "Scenario(): 20 s circle R = 2 m, 1 kHz, exact plant, RK4 at 1 ms"),
        ("compile or cache load (warm_up)", f"{compile_s:.3f} s"),
        ("freed memory kept for reuse", str(kept)),
        ("C matches numba (state)", f"{'yes' if same else 'NO'}, max relative difference {diffs[0]:.3g}"),
        ("simulate(Scenario())", f"median {med['simulate']:7.3f} ms   best {best['simulate']:7.3f} ms"),
        ("numba loop alone", f"median {med['loop']:7.3f} ms   best {best['loop']:7.3f} ms"),
        ("C loop (gcc -O2)", f"median {med['C']:7.3f} ms   best {best['C']:7.3f} ms"),
        ("simulate / C", f"median {med['simulate'] / med['C']:.2f}x   best {best['simulate'] / best['C']:.2f}x"),
        ("numba loop / C", f"median {med['loop'] / med['C']:.2f}x   best {best['loop'] / best['C']:.2f}x"),
        ("calls each (interleaved)", str(args.repeats)),
    ]
    payload = {
        "gcc": _gcc_version(gcc),
        "command": command,
        "library": str(library),
        "repeats": args.repeats,
        "match": {"same": same, "state": diffs[0], "torques": diffs[1], "nu_dot": diffs[2]},
        "median_ms": med,
        "best_ms": best,
        "ratio_median": {"simulate/C": med["simulate"] / med["C"], "loop/C": med["loop"] / med["C"]},
        "ratio_best": {"simulate/C": best["simulate"] / best["C"], "loop/C": best["loop"] / best["C"]},
    }
    return finish(args, "simulate beside the C reference loop", rows, payload, ok=same, alive=True, log_tail="")


if __name__ == "__main__":
    raise SystemExit(main())
