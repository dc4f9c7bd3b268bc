"""Fuzzing the scenario schema and simulate(): every input ends in a result or a clear message.

Random and extreme values (NaN, infinities, huge and tiny numbers, wrong types), waypoint lists
that are empty, duplicated or enormous. Whatever comes in, ``Scenario.model_validate`` either
accepts it or raises a ``ValueError`` with a message, and ``simulate`` either returns a result
(possibly ended early, with a reason) or raises a ``ValueError`` naming what cannot be run. It
never hangs: the sample and step budgets bound every run.
"""

from __future__ import annotations

import math
import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr_core import Scenario, simulate
from wmr_core.scenario import MAX_SAMPLES

EXTREME_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 1e-9, 1e9, float("nan"), float("inf")]),
    st.floats(-10, 10),
)
ANY_VALUE = st.one_of(EXTREME_FLOATS, st.integers(-10**12, 10**12), st.text(max_size=4), st.none(), st.booleans())
POINT = st.tuples(EXTREME_FLOATS, EXTREME_FLOATS)
SAFE_POINT = st.tuples(st.floats(-20, 20), st.floats(-20, 20))

WAYPOINTS = st.one_of(
    st.just([]),
    st.lists(SAFE_POINT, min_size=1, max_size=8),
    st.lists(POINT, max_size=6),
    SAFE_POINT.map(lambda p: [p, p, p]),  # duplicates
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
        optional={"times": st.none() | st.lists(EXTREME_FLOATS, max_size=8), "speed": st.none() | EXTREME_FLOATS},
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
            st.sampled_from(["m1", "J1", "m_f", "m_r", "m_l", "I_f", "I_r", "I_l", "J_f1", "r_f", "r_w", "l_f", "l_r", "d"]),
            st.one_of(EXTREME_FLOATS, st.floats(0.01, 100.0)),
            max_size=4,
        ),
        "junk": ANY_VALUE,
    },
)

#: A generous wall-time bound for one validation + run: the budgets keep every run far below it.
MAX_SECONDS = 20.0


def check(data: dict) -> None:
    started = time.perf_counter()
    try:
        scenario = Scenario.model_validate(data)
    except ValueError as exc:  # pydantic's ValidationError is a ValueError
        assert str(exc)
        return
    assert (scenario.n_control_steps + 1) <= MAX_SAMPLES
    try:
        result = simulate(scenario)
    except ValueError as exc:  # the reference or the model cannot be run: a message, not a crash
        assert str(exc)
    else:
        assert result.t.size >= 1 and np.isfinite(result.state).all()
        assert (result.reason is None) == (result.status == "completed")
        summary = result.summary()
        assert set(summary) >= {"final_error", "peak_error", "peak_tau_f", "peak_tau_alpha"}
    assert time.perf_counter() - started < MAX_SECONDS


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(SCENARIO)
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
