"""Dynamics: the paper's model (12) and the exact model of docs/physics.md §3, their closed forms and examples (§2-§5)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wmr_core._jit import uncompiled
from wmr_core.dynamics import (
    DynamicsResult,
    forward_dynamics,
    input_matrix,
    inverse_dynamics,
    kinetic_energy_exact,
    kinetic_energy_paper,
    kkt_solve,
    mass_matrix,
    multipliers,
    torques_eq16,
    torques_eq20,
    velocity_terms,
)
from wmr_core.kinematics import constraint_matrix, constraint_residuals, q_ddot_from_nu, q_dot_from_nu
from wmr_core.params import PaperModelError, VehicleParams
from wmr_core.reduced import reduced_terms

V = VehicleParams()
HEAVY_FRONT = VehicleParams(m_f=15.0, m_r=3.0, m_l=3.0)  # k = +4.2 kg m (docs/physics.md §3)
K_ZERO = VehicleParams(m_f=3.0)  # m_f l_f = (m_r + m_l) l_r, k = 0 (docs/physics.md §3)
UNEQUAL = VehicleParams(m_r=2.0, m_l=3.0)
UNEQUAL_I = VehicleParams(m_r=2.0, m_l=3.0, I_r=0.01, I_l=0.03)
N = 300
REL = 1e-9


def random_states(seed: int, n: int = N):
    """Random constrained states: q (|alpha| < 1.2), nu, and torques tau."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3.0, 3.0, size=(n, 7))
    q[:, 3] = rng.uniform(-1.2, 1.2, size=n)
    nu = np.column_stack([rng.uniform(-4.0, 4.0, n), rng.uniform(-3.0, 3.0, n)])
    tau = np.column_stack([rng.uniform(-10.0, 10.0, n), rng.uniform(-0.5, 0.5, n)])
    return q, nu, tau


def assert_close_rel(actual: np.ndarray, expected: np.ndarray, rel: float = REL) -> None:
    """|actual - expected| <= rel * max(1, |expected|) per state (last axis is the vector)."""
    scale = np.maximum(1.0, np.abs(expected).max(axis=-1, keepdims=True))
    err = np.abs(actual - expected) / scale
    assert err.max() <= rel, f"max relative error {err.max():.3e} > {rel:.1e}"


def kkt_states(vehicle: VehicleParams, model: str, seed: int):
    q, nu, tau = random_states(seed)
    q_dot = q_dot_from_nu(vehicle, q, nu)
    q_ddot, lam = kkt_solve(vehicle, q, q_dot, tau, model)
    return q, nu, tau, q_dot, q_ddot, lam


def paper_eq13_as_printed(vehicle: VehicleParams, q, q_dot, q_ddot) -> np.ndarray:
    """(13) as printed: l_r where I belongs (erratum 2)."""
    th = q[..., 2]
    cdd_t = q_ddot[..., 0] * np.cos(th) + q_ddot[..., 1] * np.sin(th)
    base = cdd_t + vehicle.l_r * q_dot[..., 2] ** 2
    f = vehicle.l_r / vehicle.r_w**2
    return np.stack([f * (base + vehicle.d * q_ddot[..., 2]), f * (base - vehicle.d * q_ddot[..., 2])], axis=-1)


# ---- the paper's examples (docs/physics.md §5) --------------------------------------------------------


@pytest.mark.parametrize("model", ["paper", "exact"])
@pytest.mark.parametrize("u", [0.0, 0.5, 3.0])
def test_example_a_constant_acceleration(model: str, u: float) -> None:
    a, v = 0.5, V
    q = np.array([0.25 * u * u / a, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0])
    res = inverse_dynamics(v, q, [u, 0.0], [a, 0.0], model)
    expected_tau_f = a * (v.r_f * v.m + v.I_f / v.r_f + 2 * v.I * v.r_f / v.r_w**2)
    assert expected_tau_f == pytest.approx(2.95, rel=1e-14)
    assert expected_tau_f == pytest.approx(a * (v.c4 + v.r_f / v.l_a * v.c2), rel=1e-14)  # §5 via (20)
    np.testing.assert_allclose(res.tau, [2.95, 0.0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(res.multipliers, [-29.0, 0.0, 0.5, 0.5, 0.0], rtol=1e-13, atol=1e-13)
    assert res.multipliers[0] == pytest.approx(-(v.m * a + 2 * v.I * a / v.r_w**2), rel=1e-14)
    fwd = forward_dynamics(v, q, [u, 0.0], [2.95, 0.0], model)
    np.testing.assert_allclose(fwd.nu_dot, [a, 0.0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(fwd.q_ddot, [a, 0, 0, 0, a / v.r_f, a / v.r_w, a / v.r_w], rtol=1e-13, atol=1e-15)


def test_example_a_from_rest_follows_the_parabola() -> None:
    """Constant torque 2.95 N m from rest: x = a t²/2, y = theta = alpha = 0 (docs/physics.md §5a)."""

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        res = forward_dynamics(V, s[:7], s[7:], [2.95, 0.0], "exact")
        return np.concatenate([q_dot_from_nu(V, s[:7], s[7:]), res.nu_dot])

    sol = solve_ivp(rhs, (0.0, 2.0), np.zeros(9), method="DOP853", rtol=1e-12, atol=1e-12, t_eval=[1.0, 2.0])
    np.testing.assert_allclose(sol.y[0], 0.25 * sol.t**2, rtol=1e-12)
    assert np.abs(sol.y[1:4]).max() < 1e-14


CIRCLE_R = 2.0
THETA0 = float(np.arcsin(V.l_r / CIRCLE_R))
ALPHA_B = float(np.arctan(-V.l_a / (CIRCLE_R * np.cos(THETA0))))
U_B = CIRCLE_R * np.cos(THETA0)
Q_B = np.array([0.0, 0.0, np.pi / 2 + THETA0, ALPHA_B, 0.0, 0.0, 0.0])


def test_example_b_geometry() -> None:
    assert pytest.approx(0.15056827, abs=5e-9) == THETA0
    assert pytest.approx(-0.34023848, abs=5e-9) == ALPHA_B
    assert pytest.approx(1.977372, abs=5e-7) == U_B
    q_dot = q_dot_from_nu(V, Q_B, [U_B, 0.0])
    # on the circle x = R(1 - cos t), y = R sin t at t = 0: c_dot = (0, R), theta_dot = -1
    np.testing.assert_allclose(q_dot[:4], [0.0, CIRCLE_R, -1.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(q_dot[4:], [20.976, 17.274, 22.274], atol=5e-4)
    assert np.abs(constraint_residuals(V, Q_B, q_dot)).max() < 1e-14


@pytest.mark.parametrize(
    "model,expected",
    [("paper", [0.0, -50.343, 0.0, 0.0, 63.276]), ("exact", [0.0, -49.144, 0.0, 0.0, 64.406])],
)
def test_example_b_circle(model: str, expected: list[float]) -> None:
    res = inverse_dynamics(V, Q_B, [U_B, 0.0], [0.0, 0.0], model)
    assert np.abs(res.tau).max() < 1e-9
    np.testing.assert_allclose(res.multipliers, expected, rtol=0, atol=5e-4)
    fwd = forward_dynamics(V, Q_B, [U_B, 0.0], [0.0, 0.0], model)
    assert np.abs(fwd.nu_dot).max() < 1e-12
    # the KKT solve with zero torque: the same multipliers, and the circle's centripetal acceleration
    q_ddot, lam = kkt_solve(V, Q_B, q_dot_from_nu(V, Q_B, [U_B, 0.0]), [0.0, 0.0], model)
    assert_close_rel(lam, res.multipliers)
    np.testing.assert_allclose(q_ddot[:2], [CIRCLE_R, 0.0], atol=1e-12)  # c_ddot of R(1 - cos t), R sin t at t = 0


# ---- closed forms against the KKT solve of (12) --------------------------------------------


@pytest.mark.parametrize("vehicle", [V, HEAVY_FRONT], ids=["default", "heavy-front"])
@pytest.mark.parametrize("model", ["paper", "exact"])
def test_multipliers_closed_forms_match_kkt(vehicle: VehicleParams, model: str) -> None:
    q, _, _, q_dot, q_ddot, lam = kkt_states(vehicle, model, 11)
    assert_close_rel(multipliers(vehicle, q, q_dot, q_ddot, model), lam)


@pytest.mark.parametrize("vehicle", [UNEQUAL, UNEQUAL_I], ids=["m", "m-and-I"])
def test_exact_multipliers_unequal_rear_wheels_match_kkt(vehicle: VehicleParams) -> None:
    q, _, _, q_dot, q_ddot, lam = kkt_states(vehicle, "exact", 12)
    assert_close_rel(multipliers(vehicle, q, q_dot, q_ddot, "exact"), lam)


@pytest.mark.parametrize("vehicle", [V, HEAVY_FRONT], ids=["default", "heavy-front"])
def test_paper_torques_16_and_20_match_kkt(vehicle: VehicleParams) -> None:
    q, _, tau, q_dot, q_ddot, _ = kkt_states(vehicle, "paper", 13)
    assert_close_rel(torques_eq16(vehicle, q, q_dot, q_ddot), tau)
    assert_close_rel(torques_eq20(vehicle, q, q_dot, q_ddot), tau)


def test_printed_eq13_is_wrong() -> None:
    """Erratum 2: with l_r instead of I the rear multipliers are far off; the corrected form is not."""
    q, _, _, q_dot, q_ddot, lam = kkt_states(V, "paper", 14)
    printed = paper_eq13_as_printed(V, q, q_dot, q_ddot)
    assert np.abs(printed - lam[:, 2:4]).max() > 10.0  # N
    with pytest.raises(AssertionError):
        assert_close_rel(printed, lam[:, 2:4])
    assert_close_rel(multipliers(V, q, q_dot, q_ddot, "paper")[:, 2:4], lam[:, 2:4])


@pytest.mark.parametrize(
    "vehicle,model",
    [(V, "paper"), (V, "exact"), (HEAVY_FRONT, "paper"), (HEAVY_FRONT, "exact"), (UNEQUAL_I, "exact")],
    ids=["paper", "exact", "paper-heavy-front", "exact-heavy-front", "exact-unequal"],
)
def test_reduced_forward_and_inverse_dynamics_match_kkt(vehicle: VehicleParams, model: str) -> None:
    """The public API (reduced model + closed forms) against the full KKT solve; unequal wheels: exact only."""
    q, nu, tau, _, q_ddot, lam = kkt_states(vehicle, model, 15)
    for i in range(0, N, 5):
        fwd = forward_dynamics(vehicle, q[i], nu[i], tau[i], model)
        assert_close_rel(fwd.q_ddot, q_ddot[i])
        assert_close_rel(fwd.multipliers, lam[i])
        inv = inverse_dynamics(vehicle, q[i], nu[i], fwd.nu_dot, model)
        assert_close_rel(inv.tau, tau[i])
        assert_close_rel(inv.multipliers, lam[i])


# ---- paper vs exact (docs/physics.md §3) --------------------------------------------------------------


@pytest.mark.parametrize("vehicle", [V, HEAVY_FRONT], ids=["default", "heavy-front"])
def test_paper_and_exact_same_motion_and_torques(vehicle: VehicleParams) -> None:
    q, nu, tau = random_states(16)
    q_dot = q_dot_from_nu(vehicle, q, nu)
    qdd_p, lam_p = kkt_solve(vehicle, q, q_dot, tau, "paper")
    qdd_e, lam_e = kkt_solve(vehicle, q, q_dot, tau, "exact")
    assert_close_rel(qdd_e, qdd_p)
    assert_close_rel(lam_e[:, [0, 2, 3]], lam_p[:, [0, 2, 3]])
    # λ2, λ5 differ by the §3 shifts
    th, al = q[:, 2], q[:, 3]
    u = q_dot[:, 0] * np.cos(th) + q_dot[:, 1] * np.sin(th)
    thd, thdd, k, l_a = q_dot[:, 2], qdd_p[:, 2], vehicle.k, vehicle.l_a
    shift = np.column_stack([k * thd * u / (l_a * np.cos(al)), -k * thdd + k * thd * u / l_a])
    assert_close_rel(lam_e[:, [1, 4]] - lam_p[:, [1, 4]], shift)
    assert np.abs(shift).max() > 1.0  # the shift is not trivially small for these states
    for i in range(0, N, 10):
        t_p = inverse_dynamics(vehicle, q[i], nu[i], [1.0, -2.0], "paper").tau
        t_e = inverse_dynamics(vehicle, q[i], nu[i], [1.0, -2.0], "exact").tau
        np.testing.assert_array_equal(t_p, t_e)  # the same reduced model (§3, §4)
        assert_close_rel(torques_eq16(vehicle, q[i], q_dot[i], q_ddot_from_nu(vehicle, q[i], nu[i], [1.0, -2.0])), t_e)


def test_difference_force_is_a_pure_constraint_reaction() -> None:
    """Spec §3: (M_ex - M_p) q_ddot + C_ex = A^T mu with mu = (0, mu2, 0, 0, mu5)."""
    v = HEAVY_FRONT
    q, nu, _ = random_states(17)
    q_dot = q_dot_from_nu(v, q, nu)
    q_ddot = q_ddot_from_nu(v, q, nu, np.random.default_rng(0).normal(size=(N, 2)))
    delta = np.einsum("nij,nj->ni", mass_matrix(v, q, "exact") - mass_matrix(v, q, "paper"), q_ddot)
    delta += velocity_terms(v, q, q_dot, "exact")
    th, al = q[:, 2], q[:, 3]
    u = q_dot[:, 0] * np.cos(th) + q_dot[:, 1] * np.sin(th)
    mu = np.zeros((N, 5))
    mu[:, 1] = -v.k * q_dot[:, 2] * u / (v.l_a * np.cos(al))
    mu[:, 4] = v.k * q_ddot[:, 2] - v.k * q_dot[:, 2] * u / v.l_a
    assert_close_rel(np.einsum("nji,nj->ni", constraint_matrix(v, q), mu), delta, rel=1e-12)


def test_k_zero_all_multipliers_coincide() -> None:
    v = K_ZERO
    assert v.k == pytest.approx(0.0, abs=1e-15) and v.J_prime == pytest.approx(v.J, rel=1e-15)
    q, nu, tau = random_states(18)
    q_dot = q_dot_from_nu(v, q, nu)
    qdd_p, lam_p = kkt_solve(v, q, q_dot, tau, "paper")
    qdd_e, lam_e = kkt_solve(v, q, q_dot, tau, "exact")
    assert_close_rel(lam_e, lam_p)
    assert_close_rel(multipliers(v, q, q_dot, qdd_p, "exact"), multipliers(v, q, q_dot, qdd_p, "paper"), rel=1e-14)
    # and with the default vehicle (k = -0.4) they do not
    q_dot = q_dot_from_nu(V, q, nu)
    _, lp = kkt_solve(V, q, q_dot, tau, "paper")
    _, le = kkt_solve(V, q, q_dot, tau, "exact")
    assert np.abs(lp - le).max() > 0.1


# ---- unequal rear wheels (docs/physics.md §3, §9) -----------------------------------------------------


@pytest.mark.parametrize(
    "call",
    [
        lambda v: inverse_dynamics(v, np.zeros(7), [1.0, 0.0], [0.0, 0.0]),
        lambda v: forward_dynamics(v, np.zeros(7), [1.0, 0.0], [0.0, 0.0], "paper"),
        lambda v: multipliers(v, np.zeros(7), np.zeros(7), np.zeros(7), "paper"),
        lambda v: mass_matrix(v, np.zeros(7), "paper"),
        lambda v: kkt_solve(v, np.zeros(7), np.zeros(7), np.zeros(2), "paper"),
        lambda v: torques_eq16(v, np.zeros(7), np.zeros(7), np.zeros(7)),
        lambda v: torques_eq20(v, np.zeros(7), np.zeros(7), np.zeros(7)),
        lambda v: kinetic_energy_paper(v, np.zeros(7), np.zeros(7)),
    ],
)
def test_paper_model_with_unequal_rear_wheels_raises(call) -> None:
    with pytest.raises(PaperModelError, match="m_r"):
        call(UNEQUAL)


def test_exact_model_unequal_rear_wheels_differs_from_symmetric_formulas() -> None:
    """The exact q_ddot really depends on the asymmetry: equal-wheel vehicle with same totals differs."""
    q, nu, tau = random_states(19)
    sym = UNEQUAL.model_copy(update={"m_r": 2.5, "m_l": 2.5})
    qd_u, qd_s = q_dot_from_nu(UNEQUAL, q, nu), q_dot_from_nu(sym, q, nu)
    qdd_u, _ = kkt_solve(UNEQUAL, q, qd_u, tau, "exact")
    qdd_s, _ = kkt_solve(sym, q, qd_s, tau, "exact")
    assert np.abs(qdd_u - qdd_s).max() > 1e-2


# ---- energy (docs/physics.md §3, §4) ------------------------------------------------------------------


@pytest.mark.parametrize(
    "vehicle,model",
    [(V, "paper"), (V, "exact"), (HEAVY_FRONT, "exact"), (UNEQUAL_I, "exact")],
    ids=["paper", "exact", "exact-heavy-front", "exact-unequal"],
)
def test_power_balance_along_forward_dynamics(vehicle: VehicleParams, model: str) -> None:
    """dT/dt = q_dot^T M q_ddot + ½ q_dot^T M_dot q_dot equals tau_f phi_f_dot + tau_alpha alpha_dot (docs/physics.md §4)."""
    q, nu, tau = random_states(20, 100)
    q_dot = q_dot_from_nu(vehicle, q, nu)
    q_ddot = np.array([forward_dynamics(vehicle, q[i], nu[i], tau[i], model).q_ddot for i in range(len(q))])
    M = mass_matrix(vehicle, q, model)
    h = 1e-6
    M_dot = (mass_matrix(vehicle, q + h * q_dot, model) - mass_matrix(vehicle, q - h * q_dot, model)) / (2 * h)
    dT = np.einsum("ni,nij,nj->n", q_dot, M, q_ddot) + 0.5 * np.einsum("ni,nij,nj->n", q_dot, M_dot, q_dot)
    power = tau[:, 0] * q_dot[:, 4] + tau[:, 1] * nu[:, 1]
    scale = np.abs(tau).max(axis=1) * np.abs(q_dot).max(axis=1) + 1.0
    assert (np.abs(dT - power) / scale).max() < 1e-8
    # the tempting tau_alpha (theta_dot + alpha_dot) is wrong by tau_alpha theta_dot
    tempting = tau[:, 0] * q_dot[:, 4] + tau[:, 1] * (q_dot[:, 2] + nu[:, 1])
    assert (np.abs(dT - tempting) / scale).max() > 1e-3
    np.testing.assert_allclose(tempting - dT, tau[:, 1] * q_dot[:, 2], rtol=1e-6, atol=1e-8 * scale.max())


@pytest.mark.parametrize("vehicle", [V, UNEQUAL_I], ids=["default", "unequal"])
def test_energy_balance_along_integrated_trajectory(vehicle: VehicleParams) -> None:
    """The §4 open-loop torques, 4 s: T_ex(t) - T_ex(0) = ∫ (tau_f phi_f_dot + tau_alpha alpha_dot) dt."""

    def torques(t: float) -> np.ndarray:
        return np.array([1.5 * np.sin(0.7 * t) + 0.5, 0.003 * np.sin(1.1 * t)])

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        q, nu, tau = s[:7], s[7:9], torques(t)
        q_dot = q_dot_from_nu(vehicle, q, nu)
        res = forward_dynamics(vehicle, q, nu, tau, "exact")
        return np.concatenate([q_dot, res.nu_dot, [tau[0] * q_dot[4] + tau[1] * nu[1], tau[1] * q_dot[2]]])

    s0 = np.zeros(11)
    s0[7] = 1.0
    t_eval = np.linspace(0.0, 4.0, 41)
    sol = solve_ivp(rhs, (0.0, 4.0), s0, method="DOP853", rtol=1e-11, atol=1e-11, t_eval=t_eval)
    assert sol.success
    q, nu = sol.y[:7].T, sol.y[7:9].T
    T = kinetic_energy_exact(vehicle, q, q_dot_from_nu(vehicle, q, nu))
    err = T - T[0] - sol.y[9]
    assert np.abs(err).max() < 1e-8 * T.max()
    defect = sol.y[10]  # ∫ tau_alpha theta_dot: what the tempting formula would add
    assert np.abs(defect).max() > 1e3 * np.abs(err).max()
    assert np.ptp(T) > 1.0  # the torques do real work


def test_kinetic_energies() -> None:
    rng = np.random.default_rng(21)
    q, q_dot = rng.normal(size=(50, 7)), rng.normal(size=(50, 7))  # arbitrary, not admissible
    for vehicle in (V, HEAVY_FRONT, UNEQUAL_I):
        T = kinetic_energy_exact(vehicle, q, q_dot)
        np.testing.assert_allclose(T, 0.5 * np.einsum("ni,nij,nj->n", q_dot, mass_matrix(vehicle, q, "exact"), q_dot))
    for vehicle in (V, HEAVY_FRONT):
        Tp = kinetic_energy_paper(vehicle, q, q_dot)
        np.testing.assert_allclose(Tp, 0.5 * np.einsum("ni,nij,nj->n", q_dot, mass_matrix(vehicle, q, "paper"), q_dot))
        # §3: T_ex - T_p = k theta_dot g1, g1 the residual of (1)
        g1 = constraint_residuals(vehicle, q, q_dot)[:, 0]
        dT = kinetic_energy_exact(vehicle, q, q_dot) - Tp
        np.testing.assert_allclose(dT, vehicle.k * q_dot[:, 2] * g1, atol=1e-12)
    # on admissible velocities both equal T* of §4
    q, nu, _ = random_states(22)
    for vehicle in (V, HEAVY_FRONT):
        q_dot = q_dot_from_nu(vehicle, q, nu)
        M_uu, M_ua, M_aa = uncompiled(reduced_terms)(vehicle.reduced_constants(), q[:, 3], nu[:, 0], nu[:, 1])[:3]
        T_star = 0.5 * M_uu * nu[:, 0] ** 2 + M_ua * nu[:, 0] * nu[:, 1] + 0.5 * M_aa * nu[:, 1] ** 2
        np.testing.assert_allclose(kinetic_energy_exact(vehicle, q, q_dot), T_star, rtol=1e-12)
        np.testing.assert_allclose(kinetic_energy_paper(vehicle, q, q_dot), T_star, rtol=1e-12)


# ---- vectorisation, result type, bad input -------------------------------------------------


def test_multipliers_vectorised_over_a_long_time_series() -> None:
    n = 20000
    q, nu, tau = random_states(23, n)
    for vehicle, model in ((V, "paper"), (V, "exact"), (UNEQUAL_I, "exact")):
        q_dot = q_dot_from_nu(vehicle, q, nu)
        q_ddot, lam = kkt_solve(vehicle, q, q_dot, tau, model)
        grid = [a.reshape(100, 200, 7) for a in (q, q_dot, q_ddot)]
        closed = multipliers(vehicle, *grid, model)
        assert closed.shape == (100, 200, 5)
        assert_close_rel(closed.reshape(n, 5), lam)
    assert torques_eq20(V, q, q_dot_from_nu(V, q, nu), q_ddot).shape == (n, 2)
    assert kinetic_energy_exact(V, q, q_dot).shape == (n,)


def test_matrices_shapes_and_input_matrix() -> None:
    E = input_matrix()
    assert E.shape == (7, 2)
    np.testing.assert_array_equal(E @ [3.0, 5.0], [0, 0, 0, 5.0, 3.0, 0, 0])  # Q_alpha = tau_alpha, Q_phi_f = tau_f
    q = np.zeros((4, 3, 7))
    assert mass_matrix(V, q, "exact").shape == (4, 3, 7, 7)
    assert velocity_terms(V, q, q, "paper").shape == (4, 3, 7)
    M = mass_matrix(V, np.array([0, 0, 0.3, 0.2, 0, 0, 0.0]), "exact")
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.abs(velocity_terms(V, q[0, 0], np.ones(7), "paper")).max() == 0.0


def test_dynamics_result() -> None:
    res = inverse_dynamics(V, (0, 0, 0.1, 0.2, 0, 0, 0), (1.0, 0.3), (0.2, -0.1))
    assert isinstance(res, DynamicsResult)
    assert res.tau.shape == (2,) and res.nu_dot.shape == (2,)
    assert res.multipliers.shape == (5,) and res.q_ddot.shape == (7,)
    np.testing.assert_array_equal(res.nu_dot, [0.2, -0.1])
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.tau = np.zeros(2)  # type: ignore[misc]


@pytest.mark.parametrize(
    "args,match",
    [
        ((np.zeros(6), [1.0, 0.0], [0.0, 0.0]), r"q must be a vector of length 7"),
        ((np.zeros((2, 7)), [1.0, 0.0], [0.0, 0.0]), r"q must be a vector of length 7, got shape \(2, 7\)"),
        ((np.zeros(7), [1.0, 0.0, 2.0], [0.0, 0.0]), r"nu must be a vector of length 2"),
        ((np.zeros(7), [1.0, 0.0], 0.0), r"must be a vector of length 2"),
        ((np.zeros(7), [np.nan, 0.0], [0.0, 0.0]), r"nu must be finite"),
    ],
)
def test_bad_inputs_single_state(args, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        inverse_dynamics(V, *args)
    with pytest.raises(ValueError, match=match.replace("nu_dot", "tau")):
        forward_dynamics(V, *args)


@pytest.mark.parametrize("model", ["Paper", "multibody", "", None, 3])
def test_unknown_model_raises_value_error(model) -> None:
    z7, z2 = np.zeros(7), np.zeros(2)
    calls = [
        lambda: inverse_dynamics(V, z7, z2, z2, model),
        lambda: forward_dynamics(V, z7, z2, z2, model),
        lambda: multipliers(V, z7, z7, z7, model),
        lambda: mass_matrix(V, z7, model),
        lambda: velocity_terms(V, z7, z7, model),
        lambda: kkt_solve(V, z7, z7, z2, model),
    ]
    for call in calls:
        with pytest.raises(ValueError, match=r"unknown model .*'paper'.*'exact'"):
            call()


def test_bad_shapes_vectorised() -> None:
    with pytest.raises(ValueError, match=r"tau must have shape \(\.\.\., 2\)"):
        kkt_solve(V, np.zeros(7), np.zeros(7), np.zeros(3), "paper")
    with pytest.raises(ValueError, match=r"q_ddot must have shape \(\.\.\., 7\)"):
        multipliers(V, np.zeros(7), np.zeros(7), np.zeros(2), "exact")


# ---- property-based: random vehicles and states --------------------------------------------

masses = st.floats(0.5, 100.0)
lengths = st.floats(0.05, 2.0)
inertias = st.floats(1e-3, 10.0)


@st.composite
def vehicles(draw) -> VehicleParams:
    equal = draw(st.booleans())
    m_r, I_r = draw(masses), draw(inertias)
    return VehicleParams(
        m1=draw(masses),
        J1=draw(st.floats(0.0, 50.0)),
        m_f=draw(masses),
        m_r=m_r,
        m_l=m_r if equal else draw(masses),
        I_f=draw(inertias),
        I_r=I_r,
        I_l=I_r if equal else draw(inertias),
        J_f1=draw(inertias),
        J_r1=draw(st.floats(0.0, 10.0)),
        J_l1=draw(st.floats(0.0, 10.0)),
        r_f=draw(lengths),
        r_w=draw(lengths),
        l_f=draw(lengths),
        l_r=draw(lengths),
        d=draw(lengths),
    )


@st.composite
def states(draw):
    q = np.array([draw(st.floats(-10, 10)) for _ in range(3)] + [draw(st.floats(-1.2, 1.2))] + [0.0, 1.0, -1.0])
    nu = np.array([draw(st.floats(-5, 5)), draw(st.floats(-3, 3))])
    tau = np.array([draw(st.floats(-50, 50)), draw(st.floats(-5, 5))])
    return q, nu, tau


def models_for(vehicle: VehicleParams) -> list[str]:
    return ["paper", "exact"] if vehicle.rear_wheels_equal else ["exact"]


PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(vehicles(), states())
def test_property_round_trip(vehicle: VehicleParams, state) -> None:
    q, nu, tau = state
    for model in models_for(vehicle):
        fwd = forward_dynamics(vehicle, q, nu, tau, model)
        inv = inverse_dynamics(vehicle, q, nu, fwd.nu_dot, model)
        assert_close_rel(inv.tau, tau, rel=1e-9)
        assert_close_rel(inv.multipliers, fwd.multipliers, rel=1e-9)
        np.testing.assert_array_equal(inv.q_ddot, fwd.q_ddot)


@PROPERTY
@given(vehicles(), states())
def test_property_closed_forms_match_kkt(vehicle: VehicleParams, state) -> None:
    q, nu, tau = state
    q_dot = q_dot_from_nu(vehicle, q, nu)
    for model in models_for(vehicle):
        q_ddot, lam = kkt_solve(vehicle, q, q_dot, tau, model)
        fwd = forward_dynamics(vehicle, q, nu, tau, model)
        # scale by the size of the inertial forces, which sets the rounding of both solutions
        scale = max(1.0, np.abs(lam).max(), vehicle.m * np.abs(q_ddot).max())
        assert np.abs(fwd.q_ddot - q_ddot).max() <= 1e-9 * max(1.0, np.abs(q_ddot).max())
        assert np.abs(fwd.multipliers - lam).max() <= 1e-9 * scale
        assert np.abs(multipliers(vehicle, q, q_dot, q_ddot, model) - lam).max() <= 1e-9 * scale
        if model == "paper":
            tscale = max(1.0, np.abs(tau).max(), vehicle.r_f * scale)  # tau_f = I_f phi_f_ddot - r_f lambda_1
            assert np.abs(torques_eq16(vehicle, q, q_dot, q_ddot) - tau).max() <= 1e-9 * tscale
            assert np.abs(torques_eq20(vehicle, q, q_dot, q_ddot) - tau).max() <= 1e-9 * tscale
