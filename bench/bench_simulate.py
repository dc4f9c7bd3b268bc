"""Speed of the default run: ``simulate(Scenario())`` (20 s, 1 kHz control, exact plant).

Prints the steady-state wall time (median and best of repeated calls in one process, after a
warm-up that compiles or loads the numba kernel), simulated seconds per wall second, the cost per
control step, and a breakdown: the compiled loop alone, and the derived series (multipliers,
energy, power, ghost pose) that the result computes on first access.

Each run allocates about 3.5 MB of fresh arrays; with glibc's defaults that memory goes back to the
system between runs and page-faults in again (about 1.9 ms per run in this VM). The lab server keeps
freed memory for reuse (``wmr_core.memory``); the script reports both and checks the second.

Target (issue 2): at most 6.7 ms for the default run (within 2x of a C implementation of the same
loop, about 3.3 ms on this kind of machine), at least 3000x real time.

Usage: ``python bench/bench_simulate.py [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from wmr_core import Scenario, simulate, warm_up
from wmr_core.kernel import MODE_TRACKING, N_STATE, run_closed_loop
from wmr_core.memory import keep_freed_memory
from wmr_core.simulation import initial_conditions

TARGET_MS = 6.7


def _time(fn, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--no-check", action="store_true", help="report only, exit 0")
    args = parser.parse_args()

    compile_s = warm_up(keep_memory=False)
    scenario = Scenario()
    # first with the allocator's defaults, then as the lab server runs (freed memory kept)
    default_malloc = _time(lambda: simulate(scenario), args.repeats)
    kept = keep_freed_memory()
    n = scenario.n_control_steps

    # the compiled loop alone, on the inputs simulate() prepares
    t = np.arange(n + 1) * scenario.dt
    derivs = scenario.trajectory.evaluate(t)
    state0, _, _ = initial_conditions(scenario, derivs[:, 0])
    c = scenario.vehicle.reduced_constants()
    out = (np.empty((n + 1, N_STATE)), np.empty((n + 1, 2)), np.empty((n + 1, 2)))
    ctrl = scenario.controller

    def loop_only():
        run_closed_loop(c, c, MODE_TRACKING, ctrl.lam, ctrl.k_s, ctrl.eps, derivs, state0, np.empty((1, 6)),
                        scenario.dt, scenario.substeps, scenario.steering_limit, *out)

    loop = _time(loop_only, args.repeats)
    sim = _time(lambda: simulate(scenario), args.repeats)

    def derived():
        r = simulate(scenario)
        r.multipliers, r.kinetic_energy, r.power, r.ideal_error_norm, r.ref_theta  # noqa: B018

    full = _time(derived, max(20, args.repeats // 10))

    med = statistics.median(sim) * 1e3
    print("simulate(Scenario()): 20 s on the circle, 1 kHz control, exact plant, RK4 at 1 ms")
    print(f"  compile or cache load (warm_up): {compile_s:8.3f} s")
    print(f"  simulate, default malloc   median {statistics.median(default_malloc) * 1e3:7.3f} ms   best {min(default_malloc) * 1e3:7.3f} ms")
    print(f"  freed memory kept for reuse (as the lab server runs): {kept}")
    print(f"  simulate   median {med:7.3f} ms   best {min(sim) * 1e3:7.3f} ms   ({args.repeats} calls)")
    print(f"  real-time factor (median): {scenario.duration / (med / 1e3):8.0f}x")
    print(f"  per control step (median): {med / n * 1e6:8.1f} ns")
    print(f"  compiled loop alone        median {statistics.median(loop) * 1e3:7.3f} ms   best {min(loop) * 1e3:7.3f} ms")
    print(f"  simulate + all derived series  median {statistics.median(full) * 1e3:7.3f} ms")
    print(f"  target: <= {TARGET_MS} ms median -> {'met' if med <= TARGET_MS else 'MISSED'}")
    return 0 if (args.no_check or med <= TARGET_MS) else 1


if __name__ == "__main__":
    raise SystemExit(main())
