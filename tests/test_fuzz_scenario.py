"""Fuzzing the scenario schema and simulate(): every input ends in a result or a clear message.

Random and extreme values (NaN, infinities, huge and tiny numbers, wrong types), waypoint lists
that are empty, duplicated or enormous. Whatever comes in, ``Scenario.model_validate`` either
accepts it or raises a *clear* error, and ``simulate`` either returns a result (possibly ended
early, with a reason) or raises a clear error. Clear means exactly one of:

* pydantic's own field check (a ``ValidationError`` entry of a built-in type such as
  ``less_than_equal``), located at a field;
* a :class:`wmr_core.ScenarioError` raised by a validator (pydantic keeps it in the entry's
  ``ctx["error"]``) or by ``simulate``, naming a field.

Any other exception (``OverflowError``, ``ZeroDivisionError``, a numpy or scipy ``ValueError``
that a validator let through) fails, and so does any warning: numpy ``RuntimeWarning``\\s are
turned into errors here. No run hangs: the sample and step budgets bound every run.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from wmr_core import Scenario, ScenarioError, simulate
from wmr_core.errors import describe_error, error_fields
from wmr_core.fields import field_specs
from wmr_core.scenario import MAX_SAMPLES
from wmr_core.trajectories import TRAJECTORIES

EXTREME_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, -1e-300, 1e300, -1e300, 1e-9, 1e9, 1e200, float("nan"), float("inf")]),
    st.floats(-10, 10),
)
ANY_VALUE = st.one_of(EXTREME_FLOATS, st.integers(-(10**12), 10**12), st.text(max_size=4), st.none(), st.booleans())
POINT = st.tuples(EXTREME_FLOATS, EXTREME_FLOATS)
SAFE_POINT = st.tuples(st.floats(-20, 20), st.floats(-20, 20))

WAYPOINTS = st.one_of(
    st.just([]),
    st.lists(SAFE_POINT, min_size=1, max_size=8),
    st.lists(POINT, max_size=6),
    st.lists(st.tuples(st.sampled_from([1e300, -1e300, 1e9, 1e-300]), st.floats(-1e300, 1e300)), max_size=5),  # huge
    SAFE_POINT.map(lambda p: [p, p, p]),  # duplicates
    SAFE_POINT.map(lambda p: [p, (p[0] + 1e-300, p[1]), (p[0] + 1.0, p[1])]),  # all but duplicates
    st.integers(201, 2000).map(lambda n: [(float(i), math.sin(i)) for i in range(n)]),  # enormous
)

TRAJECTORY = st.one_of(
    st.fixed_dictionaries({"kind": st.just("circle")}, optional={"radius": EXTREME_FLOATS, "omega": EXTREME_FLOATS}),
    st.fixed_dictionaries(
        {"kind": st.just("line")},
        optional={"v0": EXTREME_FLOATS, "accel": EXTREME_FLOATS, "heading": EXTREME_FLOATS, "start": POINT},
    ),
    st.fixed_dictionaries(
        {"kind": st.just("spline"), "waypoints": WAYPOINTS},
        optional={
            "times": st.none() | st.lists(EXTREME_FLOATS, max_size=8),
            "speed": st.none() | EXTREME_FLOATS,
            "start_velocity": st.none() | POINT,
            "end_velocity": st.none() | POINT,
        },
    ),
    # every registered kind (a new one too) with extreme values in each of its numeric fields
    st.sampled_from(TRAJECTORIES.classes()).flatmap(
        lambda cls: st.fixed_dictionaries(
            {"kind": st.just(TRAJECTORIES.kind_of(cls))}, optional=dict.fromkeys(field_specs(cls), EXTREME_FLOATS)
        )
    ),
    st.fixed_dictionaries({"kind": ANY_VALUE}),
)

SCENARIO = st.fixed_dictionaries(
    {},
    optional={
        "trajectory": TRAJECTORY,
        "duration": st.one_of(EXTREME_FLOATS, st.floats(0.01, 5.0)),
        "payload": EXTREME_FLOATS,
        "steering_limit": EXTREME_FLOATS,
        "plant_model": st.sampled_from(["paper", "exact", "other", ""]),
        "schema_version": st.one_of(st.sampled_from([0, 1, 2, -1]), ANY_VALUE),
        "controller": st.fixed_dictionaries(
            {},
            optional={
                "lam": EXTREME_FLOATS,
                "k_s": EXTREME_FLOATS,
                "eps": EXTREME_FLOATS,
                "rate_hz": st.one_of(EXTREME_FLOATS, st.sampled_from([10.0, 100.0, 1000.0, 10000.0])),
                "kind": st.sampled_from(["tracking", "open_loop", "pid"]),
                "model": st.sampled_from(["paper", "exact", 3]),
            },
        ),
        "initial": st.fixed_dictionaries(
            {},
            optional={
                "lateral": EXTREME_FLOATS,
                "longitudinal": EXTREME_FLOATS,
                "heading": EXTREME_FLOATS,
                "steering_rate": st.one_of(st.sampled_from(["reference", "consistent", "bogus"]), EXTREME_FLOATS),
            },
        ),
        "vehicle": st.dictionaries(
            st.sampled_from(
                [
                    "m1",
                    "J1",
                    "m_f",
                    "m_r",
                    "m_l",
                    "I_f",
                    "I_r",
                    "I_l",
                    "J_f1",
                    "J_r1",
                    "J_l1",
                    "r_f",
                    "r_w",
                    "l_f",
                    "l_r",
                    "d",
                ]
            ),
            st.one_of(EXTREME_FLOATS, st.floats(0.001, 100.0)),
            max_size=4,
        ),
        "junk": ANY_VALUE,
    },
)

#: A generous wall-time bound for one validation + run: the budgets keep every run far below it.
MAX_SECONDS = 20.0

#: Error types a validator of this library produces; every other type is one of pydantic's own checks.
NOT_PYDANTIC_OWN = {"value_error", "assertion_error"}


def assert_clear(exc: BaseException) -> None:
    """``exc`` is pydantic's own check or a :class:`ScenarioError`, and every error names a field."""
    if isinstance(exc, ValidationError):
        for err in exc.errors():
            inner = (err.get("ctx") or {}).get("error")
            if err["type"] in NOT_PYDANTIC_OWN:
                assert isinstance(inner, ScenarioError), f"a validator raised {type(inner).__name__}: {inner!r}"
    elif not isinstance(exc, ScenarioError):
        raise AssertionError(f"not a clear message but {type(exc).__name__}: {exc}") from exc
    pairs = error_fields(exc)
    assert pairs and all(field and message for field, message in pairs), pairs
    line = describe_error(exc)
    assert line and "\n" not in line


def check(data: dict) -> None:
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning is a bug here, not noise
        try:
            scenario = Scenario.model_validate(data)
        except Exception as exc:  # noqa: BLE001 - judged by assert_clear
            assert_clear(exc)
            return
        assert (scenario.n_control_steps + 1) <= MAX_SAMPLES
        try:
            result = simulate(scenario)
        except Exception as exc:  # noqa: BLE001 - the reference or the model cannot be run
            assert_clear(exc)
        else:
            assert result.t.size >= 1 and np.isfinite(result.state).all()
            assert (result.reason is None) == (result.status == "completed")
            summary = result.summary()
            assert set(summary.as_dict()) >= {"final_error", "peak_error", "peak_tau_f", "peak_tau_alpha"}
    assert time.perf_counter() - started < MAX_SECONDS


# Each case below once escaped validation (overflow, underflow, a division by zero or a warning).
REGRESSIONS = [
    {"trajectory": {"kind": "circle", "radius": 2, "omega": 1e200}},  # OverflowError from w**n
    {"trajectory": {"kind": "circle", "radius": 1e300, "omega": 1.0}},  # speed R|ω| overflows
    {"trajectory": {"kind": "circle", "radius": 2.0, "omega": 5e-324}},  # lap time 2π/|ω| = inf
    {"trajectory": {"kind": "line", "v0": 1e300}},  # positions overflow
    {"trajectory": {"kind": "line", "accel": 1e300}, "duration": 5.0},
    {"trajectory": {"kind": "line", "heading": 1e300}},
    {"trajectory": {"kind": "line", "start": [1e300, -1e300]}},
    {"trajectory": {"kind": "spline", "waypoints": [[0, 0], [1e300, 1e300], [-1e300, 0]]}},  # huge waypoints
    {"trajectory": {"kind": "spline", "waypoints": [[0, 0], [1e-300, 0], [1, 0]]}},  # coincident knots
    {"trajectory": {"kind": "spline", "waypoints": [[0, 0], [1, 0], [2, 0]], "speed": 1e-300}},  # knots at inf
    {"trajectory": {"kind": "spline", "waypoints": [[0, 0], [1, 0], [2, 0]], "times": [0, 1e-300, 1]}},
    {"trajectory": {"kind": "spline", "start_velocity": [1e300, 0]}},
    {"vehicle": {"r_w": 1e-300}},  # 1/r_w² divides by zero
    {"vehicle": {"r_f": 1e-300, "l_f": 1e-300, "l_r": 1e-300}},
    {"vehicle": {"m1": 1e300, "J1": 1e300}},
    {"vehicle": {"J_f1": 5e-324}},
    {"payload": 1000.0, "vehicle": {"m1": 1e-300}},
    {"initial": {"steering_rate": 1e300}},
    {"initial": {"steering_rate": float("nan")}},
    {
        "controller": {"kind": "open_loop"},
        "trajectory": {"kind": "line", "v0": 50.0},
        "duration": 600.0,
        "vehicle": {"l_r": 0.001},
    },  # the heading integration would take hours
    {"controller": {"kind": "open_loop"}, "trajectory": {"kind": "line"}, "duration": 600.0},  # 0/0 in DOP853
]


@pytest.mark.parametrize("data", REGRESSIONS)
def test_extreme_values_end_in_a_result_or_a_clear_message(data):
    check(data)


def test_huge_omega_names_the_field_and_the_allowed_range():
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"trajectory": {"kind": "circle", "radius": 2, "omega": 1e200}})
    assert_clear(err.value)
    line = describe_error(err.value)
    assert "omega" in line and "100" in line


@pytest.mark.parametrize(
    "trajectory, field",
    [
        ({"kind": "circle", "radius": 2000.0, "omega": 1.0}, "omega"),  # 2 km/s
        ({"kind": "circle", "radius": 2.0, "omega": 1e-6}, "omega"),  # 2 µm/s: never gets going
    ],
)
def test_circle_speed_out_of_range_names_omega(trajectory, field):
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"trajectory": trajectory})
    assert_clear(err.value)
    ((where, reason),) = error_fields(err.value)
    assert where.endswith(field) and "m/s" in reason and "rad/s" in reason


def test_line_too_fast_by_the_end_of_the_run_names_accel():
    scenario = Scenario.model_validate({"trajectory": {"kind": "line", "v0": 1.0, "accel": 10.0}, "duration": 60.0})
    with pytest.raises(ScenarioError) as err:
        simulate(scenario)
    assert err.value.field == "trajectory.accel" and "m/s" in err.value.reason


def test_steering_rate_error_is_a_scenario_error_naming_the_field():
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate({"initial": {"steering_rate": 1e300}})
    assert_clear(err.value)
    ((where, reason),) = error_fields(err.value)
    assert where == "initial.steering_rate" and "100" in reason


def test_an_arbitrary_exception_is_not_clear():
    """The judge itself: a numpy/Python error is not a message, even wrapped by pydantic."""
    with pytest.raises(AssertionError):
        assert_clear(OverflowError(34, "Numerical result out of range"))
    from pydantic import BaseModel, field_validator

    class Wrapped(BaseModel):
        x: float

        @field_validator("x")
        @classmethod
        def _boom(cls, value: float) -> float:
            return float(np.linalg.solve(np.zeros((2, 2)), np.ones(2))[0]) if value else value

    with pytest.raises(Exception) as err:
        Wrapped(x=1.0)
    with pytest.raises(AssertionError):
        assert_clear(err.value)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(SCENARIO)
@example({"trajectory": {"kind": "circle", "radius": 2, "omega": 1e200}})
def test_any_scenario_ends_in_a_result_or_a_clear_message(data):
    check(data)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.5, 50.0),  # λ
    st.floats(0.0, 200.0),  # k_s
    st.floats(0.0, 1.0),  # ε
    st.floats(-3.0, 3.0),  # lateral offset
    st.floats(-1.2, 1.2),  # heading error
    st.sampled_from(["line", "circle", "spline"]),
)
def test_valid_but_aggressive_runs_end_cleanly(lam, k_s, eps, lateral, heading, kind):
    """Within the schema, any gains and offsets give a finite record and a reason if it ended early."""
    check(
        {
            "trajectory": {"kind": kind},
            "duration": 5.0,
            "controller": {"lam": lam, "k_s": k_s, "eps": eps},
            "initial": {"lateral": lateral, "heading": heading},
        }
    )
