"""Speed of the default run: ``simulate(Scenario())`` (20 s, 1 kHz control, exact plant).

Prints the steady-state wall time (median and best of repeated calls in one process, after a
warm-up that compiles or loads the numba kernel), simulated seconds per wall second, the cost per
control step, and a breakdown: the compiled loop alone, and the derived series (multipliers,
energy, power, ghost pose) that the result computes on first access.

Each run allocates about 4.5 MB of fresh arrays (its records in one block, the sampled reference and
the times); with glibc's defaults the next run reuses what the last one freed (one block raises
glibc's dynamic mmap and trim thresholds to its size, ``wmr_core.simulation._records``). The lab
server also opts in to keeping freed memory for reuse (``wmr_core.keep_freed_memory()``); the script
reports both and checks the second.

Long runs: a 600 s line against thirty 20 s lines (the same simulated time). On a line the error
decays towards exact zeros, and without the kernel's flush to zero (``wmr_core.kernel.FLUSH_BELOW``)
it reached the subnormal floats after ~350 s, where every operation is a slow CPU assist: the
600 s line cost several times more than thirty short ones. The script also times the largest runs
the limits allow (600 s of tracking at 1.67 kHz, the open-loop route on a 600 s spline; the limits
are in docs/user-guide.md).

Robustness (docs/physics.md §11): the friction plant against the rigid one, and everything on (the
friction plant, all three actuator limits, noise on every measured entry) against the default run,
both at most 2x; the friction plant at the stiffest grip the lab allows (μ = 5, v_ε = 3 mm/s, where
it steps with the W-method) at most 4x. These two ratios are of interleaved medians of the calling thread's CPU time
(``time.thread_time``): a run is single-threaded, and CPU time leaves out the time other processes
of a loaded machine take the core away, which the wall clock adds to one run and not the next.

Targets: at most 6.7 ms for the default run (within 2x of the same loop in C,
``bench.bench_c_reference``, on the machine the target was set on), at least 3000x real time; a 600 s line at most 1.6x thirty
20 s lines (best of ``--long-repeats``, which a loaded machine disturbs least); the friction plant
and everything on at most 2x.

Usage: ``python bench/bench_simulate.py [--repeats N] [--long-repeats N] [--no-check]`` (``--no-check`` only
reports; otherwise the exit status is 1 when a target is missed)
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from wmr_core import LineTrajectory, Scenario, SplineTrajectory, keep_freed_memory, simulate, warm_up
from wmr_core.kernel import N_STATE, plant_off, run_loop
from wmr_core.scenario import MAX_SAMPLES
from wmr_core.simulation import initial_conditions

TARGET_MS = 6.7
#: A 600 s line may cost at most this many times thirty 20 s lines.
LONG_RATIO_TARGET = 1.6
#: The longest run and the highest control rate its sample budget allows (about 1.67 kHz).
LONGEST_S = 600.0
TOP_RATE_HZ = (MAX_SAMPLES - 1) / LONGEST_S


def _time(fn, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def long_against_short(repeats: int) -> tuple[float, float]:
    """Best wall times [s] of thirty 20 s lines in a row and of one 600 s line (interleaved)."""
    short = Scenario(trajectory=LineTrajectory(), duration=LONGEST_S / 30)
    long = Scenario(trajectory=LineTrajectory(), duration=LONGEST_S)
    thirty, single = [], []
    for _ in range(repeats):
        thirty += _time(lambda: [simulate(short) for _ in range(30)], 1)
        single += _time(lambda: simulate(long), 1)
    return min(thirty), min(single)


#: The friction plant may cost at most this many times the rigid plant; everything on, the default run.
ROBUSTNESS_RATIO_TARGET = 2.0
#: The friction plant at the stiffest corner (:data:`STIFFEST`) may cost at most this many times the rigid plant.
STIFF_RATIO_TARGET = 4.0
#: The stiffest slip dynamics the lab allows: the largest μ and the smallest v_ε (docs/physics.md §11).
STIFFEST = {"vehicle": {"mu": 5.0}, "plant": {"kind": "friction", "v_eps": 3e-3}}

#: Everything of docs/physics.md §11 on: the friction plant, the three actuator limits (they bind on
#: the default circle's start) and noise on every measured entry.
EVERYTHING_ON = {
    "plant": {"kind": "friction"},
    "robustness": {
        "tau_f_max": 5.0,
        "tau_alpha_max": 1.0,
        "steering_rate_max": 2.0,
        "noise_position": 0.002,
        "noise_heading": 0.002,
        "noise_steering": 0.002,
        "noise_speed": 0.005,
        "noise_steering_rate": 0.01,
        "seed": 1,
    },
}


def robustness_runs(repeats: int) -> dict[str, float]:
    """Median CPU time [s] of ``simulate`` for the default run, the friction plant and everything on (interleaved)."""
    runs = {
        "default (rigid)": Scenario(),
        "friction plant": Scenario(plant={"kind": "friction"}),
        "everything on": Scenario(**EVERYTHING_ON),
        "friction, μ = 5, v_ε = 3 mm/s": Scenario(**STIFFEST),
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    for scenario in runs.values():
        simulate(scenario)  # the noise draw's first call
    for _ in range(repeats):
        for name, scenario in runs.items():
            start = time.thread_time()
            simulate(scenario)
            times[name].append(time.thread_time() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def worst_cases() -> list[tuple[str, Scenario]]:
    """The largest runs the limits allow (docs/user-guide.md "Limits")."""
    top = {"rate_hz": TOP_RATE_HZ}
    return [
        ("600 s of tracking at 1.67 kHz, circle", Scenario(duration=LONGEST_S, controller=top)),
        (
            "600 s of tracking at 1.67 kHz, line",
            Scenario(trajectory=LineTrajectory(), duration=LONGEST_S, controller=top),
        ),
        (
            "open-loop route, 600 s spline at 1.67 kHz",
            Scenario(
                trajectory=SplineTrajectory(),
                duration=LONGEST_S,
                controller={"kind": "open_loop", **top},
                initial={"steering_rate": "consistent"},  # it runs to the end (else it stops at ~1 s)
            ),
        ),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--long-repeats", type=int, default=5, help="repeats of the long-run comparison (best is used)")
    parser.add_argument("--no-check", action="store_true", help="report only, exit 0")
    parser.add_argument("--robustness-only", action="store_true", help="only the plants' cost ratios")
    args = parser.parse_args()
    if args.robustness_only:
        warm_up()
        robust = robustness_runs(max(20, args.repeats // 4))
        base = robust["default (rigid)"]
        for name, value in robust.items():
            print(f"  {name:30s} {value * 1e3:7.3f} ms   ratio {value / base:5.2f}")
        return 0

    compile_s = warm_up()  # it leaves the allocator alone: this script opts in below
    scenario = Scenario()
    # first with the allocator's defaults, then as the lab server runs (freed memory kept)
    default_malloc = _time(lambda: simulate(scenario), args.repeats)
    kept = keep_freed_memory()
    n = scenario.n_control_steps

    # the compiled loop alone, on the inputs simulate() prepares
    t = np.arange(n + 1) * scenario.dt
    derivs = scenario.trajectory.evaluate(t)
    state0, e0, e0_dot = initial_conditions(scenario, derivs[:, 0])
    c = scenario.vehicle.reduced_constants()
    out = (np.empty((n + 1, N_STATE)), np.empty((n + 1, 2)), np.empty((n + 1, 2)))
    inputs = scenario.controller.kernel_inputs(scenario, t, derivs, state0, e0, e0_dot)
    off = plant_off(n)

    def loop_only():
        run_loop(
            c,
            c,
            int(inputs.mode),
            inputs.gains,
            inputs.ref,
            state0,
            inputs.planned,
            scenario.dt,
            scenario.substeps,
            scenario.steering_limit,
            *out,
            *off,
        )

    loop = _time(loop_only, args.repeats)
    sim = _time(lambda: simulate(scenario), args.repeats)

    def derived():
        r = simulate(scenario)
        r.multipliers, r.kinetic_energy, r.power, r.ideal_error_norm, r.ref_theta  # noqa: B018 - the accesses compute and cache the derived series

    full = _time(derived, max(20, args.repeats // 10))

    med = statistics.median(sim) * 1e3
    print("simulate(Scenario()): 20 s on the circle, 1 kHz control, exact plant, RK4 at 1 ms")
    print(f"  compile or cache load (warm_up): {compile_s:8.3f} s")
    print(
        f"  simulate, default malloc   median {statistics.median(default_malloc) * 1e3:7.3f} ms   best {min(default_malloc) * 1e3:7.3f} ms"
    )
    print(f"  freed memory kept for reuse (as the lab server runs): {kept}")
    print(f"  simulate   median {med:7.3f} ms   best {min(sim) * 1e3:7.3f} ms   ({args.repeats} calls)")
    print(f"  real-time factor (median): {scenario.duration / (med / 1e3):8.0f}x")
    print(f"  per control step (median): {med / n * 1e6:8.1f} ns")
    print(
        f"  compiled loop alone        median {statistics.median(loop) * 1e3:7.3f} ms   best {min(loop) * 1e3:7.3f} ms"
    )
    print(f"  simulate + all derived series  median {statistics.median(full) * 1e3:7.3f} ms")
    print(f"  target: <= {TARGET_MS} ms median -> {'met' if med <= TARGET_MS else 'MISSED'}")

    thirty, single = long_against_short(args.long_repeats)
    ratio = single / thirty
    print(
        f"long runs: a {LONGEST_S:.0f} s line against thirty {LONGEST_S / 30:.0f} s lines (best of {args.long_repeats})"
    )
    print(f"  thirty 20 s lines {thirty:7.3f} s   one 600 s line {single:7.3f} s   ratio {ratio:5.2f}")
    print(f"  target: ratio <= {LONG_RATIO_TARGET} -> {'met' if ratio <= LONG_RATIO_TARGET else 'MISSED'}")

    robust = robustness_runs(max(20, args.repeats // 4))
    base = robust["default (rigid)"]
    friction_ratio = robust["friction plant"] / base
    everything_ratio = robust["everything on"] / base
    stiff_ratio = robust["friction, μ = 5, v_ε = 3 mm/s"] / base
    print("robustness (docs/physics.md §11): median CPU time of simulate, interleaved")
    for name, value in robust.items():
        print(f"  {name:30s} {value * 1e3:7.3f} ms   ratio {value / base:5.2f}")
    robust_ok = max(friction_ratio, everything_ratio) <= ROBUSTNESS_RATIO_TARGET and stiff_ratio <= STIFF_RATIO_TARGET
    print(
        f"  target: friction plant and everything on <= {ROBUSTNESS_RATIO_TARGET}x the default run, the stiffest "
        f"corner <= {STIFF_RATIO_TARGET}x -> {'met' if robust_ok else 'MISSED'}"
    )

    print("worst cases (the limits of docs/user-guide.md; one run each)")
    for label, worst in worst_cases():
        start = time.perf_counter()
        r = simulate(worst)
        print(f"  {label:44s} {time.perf_counter() - start:7.3f} s   {r.t.size} samples, {r.status}")
    ok = med <= TARGET_MS and ratio <= LONG_RATIO_TARGET and robust_ok
    return 0 if (args.no_check or ok) else 1


if __name__ == "__main__":
    raise SystemExit(main())
