"""Rolling constraints, the kinematic map S(q) and the reduced model built from them (docs/physics.md §1, §2, §4)."""

from __future__ import annotations

import numpy as np
import pytest

from wmr_core._jit import uncompiled
from wmr_core.dynamics import input_matrix, mass_matrix, velocity_terms
from wmr_core.kinematics import (
    S_dot_nu,
    S_matrix,
    constraint_bias,
    constraint_matrix,
    constraint_residuals,
    q_ddot_from_nu,
    q_dot_from_nu,
)
from wmr_core.params import VehicleParams
from wmr_core.reduced import reduced_terms

V = VehicleParams()
UNEQUAL = VehicleParams(m_r=2.0, m_l=3.0, I_r=0.01, I_l=0.03)
N = 300


def random_states(seed: int, n: int = N) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random ``q`` (|alpha| < 1.2), ``nu`` and ``nu_dot``."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3.0, 3.0, size=(n, 7))
    q[:, 3] = rng.uniform(-1.2, 1.2, size=n)
    return q, rng.normal(0.0, 2.0, size=(n, 2)), rng.normal(0.0, 3.0, size=(n, 2))


def matvec(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", M, x)


def test_residuals_are_the_printed_constraints() -> None:
    """Residual order (1)..(5) and the printed equations of docs/physics.md §1 for an arbitrary (inadmissible) q_dot."""
    rng = np.random.default_rng(0)
    q, qd = rng.normal(size=7), rng.normal(size=7)
    x, y, th, al = q[:4]
    xd, yd, thd, ad, pf, pr, pl = qd
    v = V
    expected = [
        -xd * np.sin(th) + yd * np.cos(th) - v.l_r * thd,  # (1)
        xd * np.cos(th + al) + yd * np.sin(th + al) + v.l_f * thd * np.sin(al) - v.r_f * pf,  # (2)
        xd * np.sin(th + al) - yd * np.cos(th + al) - v.l_f * thd * np.cos(al),  # (3)
        xd * np.cos(th) + yd * np.sin(th) + v.d * thd - v.r_w * pr,  # (4)
        xd * np.cos(th) + yd * np.sin(th) - v.d * thd - v.r_w * pl,  # (5)
    ]
    np.testing.assert_allclose(constraint_residuals(v, q, qd), expected, rtol=0, atol=1e-15)
    A = constraint_matrix(v, q)
    assert A.shape == (5, 7)
    np.testing.assert_allclose(A @ qd, np.array(expected)[[1, 2, 3, 4, 0]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("vehicle", [V, UNEQUAL], ids=["default", "unequal"])
def test_S_columns_satisfy_the_constraints(vehicle: VehicleParams) -> None:
    q, nu, _ = random_states(1)
    S = S_matrix(vehicle, q)
    assert S.shape == (N, 7, 2)
    for j in range(2):
        assert np.abs(constraint_residuals(vehicle, q, S[..., j])).max() < 1e-14
    assert np.abs(constraint_matrix(vehicle, q) @ S).max() < 1e-14
    # the printed first column (docs/physics.md §1) and q_dot = S nu
    T, th, al = np.tan(q[:, 3]), q[:, 2], q[:, 3]
    v = vehicle
    col1 = np.stack(
        [
            np.cos(th) - v.l_r * T / v.l_a * np.sin(th),
            np.sin(th) + v.l_r * T / v.l_a * np.cos(th),
            T / v.l_a,
            0 * T,
            1 / (v.r_f * np.cos(al)),
            (1 + v.d * T / v.l_a) / v.r_w,
            (1 - v.d * T / v.l_a) / v.r_w,
        ],
        axis=-1,
    )
    np.testing.assert_allclose(S[..., 0], col1, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(S[..., 1], np.broadcast_to(np.eye(7)[3], (N, 7)))
    np.testing.assert_allclose(q_dot_from_nu(v, q, nu), matvec(S, nu), rtol=1e-14, atol=1e-14)


def test_S_spans_the_kernel_of_A() -> None:
    """rank A = 5, so ker A is 2-dimensional and S (rank 2) spans it."""
    q, _, _ = random_states(2, 20)
    A, S = constraint_matrix(V, q), S_matrix(V, q)
    assert (np.linalg.matrix_rank(A) == 5).all() and (np.linalg.matrix_rank(S) == 2).all()


def test_q_ddot_satisfies_the_acceleration_constraints() -> None:
    q, nu, nu_dot = random_states(3)
    q_dot = q_dot_from_nu(V, q, nu)
    q_ddot = q_ddot_from_nu(V, q, nu, nu_dot)
    residual = matvec(constraint_matrix(V, q), q_ddot) + constraint_bias(V, q, q_dot)
    assert np.abs(residual).max() < 1e-12 * max(1.0, np.abs(q_ddot).max())


def test_bias_matches_printed_derivatives_6_to_10() -> None:
    """On constrained motion ``A q_ddot + bias = 0`` is (7), (8), (9), (10), (6) of docs/physics.md §1."""
    q, nu, nu_dot = random_states(4)
    v = V
    qd, qdd = q_dot_from_nu(v, q, nu), q_ddot_from_nu(v, q, nu, nu_dot)
    th, al = q[:, 2], q[:, 3]
    xd, yd, thd, ad, pfd = qd[:, :5].T
    xdd, ydd, thdd, add, pfdd, prdd, pldd = qdd.T
    ctd, std = np.cos(th + al), np.sin(th + al)
    eq6 = -xdd * np.sin(th) + ydd * np.cos(th) - thd * (xd * np.cos(th) + yd * np.sin(th)) - v.l_r * thdd
    eq7 = xdd * ctd + ydd * std - v.l_f * thd**2 * np.cos(al) + v.l_f * thdd * np.sin(al) - v.r_f * pfdd
    eq8 = -xdd * std + ydd * ctd + v.l_f * thd**2 * np.sin(al) + v.l_f * thdd * np.cos(al) - v.r_f * (thd + ad) * pfd
    base = xdd * np.cos(th) + ydd * np.sin(th) + v.l_r * thd**2
    eq9 = base + v.d * thdd - v.r_w * prdd
    eq10 = base - v.d * thdd - v.r_w * pldd
    scale = max(1.0, np.abs(qdd).max())
    for eq in (eq6, eq7, eq8, eq9, eq10):
        assert np.abs(eq).max() < 1e-12 * scale


def test_S_dot_nu_against_central_differences() -> None:
    q, nu, _ = random_states(5)
    qd = q_dot_from_nu(V, q, nu)
    h = 1e-6
    fd = matvec((S_matrix(V, q + h * qd) - S_matrix(V, q - h * qd)) / (2 * h), nu)
    exact = S_dot_nu(V, q, nu)
    assert np.abs(fd - exact).max() < 1e-7 * max(1.0, np.abs(exact).max())
    # and q_ddot is S nu_dot + S_dot nu
    nu_dot = np.random.default_rng(6).normal(size=(N, 2))
    np.testing.assert_allclose(
        q_ddot_from_nu(V, q, nu, nu_dot), matvec(S_matrix(V, q), nu_dot) + exact, rtol=1e-13, atol=1e-12
    )


def test_q_ddot_is_the_time_derivative_along_motion() -> None:
    """Differentiate q_dot = S(q(t)) nu(t) along a short path with nu(t) = nu0 + nu_dot t."""
    q, nu, nu_dot = random_states(7, 50)
    h = 1e-5

    def qdot_at(t: float) -> np.ndarray:
        qt = q + t * q_dot_from_nu(V, q, nu) + 0.5 * t**2 * q_ddot_from_nu(V, q, nu, nu_dot)
        return q_dot_from_nu(V, qt, nu + t * nu_dot)

    fd = (qdot_at(h) - qdot_at(-h)) / (2 * h)
    exact = q_ddot_from_nu(V, q, nu, nu_dot)
    assert np.abs(fd - exact).max() < 1e-6 * max(1.0, np.abs(exact).max())


def test_vectorised_over_leading_axes_and_broadcasting() -> None:
    q, nu, nu_dot = random_states(8, 12)
    q3, nu3, nud3 = q.reshape(3, 4, 7), nu.reshape(3, 4, 2), nu_dot.reshape(3, 4, 2)
    assert S_matrix(V, q3).shape == (3, 4, 7, 2)
    assert constraint_matrix(V, q3).shape == (3, 4, 5, 7)
    np.testing.assert_array_equal(q_ddot_from_nu(V, q3, nu3, nud3).reshape(12, 7), q_ddot_from_nu(V, q, nu, nu_dot))
    # one configuration, many velocities
    qd = q_dot_from_nu(V, q[0], nu)
    assert qd.shape == (12, 7)
    assert constraint_bias(V, q[0], qd).shape == (12, 5)
    assert np.abs(constraint_residuals(V, q[0], qd)).max() < 1e-14
    # single state
    assert q_dot_from_nu(V, list(q[0]), (1.0, 0.5)).shape == (7,)


@pytest.mark.parametrize(
    "call",
    [
        lambda: S_matrix(V, np.zeros(6)),
        lambda: constraint_matrix(V, 0.0),
        lambda: q_dot_from_nu(V, np.zeros(7), np.zeros(3)),
        lambda: q_ddot_from_nu(V, np.zeros(7), np.zeros(2), np.zeros((4, 1))),
        lambda: constraint_residuals(V, np.zeros(7), np.zeros(5)),
        lambda: constraint_bias(V, np.zeros((2, 8)), np.zeros(7)),
    ],
)
def test_bad_shapes_raise_clear_value_errors(call) -> None:
    with pytest.raises(ValueError, match=r"must have shape \(\.\.\., [27]\)"):
        call()


# ---- the reduced model of docs/physics.md §4 from the full one ---------------------------------------


def reduced_from_full(vehicle: VehicleParams, q: np.ndarray, nu: np.ndarray, model: str):
    """``M_r = S^T M S``, ``h = S^T (M S_dot nu + C)``, ``B = S^T E`` (docs/physics.md §4)."""
    S = S_matrix(vehicle, q)
    St = np.swapaxes(S, -1, -2)
    M = mass_matrix(vehicle, q, model)
    C = velocity_terms(vehicle, q, q_dot_from_nu(vehicle, q, nu), model)
    M_r = St @ M @ S
    h = matvec(St, matvec(M, S_dot_nu(vehicle, q, nu)) + C)
    return M_r, h, St @ input_matrix()


@pytest.mark.parametrize(
    "vehicle,model",
    [(V, "paper"), (V, "exact"), (UNEQUAL, "exact"), (VehicleParams(m_f=15.0, m_r=3.0, m_l=3.0), "exact")],
    ids=["paper", "exact", "exact-unequal", "exact-heavy-front"],
)
def test_reduced_terms_equal_projection_of_full_model(vehicle: VehicleParams, model: str) -> None:
    q, nu, _ = random_states(9)
    M_r, h, B = reduced_from_full(vehicle, q, nu, model)
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = uncompiled(reduced_terms)(
        vehicle.reduced_constants(), q[:, 3], nu[:, 0], nu[:, 1]
    )
    np.testing.assert_allclose(M_r[:, 0, 0], M_uu, rtol=1e-12)
    np.testing.assert_allclose(M_r[:, 0, 1], M_ua, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(M_r[:, 1, 0], M_ua, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(M_r[:, 1, 1], M_aa, rtol=1e-13)
    scale = np.abs(h).max()
    np.testing.assert_allclose(h[:, 0], h_1, rtol=1e-11, atol=1e-13 * scale)
    np.testing.assert_allclose(h[:, 1], h_2, rtol=1e-11, atol=1e-13 * scale)
    np.testing.assert_allclose(B[:, 0, 0], B_11, rtol=1e-13)
    np.testing.assert_array_equal(B[:, 0, 1], 0.0)
    np.testing.assert_array_equal(B[:, 1, 0], 0.0)
    np.testing.assert_array_equal(B[:, 1, 1], 1.0)


def test_unequal_wheel_term_of_section_9_is_needed() -> None:
    """Exact projection for unequal rear wheels vs the symmetric vehicle with the same totals.

    Same m, k, J and I_r + I_l, so M_uu differs only by the §9 term ``2 d T [(m_r - m_l) + (I_r - I_l)/r_w²]/l_a``.
    """
    q, nu, _ = random_states(10, 50)
    symmetric = UNEQUAL.model_copy(update={"m_r": 2.5, "m_l": 2.5, "I_r": 0.02, "I_l": 0.02})
    M_r, _, _ = reduced_from_full(UNEQUAL, q, nu, "exact")
    M_r_sym, _, _ = reduced_from_full(symmetric, q, nu, "exact")
    v = UNEQUAL
    term = 2 * v.d * np.tan(q[:, 3]) * ((v.m_r - v.m_l) + (v.I_r - v.I_l) / v.r_w**2) / v.l_a
    np.testing.assert_allclose(M_r[:, 0, 0] - M_r_sym[:, 0, 0], term, rtol=1e-9, atol=1e-12)
    assert np.abs(term).max() > 1.0


def test_section_4_nominal_numbers() -> None:
    c = V.reduced_constants()
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = uncompiled(reduced_terms)(c, 0.0, 1.0, 0.0)
    np.testing.assert_allclose([M_uu, M_ua, M_aa, B_11], [59.0, 0.0, 0.005, 10.0], rtol=1e-14, atol=1e-16)
    assert h_1 == 0.0 and h_2 == 0.0
    M_r, _, B = reduced_from_full(V, np.zeros(7), np.array([1.0, 0.0]), "paper")
    np.testing.assert_allclose(M_r, np.diag([59.0, 0.005]), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(B, np.diag([10.0, 1.0]), rtol=1e-14)
    # circle steering angle of §5b
    alpha = -0.34024
    q = np.array([0.0, 0.0, 1.0, alpha, 0.0, 0.0, 0.0])
    for model in ("paper", "exact"):
        M_r, _, B = reduced_from_full(V, q, np.array([1.977372, 0.0]), model)
        assert M_r[0, 0] == pytest.approx(62.0759, abs=5e-5)
        assert M_r[0, 1] == pytest.approx(-2.5286e-3, abs=5e-8)
        assert M_r[1, 1] == pytest.approx(0.005, rel=1e-14)
        assert B[0, 0] == pytest.approx(10.6081, abs=5e-5)
