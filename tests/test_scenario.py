"""The scenario schema: units it documents, and the one error type its validators raise."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

import wmr_core
from wmr_core import PaperModelError, ReferenceInvalid, Scenario, ScenarioError, simulate
from wmr_core.errors import describe_error, error_fields
from wmr_core.io import scenario_json_schema


def test_eps_is_documented_in_metres_per_second():
    """ε is added to D = (l_r/l_a) u (1+T²), a speed (docs/physics.md §6.2): its unit is m/s."""
    eps = scenario_json_schema()["$defs"]["TrackingController"]["properties"]["eps"]
    assert "[m/s]" in eps["description"] and "m/s²" not in eps["description"]


def test_scenario_error_is_the_public_error_type():
    assert wmr_core.ScenarioError is ScenarioError
    assert issubclass(ReferenceInvalid, ScenarioError) and issubclass(PaperModelError, ScenarioError)
    err = ReferenceInvalid("trajectory.radius", "must exceed l_r")
    assert (err.field, err.reason, str(err)) == (
        "trajectory.radius",
        "must exceed l_r",
        "trajectory.radius: must exceed l_r",
    )
    assert ReferenceInvalid("no direction").field == "trajectory"  # the one-argument form still works


@pytest.mark.parametrize("rate", [1e300, -101.0, float("nan"), float("inf")])
def test_steering_rate_out_of_range_is_a_scenario_error(rate):
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"initial": {"steering_rate": rate}})
    entries = [e for e in err.value.errors() if isinstance((e.get("ctx") or {}).get("error"), ScenarioError)]
    assert entries, err.value.errors()
    assert ("initial.steering_rate", entries[0]["ctx"]["error"].reason) in error_fields(err.value)
    assert "±100 rad/s" in describe_error(err.value)


def test_budget_errors_name_the_duration_and_the_allowed_range():
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"duration": 600.0, "controller": {"rate_hz": 10000.0}})
    ((field, reason),) = error_fields(err.value)
    assert field == "duration" and "allowed duration <= 100 s at 10000 Hz" in reason


def test_simulate_raises_only_scenario_errors_naming_a_field():
    cases = [
        ({"trajectory": {"kind": "circle", "radius": 0.2}}, "trajectory.radius"),
        ({"vehicle": {"m_l": 3.0}, "plant_model": "paper"}, "vehicle.m_l"),
        ({"trajectory": {"kind": "line", "v0": 0.0, "accel": 0.0}}, "trajectory.accel"),
        ({"trajectory": {"kind": "line", "v0": 40.0, "accel": 1.0}}, "trajectory.accel"),  # 60 m/s at 20 s
    ]
    for data, field in cases:
        with pytest.raises(ScenarioError) as err:
            simulate(Scenario.model_validate(data))
        assert err.value.field == field, (data, err.value)


def test_field_of_a_field_validator_is_not_repeated():
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"trajectory": {"kind": "circle", "omega": 0.0}})
    assert describe_error(err.value).startswith("trajectory.circle.omega: must be nonzero")


def test_a_scenario_file_with_a_huge_omega_gives_one_line_naming_the_field():
    from wmr_core.io import ScenarioFileError, scenario_from_json

    with pytest.raises(ScenarioFileError) as err:
        scenario_from_json('{"trajectory": {"kind": "circle", "radius": 2, "omega": 1e200}}')
    text = str(err.value)
    assert "\n" not in text and "trajectory.circle.omega" in text and "100" in text
    with pytest.raises(ScenarioFileError) as err:
        scenario_from_json('{"trajectory": {"kind": "circle", "omega": 0}}')
    assert "omega: must be nonzero" in str(err.value) and "omega: Value error" not in str(err.value)


# ---- controllers and plants: one model per kind, older files still load -------------------------
def test_a_controller_without_kind_is_the_tracking_controller():
    from wmr_core import TrackingController

    assert Scenario(controller={"lam": 3.0}).controller == TrackingController(lam=3.0)
    assert Scenario().controller == TrackingController()


def test_an_old_open_loop_dump_loads_and_saves_in_the_new_shape():
    """Before the kinds, every controller was dumped with every gain; the open-loop route never
    read k_s or ε (docs/physics.md §9), so they are dropped, after their old range check."""
    from wmr_core import OpenLoopController

    old = {"kind": "open_loop", "lam": 3.0, "k_s": 30.0, "eps": 0.001, "rate_hz": 500.0, "model": "exact"}
    scenario = Scenario.model_validate({"controller": old})
    assert scenario.controller == OpenLoopController(lam=3.0, rate_hz=500.0, model="exact")
    assert set(scenario.model_dump()["controller"]) == {"kind", "lam", "rate_hz", "model"}
    with pytest.raises(ValidationError) as err:  # a bad legacy value is still an error naming it
        Scenario.model_validate({"controller": {**old, "k_s": 1e300}})
    assert describe_error(err.value).startswith("controller.open_loop.k_s:")
    with pytest.raises(ValidationError, match="extra"):  # anything else stays unknown
        Scenario.model_validate({"controller": {**old, "gain": 1.0}})


def test_the_old_plant_model_key_is_the_rigid_plant():
    from wmr_core import RigidPlant

    for model in ("paper", "exact"):
        scenario = Scenario.model_validate({"plant_model": model})
        assert scenario.plant == RigidPlant(model=model) and scenario.plant_model == model
        assert "plant_model" not in scenario.model_dump()
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"plant_model": "other"})
    assert describe_error(err.value).startswith("plant.rigid.model:")  # the union's tag names the kind
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"plant_model": "paper", "plant": {"kind": "rigid"}})
    assert describe_error(err.value).startswith("plant_model:")


def test_controller_fields_declare_the_model_ranges_and_the_gui_ranges():
    """The validation range is the truth; the GUI's slider may span less (λ to 10 of 50)."""
    from wmr_core import OpenLoopController, TrackingController
    from wmr_core.fields import field_specs

    specs = field_specs(TrackingController)
    expected = {  # name: (label, unit, model range, GUI range, step)
        "lam": ("λ", "1/s", (0.0, 50.0), (0.1, 10.0), 0.1),
        "k_s": ("k_s", "1/s", (0.0, 1000.0), (0.0, 100.0), 1.0),
        "eps": ("ε", "m/s", (0.0, 10.0), (0.0, 1.0), 1e-4),
        "rate_hz": ("Control rate", "Hz", (10.0, 10000.0), (50.0, 2000.0), 50.0),
    }
    for name, (label, unit, bounds, gui, step) in expected.items():
        spec = specs[name]
        assert (spec.label, spec.unit, (spec.minimum, spec.maximum), (spec.gui_min, spec.gui_max), spec.step) == (
            label,
            unit,
            bounds,
            gui,
            step,
        ), name
        assert spec.hint
    assert set(field_specs(OpenLoopController)) == {"lam", "rate_hz"}  # only what the route uses
    with pytest.raises(ValidationError):
        TrackingController(lam=0.0)  # λ > 0 is exclusive
    TrackingController(lam=50.0, k_s=1000.0, eps=10.0, rate_hz=10.0)
