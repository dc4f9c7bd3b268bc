"""Closed-loop simulation against the spec: paper examples, constraints, energy, tracking (§5, §6.3, §9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_core import (
    CircleTrajectory,
    InitialError,
    LineTrajectory,
    OpenLoopController,
    Scenario,
    SimulationResult,
    SplineTrajectory,
    TrackingController,
    VehicleParams,
    simulate,
)
from wmr_core.kinematics import constraint_residuals

TRAJECTORIES = {"line": LineTrajectory(), "circle": CircleTrajectory(), "spline": SplineTrajectory()}


def run(traj: str = "circle", lam: float = 2.0, start: str | float = "reference", **kw) -> SimulationResult:
    controller = kw.pop("controller", {})
    return simulate(
        Scenario(
            trajectory=TRAJECTORIES[traj],
            controller={"lam": lam, **controller},
            initial=InitialError(steering_rate=start, **kw.pop("initial", {})),
            **kw,
        )
    )


def at(result, seconds: float) -> int:
    return int(round(seconds * result.scenario.controller.rate_hz))


def five_point_derivative(f: np.ndarray, h: float) -> np.ndarray:
    """Central 4th-order finite difference along axis 0 (drops two samples at each end)."""
    return (f[:-4] - 8.0 * f[1:-3] + 8.0 * f[3:-1] - f[4:]) / (12.0 * h)


# ---- the default scenario ----------------------------------------------------------------------
def test_default_scenario_is_the_labs_default():
    s = Scenario()
    assert isinstance(s.trajectory, CircleTrajectory) and s.trajectory.radius == 2.0
    assert (s.duration, s.controller.lam, s.controller.k_s, s.controller.eps, s.controller.rate_hz) == (
        20.0,
        2.0,
        30.0,
        1e-3,
        1000.0,
    )
    assert s.initial.lateral == 0.3 and s.initial.steering_rate == "reference" and s.plant_model == "exact"
    r = simulate(s)
    assert r.status == "completed" and r.reason is None
    assert r.t[0] == 0.0 and r.t[-1] == pytest.approx(20.0) and r.t.size == 20001
    # §9: lateral +0.3 on the circle is x0 = -0.3 (radially outward), on the reference's state
    assert r.state[0, 0] == pytest.approx(-0.3) and r.state[0, 1] == pytest.approx(0.0)
    theta0 = math.asin(0.3 / 2.0)
    assert r.state[0, 2] == pytest.approx(math.pi / 2 + theta0, abs=1e-12)
    assert r.state[0, 3] == pytest.approx(-0.34023848, abs=1e-8)
    assert r.state[0, 4] == pytest.approx(2.0 * math.cos(theta0), abs=1e-12)


# ---- paper examples ----------------------------------------------------------------------------
def test_example_2_circle_needs_no_torque_and_stays_on_the_circle():
    """§5(b): on the circle at constant speed tau_f = tau_alpha = 0; the run stays on the circle."""
    r = run("circle", controller={"kind": "open_loop"}, initial={"lateral": 0.0})
    assert r.status == "completed"
    assert np.abs(r.tau).max() < 1e-9
    assert r.error_norm.max() < 1e-9
    radius = np.hypot(r.state[:, 0] - 2.0, r.state[:, 1])
    assert np.abs(radius - 2.0).max() < 1e-9
    # and the exact model's multipliers of §5(b) hold along the run
    assert r.multipliers[-1] == pytest.approx([0, -49.144, 0, 0, 64.406], abs=2e-3)


def test_example_2_with_exactly_zero_torque_follows_the_circle():
    """§5(b): from the consistent state (θ = π/2 + θ0, α, u = R cos θ0, α̇ = 0) and τ = 0, the plant's
    RK4 step (the kernel's own) follows the circle: |r - centre| = R to 1e-9 m over 20 s."""
    from wmr_core._sincos import sincos
    from wmr_core.kernel import _rk4_steps

    v = VehicleParams()
    c = v.reduced_constants()
    theta0 = math.asin(v.l_r / 2.0)
    alpha = math.atan(-v.l_a / (2.0 * math.cos(theta0)))
    s = np.array([0.0, 0.0, math.pi / 2 + theta0, alpha, 2.0 * math.cos(theta0), 0.0, 0.0, 0.0, 0.0])
    worst = 0.0
    for _ in range(20000):
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        _rk4_steps(c, s, sin_t, cos_t, sin_a, cos_a, 0.0, 0.0, 1e-3, 1, np.inf)
        worst = max(worst, abs(math.hypot(s[0] - 2.0, s[1]) - 2.0))
    assert worst < 1e-9
    assert s[3] == pytest.approx(alpha, abs=1e-12) and s[5] == pytest.approx(0.0, abs=1e-12)
    assert s[2] == pytest.approx(math.pi / 2 + theta0 - 20.0, abs=1e-9)  # θ = π/2 + θ0 − t


def test_example_1_line_from_rest_with_constant_drive_torque():
    """§5(a): x_d = a t²/2 from rest needs tau_f = 2.95 N m for a = 0.5 and tau_alpha = 0."""
    line = LineTrajectory(v0=0.0, accel=0.5)
    r = simulate(
        Scenario(
            trajectory=line,
            duration=5.0,
            controller=OpenLoopController(),
            initial=InitialError(lateral=0.0),
        )
    )
    assert r.status == "completed"
    assert r.tau[:, 0] == pytest.approx(2.95, abs=1e-9)
    assert np.abs(r.tau[:, 1]).max() < 1e-12
    assert r.state[:, 0] == pytest.approx(0.25 * r.t**2, abs=1e-9)
    assert np.abs(r.state[:, 1:4]).max() < 1e-12
    assert r.multipliers[1:] == pytest.approx(np.tile([-29.0, 0.0, 0.5, 0.5, 0.0], (r.t.size - 1, 1)), abs=1e-9)


# ---- constraints and energy along a spline run (§9 "What tests should compare") -------------------
@pytest.fixture(scope="module")
def spline_run():
    return run("spline", start="reference")


def test_constraint_residuals_from_finite_differences(spline_run):
    r = spline_run
    h = r.scenario.dt
    q_dot = five_point_derivative(r.q, h)
    res = constraint_residuals(r.scenario.vehicle, r.q[2:-2], q_dot)
    # the stencil's own error: the held torques make alpha'' jump at every sample (2.5e-9 seen)
    assert np.abs(res).max() < 1e-8
    # the check can fail: a 1 cm error in l_r breaks constraint (1) by orders of magnitude
    wrong = r.scenario.vehicle.model_copy(update={"l_r": 0.31})
    assert np.abs(constraint_residuals(wrong, r.q[2:-2], q_dot)[:, 0]).max() > 1e-4


def test_energy_balance_with_held_torques(spline_run):
    """T_ex(t) - T_ex(0) equals the work of the held torques, tau_f Δphi_f + tau_alpha Δalpha (§4, §9)."""
    r = spline_run
    T = r.kinetic_energy
    work = np.concatenate([[0.0], np.cumsum(r.tau[:-1, 0] * np.diff(r.q[:, 4]) + r.tau[:-1, 1] * np.diff(r.q[:, 3]))])
    assert np.abs(T - T[0] - work).max() < 1e-6 * T.max()
    # the tempting tau_alpha (theta_dot + alpha_dot) of §4 does not balance
    wrong = np.concatenate(
        [[0.0], np.cumsum(r.tau[:-1, 0] * np.diff(r.q[:, 4]) + r.tau[:-1, 1] * np.diff(r.q[:, 3] + r.q[:, 2]))]
    )
    assert np.abs(T - T[0] - wrong).max() > 1e3 * np.abs(T - T[0] - work).max()
    # the power series: over each period, dT/dt is the mean power of the held torque at its ends
    held_at_end = r.tau[:-1, 0] * r.q_dot[1:, 4] + r.tau[:-1, 1] * r.nu[1:, 1]
    mean_power = 0.5 * (r.power[:-1] + held_at_end)
    assert np.abs(np.diff(T) / r.scenario.dt - mean_power).max() < 1e-4 * np.abs(r.power).max()


def test_energy_of_exact_and_paper_plants_agree():
    """Both plant models share the reduced dynamics (§3, §4): same motion, different λ2, λ5 only."""
    exact = run("circle", plant={"model": "exact"})
    paper = run("circle", plant={"model": "paper"})
    assert np.array_equal(exact.state, paper.state)
    diff = exact.multipliers - paper.multipliers
    assert np.abs(diff[:, [0, 2, 3]]).max() < 1e-9
    assert np.abs(diff[:, 1]).max() > 0.5 and np.abs(diff[:, 4]).max() > 0.5


# ---- tracking (§6.3, §9) ---------------------------------------------------------------------------
@pytest.mark.parametrize("traj", ["line", "circle", "spline"])
@pytest.mark.parametrize("lam", [1.0, 2.0, 5.0])
def test_consistent_start_reproduces_the_ideal_error_curve(traj, lam):
    r = run(traj, lam, start="consistent")
    assert r.status == "completed"
    ideal = 0.3 * (1.0 + lam * r.t) * np.exp(-lam * r.t)
    assert r.ideal_error_norm == pytest.approx(ideal, abs=1e-15)
    assert np.abs(r.error_norm - ideal).max() < 3e-4


def test_the_ideal_error_norm_is_the_norm_of_eq_19_bit_for_bit():
    """Column by column (the charts' cost, docs/performance.md), the same values as the norm of the
    error vector (19) over its pairs, for starts from micrometres to metres and ė0 ≠ 0."""
    from wmr_core.controllers.open_loop import ideal_error_norm

    rng = np.random.default_rng(19)
    for _ in range(60):
        t = np.sort(rng.uniform(0.0, 60.0, int(rng.integers(1, 5000))))
        lam = float(rng.uniform(0.01, 20.0))
        e0 = rng.normal(size=2) * 10.0 ** rng.uniform(-6.0, 1.0)
        e0_dot = rng.normal(size=2) * rng.uniform(0.0, 3.0)
        A, B = e0[None, :], (e0_dot + lam * e0)[None, :]
        norm = np.linalg.norm(np.exp(-lam * t[:, None]) * (A + B * t[:, None]), axis=-1)
        assert np.array_equal(ideal_error_norm(t, lam, e0, e0_dot), norm)


@pytest.mark.parametrize(
    "lam, printed",
    [
        (5.0, ("1.4e-4", "1.7e-4", "1.4e-4")),
        (8.0, ("7.8e-4", "6.1e-4", "7.8e-4")),
        (10.0, ("1.9e-3", "1.3e-3", "1.9e-3")),
    ],
)
def test_consistent_start_deviation_grows_with_lambda(lam, printed):
    """docs/physics.md §9 "What tests should compare": within 3e-4 m of the ideal curve for λ <= 5 only; the
    printed deviations at λ = 5, 8, 10 (line / circle / spline, 20 s), to their two digits."""
    for traj, text in zip(("line", "circle", "spline"), printed):
        r = run(traj, lam, start="consistent")
        dev = np.abs(r.error_norm - r.ideal_error_norm).max()
        value, mantissa = float(text), float(text.split("e")[0])
        assert dev == pytest.approx(value, abs=0.05 * value / mantissa)  # half a unit of the last digit
        assert (dev < 3e-4) == (lam <= 5.0)


def test_consistent_start_at_lambda_2_deviates_by_the_zoh_figure():
    """§6.3: 1.9e-5 / 2.5e-5 / 2.1e-5 m (line / circle / spline) at 1 kHz."""
    for traj, expected in (("line", 1.9e-5), ("circle", 2.5e-5), ("spline", 2.1e-5)):
        r = run(traj, 2.0, start="consistent")
        assert np.abs(r.error_norm - r.ideal_error_norm).max() == pytest.approx(expected, rel=0.1)


# §6.3 table: |e| at 0.5, 1, 2, 5 s, max deviation from ideal, peak alpha [deg], peak tau_f, peak tau_alpha
TABLE = {
    ("line", 1): (0.276, 0.224, 0.125, 0.0125, 0.0036, 5.4, 0.08, 0.105),
    ("line", 2): (0.228, 0.127, 0.029, 1.59e-4, 0.0073, 14.5, 0.73, 0.420),
    ("line", 5): (0.098, 0.0142, 1.79e-4, 2.1e-10, 0.019, 39.0, 9.71, 2.63),
    ("circle", 1): (0.276, 0.224, 0.125, 0.0125, 0.0036, 20.9, 0.66, 0.048),
    ("circle", 2): (0.228, 0.127, 0.029, 1.60e-4, 0.0073, 23.9, 1.78, 0.193),
    ("circle", 5): (0.098, 0.0142, 1.80e-4, 1.4e-10, 0.019, 34.3, 10.34, 1.23),
    ("spline", 1): (0.276, 0.224, 0.125, 0.0125, 0.0036, 18.9, 0.98, 0.098),
    ("spline", 2): (0.228, 0.127, 0.029, 1.62e-4, 0.0073, 18.9, 0.98, 0.413),
    ("spline", 5): (0.098, 0.0142, 1.79e-4, 2.0e-6, 0.019, 38.5, 9.53, 2.62),
}


@pytest.mark.parametrize("traj, lam", sorted(TABLE))
def test_reference_start_reproduces_the_prototype_table(traj, lam):
    """§6.3 with the `reference` start (alpha_dot(0) = the reference's): the printed figures."""
    r = run(traj, float(lam))
    assert r.status == "completed"
    expected = TABLE[(traj, lam)]
    e = r.error_norm
    for seconds, want in zip((0.5, 1.0, 2.0, 5.0), expected[:4]):
        # the table prints 2-3 digits; tiny late errors are dominated by ZOH effects (abs tol)
        assert e[at(r, seconds)] == pytest.approx(want, rel=6e-3, abs=3e-6)
    assert np.abs(e - r.ideal_error_norm).max() == pytest.approx(expected[4], rel=0.06)
    assert math.degrees(np.abs(r.state[:, 3]).max()) == pytest.approx(expected[5], abs=0.06)
    assert np.abs(r.tau[:, 0]).max() == pytest.approx(expected[6], rel=0.02, abs=6e-3)
    assert np.abs(r.tau[:, 1]).max() == pytest.approx(expected[7], rel=0.02)


@pytest.mark.parametrize("lam, simulated", [(1.0, 3.6e-3), (2.0, 7.3e-3), (5.0, 19.2e-3)])
def test_reference_start_transient_matches_the_section_9_estimate(lam, simulated):
    """§9: extra transient ≈ (l_r u/l_a)|δ0|/(k_s λ e): 3.6 / 7.3 / 19.2 mm simulated on the line."""
    r = run("line", lam)
    dev = np.abs(r.error_norm - r.ideal_error_norm).max()
    assert dev == pytest.approx(simulated, rel=0.03)
    consistent = run("line", lam, start="consistent")
    delta0 = abs(r.state[0, 5] - consistent.state[0, 5])
    v = r.scenario.vehicle
    predicted = (v.l_r * 1.0 / v.l_a) * delta0 / (30.0 * lam * math.e)
    assert dev == pytest.approx(predicted, rel=0.06)


def test_heading_error_uses_the_full_ideal_curve():
    r = run("line", 2.0, start="consistent", initial={"heading": 0.1})
    assert np.linalg.norm(r.e0_dot) > 0.05
    assert np.abs(r.error_norm - r.ideal_error_norm).max() < 3e-4


def test_payload_the_controller_does_not_know():
    """§6.3 robustness: +20 % frame mass, nominal controller, λ = 2: max |e| over 10-20 s."""
    for traj, expected, tol in (("line", 1.4e-8, 0.2), ("circle", 2.4e-8, 0.2), ("spline", 3.2e-3, 0.05)):
        r = run(traj, 2.0, payload=10.0)
        assert r.error_norm[at(r, 10.0) :].max() == pytest.approx(expected, rel=tol)


def test_control_rate_changes_the_zoh_error_only():
    slow = run("spline", 2.0, start="consistent", controller={"rate_hz": 100.0})
    assert slow.status == "completed" and slow.t.size == 2001 and slow.scenario.substeps == 10
    # §6.2 practical notes: half-sample ZOH delay ≈ 1.35e-4 m steady error at 100 Hz on the spline
    assert slow.error_norm[at(slow, 10.0) :].max() == pytest.approx(1.35e-4, rel=0.35)


# ---- the paper's open-loop route (§6.3, §9) --------------------------------------------------------
@pytest.mark.parametrize("traj", ["line", "circle", "spline"])
def test_open_loop_route_is_exact_with_perfect_model_and_consistent_start(traj):
    r = run(traj, 2.0, start="consistent", controller={"kind": "open_loop"})
    assert r.status == "completed"
    assert np.abs(r.error_norm - r.ideal_error_norm).max() < 1e-4


def test_open_loop_route_diverges_from_an_inconsistent_start():
    for traj in ("line", "spline"):  # §6.3: alpha runs to the limit within about 1 s
        r = run(traj, 2.0, controller={"kind": "open_loop"})
        assert r.status == "steering_limit" and r.ended_early
        assert 0.7 < r.t[-1] < 1.3
        assert "steering limit" in r.reason and "1.550 rad" in r.reason
    circle = run("circle", 2.0, controller={"kind": "open_loop"})
    assert circle.status == "completed"
    assert circle.error_norm.max() == pytest.approx(18.8, rel=0.01)


def test_open_loop_route_with_a_payload_keeps_a_steady_error():
    """§6.3: 3.8 mm (line), 2.5 cm (circle), 17 cm (spline) with +20 % payload."""
    for traj, expected in (("line", 3.8e-3), ("circle", 2.5e-2), ("spline", 0.17)):
        r = run(traj, 2.0, start="consistent", payload=10.0, controller={"kind": "open_loop"})
        assert r.error_norm[at(r, 10.0) :].max() == pytest.approx(expected, rel=0.05)


# ---- long runs: the kernel's cost does not depend on how small the error has become -------------
def _subnormal_count(x: np.ndarray) -> int:
    return int(np.count_nonzero((np.abs(x) < np.finfo(float).tiny) & (x != 0)))


@pytest.mark.parametrize(
    "scenario",
    [
        Scenario(trajectory=LineTrajectory(), duration=600.0),
        Scenario(
            trajectory=LineTrajectory(),
            duration=400.0,
            controller=OpenLoopController(),
            initial=InitialError(steering_rate="consistent"),
        ),
    ],
    ids=["tracking", "open_loop"],
)
def test_long_line_run_records_no_subnormal_floats(scenario):
    """On a line the error decays as e^(-λt) towards exact zeros: after ~350 s it would reach the
    subnormal floats, on which every operation is a slow CPU assist. The kernel flushes values
    below FLUSH_BELOW (far below any physical scale) to zero, so none is ever recorded."""
    from wmr_core.kernel import FLUSH_BELOW

    r = simulate(scenario)
    assert r.status == "completed"
    # precondition: the decaying steering angle did get below the flush threshold
    assert np.any(r.state[:, 3] == 0.0) and np.abs(r.state[: at(r, 10.0), 3]).max() > FLUSH_BELOW
    for name in ("state", "tau", "nu_dot"):
        assert _subnormal_count(getattr(r, name)) == 0, name


# ---- runs that go wrong end with a reason --------------------------------------------------------
def test_from_rest_with_small_eps_diverges_with_a_reason():
    """§6.2: from rest with a 0.3 m offset, ε = 1e-3 demands huge steering torque and diverges."""
    r = simulate(Scenario(trajectory=LineTrajectory(v0=0.0, accel=0.5), duration=5.0))
    assert r.ended_early and r.status in {"steering_limit", "not_finite"}
    assert r.t[-1] < 0.5 and r.reason
    assert np.isfinite(r.state).all()
    ok = simulate(
        Scenario(trajectory=LineTrajectory(v0=0.0, accel=0.5), duration=5.0, controller=TrackingController(eps=0.1))
    )
    assert ok.status == "completed" and ok.error_norm[-1] < 1e-3


# ---- driving backwards: the law assumes forward motion (docs/physics.md §6.1) ----------------------
def _ahead_on_the_line(lam: float = 10.0, longitudinal: float = 1.0, lateral: float = 0.0) -> SimulationResult:
    """The robot starts ahead of the reference; with a large λ the law backs it up to wait."""
    return simulate(
        Scenario(
            trajectory=LineTrajectory(),
            duration=5.0,
            controller=TrackingController(lam=lam),
            initial=InitialError(longitudinal=longitudinal, lateral=lateral),
        )
    )


def test_a_run_that_drives_backwards_is_reported_reversed_with_the_time():
    from app.views.numbers import numbers_markdown
    from wmr_core.simulation import REVERSE_TOLERANCE

    r = _ahead_on_the_line()
    u = r.nu[:, 0]
    assert u.min() < -1.0  # precondition: it really drove backwards, fast
    assert r.status == "reversed" and not r.ended_early
    assert r.t[-1] == pytest.approx(r.scenario.duration)  # the run went on to its end
    # when: the recorded u crosses zero (interpolated) less than one control period before
    k = int(np.flatnonzero(u < 0.0)[0])
    t_zero = r.t[k - 1] + (r.t[k] - r.t[k - 1]) * u[k - 1] / (u[k - 1] - u[k])
    assert 0.0 <= r.reversed_at - t_zero <= r.scenario.dt
    assert u[r.t <= r.reversed_at - r.scenario.dt / 2].min() >= -REVERSE_TOLERANCE
    summary = r.summary()
    assert (summary.status, summary.ended_early, summary.reversed_at) == ("reversed", False, r.reversed_at)
    assert "backwards" in r.reason and "forward motion" in r.reason
    assert f"t = {r.reversed_at:.3f} s" in r.reason and f"{u.min():.3g} m/s" in r.reason
    shown = numbers_markdown(summary)
    assert "Reversed" in shown and r.reason in shown and "Run completed" not in shown
    assert r.subsample(np.arange(0, r.t.size, 10)).reversed_at == r.reversed_at


def test_an_early_end_wins_over_a_reversal():
    r = _ahead_on_the_line(longitudinal=2.0, lateral=0.01)
    assert r.nu[:, 0].min() < -0.1  # precondition: it drove backwards before it stopped
    assert r.status == "steering_limit" and r.ended_early and r.reversed_at is not None
    assert r.reason.startswith("|alpha| exceeded") and "backwards" in r.reason


def test_runs_from_rest_do_not_count_as_reversed():
    """The paper's example (a) starts at exactly u = 0: rounding there is not driving backwards."""
    line = LineTrajectory(v0=0.0, accel=0.5)
    tracking = simulate(Scenario(trajectory=line, duration=5.0, controller=TrackingController(eps=0.1)))
    open_loop = simulate(
        Scenario(
            trajectory=line,
            duration=5.0,
            controller=OpenLoopController(),
            initial=InitialError(lateral=0.0),
        )
    )
    for r in (tracking, open_loop):
        assert r.nu[0, 0] == 0.0
        assert r.status == "completed" and r.reversed_at is None and r.summary().reversed_at is None
    from wmr_core.simulation import first_reversal

    assert first_reversal(np.array([0.0, -1e-12, 0.5])) is None  # a rounding error below u = 0
    assert first_reversal(np.array([0.0, -np.inf, 0.1, -0.01, np.nan])) == 3


def test_unequal_rear_wheels_need_the_exact_models():
    from wmr_core import PaperModelError

    v = VehicleParams(m_r=2.0, m_l=3.0)
    with pytest.raises(PaperModelError, match="m_r"):
        simulate(Scenario(vehicle=v))  # the controller's model is the paper's by default
    r = simulate(
        Scenario(
            vehicle=v, controller=TrackingController(model="exact"), initial=InitialError(steering_rate="consistent")
        )
    )
    assert r.status == "completed"
    # the controller uses the same exact reduced model as the plant: the ideal curve holds
    assert np.abs(r.error_norm - r.ideal_error_norm).max() < 3e-4


def test_impossible_scenarios_raise_clear_errors():
    from wmr_core import ReferenceInvalid

    with pytest.raises(ReferenceInvalid, match="l_r"):
        simulate(Scenario(trajectory=CircleTrajectory(radius=0.2)))
    with pytest.raises(ValueError, match="budget"):
        Scenario(duration=600.0, controller=TrackingController(rate_hz=10000.0))
    with pytest.raises(ValueError, match="duration"):
        Scenario(duration=float("nan"))
    with pytest.raises(ValueError, match="steering_rate"):
        InitialError(steering_rate=float("inf"))


def test_subsampled_result_derives_the_same_values():
    full = run("spline", 2.0)
    idx = np.unique(np.r_[0, np.linspace(0, full.t.size - 1, 500).astype(int)])
    part = full.subsample(idx)
    for name in ("error_norm", "ideal_error_norm", "multipliers", "kinetic_energy", "power", "ref_theta", "ref_alpha"):
        assert getattr(part, name) == pytest.approx(getattr(full, name)[idx], rel=1e-9, abs=1e-12), name
    with pytest.raises(ValueError, match="indices"):
        full.subsample([3, 2])


def test_derived_series_are_computed_once_per_result():
    r = run("circle", 2.0)
    assert r.multipliers is r.multipliers and r.q is r.q


def test_a_lean_result_drops_the_cached_series_but_derives_the_same_values():
    r = run("circle", 2.0)
    cached = r.multipliers
    lean = r.lean()
    assert "multipliers" in vars(r) and "multipliers" not in vars(lean)  # the cache stayed behind
    assert lean.state is r.state and lean.scenario is r.scenario  # the records are shared, not copied
    assert lean.multipliers is not cached and lean.multipliers == pytest.approx(cached, rel=0, abs=0)


def test_the_same_source_runs_uncompiled():
    """NUMBA_DISABLE_JIT=1 runs the kernel as plain Python (debugging, coverage): same numbers."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json; from wmr_core import *; "
        "r = simulate(Scenario(duration=0.5, trajectory=SplineTrajectory())); "
        "print(json.dumps([r.state[-1].tolist(), r.tau[-1].tolist(), r.multipliers[-1].tolist()]))"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, check=True)
    state, tau, lam = (np.array(a) for a in json.loads(out.stdout))
    r = simulate(Scenario(duration=0.5, trajectory=SplineTrajectory()))
    assert state == pytest.approx(r.state[-1], rel=1e-12, abs=1e-12)
    assert tau == pytest.approx(r.tau[-1], rel=1e-10, abs=1e-12)
    assert lam == pytest.approx(r.multipliers[-1], rel=1e-10, abs=1e-10)
