"""Wheel loads, friction demand and tipping (docs/physics.md §10).

The expected numbers are computed here independently of the balance in ``wmr_core.contact``: static
loads from each body's weight and position, the load transfer of a steady turn from the instantaneous
centre of rotation and the roll-moment balance, and the prototype's friction figures (without load
transfer) quoted in docs/physics.md §10.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from wmr_core import Scenario, VehicleParams, simulate
from wmr_core.contact import (
    WHEELS,
    ContactReport,
    contact_constants,
    contact_from_reduced,
    contact_report,
    contact_samples,
    friction_demand,
    mass_centre_acceleration,
    multipliers_from_state,
    static_loads,
    tangential_forces,
    wheel_loads,
)
from wmr_core.dynamics import multipliers
from wmr_core.kinematics import q_ddot_from_nu, q_dot_from_nu

G = 9.81
HEAVY_FRONT = VehicleParams(m_f=15.0, m_r=3.0, m_l=3.0, h=0.5)  # k = +4.2 kg m (docs/physics.md §3)
UNEQUAL = VehicleParams(m_r=2.0, m_l=3.5, I_l=0.02, h=0.4, mu=0.9, mu_rear=0.5)
VEHICLES = [VehicleParams(), HEAVY_FRONT, UNEQUAL]


def _random_motion(vehicle: VehicleParams, n: int = 200, seed: int = 3):
    """Random admissible states: q, q_dot = S nu, q_ddot = S nu_dot + S_dot nu (docs/physics.md §1, §4)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3.0, 3.0, (n, 7))
    q[:, 3] = rng.uniform(-1.2, 1.2, n)
    nu = np.column_stack((rng.uniform(-3.0, 3.0, n), rng.uniform(-2.0, 2.0, n)))
    nu_dot = np.column_stack((rng.uniform(-5.0, 5.0, n), rng.uniform(-20.0, 20.0, n)))
    return q, q_dot_from_nu(vehicle, q, nu), q_ddot_from_nu(vehicle, q, nu, nu_dot), nu, nu_dot


def _at_rest(vehicle: VehicleParams) -> np.ndarray:
    q = np.array([0.4, -1.0, 0.7, 0.2, 0.0, 0.0, 0.0])
    return wheel_loads(vehicle, q, np.zeros(7), np.zeros(7))


# ---- loads ------------------------------------------------------------------------------------
def test_static_loads_of_the_default_vehicle_by_hand() -> None:
    """Each body's weight at its own place; moments about the rear axle and about the body axis."""
    v = VehicleParams()
    # (mass, position along e_t from c, position along e_n) of frame, front wheel, right and left rear wheel
    bodies = [(v.m1, 0.0, 0.0), (v.m_f, v.l_f, 0.0), (v.m_r, -v.l_r, -v.d), (v.m_l, -v.l_r, v.d)]
    weight = sum(mass for mass, _, _ in bodies) * G
    front = sum(mass * G * (x + v.l_r) for mass, x, _ in bodies) / v.l_a  # moments about the rear axle
    assert front == pytest.approx(229.8, abs=0.05) and weight - front == pytest.approx(319.5, abs=0.05)
    N = _at_rest(v)
    assert pytest.approx([front, (weight - front) / 2, (weight - front) / 2], rel=1e-12) == N
    assert static_loads(v) == pytest.approx(N, rel=1e-12)


def test_unequal_rear_wheels_at_rest_by_hand() -> None:
    """Roll moments about the body axis: ``d (N_l − N_r) = g d (m_l − m_r)``; pitch as above."""
    v = UNEQUAL
    N = _at_rest(v)
    assert N[2] - N[1] == pytest.approx(G * (v.m_l - v.m_r), rel=1e-12)
    front = G * (v.m_f * v.l_a + v.m1 * v.l_r) / v.l_a  # rear wheels sit on the axle
    assert N[0] == pytest.approx(front, rel=1e-12)


@pytest.mark.parametrize("vehicle", VEHICLES, ids=["default", "heavy_front", "unequal"])
def test_loads_sum_to_the_weight_at_any_state(vehicle: VehicleParams) -> None:
    q, q_dot, q_ddot, _, _ = _random_motion(vehicle)
    N = wheel_loads(vehicle, q, q_dot, q_ddot)
    assert N.shape == (3, q.shape[0])
    assert N.sum(axis=0) == pytest.approx(np.full(q.shape[0], vehicle.m * G), rel=1e-12)
    assert np.ptp(N, axis=1).min() > 1.0  # the accelerations really moved load around


@pytest.mark.parametrize("vehicle", VEHICLES, ids=["default", "heavy_front", "unequal"])
def test_contact_forces_add_up_to_m_a_of_the_mass_centre(vehicle: VehicleParams) -> None:
    """Signs of docs/physics.md §2 with the exact multipliers: the ground forces accelerate G = c + (k/m) e_t + …"""
    q, q_dot, q_ddot, _, _ = _random_motion(vehicle)
    lam = multipliers(vehicle, q, q_dot, q_ddot, "exact")
    F = tangential_forces(lam, wheel_loads(vehicle, q, q_dot, q_ddot))
    alpha = q[:, 3]
    # body components: front (along e_w, across e_wn), rear (along e_t, across e_n)
    total_t = F[0, 0] * np.cos(alpha) - F[0, 1] * np.sin(alpha) + F[1, 0] + F[2, 0]
    total_n = F[0, 0] * np.sin(alpha) + F[0, 1] * np.cos(alpha) + F[1, 1] + F[2, 1]
    a_t, a_n = mass_centre_acceleration(vehicle, q, q_dot, q_ddot)
    scale = vehicle.m * np.abs(np.hypot(a_t, a_n)).max()
    assert np.abs(total_t - vehicle.m * a_t).max() < 1e-12 * scale
    assert np.abs(total_n - vehicle.m * a_n).max() < 1e-12 * scale
    # the rear lateral force is split in proportion to the loads
    N = wheel_loads(vehicle, q, q_dot, q_ddot)
    both = (N[1] > 0) & (N[2] > 0)
    assert both.sum() > 50
    assert F[1, 1][both] / F[2, 1][both] == pytest.approx(N[1][both] / N[2][both], rel=1e-10)


def test_the_split_by_load_gives_the_smallest_worst_rear_demand() -> None:
    """docs/physics.md §10: on the default circle in steady state the split by load asks 0.294 of both rear
    wheels; 50/50 would ask 0.512 of the inner (right) one and 0.207 of the outer one."""
    r = simulate(Scenario())
    v = r.scenario.plant_vehicle()
    steady = r.t > 10.0
    N = wheel_loads(v, r.q, r.q_dot, r.q_ddot)[:, steady]
    lam = multipliers(v, r.q, r.q_dot, r.q_ddot, "exact")[steady]
    lateral = -lam[:, 4]

    def demands(share):
        inner = np.hypot(lam[:, 2], share * lateral) / (v.mu * N[1])
        outer = np.hypot(lam[:, 3], (1.0 - share) * lateral) / (v.mu * N[2])
        return inner.mean(), outer.mean()

    by_load = demands(N[1] / (N[1] + N[2]))
    assert by_load == pytest.approx((0.294, 0.294), abs=5e-4)
    assert demands(0.5) == pytest.approx((0.512, 0.207), abs=5e-4)
    assert contact_samples(r, np.flatnonzero(steady)).demand[1].mean() == pytest.approx(by_load[0], rel=1e-9)
    for share in np.linspace(0.0, 1.0, 41):  # no other split does better for the worse rear wheel
        assert max(demands(share)) >= max(by_load) - 1e-9


def test_steady_turn_load_transfer_from_the_roll_moment_balance() -> None:
    """A steady turn by hand: G circles the instantaneous centre, ``ΔN = m a_lat h/(2d)`` per rear wheel.

    The centre of rotation is on the rear-axle line at ``l_a/tanα`` to the left of its midpoint; G,
    ``k/m`` ahead of c, accelerates towards it with ``θ̇² (ICR − G)``, whose lateral part is ``θ̇² l_a/tanα``.
    """
    v = VehicleParams()
    alpha, u = -0.34, 1.9
    q = np.array([0.0, 0.0, 1.2, alpha, 0.0, 0.0, 0.0])
    nu = np.array([u, 0.0])
    N = wheel_loads(v, q, q_dot_from_nu(v, q, nu), q_ddot_from_nu(v, q, nu, np.zeros(2)))
    theta_dot = u * math.tan(alpha) / v.l_a
    a_lat = theta_dot**2 * v.l_a / math.tan(alpha)  # < 0: towards the right, the centre
    a_long = -(theta_dot**2) * (v.l_r + v.k / v.m)  # G is l_r + k/m ahead of the axle
    transfer = v.m * abs(a_lat) * v.h / (2 * v.d)
    rest = static_loads(v)
    assert N[2] - rest[2] == pytest.approx(transfer - (N[0] - rest[0]) / 2, rel=1e-12)  # outer (left) gains
    assert N[1] - rest[1] == pytest.approx(-transfer - (N[0] - rest[0]) / 2, rel=1e-12)
    assert N[0] - rest[0] == pytest.approx(-v.m * a_long * v.h / v.l_a, rel=1e-12)  # pitch: the front gains


def test_steady_circle_of_the_lab_by_hand() -> None:
    """The default run settles on the circle of docs/physics.md §5b: ``N_l − N_r = m ω² √(R² − l_r²) h/d``."""
    radius, omega = 2.0, 1.0
    result = simulate(Scenario(trajectory={"kind": "circle", "radius": radius, "omega": omega}))
    v = result.scenario.vehicle
    steady = result.t > 10.0
    s = contact_samples(result, np.flatnonzero(steady))
    hand = v.m * omega**2 * math.sqrt(radius**2 - v.l_r**2) * v.h / v.d
    assert s.loads[2] - s.loads[1] == pytest.approx(np.full(steady.sum(), hand), rel=1e-5)


# ---- friction demand --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("vehicle", "model"),
    [
        (VehicleParams(), "paper"),
        (VehicleParams(), "exact"),
        (HEAVY_FRONT, "paper"),
        (HEAVY_FRONT, "exact"),
        (UNEQUAL, "exact"),
    ],
    ids=["default-paper", "default-exact", "heavy_front-paper", "heavy_front-exact", "unequal-exact"],
)
def test_compiled_multipliers_equal_the_closed_forms(vehicle: VehicleParams, model: str) -> None:
    """multipliers_from_state (the charts' multipliers, from the reduced state) against
    dynamics.multipliers of q, q_dot, q_ddot, in both models (docs/physics.md §2, §3)."""
    q, q_dot, q_ddot, nu, nu_dot = _random_motion(vehicle)
    state = np.column_stack((q[:, :4], nu))  # (x, y, θ, α, u, α̇)
    want = multipliers(vehicle, q, q_dot, q_ddot, model)
    got = multipliers_from_state(vehicle, state, nu_dot, model)
    assert got.shape == want.shape == (len(q), 5)
    assert np.abs(got - want).max() < 1e-11 * vehicle.m * 50.0
    assert np.abs(want).max() > vehicle.m  # a real motion, not zeros


def test_a_runs_multipliers_are_the_closed_forms_of_its_plant_model() -> None:
    r = simulate(Scenario.model_validate({"plant": {"kind": "rigid", "model": "paper"}, "duration": 4.0}))
    v = r.scenario.plant_vehicle()
    want = multipliers(v, r.q, r.q_dot, r.q_ddot, "paper")
    assert np.abs(r.multipliers - want).max() < 1e-9 * np.abs(want).max()


@pytest.mark.parametrize("vehicle", VEHICLES, ids=["default", "heavy_front", "unequal"])
def test_compiled_path_equals_the_array_formulas(vehicle: VehicleParams) -> None:
    """The report's compiled formula against dynamics.multipliers("exact") and the array functions."""
    q, q_dot, q_ddot, nu, nu_dot = _random_motion(vehicle)
    N = wheel_loads(vehicle, q, q_dot, q_ddot)
    lam = multipliers(vehicle, q, q_dot, q_ddot, "exact")
    F = np.hypot(*np.moveaxis(tangential_forces(lam, N), 1, 0))
    c = contact_constants(vehicle)
    got = np.array([contact_from_reduced(c, *row) for row in zip(q[:, 3], nu[:, 0], nu[:, 1], *nu_dot.T)]).T
    scale = vehicle.m * 50.0
    assert np.abs(got[:3] - N).max() < 1e-11 * scale
    assert np.abs(got[3:] - F).max() < 1e-11 * scale
    D = friction_demand(vehicle, lam, N)
    mu = np.array(vehicle.wheel_mu)[:, None]
    on = N > 0
    assert D[on] == pytest.approx((F / (mu * N))[on], rel=1e-12)
    assert np.isinf(D[~on]).all()


def test_per_wheel_friction_coefficients() -> None:
    q, q_dot, q_ddot, _, _ = _random_motion(VehicleParams())
    v = VehicleParams(mu=0.8)
    lam = multipliers(v, q, q_dot, q_ddot, "exact")
    N = wheel_loads(v, q, q_dot, q_ddot)
    base = friction_demand(v, lam, N)
    front = friction_demand(v.model_copy(update={"mu_front": 0.4}), lam, N)
    rear = friction_demand(v.model_copy(update={"mu_rear": 1.6}), lam, N)
    on = np.isfinite(base) & (base > 0)
    assert front[0][on[0]] / base[0][on[0]] == pytest.approx(2.0) and np.array_equal(front[1:], base[1:])
    assert rear[1:][on[1:]] / base[1:][on[1:]] == pytest.approx(0.5) and np.array_equal(rear[0], base[0])


# ---- runs -------------------------------------------------------------------------------------
def _brute_force(result) -> list[tuple]:
    """Every sample, through the array functions: (peak, time above 1, first above, min load, lifts at)."""
    v = result.scenario.plant_vehicle()
    N = wheel_loads(v, result.q, result.q_dot, result.q_ddot)
    D = friction_demand(v, multipliers(v, result.q, result.q_dot, result.q_ddot, "exact"), N)
    dt, t = np.diff(result.t), result.t
    out = []
    for w in range(3):
        on = N[w] > 0
        above, lifted = on & (D[w] > 1.0), N[w] < 0
        peak = np.where(on, D[w], -np.inf).max()
        first = float(t[np.argmax(above)]) if above.any() else None
        lifts = float(t[np.argmax(lifted)]) if lifted.any() else None
        out.append((peak, dt[above[:-1]].sum(), first, N[w].min(), lifts, dt[lifted[:-1]].sum()))
    return out


RUNS = {
    "default": Scenario(),
    "lambda_10": Scenario(controller={"lam": 10.0}),
    "unequal_payload": Scenario(vehicle=UNEQUAL, payload=20.0, controller={"lam": 5.0, "model": "exact"}),
    "tipping": Scenario(vehicle=VehicleParams(h=1.5), trajectory={"kind": "circle", "radius": 1.0, "omega": 2.0}),
    "spline_60s": Scenario(trajectory={"kind": "spline"}, duration=60.0, controller={"lam": 5.0}),
}


@pytest.mark.parametrize("name", RUNS)
def test_cheap_report_equals_every_sample(name: str) -> None:
    result = simulate(RUNS[name])
    report = contact_report(result)
    assert report.samples == result.t.size and report.evaluated < 0.15 * report.samples
    for wheel, (peak, above, first, min_load, lifts, lifted) in zip(report.wheels, _brute_force(result)):
        if math.isfinite(peak):
            assert wheel.peak_demand == pytest.approx(peak, rel=1e-12)
        assert wheel.time_above == pytest.approx(above, abs=1e-12)
        assert wheel.first_above == (None if first is None else pytest.approx(first, abs=1e-12))
        assert wheel.min_load == pytest.approx(min_load, rel=1e-12)
        assert wheel.lifts_at == (None if lifts is None else pytest.approx(lifts, abs=1e-12))
        assert wheel.time_lifted == pytest.approx(lifted, abs=1e-12)


#: docs/physics.md §10 "Numbers on the default circle", as printed: per λ, at h = 0 and at h = 0.3 m,
#: the friction the front wheel needs and its time above μ = 0.7 [ms], and the tipping at h = 0.3 m
#: (when the inner rear wheel lifts [s] and for how long [ms]).
SECTION_10_TABLE = {
    2.0: ("0.39", 0, "0.375", 0, None),
    3.0: ("0.58", 0, "0.555", 0, None),
    4.0: ("0.82", 65, "0.775", 54, ("0.036", 48)),
    5.0: ("1.09", 96, "1.02", 93, ("0.016", 100)),
    10.0: ("2.655", 192, "2.34", 163, ("0.002", 120)),
}


def _printed(text: str) -> tuple[float, float]:
    """A printed number and half a unit of its last digit (how far the value may be from it)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return float(text), 0.5 * 10.0**-decimals + 1e-9


@pytest.mark.parametrize("lam", sorted(SECTION_10_TABLE))
def test_the_section_10_table_to_its_printed_digits(lam: float) -> None:
    """docs/physics.md §10: the h = 0 column is the prototype's (static loads; it printed 2.66 where the
    run gives 2.6546), the h = 0.3 m columns the library's with load transfer; every entry recomputed."""
    flat, flat_ms, loaded, loaded_ms, tips = SECTION_10_TABLE[lam]
    for h, need, above_ms in ((0.0, flat, flat_ms), (0.3, loaded, loaded_ms)):
        report = contact_report(simulate(Scenario(vehicle=VehicleParams(h=h), controller={"lam": lam})))
        front = report.wheels[0]
        value, tol = _printed(need)
        assert front.mu_needed == pytest.approx(value, abs=tol)
        assert front.time_above * 1e3 == pytest.approx(above_ms, abs=0.5 + 1e-9)
        if h == 0.0 or tips is None:
            assert report.tips_at is None
        else:
            at, lifted_ms = tips
            value, tol = _printed(at)
            assert report.tipping_wheel == "right rear" and report.tips_at == pytest.approx(value, abs=tol)
            assert report.wheels[1].time_lifted * 1e3 == pytest.approx(lifted_ms, abs=0.5 + 1e-9)


def test_default_circle_is_feasible_at_lambda_2_and_not_at_lambda_10() -> None:
    ok = contact_report(simulate(Scenario()))
    assert ok.feasible and ok.peak_demand < 1.0
    (line,) = ok.summary_lines()
    assert line.startswith("within friction: peak demand 0.5") and "front wheel" in line
    bad = contact_report(simulate(Scenario(controller={"lam": 10.0})))
    assert not bad.feasible and bad.wheels[0].peak_demand > 2.0 and bad.wheels[0].first_above == 0.0
    assert any(
        re.fullmatch(
            r"front wheel exceeds friction for \d+ ms from t = 0\.00 s \(peak [\d.]+: needs μ ≥ [\d.]+, has 0\.7\)", s
        )
        for s in bad.summary_lines()
    )


def _tipping_run(h: float):
    """A tight fast circle (R = 1 m at 2.5 rad/s), started on it: the lateral acceleration is steady."""
    return simulate(
        Scenario(
            vehicle=VehicleParams(h=h),
            trajectory={"kind": "circle", "radius": 1.0, "omega": 2.5},
            initial={"lateral": 0.0, "steering_rate": "consistent"},
            duration=3.0,
        )
    )


def test_a_high_vehicle_on_a_tight_fast_circle_tips() -> None:
    """By hand: the inner rear wheel lifts once ``m a_lat h/(2d)`` exceeds its static share of the rear load."""
    v, R, omega = VehicleParams(), 1.0, 2.5
    a_lat = omega**2 * math.sqrt(R**2 - v.l_r**2)  # G's lateral acceleration, as in the steady turn above
    rear_each = static_loads(v)[1]
    for h, tips in ((0.6, True), (0.05, False)):
        ratio = v.m * a_lat * h / (2 * v.d) / rear_each  # transfer over the static load of one rear wheel
        assert ratio > 2.0 if tips else ratio < 0.5  # far from the edge either way
        report = contact_report(_tipping_run(h))
        if tips:
            assert report.tipping_wheel == "right rear" and report.tips_at is not None and not report.feasible
            assert report.wheels[1].time_lifted > 2.5
            assert report.summary_lines()[0].startswith(f"tips at t = {report.tips_at:.2f} s: right rear wheel lifts")
        else:
            assert report.tips_at is None and report.wheels[1].min_load > 0.0


def test_report_as_dict_is_json() -> None:
    report = contact_report(_tipping_run(0.6))
    data = json.loads(json.dumps(report.as_dict(), allow_nan=False))
    assert set(data["wheels"]) == set(WHEELS)
    assert data["tipping_wheel"] == "right rear" and data["feasible"] is False
    assert data["lines"] == report.summary_lines()
    assert isinstance(report, ContactReport)


def test_short_runs_are_evaluated_at_every_sample() -> None:
    result = simulate(Scenario(duration=0.5))
    report = contact_report(result)
    assert report.evaluated == report.samples == result.t.size
