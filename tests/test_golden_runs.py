"""Every recorded array of a run stays bit-identical to what main recorded before the records were reworked.

tests/golden/simulate_digests.json holds, for each run below, the SHA-256 of each recorded array (its
dtype, shape and bytes) and the run's status, reason and reversal time, written by main's code before
the kernel's outputs moved into one block (issue 26). Any change to a recorded bit fails here.
Regenerate only for a change meant to alter the numbers: ``python tests/test_golden_runs.py --write``.

The digests hold on the platform they were written on: another CPU or libm may round a sine
differently in the last bit. The file also holds a digest of the math functions a run calls; where
it differs, the comparison is skipped (it says so) instead of failing on a rounding of the platform.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
import pytest

from wmr_core import Scenario, simulate
from wmr_core._sincos import sincos
from wmr_core.presets import PRESETS
from wmr_core.results import SimulationResult

GOLDEN = Path(__file__).parent / "golden" / "simulate_digests.json"

#: The recorded fields (the kernel's records and the sampled reference).
FIELDS = ("t", "state", "tau", "nu_dot", "reference", "e0", "e0_dot", "tau_commanded", "slip", "extra")


def _preset(name: str, duration: float) -> Callable[[], Scenario]:
    return lambda: PRESETS.get(name).scenario.model_copy(update={"duration": duration})


RUNS: dict[str, Callable[[], Scenario]] = {
    "default": lambda: Scenario(duration=3.0),
    "exact_model": lambda: Scenario(duration=2.0, controller={"model": "exact"}),
    "control_200hz": lambda: Scenario(duration=2.0, controller={"rate_hz": 200.0}),
    "open_loop": lambda: Scenario(duration=2.0, controller={"kind": "open_loop"}),
    "pure_pursuit": lambda: Scenario(duration=2.0, controller={"kind": "pure_pursuit"}),
    "stanley": lambda: Scenario(duration=2.0, controller={"kind": "stanley"}),
    "friction": lambda: Scenario(duration=1.5, controller={"lam": 10.0}, plant={"kind": "friction"}),
    "friction_stanley": lambda: Scenario(duration=1.0, controller={"kind": "stanley"}, plant={"kind": "friction"}),
    "torque_limit": lambda: Scenario(duration=2.0, robustness={"tau_f_max": 0.5, "steering_rate_max": 1.0}),
    "steering_limit": lambda: Scenario(duration=3.0, steering_limit=0.5, controller={"lam": 6.0}),
    "diverges_from_rest": lambda: Scenario(duration=5.0, trajectory={"kind": "line", "v0": 0.0, "accel": 0.5}),
    "fails_at_first_sample": lambda: Scenario(duration=1.0, steering_limit=0.01),
    "paper_example_1": _preset("paper-example-1", 2.0),
    "unknown_payload_spline": _preset("unknown-payload", 2.0),
    "noisy_encoders": _preset("noisy-encoders", 2.0),
    "tips_over": _preset("tips-over", 2.0),
    "wheel_slides": _preset("wheel-slides", 1.0),
}


def digests(result: SimulationResult) -> dict[str, object]:
    """The run's recorded arrays as digests, with its status, reason and reversal time."""
    out: dict[str, object] = {}
    for name in FIELDS:
        a = getattr(result, name)
        if a is None:
            out[name] = None
            continue
        a = np.ascontiguousarray(a)
        h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
        out[name] = h.hexdigest()
    out["status"] = result.status
    out["reason"] = result.reason
    out["reversed_at"] = result.reversed_at
    return out


def platform_digest() -> str:
    """SHA-256 of NumPy's and the compiled kernel's transcendental functions on a grid of arguments."""
    x = np.linspace(-40.0, 40.0, 100_001)
    h = hashlib.sha256()
    for f in (np.sin, np.cos, np.exp, np.tanh, np.arctan):
        h.update(f(x).tobytes())
    h.update(np.arctan2(x, x[::-1]).tobytes() + np.hypot(x, x[::-1]).tobytes())
    h.update(_compiled_sincos(x).tobytes())  # the kernel's libm call
    return h.hexdigest()


@numba.njit(cache=False)
def _compiled_sincos(x: np.ndarray) -> np.ndarray:
    out = np.empty((x.size, 2))
    for i in range(x.size):
        out[i, 0], out[i, 1] = sincos(x[i])
    return out


def _golden(name: str) -> object:
    table = json.loads(GOLDEN.read_text(encoding="utf-8"))
    if table["_platform"] != platform_digest():
        pytest.skip("this platform's math functions round differently from the one the digests were written on")
    return table[name]


@pytest.mark.parametrize("name", list(RUNS))
def test_the_records_are_bit_identical_to_main_s(name: str) -> None:
    assert digests(simulate(RUNS[name]())) == _golden(name)


def test_a_finer_plant_step_is_bit_identical_too() -> None:
    assert digests(simulate(Scenario(duration=0.5), plant_step=1e-4)) == _golden("default_plant_step_1e-4")


def _write() -> None:
    table = {name: digests(simulate(make())) for name, make in RUNS.items()}
    table["default_plant_step_1e-4"] = digests(simulate(Scenario(duration=0.5), plant_step=1e-4))
    table["_platform"] = platform_digest()
    GOLDEN.write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    _write()
