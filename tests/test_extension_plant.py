"""Adding a plant model is one class registered in PLANTS (README "Adding to the lab").

The test's plant is real: the rigid plant with the payload as a point mass at c. A point mass at
the reference point adds to the mass m1 but nothing to the body's inertia J1 about c, where the
lab's rigid plant scales J1 with the mass (a payload spread like the body, docs/physics.md §9).
Assertable: without a payload it is the rigid plant, sample for sample; with one, the kernel and
the derived series use the same vehicle (the energy balance of the held torques closes), and the
lighter inertia changes the motion.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from pydantic import ValidationError

from wmr_core import PLANTS, Scenario, ScenarioError, SplineTrajectory, VehicleParams, simulate
from wmr_core.controllers import ModelName
from wmr_core.io import scenario_json_schema
from wmr_core.plants import PlantBase


class PointPayloadPlant(PlantBase):
    """Rigid bodies; the payload a point mass at c (m1 grows, J1 about c does not)."""

    kind: Literal["point_payload"] = "point_payload"
    model: ModelName = "exact"

    def vehicle(self, vehicle: VehicleParams, payload: float) -> VehicleParams:
        return vehicle.model_copy(update={"m1": vehicle.m1 + payload}) if payload > 0.0 else vehicle

    @property
    def reported_model(self) -> ModelName:
        return self.model


def _run(plant: dict, payload: float):
    return simulate(Scenario(trajectory=SplineTrajectory(), duration=5.0, plant=plant, payload=payload))


def _energy_gap(r) -> float:
    """Largest |T(t) - T(0) - work of the held torques| relative to max T (docs/physics.md §4)."""
    T = r.kinetic_energy
    work = np.concatenate([[0.0], np.cumsum(r.tau[:-1, 0] * np.diff(r.q[:, 4]) + r.tau[:-1, 1] * np.diff(r.q[:, 3]))])
    return float(np.abs(T - T[0] - work).max() / T.max())


def test_a_registered_plant_is_accepted_run_and_listed_and_gone_afterwards():
    assert "point_payload" not in PLANTS
    with PLANTS.registered(PointPayloadPlant):
        scenario = Scenario(plant={"kind": "point_payload"}, payload=10.0)
        assert isinstance(scenario.plant, PointPayloadPlant)
        v, carried = scenario.vehicle, scenario.plant_vehicle()
        assert (carried.m1, carried.J1) == (v.m1 + 10.0, v.J1)
        assert "PointPayloadPlant" in scenario_json_schema()["$defs"]
        # without a payload it is the rigid plant, sample for sample
        assert np.array_equal(_run({"kind": "point_payload"}, 0.0).state, _run({"kind": "rigid"}, 0.0).state)
        point, rigid = _run({"kind": "point_payload"}, 10.0), _run({"kind": "rigid"}, 10.0)
        assert point.status == rigid.status == "completed"
        # the kernel simulated the vehicle the derived series use: the energy balance closes ...
        assert _energy_gap(point) < 1e-6
        # ... and it is not the rigid plant's vehicle (whose J1 grows too): its motion differs
        assert np.abs(point.state[:, 2] - rigid.state[:, 2]).max() > 1e-6
        assert _energy_gap(rigid) < 1e-6
    assert "point_payload" not in PLANTS
    assert "PointPayloadPlant" not in scenario_json_schema()["$defs"]
    with pytest.raises(ValidationError, match="plant"):
        Scenario(plant={"kind": "point_payload"})


def test_an_unknown_plant_kind_is_an_error_in_the_schema_and_the_registry():
    with pytest.raises(ValidationError) as err:
        Scenario(plant={"kind": "sliding_block"})
    assert "plant" in str(err.value) and "'rigid'" in str(err.value)
    with pytest.raises(ScenarioError) as reg:
        PLANTS.get("sliding_block", "plant.kind")
    assert reg.value.field == "plant.kind" and "rigid" in reg.value.reason
