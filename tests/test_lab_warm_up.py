"""A lab that warmed up (``LabServer(warm_up=True)``) compiles nothing for its first tab's run:
the kernels of the view (app/views/simplify.py) are compiled, or loaded from numba's cache, before
it serves, as the library's are. In a fresh interpreter, as a server starts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="nothing is compiled under NUMBA_DISABLE_JIT=1"
    ),
]

REPO = Path(__file__).resolve().parents[1]

_FRESH = r"""
import importlib, json, pkgutil
from numba.core.dispatcher import Dispatcher
import app, wmr_core
from app.server.lab import LabServer
from app.views.geometry import chart_pixels_for
from app.views.run import prepare_run
found = {}
for package in (wmr_core, app):
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if info.name.endswith("__main__"):
            continue
        for value in vars(importlib.import_module(info.name)).values():
            if isinstance(value, Dispatcher):
                found[f"{value.py_func.__module__}.{value.py_func.__qualname__}"] = value
sigs = lambda: {n: set(map(str, d.signatures)) for n, d in found.items()}
lab = LabServer("127.0.0.1", 0, warm_up=True, run_process=False)
try:
    before = sigs()
    base = lab.scenario
    scenario = base.model_copy(update={"controller": base.controller.model_copy(update={"lam": 3.3})})
    prepare_run(wmr_core.simulate(scenario), None, lambda key: chart_pixels_for(1366, 768, key), None)
    after = sigs()
finally:
    lab.stop()
print(json.dumps({n: sorted(after[n] - before[n]) for n in found if after[n] - before[n]}))
"""


def test_a_warmed_up_lab_compiles_nothing_for_its_first_run():
    done = subprocess.run([sys.executable, "-c", _FRESH], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {}
