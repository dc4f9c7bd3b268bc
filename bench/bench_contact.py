"""Cost of the contact figures (wheel loads, friction demand, tipping) beside ``simulate``.

The lab computes ``result.contact`` for every run it shows (docs/physics.md §10), so it must stay
cheap: ``simulate`` plus ``contact_report`` within 10 % of ``simulate`` alone on the default run.

    python -m bench.bench_contact            # prints the medians and the ratio; exit 1 if missed
    python -m bench.bench_contact --no-check # only reports
"""

from __future__ import annotations

import argparse
import statistics
import time

import wmr_core
from wmr_core import Scenario, simulate
from wmr_core.contact import contact_report

TARGET = 1.10


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=100, help="interleaved calls of each (default 100)")
    parser.add_argument("--no-check", action="store_true", help="report only; exit 0")
    args = parser.parse_args()
    wmr_core.keep_freed_memory()
    wmr_core.warm_up()
    scenario = Scenario()
    for _ in range(20):
        contact_report(simulate(scenario))
    alone: list[float] = []
    with_contact: list[float] = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        simulate(scenario)
        alone.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        contact_report(simulate(scenario))
        with_contact.append(time.perf_counter() - t0)
    a, b = statistics.median(alone) * 1e3, statistics.median(with_contact) * 1e3
    ratio = b / a
    print(f"simulate median {a:.3f} ms; simulate + contact_report median {b:.3f} ms; ratio {ratio:.3f}")
    met = ratio <= TARGET
    print(f"target: ratio <= {TARGET} -> {'met' if met else 'MISSED'}")
    return 0 if met or args.no_check else 1


if __name__ == "__main__":
    raise SystemExit(main())
