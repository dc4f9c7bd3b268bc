"""The C reference loop (bench/c_reference/) computes what the numba kernel computes.

This is what makes the C timing of ``bench/bench_c_reference.py`` honest: the C loop is timed on
the inputs ``simulate`` prepares, and it must record the same states, torques and accelerations
as the compiled kernel (docs/physics.md §9). Both use IEEE double arithmetic with the same order
of operations and glibc's sin and cos, so they are expected to agree to rounding, far inside the
tolerance below. No timing is asserted here.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.c_reference import CReferenceLoop, compile_library, gcc_path, max_relative_difference, prepare, run_numba
from wmr_core import Scenario, simulate
from wmr_core.trajectories import LineTrajectory

#: Per column, relative to max(1, the column's largest magnitude).
TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def c_loop() -> CReferenceLoop:
    if gcc_path() is None:
        pytest.skip("gcc is not installed: the C reference loop cannot be built")
    library, _ = compile_library()
    return CReferenceLoop(library)


SCENARIOS = {
    # the default run, shortened: circle R = 2 m, 1 kHz, λ = 2, k_s = 30, ε = 1e-3
    "default": dict(duration=1.0),
    # the plant carries a payload the controller does not know: plant and controller constants differ
    "payload": dict(duration=1.0, payload=5.0),
    # several RK4 steps per control period
    "250 Hz control": dict(duration=1.0, controller={"rate_hz": 250.0}),
    # the run ends early at the steering limit, mid-run
    "steering limit": dict(duration=1.0, steering_limit=0.5, initial={"heading": 1.0}),
}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_c_loop_records_what_the_kernel_records(c_loop: CReferenceLoop, name: str) -> None:
    inputs = prepare(Scenario(**SCENARIOS[name]))
    numba_out, c_out = inputs.outputs(), inputs.outputs()
    numba_rows, numba_status = run_numba(inputs, numba_out)
    c_rows, c_status = c_loop.run(inputs, c_out)

    assert (c_rows, c_status) == (numba_rows, numba_status)
    assert c_rows > 1, "the scenario must run past its first sample to compare anything"
    for label, a, b in zip(("state", "torques", "nu_dot"), numba_out, c_out):
        diff = max_relative_difference(a[:c_rows], b[:c_rows])
        assert diff <= TOLERANCE, f"{name}: {label} differs by {diff:.3g} (relative)"


def test_c_loop_flushes_what_the_kernel_flushes(c_loop: CReferenceLoop) -> None:
    """A long line: the decaying error falls below the kernel's flush threshold, and both loops
    set the same entries to exactly zero (a relative tolerance alone cannot see a value of 1e-200)."""
    inputs = prepare(Scenario(duration=200.0, trajectory=LineTrajectory()))
    numba_out, c_out = inputs.outputs(), inputs.outputs()
    numba_rows, _ = run_numba(inputs, numba_out)
    c_rows, _ = c_loop.run(inputs, c_out)

    assert c_rows == numba_rows
    # precondition: the steering angle decays to zero and is flushed there
    assert np.any(numba_out[0][:, 3] == 0.0), "the scenario no longer reaches the flush threshold"
    for label, a, b in zip(("state", "torques", "nu_dot"), numba_out, c_out):
        assert max_relative_difference(a, b) <= TOLERANCE, label
        assert np.array_equal(a == 0.0, b == 0.0), f"{label}: the loops flush different entries to zero"


def test_c_loop_on_simulate_inputs_reproduces_simulate(c_loop: CReferenceLoop) -> None:
    """prepare() hands the C loop what simulate() hands the kernel: the C run is simulate's run."""
    scenario = Scenario(duration=1.0)
    result = simulate(scenario)
    inputs = prepare(scenario)
    out = inputs.outputs()
    rows, _ = c_loop.run(inputs, out)

    assert rows == len(result.t)
    assert max_relative_difference(result.state, out[0]) <= TOLERANCE
    assert max_relative_difference(result.tau, out[1]) <= TOLERANCE


def test_c_loop_refuses_an_open_loop_scenario() -> None:
    with pytest.raises(ValueError, match="controller.kind"):
        prepare(Scenario(duration=0.1, controller={"kind": "open_loop"}))


def test_c_loop_refuses_arrays_of_the_wrong_layout(c_loop: CReferenceLoop) -> None:
    inputs = prepare(Scenario(duration=0.1))
    state, tau, nu_dot = inputs.outputs()
    with pytest.raises(ValueError, match="C-contiguous float64"):
        c_loop.run(inputs, (np.asfortranarray(state), tau, nu_dot))
