"""Adding a controller is one class registered in CONTROLLERS (README "Adding to the lab").

The test's controller is real: "reference feed-forward", the torques the reference's own
kinematic state needs (docs/physics.md §9's open-loop step, on the plan e(t) = 0), with no
feedback at all. It reuses the open-loop route's compiled step with its own preparation, so the
kernel needs no new line. Its behaviour is assertable: from a lateral offset on a straight line at
constant speed the robot drives parallel to the line, keeping the offset, where the tracking law
removes it; without an offset it follows the reference as exactly as the open-loop route.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from pydantic import ValidationError

from wmr_core import CONTROLLERS, LineTrajectory, Scenario, ScenarioError, simulate
from wmr_core.controllers import ControllerBase, KernelInputs
from wmr_core.controllers.open_loop import MODE_OPEN_LOOP, OPEN_LOOP_EPS
from wmr_core.fields import field_specs, quantity
from wmr_core.io import scenario_json_schema
from wmr_core.kernel import N_STATE, STATUS_UNKNOWN_MODE, plant_off, run_loop
from wmr_core.reference import reference_pose


class FeedForward(ControllerBase):
    """The reference's own torques, fed forward (no feedback)."""

    kind: Literal["feed_forward"] = "feed_forward"
    lam: float = quantity(1.0, label="λ", unit="1/s", gt=0.0, le=50.0)  # unused on the plan e = 0

    def kernel_inputs(self, scenario, t, derivs, state0, e0, e0_dot) -> KernelInputs:
        t_plan = np.arange(2 * (t.size - 1) + 1) * (0.5 * scenario.dt)
        pose = reference_pose(scenario.trajectory, scenario.vehicle, t_plan)
        planned = np.column_stack([pose.r, pose.theta, pose.alpha, pose.u, pose.alpha_dot])
        return KernelInputs(MODE_OPEN_LOOP, self.lam, 0.0, OPEN_LOOP_EPS, scenario.trajectory.evaluate(t_plan), planned)


LINE = LineTrajectory(v0=1.0, accel=0.0)


def _schema_kinds() -> dict:
    """The controller kinds the scenario's JSON schema lists (its discriminator's mapping)."""
    return scenario_json_schema()["properties"]["controller"]["discriminator"]["mapping"]


def _run(controller: dict, lateral: float):
    return simulate(Scenario(trajectory=LINE, duration=5.0, controller=controller, initial={"lateral": lateral}))


def test_a_registered_controller_is_accepted_run_and_listed_and_gone_afterwards():
    assert "feed_forward" not in CONTROLLERS
    with CONTROLLERS.registered(FeedForward):
        scenario = Scenario(controller={"kind": "feed_forward"})
        assert isinstance(scenario.controller, FeedForward)
        assert "feed_forward" in _schema_kinds() and "FeedForward" in scenario_json_schema()["$defs"]
        assert field_specs(FeedForward)["lam"].title == "λ [1/s]"
        # no feedback: the 0.3 m offset on a straight line stays (the robot drives parallel) ...
        ff = _run({"kind": "feed_forward"}, 0.3)
        assert ff.status == "completed"
        assert ff.error_norm == pytest.approx(0.3, rel=1e-9)
        # ... where the tracking law removes it (e(5 s) = 0.3 (1 + 2·5) e^-10 ≈ 1.5e-4 m)
        assert _run({"kind": "tracking"}, 0.3).error_norm[-1] < 1e-3
        # from the reference itself it follows it (the open-loop step's accuracy)
        assert _run({"kind": "feed_forward"}, 0.0).error_norm.max() < 1e-9
    assert "feed_forward" not in CONTROLLERS
    assert "feed_forward" not in _schema_kinds() and "FeedForward" not in scenario_json_schema()["$defs"]
    with pytest.raises(ValidationError, match="feed_forward"):
        Scenario(controller={"kind": "feed_forward"})


def test_an_unknown_controller_kind_is_an_error_in_the_schema_and_the_registry():
    with pytest.raises(ValidationError) as err:
        Scenario(controller={"kind": "pid"})
    assert "'pid'" in str(err.value) and "tracking" in str(err.value)
    assert set(_schema_kinds()) == set(CONTROLLERS.kinds())
    with pytest.raises(ScenarioError) as reg:
        CONTROLLERS.get("pid", "controller.kind")
    assert reg.value.field == "controller.kind" and "tracking" in reg.value.reason


def test_the_kernel_refuses_an_unknown_mode_and_simulate_names_the_kind():
    scenario = Scenario(duration=0.1)
    n = scenario.n_control_steps
    t = np.arange(n + 1) * scenario.dt
    ref = np.ascontiguousarray(scenario.trajectory.evaluate(t))
    c = scenario.vehicle.reduced_constants()
    out = (np.zeros((n + 1, N_STATE)), np.zeros((n + 1, 2)), np.zeros((n + 1, 2)))
    state0 = np.zeros(N_STATE)
    state0[4] = 2.0
    off = plant_off(n)
    n_rec, status = run_loop(
        c, c, 7, 2.0, 30.0, 1e-3, ref, state0, np.zeros((1, 6)), scenario.dt, scenario.substeps, 1.55, *out, *off
    )
    assert (n_rec, status) == (0, STATUS_UNKNOWN_MODE)
    assert not out[1].any()  # no torque computed: nothing ran as another controller

    class Unstepped(FeedForward):
        kind: Literal["unstepped"] = "unstepped"  # type: ignore[assignment]

        def kernel_inputs(self, scenario, t, derivs, state0, e0, e0_dot) -> KernelInputs:
            return KernelInputs(99, 1.0, 0.0, 0.0, derivs)

    with CONTROLLERS.registered(Unstepped), pytest.raises(ScenarioError) as err:
        simulate(Scenario(duration=0.1, controller={"kind": "unstepped"}))
    assert err.value.field == "controller.kind" and "'unstepped'" in err.value.reason
