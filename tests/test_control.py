"""The tracking law (docs/physics.md §6.2) and the planned error curve (19), state by state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_core import VehicleParams
from wmr_core._jit import uncompiled
from wmr_core.controllers.open_loop import planned_error
from wmr_core.controllers.tracking import tracking_law
from wmr_core.kinematics import q_ddot_from_nu, q_dot_from_nu
from wmr_core.reduced import reduced_accelerations

VEHICLE = VehicleParams()
C = VEHICLE.reduced_constants()

finite = dict(allow_nan=False, allow_infinity=False)
states = st.tuples(
    st.floats(-5, 5, **finite),  # x
    st.floats(-5, 5, **finite),  # y
    st.floats(-np.pi, np.pi, **finite),  # theta
    st.floats(-1.0, 1.0, **finite),  # alpha
    st.floats(0.3, 3.0, **finite),  # u (forward, away from the u = 0 singularity)
)
references = st.lists(st.floats(-3, 3, **finite), min_size=8, max_size=8)


def closed_loop_acceleration(vehicle, state, alpha_dot, ref, lam, k_s, eps):
    """c'' of the plant under the law's torques (reduced forward dynamics, §4) and α̇*."""
    x, y, theta, alpha, u = state
    c = vehicle.reduced_constants()
    tau_f, tau_alpha, alpha_dot_star = tracking_law(c, lam, k_s, eps, x, y, theta, alpha, u, alpha_dot, ref)
    nu_dot = np.array(reduced_accelerations(c, alpha, u, alpha_dot, tau_f, tau_alpha))
    q = np.array([x, y, theta, alpha, 0.0, 0.0, 0.0])
    nu = np.array([u, alpha_dot])
    return q_ddot_from_nu(vehicle, q, nu, nu_dot)[:2], q_dot_from_nu(vehicle, q, nu)[:2], nu_dot, alpha_dot_star


@settings(max_examples=200, deadline=None)
@given(states, references, st.floats(0.5, 8.0), st.floats(0.0, 50.0))
def test_on_the_steering_target_the_error_obeys_the_paper_dynamics(state, ref, lam, k_s):
    """§6.2 closed loop: with α̇ = α̇* the plant's c'' equals a = r_d'' - 2λė - λ²e (|D| ≫ ε)."""
    ref = np.array(ref).reshape(4, 2)
    x, y, theta, alpha, u = state
    _, _, alpha_dot_star = tracking_law(C, lam, k_s, 0.0, x, y, theta, alpha, u, 0.0, ref)
    c_dd, c_d, _, _ = closed_loop_acceleration(VEHICLE, state, alpha_dot_star, ref, lam, k_s, 0.0)
    e = np.array([x, y]) - ref[0]
    a = ref[2] - 2.0 * lam * (c_d - ref[1]) - lam**2 * e
    assert c_dd == pytest.approx(a, rel=1e-9, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(states, references, st.floats(-2.0, 2.0), st.floats(0.5, 8.0), st.floats(1.0, 50.0))
def test_line_9_is_the_rate_of_the_steering_target(state, ref, alpha_dot, lam, k_s):
    """§6.2 line 9 equals d/dt α̇* along the closed-loop motion, hence δ' = -k_s δ (line 10)."""
    ref = np.array(ref).reshape(4, 2)
    x, y, theta, alpha, u = state
    _, _, nu_dot, star = closed_loop_acceleration(VEHICLE, state, alpha_dot, ref, lam, k_s, 0.0)
    law_rate = nu_dot[1] - k_s * (star - alpha_dot)  # α̈* minus the line-10 term
    rates = q_dot_from_nu(VEHICLE, np.array([x, y, theta, alpha, 0, 0, 0.0]), np.array([u, alpha_dot]))

    def target_after(h):
        """α̇* after moving the state and the reference by h along their rates (2nd order)."""
        moved = (
            x + h * rates[0],
            y + h * rates[1],
            theta + h * rates[2],
            alpha + h * alpha_dot + 0.5 * h * h * nu_dot[1],
            u + h * nu_dot[0],
        )
        moved_ref = ref.copy()
        moved_ref[:3] += h * ref[1:]
        moved_ref[:2] += 0.5 * h * h * ref[2:]
        return closed_loop_acceleration(VEHICLE, moved, alpha_dot + h * nu_dot[1], moved_ref, lam, k_s, 0.0)[3]

    h = 1e-6
    central = (target_after(h) - target_after(-h)) / (2 * h)
    assert law_rate == pytest.approx(central, rel=1e-4, abs=1e-4 * (1 + abs(star)))


def test_damped_inverse_is_finite_at_rest():
    """Line 4: with ε > 0 the law stays finite at u = 0 (the paper's example (a) starts there)."""
    ref = np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.0], [0.0, 0.0]])
    tau_f, tau_alpha, star = tracking_law(C, 2.0, 30.0, 0.1, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, ref)
    assert np.isfinite([tau_f, tau_alpha, star]).all() and star == 0.0
    # and with ε = 0 it is 0/0: nan, not an exception (numpy error model)
    assert np.isnan(tracking_law(C, 2.0, 30.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, ref)[2])


def test_uncompiled_law_equals_compiled_law():
    """One source: the Python function numba compiles gives the same torques."""
    ref = np.array([[0.1, -0.2], [1.0, 0.3], [0.2, -0.4], [0.05, 0.1]])
    args = (C, 2.0, 30.0, 1e-3, 0.2, 0.1, 0.3, -0.2, 1.2, 0.4, ref)
    assert uncompiled(tracking_law)(*args) == pytest.approx(tracking_law(*args), rel=1e-13, abs=1e-15)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.2, 10.0), st.lists(st.floats(-1, 1, **finite), min_size=4, max_size=4))
def test_planned_error_solves_the_error_dynamics(lam, values):
    """Eq. (19): e'' + 2λe' + λ²e = 0 with e(0) = e0, e'(0) = ė0, and the derivatives agree."""
    e0, e0_dot = np.array(values[:2]), np.array(values[2:])
    t = np.linspace(0.0, 3.0, 301)
    e, e1, e2, e3 = planned_error(t, lam, e0, e0_dot)
    assert e[0] == pytest.approx(e0, abs=1e-14) and e1[0] == pytest.approx(e0_dot, abs=1e-14)
    assert np.abs(e2 + 2 * lam * e1 + lam**2 * e).max() < 1e-9 * (1 + lam**2)
    assert np.abs(e3 + 2 * lam * e2 + lam**2 * e1).max() < 1e-9 * (1 + lam**3)
    assert np.gradient(e[:, 0], t)[1:-1] == pytest.approx(e1[1:-1, 0], abs=2e-3 * (1 + lam**3))
