"""Vehicle parameters and the derived constants of docs/physics.md §0 (and their validation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from wmr_core.params import PaperModelError, VehicleParams
from wmr_core.reduced import RC

# docs/physics.md §0 table (printed to 6-7 significant figures)
DERIVED = {
    "m": 56.0,
    "l_a": 0.7,
    "J": 6.611667,
    "J_prime": 6.371667,
    "k": -0.4,
    "c1": 6.496667,
    "c2": 23.8,
    "c3": 0.42,
    "c4": 2.5,
    "c5": 0.968095,
    "c6": 0.02,
    "m_e": 58.0,
    "J_P": 11.411667,
    "J_e": 11.536667,
}

POSITIVE = ["m1", "m_f", "m_r", "m_l", "J_f1", "r_f", "r_w", "l_f", "l_r", "d"]
NON_NEGATIVE = ["J1", "I_f", "I_r", "I_l", "J_r1", "J_l1"]


@pytest.mark.parametrize("name,value", DERIVED.items())
def test_derived_constants_of_spec_section_0(name: str, value: float) -> None:
    # printed values have 6 decimals: 5e-7 absolute is the printing resolution
    assert getattr(VehicleParams(), name) == pytest.approx(value, abs=5e-7)


def test_derived_constants_exact_identities() -> None:
    v = VehicleParams()
    assert pytest.approx(50.0 * (1.0 + 0.36) / 12.0, rel=1e-15) == v.J1
    assert v.J_prime == pytest.approx(v.J - 2 * v.l_r * (2 * v.m_r * v.l_r - v.m_f * v.l_f), rel=1e-14)  # paper's print
    assert pytest.approx(v.J_prime + v.m * v.l_r**2, rel=1e-14) == v.J_P
    assert v.c4 + v.r_f / v.l_a * v.c2 == pytest.approx(v.r_f * v.m + v.I_f / v.r_f + 2 * v.I * v.r_f / v.r_w**2)
    assert v.rear_asymmetry == 0.0
    assert v.rear_wheels_equal


def test_reduced_constants_vector() -> None:
    """Layout is owned by wmr_core.reduced.RC; only check what every layout must satisfy."""
    for v in (VehicleParams(), VehicleParams(m_r=2.0, m_l=3.0)):
        c = v.reduced_constants()
        assert c.dtype == np.float64 and c.shape == (len(RC),) and np.isfinite(c).all()
    assert not np.array_equal(VehicleParams().reduced_constants(), VehicleParams(m_l=3.0).reduced_constants())


def _bounds(field: str) -> tuple[float, float]:
    """The (lo, hi) a field's schema declares."""
    schema = VehicleParams.model_json_schema()["properties"][field]
    return schema["minimum"], schema["maximum"]


@pytest.mark.parametrize("field", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, 5e-324])
def test_non_positive_rejected(field: str, value: float) -> None:
    lo, _ = _bounds(field)
    assert lo > 0.0
    with pytest.raises(ValidationError) as err:
        VehicleParams(**{field: value})
    (entry,) = err.value.errors()
    assert entry["loc"] == (field,) and entry["type"] == "greater_than_equal" and entry["ctx"]["ge"] == lo


@pytest.mark.parametrize("field", POSITIVE + NON_NEGATIVE)
@pytest.mark.parametrize("value", [1e5, 1e300])
def test_huge_rejected(field: str, value: float) -> None:
    _, hi = _bounds(field)
    with pytest.raises(ValidationError) as err:
        VehicleParams(**{field: value})
    (entry,) = err.value.errors()
    assert entry["loc"] == (field,) and entry["type"] == "less_than_equal" and entry["ctx"]["le"] == hi


@pytest.mark.parametrize("end", [0, 1])
def test_every_vehicle_within_the_bounds_has_finite_normal_constants(end: int) -> None:
    """At the corners of the schema (all fields at one end) the derived constants neither overflow
    nor underflow: no warning, every constant finite and non-zero where it divides (1/r_w, 1/l_a)."""
    import warnings

    fields = {name: _bounds(name)[end] for name in POSITIVE + NON_NEGATIVE}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = VehicleParams(**fields)
        c = v.reduced_constants()
        assert np.isfinite(c).all()
        assert all(math.isfinite(getattr(v, name)) for name in DERIVED)


def test_errors_are_scenario_errors_naming_the_field() -> None:
    from wmr_core import ScenarioError

    with pytest.raises(ScenarioError) as err:
        VehicleParams(m_l=3.0).require_paper_model()
    assert err.value.field == "vehicle.m_l" and "m_r == m_l" in err.value.reason
    with pytest.raises(ScenarioError) as err:
        VehicleParams(I_l=0.02).require_paper_model()
    assert err.value.field == "vehicle.I_l"
    with pytest.raises(ScenarioError) as err:
        VehicleParams().with_payload(math.nan)
    assert err.value.field == "payload"
    assert issubclass(PaperModelError, ScenarioError) and PaperModelError("why").field == "vehicle"


@pytest.mark.parametrize("field", NON_NEGATIVE)
def test_negative_inertia_rejected(field: str) -> None:
    with pytest.raises(ValidationError) as err:
        VehicleParams(**{field: -1e-3})
    msg = str(err.value)
    assert field in msg and "greater than or equal to 0" in msg


@pytest.mark.parametrize("field", NON_NEGATIVE)
def test_zero_inertia_allowed(field: str) -> None:
    assert getattr(VehicleParams(**{field: 0.0}), field) == 0.0


@pytest.mark.parametrize("field", POSITIVE + NON_NEGATIVE)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(field: str, value: float) -> None:
    with pytest.raises(ValidationError) as err:
        VehicleParams(**{field: value})
    msg = str(err.value)
    assert field in msg and "finite" in msg


def test_unknown_field_rejected() -> None:
    with pytest.raises(ValidationError, match="mass"):
        VehicleParams(mass=3.0)  # type: ignore[call-arg]


def test_paper_model_requires_equal_rear_wheels() -> None:
    VehicleParams().require_paper_model()  # no error
    with pytest.raises(PaperModelError, match="m_r") as err:
        VehicleParams(m_r=2.0, m_l=3.0).require_paper_model()
    assert "m_l" in str(err.value)
    assert isinstance(err.value, ValueError)
    with pytest.raises(PaperModelError, match="I_r"):
        VehicleParams(I_l=0.02).require_paper_model()


def test_unequal_rear_wheels_general_forms() -> None:
    v = VehicleParams(m_r=2.0, m_l=3.0, I_r=0.01, I_l=0.03)
    assert v.k == pytest.approx(0.8 - 5.0 * 0.3)
    assert v.m_e == pytest.approx(v.m + 0.04 / 0.01)
    assert v.J_e == pytest.approx(v.J + 2 * v.l_r * v.k + v.m * v.l_r**2 + 0.04 * v.d**2 / v.r_w**2)
    assert v.rear_asymmetry == pytest.approx(-1.0 - 0.02 / 0.01)


def test_with_payload() -> None:
    v = VehicleParams()
    p = v.with_payload(10.0)
    assert p.m1 == 60.0
    assert pytest.approx(v.J1 * 1.2, rel=1e-15) == p.J1
    assert p.m == 66.0
    assert p.model_dump(exclude={"m1", "J1"}) == v.model_dump(exclude={"m1", "J1"})
    assert v.m1 == 50.0  # the original is untouched
    assert v.with_payload(0.0) == v
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="payload"):
            v.with_payload(bad)


def test_frozen() -> None:
    v = VehicleParams()
    with pytest.raises(ValidationError, match="frozen"):
        v.m1 = 10.0  # type: ignore[misc]
    assert hash(v) == hash(VehicleParams())


# ---- contact parameters (docs/physics.md §10) ---------------------------------------------------
CONTACT = {"h": (0.0, 10.0), "mu": (1e-3, 5.0), "mu_front": (1e-3, 5.0), "mu_rear": (1e-3, 5.0), "g": (0.1, 100.0)}


def test_contact_defaults_and_per_wheel_friction() -> None:
    v = VehicleParams()
    assert (v.h, v.mu, v.g) == (0.3, 0.7, 9.81) and v.mu_front is None and v.mu_rear is None
    assert v.wheel_mu == (0.7, 0.7, 0.7)
    assert VehicleParams(mu=0.5).wheel_mu == (0.5, 0.5, 0.5)
    assert VehicleParams(mu=0.5, mu_front=0.9).wheel_mu == (0.9, 0.5, 0.5)
    assert VehicleParams(mu_rear=0.2).wheel_mu == (0.7, 0.2, 0.2)


def test_contact_parameters_leave_the_motion_alone() -> None:
    v = VehicleParams(h=2.0, mu=0.1, mu_front=0.2, mu_rear=3.0, g=1.6)
    assert np.array_equal(v.reduced_constants(), VehicleParams().reduced_constants())
    assert all(getattr(v, name) == getattr(VehicleParams(), name) for name in DERIVED)


@pytest.mark.parametrize("field", CONTACT)
def test_contact_parameters_are_declared_for_forms(field: str) -> None:
    from wmr_core.fields import field_specs

    spec = field_specs(VehicleParams)[field]
    assert (spec.minimum, spec.maximum) == CONTACT[field] and spec.label
    assert spec.minimum <= spec.gui_min < spec.gui_max <= spec.maximum
    assert spec.unit == {"h": "m", "g": "m/s²"}.get(field, "")


@pytest.mark.parametrize("field", CONTACT)
def test_contact_parameters_out_of_range_name_the_field_and_the_bound(field: str) -> None:
    from wmr_core.errors import describe_error

    lo, hi = CONTACT[field]
    for value in (lo - 1.0, hi * 2.0, math.nan, math.inf):
        with pytest.raises(ValidationError) as err:
            VehicleParams(**{field: value})
        line = describe_error(err.value)
        assert line.startswith(f"{field}: ") and "\n" not in line
        if math.isfinite(value):
            assert f"{lo:g}" in line or f"{hi:g}" in line
