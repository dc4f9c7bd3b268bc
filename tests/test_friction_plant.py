"""The friction plant (docs/physics.md §11): rolls like the rigid plant below the limit, slides above it."""

from __future__ import annotations

import numpy as np
import pytest

from wmr_core import Scenario, simulate
from wmr_core.plants.friction import SLIDE_FACTOR


def departure(a, b) -> float:
    """Largest distance between the two runs' positions of c [m]."""
    return float(np.hypot(*(a.state[:, :2] - b.state[:, :2]).T).max())


def runs(**changes):
    rigid = simulate(Scenario(**changes))
    sliding = simulate(Scenario(plant={"kind": "friction"}, **changes))
    return rigid, sliding


def test_below_the_limit_it_rolls_like_the_rigid_plant():
    """λ = 2 on the default circle needs |F|/(μN) ≈ 0.4 (docs/physics.md §10): no wheel slides, and the
    regularised friction only creeps by v_lat ~ v_ε: within a few mm over 20 s."""
    rigid, sliding = runs()
    assert rigid.contact.feasible
    assert departure(rigid, sliding) < 5e-3
    assert not sliding.sliding.any()
    assert np.abs(sliding.slip_speed).max() < SLIDE_FACTOR * sliding.scenario.plant.v_eps


def test_with_a_huge_mu_it_is_the_rigid_plant():
    rigid, sliding = runs(vehicle={"mu": 5.0})
    assert departure(rigid, sliding) < 3e-3


def test_above_the_limit_the_front_wheel_slides_off_the_path():
    """λ = 10 needs |F|/(μN) ≈ 2.7 at the front wheel: the wheel slides and the robot departs by tens of mm."""
    rigid, sliding = runs(controller={"kind": "tracking", "lam": 10.0})
    assert not rigid.contact.feasible
    assert departure(rigid, sliding) > 0.03
    front = sliding.sliding[:, 0]
    assert front.any() and front[sliding.t < 0.5].any()  # where the demand exceeds 1: at the start
    assert 0.05 < front.sum() * sliding.scenario.dt < 1.0
    assert sliding.summary().robustness.sliding["front"].slides
    assert any("front wheel slides" in line for line in sliding.summary().robustness.lines)


def test_friction_opposes_the_slip():
    """A robot sliding sideways at rest (v > 0, no rolling, no yaw) is braked: v̇ < 0, with the
    Coulomb limit μ(N_f + N_r)/m once |v| >> v_ε. A flipped tanh sign would accelerate the slide."""
    from wmr_core.contact import static_loads
    from wmr_core.kernel import friction_rates
    from wmr_core.plants.friction import friction_constants

    vehicle = Scenario().vehicle
    cf = friction_constants(vehicle, 0.01)
    for v in (0.001, 0.5):
        rates, slips, forces, _, _ = friction_rates(cf, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert slips[1] == slips[2] == v and slips[0] == slips[3] == slips[4] == 0.0 and rates[9] < 0.0
    limit = vehicle.mu * static_loads(vehicle).sum() / vehicle.m  # μ g for a uniform μ
    np.testing.assert_allclose(-rates[9], limit, rtol=1e-9)  # at α = 0 the lateral row is m v̇ = F_f + F_r


def test_an_unrolling_start_rolls():
    """A run starts rolling (v = l_r ω, ω = u tanα/l_a): the first slip speeds are zero."""
    sliding = simulate(Scenario(plant={"kind": "friction"}, duration=0.5))
    np.testing.assert_allclose(sliding.slip_speed[0], 0.0, atol=1e-12)


@pytest.mark.parametrize("v_eps", [0.0, 1e-3, 2.0])
def test_v_eps_outside_its_range_is_one_clear_error(v_eps):
    from pydantic import ValidationError

    from wmr_core import ScenarioError, describe_error

    with pytest.raises((ValidationError, ScenarioError)) as err:
        Scenario(plant={"kind": "friction", "v_eps": v_eps})
    assert describe_error(err.value).startswith("plant.friction.v_eps:")


# ---- converged at every grip the lab allows (docs/physics.md §11 "Integration") -------------------
#: The corners of the allowed (μ, v_ε) (docs/physics.md §10, §11), the default and a stiff middle.
GRIPS = [(1e-3, 3e-3), (1e-3, 1.0), (5.0, 3e-3), (5.0, 1.0), (0.7, 0.01), (2.0, 3e-3)]


@pytest.mark.parametrize("rate_hz", [1000.0, 100.0])
@pytest.mark.parametrize(("mu", "v_eps", "lam"), [(*g, 2.0) for g in GRIPS] + [(0.7, 3e-3, 10.0), (2.5, 3e-3, 10.0)])
def test_the_default_step_is_converged(mu: float, v_eps: float, lam: float, rate_hz: float) -> None:
    """The same scenario with the plant's step 10x finer (the controller's hold unchanged): the peak
    slip within 30 %, the path within 0.1 mm, and no slide where the finer run has none. The stiffest
    corner (μ = 5, v_ε = 3 mm/s) was 19.99 against 0.24 mm/s with RK4 at 1 ms."""
    scenario = Scenario(
        vehicle={"mu": mu},
        plant={"kind": "friction", "v_eps": v_eps},
        controller={"lam": lam, "rate_hz": rate_hz},
        duration=1.5,
    )
    coarse = simulate(scenario)
    fine = simulate(scenario, plant_step=scenario.dt / scenario.substeps / 10)
    assert coarse.status == fine.status == "completed"
    assert departure(coarse, fine) < 1e-4
    peak, peak_fine = np.abs(coarse.slip_speed).max(axis=0), np.abs(fine.slip_speed).max(axis=0)
    assert peak == pytest.approx(peak_fine, rel=0.3)
    assert not (coarse.sliding & ~fine.sliding.any(axis=0)).any()


def test_a_plant_step_override_leaves_a_rigid_run_unchanged() -> None:
    scenario = Scenario(duration=2.0)
    assert departure(simulate(scenario), simulate(scenario, plant_step=1e-4)) < 1e-9


# ---- the plant's own velocities and energy (docs/physics.md §11 "Energy") -----------------------
LIMITS_AND_NOISE = {
    "tau_f_max": 1.0,
    "tau_alpha_max": 0.3,
    "steering_rate_max": 0.5,
    "noise_position": 0.002,
    "noise_heading": 0.002,
    "noise_steering": 0.002,
    "noise_speed": 0.005,
    "noise_steering_rate": 0.01,
    "seed": 4,
}
ENERGY_RUNS = {
    "rigid": {},
    "rigid, limits and noise": {"robustness": LIMITS_AND_NOISE},
    "friction": {"plant": {"kind": "friction"}},
    "friction, limits and noise": {"plant": {"kind": "friction"}, "robustness": LIMITS_AND_NOISE},
    "friction, sliding (λ = 10)": {"plant": {"kind": "friction"}, "controller": {"lam": 10.0}},
    "friction, stiffest grip, λ = 10": {
        "plant": {"kind": "friction", "v_eps": 3e-3},
        "vehicle": {"mu": 5.0},
        "controller": {"lam": 10.0},
    },
    "friction, soft and slippery, 100 Hz, limits": {
        "plant": {"kind": "friction", "v_eps": 1.0},
        "vehicle": {"mu": 0.05},
        "controller": {"rate_hz": 100.0},
        "robustness": {"steering_rate_max": 0.5, "tau_f_max": 2.0},
    },
}


@pytest.mark.parametrize("name", ENERGY_RUNS)
def test_the_energy_balance_closes(name: str) -> None:
    """``T − T0 = W_torques + W_friction + W_rate_limit`` to 1e-5 of the largest T, in every run;
    friction never does positive work."""
    r = simulate(Scenario(duration=2.0, **ENERGY_RUNS[name]))
    assert r.t.size > 100  # the slippery one ends at the steering limit: its recorded samples count
    ke = r.kinetic_energy
    assert np.abs(r.energy_residual).max() < 1e-5 * ke.max()
    # what docs/physics.md §11 "Energy" says of these runs
    assert np.abs(r.energy_residual).max() < (3e-6 if "friction" in name else 1e-11) * ke.max()
    assert np.all(np.diff(r.friction_work) <= 0.0)
    if "limits" in name:
        assert abs(r.rate_limit_work[-1]) > 1e-6  # the limit bound (it can add energy: yaw against steering)
    else:
        assert np.all(r.rate_limit_work == 0.0)
    if "friction" in name:
        assert r.friction_work[-1] < 0.0
    else:
        assert np.all(r.friction_work == 0.0)


def test_the_reported_velocities_are_the_plant_s_own() -> None:
    """In a sliding run the yaw rate is the plant's ω, not u tanα/l_a of the rolling map: it is the
    rate of the recorded heading (the issue measured −3.33 rad/s against −1.90 in the wheel-slides preset)."""
    r = simulate(Scenario(plant={"kind": "friction"}, controller={"lam": 10.0}, duration=1.0))
    sliding = r.sliding[:, 0]
    assert sliding.any()
    rate = np.gradient(r.state[:, 2], r.t)
    assert np.abs(r.q_dot[1:-1, 2] - rate[1:-1]).max() < 1e-3
    rolling_map = r.state[:, 4] * np.tan(r.state[:, 3]) / r.scenario.vehicle.l_a
    assert np.abs(rolling_map - r.q_dot[:, 2])[sliding].max() > 0.5  # what the rolling map would claim
    xy_rate = np.gradient(r.state[:, :2], r.t, axis=0)
    assert np.abs(r.q_dot[1:-1, :2] - xy_rate[1:-1]).max() < 1e-3
    # the torques' work from the plant's own wheel and steering rates (held torques: each period's
    # torque times the trapezoid of the rates) is the recorded torque work
    rates = 0.5 * (r.q_dot[1:, 3:5] + r.q_dot[:-1, 3:5]) * np.diff(r.t)[:, None]
    work = np.concatenate(([0.0], np.cumsum(r.tau[:-1, 1] * rates[:, 0] + r.tau[:-1, 0] * rates[:, 1])))
    assert np.abs(work - r.torque_work).max() < 2e-3 * np.abs(r.torque_work).max()


# ---- the numbers docs/physics.md §11 prints, recomputed ---------------------------------------
def _near(value: float, text: str) -> bool:
    """``value`` rounds to the printed ``text`` (half a unit of its last digit)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= 0.5 * 10.0**-decimals + 1e-12


def test_the_section_11_departures_from_the_rigid_run() -> None:
    """§11 "Checked with the library": 3.09 mm over 20 s on the default circle, 0.42 mm at μ = 5; at λ = 10
    the front wheel slides for 336 ms from t = 0.001 s, no rear wheel slides (the inner one uses up to 0.80
    of its grip) and the path departs by up to 135 mm; the contact report's line says 336 ms."""
    rigid, sliding = runs()
    assert _near(departure(rigid, sliding) * 1e3, "3.09")
    rigid, sliding = runs(vehicle={"mu": 5.0})
    assert _near(departure(rigid, sliding) * 1e3, "0.42")
    rigid, sliding = runs(controller={"kind": "tracking", "lam": 10.0})
    front = sliding.sliding[:, 0]
    assert _near(front.sum() * sliding.scenario.dt * 1e3, "336") and _near(sliding.t[np.argmax(front)], "0.001")
    assert not sliding.sliding[:, 1:].any() and _near(np.nanmax(sliding.friction_used[:, 1]), "0.80")
    assert _near(departure(rigid, sliding) * 1e3, "135")
    assert (
        "front wheel slid for 336 ms from t = 0.00 s (friction used up to 1.00 of μN)"
        in sliding.contact.summary_lines()
    )


def test_the_section_11_rolling_map_figures() -> None:
    """§11 "Energy": in the wheel-slides preset the rolling map gives −3.61 rad/s of yaw where the heading
    turns at −1.44, and 214.5 J of kinetic energy against the plant's 152.7 J."""
    from wmr_core import dynamics, kinematics
    from wmr_core.presets import PRESETS

    r = simulate(PRESETS.get("wheel-slides").scenario.model_copy(update={"duration": 0.5}))
    v = r.scenario.plant_vehicle()
    rolling = kinematics.q_dot_from_nu(v, r.q, r.nu)
    i = int(np.argmax(np.abs(rolling[:, 2] - r.q_dot[:, 2])))
    assert _near(rolling[i, 2], "-3.61") and _near(r.q_dot[i, 2], "-1.44")
    ke = dynamics.kinetic_energy_exact(v, r.q, rolling)
    j = int(np.argmax(np.abs(ke - r.kinetic_energy)))
    assert _near(ke[j], "214.5") and _near(r.kinetic_energy[j], "152.7")


#: §11's convergence table (default circle, 5 s): μ, v_ε, peak lateral slip at 1 ms and 0.1 ms [mm/s], the
#: path apart [m], the friction work [J] and the energy residual over the largest T.
SECTION_11_TABLE = [
    (5.0, 3e-3, "0.2271", "0.2272", "1.0e-6", "-0.0742", "1.1e-6"),
    (5.0, 1e-2, "0.7565", "0.7568", "9.5e-7", "-0.2473", "5.7e-7"),
    (2.0, 3e-3, "0.5734", "0.5736", "9.4e-7", "-0.1861", "6.3e-7"),
    (0.7, 1e-2, "6.029", "6.030", "1.5e-6", "-1.8265", "7.8e-7"),
]


def _near_sci(value: float, text: str) -> bool:
    """``value`` rounds to the printed ``text`` in scientific notation (half a unit of its last digit)."""
    mantissa, exponent = text.split("e")
    return _near(value / 10.0 ** int(exponent), mantissa)


@pytest.mark.parametrize(("mu", "v_eps", "peak", "peak_fine", "apart", "work", "residual"), SECTION_11_TABLE)
def test_the_section_11_convergence_table(mu, v_eps, peak, peak_fine, apart, work, residual) -> None:
    scenario = Scenario(vehicle={"mu": mu}, plant={"kind": "friction", "v_eps": v_eps}, duration=5.0)
    coarse, fine = simulate(scenario), simulate(scenario, plant_step=1e-4)
    assert _near(np.abs(coarse.slip_speed).max() * 1e3, peak) and _near(np.abs(fine.slip_speed).max() * 1e3, peak_fine)
    assert _near(coarse.friction_work[-1], work) and _near(fine.friction_work[-1], work)
    assert _near_sci(departure(coarse, fine), apart)
    assert _near_sci(np.abs(coarse.energy_residual).max() / coarse.kinetic_energy.max(), residual)


def test_the_section_11_spin_modes() -> None:
    """§11 "Integration": each wheel's free spin is a mode of rate μ N r²/(I v_ε) with the static load,
    16 100 s⁻¹ at the front and 11 200 s⁻¹ at each rear wheel at the defaults (μ = 0.7, v_ε = 10 mm/s)."""
    from wmr_core.contact import static_loads

    v = Scenario().vehicle
    loads = static_loads(v)
    front = v.mu * loads[0] * v.r_f**2 / (v.I_f * 0.01)
    rear = v.mu * loads[1] * v.r_w**2 / (v.I_r * 0.01)
    assert round(front, -2) == 16100.0 and round(rear, -2) == 11200.0


def test_with_everything_on_the_energy_residual_after_20_s() -> None:
    """§11 "Energy": with noise on the residual grows with the torque jumps, to 3e-6 of the largest T after
    20 s with everything of §11 on (the bench's run), well within 1e-5."""
    from bench.bench_simulate import EVERYTHING_ON

    r = simulate(Scenario(**EVERYTHING_ON))
    assert _near_sci(np.abs(r.energy_residual).max() / r.kinetic_energy.max(), "3e-6")


# ---- a friction circle at every wheel, with the loads the plant's forces make (docs/physics.md §11) ----
def _line(accel: float, v0: float, duration: float):
    """A straight run at μ = 0.1 that asks more drive (accel > 0) or braking than the front wheel has."""
    changes = {
        "trajectory": {"kind": "line", "v0": v0, "accel": accel},
        "vehicle": {"mu": 0.1},
        "initial": {"lateral": 0.0},
        "duration": duration,
    }
    return simulate(Scenario(**changes)), simulate(Scenario(plant={"kind": "friction"}, **changes))


def _within_circles(r) -> None:
    """Sample by sample: every wheel's total friction force (along and across it) within μN_j with its
    loaded N_j, no grip off the ground, and every wheel's friction power never positive."""
    F, N = r.friction_forces, r.plant_loads
    mu = np.asarray(r.scenario.plant_vehicle().wheel_mu)
    assert np.all(N >= 0.0)
    assert np.all(np.hypot(F[:, :, 0], F[:, :, 1]) <= mu * N * (1.0 + 1e-12))
    assert np.all(F[N == 0.0] == 0.0)
    across = r.slip_speed[:, [0, 1, 1]]
    power = F[:, :, 0] * r.slip_long + F[:, :, 1] * across
    assert np.all(power <= 0.0)
    assert np.nanmax(r.friction_used) <= 1.0 + 1e-12


def test_the_front_wheel_spins_under_more_drive_than_its_grip():
    """Asked for 2 m/s² at μ = 0.1 the front wheel spins (its contact slips backward) and the robot gains
    only about μ N_f / m; the controller measures its speed with the idle rear wheels' encoders
    (docs/physics.md §11), which roll: it is not misled about its speed, only about grip."""
    rigid, r = _line(2.0, 0.5, 2.0)
    _within_circles(r)
    v = r.scenario.plant_vehicle()
    assert r.front_slip_long.min() < -1.0 and r.sliding[:, 0].mean() > 0.9  # spins: r_f φ̇_f far above v_w
    assert r.state[-1, 4] < 0.5 * rigid.state[-1, 4]
    odometry = 0.5 * v.r_w * (r.q_dot[:, 5] + r.q_dot[:, 6])
    assert np.abs(odometry - r.state[:, 4]).max() < 1e-3 and not r.sliding[:, 1:].any()
    assert np.abs(r.energy_residual).max() < 1e-5 * r.kinetic_energy.max()


def test_the_controller_measures_the_speed_with_the_rear_wheels_encoders():
    """docs/physics.md §11: the measured u is ``r_w (φ̇_r + φ̇_l)/2``. In the wheel-slides preset the
    inner rear wheel lifts at the start and spins on freely: the encoders then misread the speed, and
    the torques the controller commanded are the tracking law's on that reading, not on the body's u."""
    from wmr_core.controllers.tracking import tracking_law
    from wmr_core.presets import PRESETS

    r = simulate(PRESETS.get("wheel-slides").scenario.model_copy(update={"duration": 0.3}))
    v, ctrl = r.scenario.vehicle, r.scenario.controller
    odometry = 0.5 * v.r_w * (r.q_dot[:, 5] + r.q_dot[:, 6])
    k = int(np.argmax(np.abs(odometry - r.state[:, 4])))
    assert abs(odometry[k] - r.state[k, 4]) > 1e-3
    c = v.reduced_constants()

    def law(u: float) -> np.ndarray:
        x, y, theta, alpha, _, alpha_dot = r.state[k, :6]
        ref = np.ascontiguousarray(r.reference[:, k, :])
        return np.array(tracking_law(c, ctrl.lam, ctrl.k_s, ctrl.eps, x, y, theta, alpha, u, alpha_dot, ref)[:2])

    np.testing.assert_allclose(r.commanded_tau[k], law(odometry[k]), rtol=1e-9, atol=1e-12)
    assert np.abs(r.commanded_tau[k] - law(r.state[k, 4])).max() > 1e-6


def test_the_front_wheel_turns_against_the_ground_under_more_braking_than_its_grip():
    rigid, r = _line(-2.0, 3.0, 1.2)
    _within_circles(r)
    assert r.front_slip_long.max() > 1.0 and r.sliding[:, 0].mean() > 0.9
    assert r.state[-1, 4] > 2.0 * rigid.state[-1, 4]  # it cannot stop as fast as the rolling robot
    assert np.abs(r.energy_residual).max() < 1e-5 * r.kinetic_energy.max()


def test_a_lifted_wheel_has_no_grip_and_the_plant_runs_on():
    """The wheel-slides preset (λ = 10, h = 0.3 m) lifts the inner rear wheel at the start: its load is
    zero, it carries no lateral force, the plant runs to the end and the contact report says it tips."""
    from wmr_core.presets import PRESETS

    r = simulate(PRESETS.get("wheel-slides").scenario.model_copy(update={"duration": 2.0}))
    assert r.status == "completed"
    _within_circles(r)
    lifted = r.plant_loads[:, 1] == 0.0
    assert lifted.any() and np.all(r.friction_forces[lifted, 1, 1] == 0.0)
    assert r.contact.tips_at is not None


def test_the_contact_report_of_a_friction_run():
    """The demand (the rolling closed forms on the recorded motion, above 1 where the plant slid) beside
    the friction the plant used (at most 1 at the front) and where each wheel slid."""
    r = simulate(Scenario(plant={"kind": "friction"}, controller={"lam": 10.0}, duration=1.0))
    front = r.contact.wheels[0]
    assert front.peak_demand > 1.0 and front.peak_used is not None and front.peak_used <= 1.0 + 1e-12
    assert front.time_slid == pytest.approx(r.sliding[:, 0].sum() * r.scenario.dt) and front.first_slid is not None
    assert any(line.startswith("front wheel slid for") for line in r.contact.summary_lines())
    assert r.contact.as_dict()["wheels"]["front"]["peak_used"] == front.peak_used
    rolling = simulate(Scenario(controller={"lam": 10.0}, duration=1.0)).contact.wheels[0]
    assert rolling.peak_used is None and rolling.time_slid is None
    from wmr_core.sweep.metrics import peak_friction_used, time_slid

    assert peak_friction_used(r) == pytest.approx(np.nanmax(r.friction_used)) and time_slid(r) > 0.1
    assert np.isnan(peak_friction_used(simulate(Scenario(duration=0.5))))


#: Sliding runs whose every wheel is checked against its circle sample by sample (docs/physics.md §11).
CIRCLE_RUNS = {
    "λ = 10": {"controller": {"lam": 10.0}, "duration": 2.0},
    "λ = 10, μ = 0.2": {"controller": {"lam": 10.0}, "vehicle": {"mu": 0.2}, "duration": 2.0},
    "μ = 0.05, default circle": {"vehicle": {"mu": 0.05}, "duration": 5.0},
    "λ = 10, μ = 5, v_ε = 3 mm/s": {
        "controller": {"lam": 10.0},
        "vehicle": {"mu": 5.0},
        "plant": {"kind": "friction", "v_eps": 3e-3},
        "duration": 2.0,
    },
}


@pytest.mark.parametrize("name", CIRCLE_RUNS)
def test_every_wheel_stays_within_its_friction_circle(name: str) -> None:
    """Each wheel's total friction force (along and across) ≤ μN_j with its loaded N_j, its friction
    power ≤ 0, sample by sample; the energy balance closes (docs/physics.md §11)."""
    changes = {"plant": {"kind": "friction"}, **CIRCLE_RUNS[name]}
    r = simulate(Scenario(**changes))
    assert r.t.size > 1000
    _within_circles(r)
    assert np.abs(r.energy_residual).max() < 1e-5 * r.kinetic_energy.max()


def test_on_a_slippery_circle_every_wheel_slides_and_is_reported():
    """μ = 0.05 on the default circle: all three wheels slide; the contact report, the summary lines and
    the sweep metrics name each wheel, the rear ones too (their slips are their own)."""
    from wmr_core.sweep.metrics import peak_friction_used, time_slid

    r = simulate(Scenario(plant={"kind": "friction"}, vehicle={"mu": 0.05}, duration=5.0))
    assert r.sliding.mean(axis=0).min() > 0.9
    for wheel in r.contact.wheels:
        assert wheel.time_slid is not None and wheel.time_slid > 3.0 and wheel.peak_used <= 1.0 + 1e-12
        assert any(line.startswith(f"{wheel.wheel} wheel slid for") for line in r.contact.summary_lines())
    lines = r.summary().robustness.lines
    assert any(line.startswith("right rear wheel slides") for line in lines)
    assert any(line.startswith("left rear wheel slides") for line in lines)
    assert time_slid(r) > 3.0 and peak_friction_used(r) == pytest.approx(1.0, abs=1e-6)


def test_in_stick_the_rear_circles_split_the_lateral_force_by_load():
    """docs/physics.md §10, §11: on the default circle in steady state (t > 10 s) the two rear wheels'
    lateral forces are in the ratio of their loads and both use 0.290 of their grip; a 50/50 split of
    the same force would ask 0.504 of the inner (right) wheel."""
    r = simulate(Scenario(plant={"kind": "friction"}))
    steady = r.t > 10.0
    F, N, used = r.friction_forces[steady], r.plant_loads[steady], r.friction_used[steady]
    np.testing.assert_allclose(F[:, 1, 1] / F[:, 2, 1], N[:, 1] / N[:, 2], rtol=1e-9)
    assert _near(used[:, 1].mean(), "0.290") and _near(used[:, 2].mean(), "0.290")
    mu = r.scenario.vehicle.mu
    half = np.hypot(F[:, 1, 0], 0.5 * (F[:, 1, 1] + F[:, 2, 1])) / (mu * N[:, 1])
    assert _near(half.mean(), "0.504")
