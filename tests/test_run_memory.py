"""What a run's records cost in memory, and that a kept result is the caller's alone (issue 26 part 2).

``simulate`` carves the kernel's records from one fresh block per run, so that with glibc's
default settings the next run reuses the memory the last one freed instead of faulting in fresh
pages (:func:`wmr_core.simulation._records`). A result a caller keeps must never share memory with
a later run's, in its own thread or another.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from wmr_core import Scenario, simulate
from wmr_core.results import SimulationResult

ARRAYS = ("t", "state", "tau", "nu_dot", "reference", "tau_commanded", "slip", "extra")


def _arrays(result: SimulationResult) -> dict[str, np.ndarray]:
    return {name: getattr(result, name) for name in ARRAYS if getattr(result, name) is not None}


def _scenario(i: int) -> Scenario:
    plant = {"kind": "friction"} if i % 3 == 2 else {"kind": "rigid"}
    return Scenario(duration=0.5 + 0.1 * (i % 4), controller={"lam": 1.0 + 0.5 * i}, plant=plant)


def _runs_in_a_thread(first: int) -> list[tuple[SimulationResult, dict[str, np.ndarray]]]:
    """Four runs, each kept with a copy of its arrays taken at once."""
    kept = []
    for i in range(first, first + 4):
        result = simulate(_scenario(i))
        kept.append((result, {k: a.copy() for k, a in _arrays(result).items()}))
    return kept


def test_a_kept_result_is_not_changed_by_later_runs_in_any_thread() -> None:
    with ThreadPoolExecutor(max_workers=3) as pool:
        batches = list(pool.map(_runs_in_a_thread, (0, 4, 8, 12, 16, 20)))
    kept = [pair for batch in batches for pair in batch]
    for result, copies in kept:
        for name, a in _arrays(result).items():
            np.testing.assert_array_equal(a, copies[name], err_msg=name)
    # and no two kept runs share memory at all (a pool of reused buffers would)
    for i, (a, _) in enumerate(kept):
        for b, _ in kept[i + 1 :]:
            for x in _arrays(a).values():
                for y in _arrays(b).values():
                    assert not np.shares_memory(x, y)


def test_a_dropped_run_s_memory_is_reused_not_shared_with_the_kept_one() -> None:
    """The caller keeps the last run while the next one records (as the lab does)."""
    last = simulate(Scenario(duration=1.0))
    frozen = last.state.copy()
    for lam in (1.0, 3.0, 5.0):
        nxt = simulate(Scenario(duration=1.0, controller={"lam": lam}))
        assert not np.shares_memory(nxt.state, last.state)
        np.testing.assert_array_equal(last.state, frozen)
        last, frozen = nxt, nxt.state.copy()


_FAULTS = """
import json, resource, statistics
from wmr_core import Scenario, simulate, warm_up
warm_up()
scenario = Scenario()
medians = {}
for keep in (0, 1):  # drop each run, or keep the last one (as the lab does)
    kept = [simulate(scenario) for _ in range(5)][-keep:] if keep else []
    faults = []
    for _ in range(20):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        kept.append(simulate(scenario))
        faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
        del kept[: len(kept) - keep]
    medians[keep] = statistics.median(faults)
print(json.dumps(medians))
"""


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's allocator only")
def test_the_plain_call_takes_no_fresh_pages_with_glibc_defaults() -> None:
    """A fresh process that never opts in (no ``keep_freed_memory``): the default run, called again
    and again, dropped at once or kept until the next one, faults in almost none of its 4.5 MB
    (about 1100 and 550 pages a run when each record was its own array)."""
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [sys.executable, "-c", _FAULTS], capture_output=True, text=True, cwd=root, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    medians = json.loads(done.stdout.strip().splitlines()[-1])
    assert max(medians.values()) < 50, f"page faults per run (by runs kept): {medians}"


def test_writing_into_a_kept_result_changes_no_later_run() -> None:
    """The sampled reference and the start pose are kept for the next runs: a caller that writes
    into its result's arrays must not reach them."""
    first = simulate(Scenario(duration=1.0))
    reference, t, state = first.reference.copy(), first.t.copy(), first.state.copy()
    for a in (first.reference, first.t, first.state):
        a[...] = 99.0
    again = simulate(Scenario(duration=1.0))
    np.testing.assert_array_equal(again.reference, reference)
    np.testing.assert_array_equal(again.t, t)
    np.testing.assert_array_equal(again.state, state)
