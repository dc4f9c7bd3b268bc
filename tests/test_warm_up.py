"""``warm_up()`` compiles every signature the lab's runs reach, so a first run never compiles.

Checked in a fresh interpreter (this process has compiled whatever earlier tests reached): after
``warm_up()``, every numba dispatcher of every ``wmr_core`` module (found by scanning the modules,
so that a new compiled function cannot be forgotten) keeps its set of signatures through runs of
every trajectory kind, controller kind, plant and controller model and start, through every derived
series of each result and of a subsampled result (what the app plots), and through the exports.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

_SCRIPT = r"""
import importlib, itertools, json, pkgutil, sys
import numpy as np
from numba.core.dispatcher import Dispatcher
import wmr_core
from wmr_core import Scenario, SimulationResult, simulate, warm_up
from wmr_core.io import result_to_csv, result_to_json

def dispatchers():
    found = {}
    for info in pkgutil.walk_packages(wmr_core.__path__, "wmr_core."):
        if info.name == "wmr_core.__main__":
            continue
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if isinstance(value, Dispatcher):
                found[f"{value.py_func.__module__}.{value.py_func.__qualname__}"] = value
    return found

def signatures(found):
    return {name: sorted(str(s) for s in d.signatures) for name, d in found.items()}

def derived_names():
    names = []
    for cls in SimulationResult.__mro__:
        for name, value in vars(cls).items():
            if isinstance(value, property) or type(value).__name__ == "_derived":
                names.append(name)
    return sorted(set(names))

def touch(result):
    for name in derived_names():
        getattr(result, name)
    result.summary()
    result_to_csv(result)
    result_to_json(result)

found = dispatchers()
warm_up()
before = signatures(found)
kinds = [{"kind": "line"}, {"kind": "circle"}, {"kind": "spline"}]
for trajectory, controller, plant, model, start in itertools.product(
        kinds, ("tracking", "open_loop"), ("exact", "paper"), ("paper", "exact"), ("reference", "consistent", 0.1)):
    scenario = Scenario(duration=0.05, trajectory=trajectory, plant={"model": plant},
                        controller={"kind": controller, "model": model}, initial={"steering_rate": start})
    result = simulate(scenario)
    touch(result)
    idx = np.unique(np.r_[0, np.linspace(0, result.t.size - 1, 7).astype(int)])
    touch(result.subsample(idx))
touch(simulate(Scenario()))  # the lab's default run, full length
after = signatures(found)
new = {name: sorted(set(after[name]) - set(before[name])) for name in found if set(after[name]) - set(before[name])}
print(json.dumps({"dispatchers": sorted(found), "new": new}))
"""


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="nothing is compiled under NUMBA_DISABLE_JIT=1")
def test_warm_up_covers_every_compiled_signature():
    done = subprocess.run([sys.executable, "-c", _SCRIPT], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    # The scan finds the kernel and the reduced formulas (a scan that finds nothing proves nothing).
    assert any(name.startswith("wmr_core.kernel.") for name in report["dispatchers"]), report
    assert "wmr_core.reduced.rates_from_trig" in report["dispatchers"], report
    assert report["new"] == {}, f"signatures compiled after warm_up(): {report['new']}"


def test_warm_up_leaves_the_allocator_alone(monkeypatch):
    """A library must not change its host process behind its back: only an explicit
    ``wmr_core.keep_freed_memory()`` sets glibc's options (docs: wmr_core/memory.py)."""
    import wmr_core
    from wmr_core import memory

    calls = []

    class RecordingLibc:
        def mallopt(self, option, value):
            calls.append((option, value))
            return 1

    monkeypatch.setattr(memory, "_LIBC", RecordingLibc())
    wmr_core.warm_up()
    assert calls == []
    assert wmr_core.keep_freed_memory() is True and len(calls) == 2
