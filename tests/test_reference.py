"""Reference pose along a path (docs/physics.md §9, eq. (18) with constraints (1) and (3); numbers of §5, §6.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_core.params import VehicleParams
from wmr_core.reference import ReferencePose, initial_heading, path_frame, reference_pose
from wmr_core.trajectories import CircleTrajectory, LineTrajectory, SplineTrajectory

VEHICLE = VehicleParams()
L_R, L_A = VEHICLE.l_r, VEHICLE.l_a
THETA0 = 0.15056827  # docs/physics.md §5b: asin(l_r/R), R = 2 m
ALPHA = -0.34023848  # docs/physics.md §5b: atan(-l_a/(R cos θ0))
U_CIRCLE = 1.977372  # docs/physics.md §5b: R cos θ0


def fd(y: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central difference on a uniform grid (interior points 2..-3)."""
    return (-y[4:] + 8 * y[3:-1] - 8 * y[1:-3] + y[:-4]) / (12 * h)


# ---- circle (docs/physics.md §5b) ------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["auto", "integrate"])
def test_circle_pose_is_paper_example_b(method):
    t = np.linspace(0.0, 20.0, 4001)
    p = reference_pose(CircleTrajectory(), VEHICLE, t, method=method)
    assert math.isclose(math.asin(L_R / 2.0), THETA0, abs_tol=5e-9)
    np.testing.assert_allclose(p.theta, math.pi / 2 + math.asin(0.15) - t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.theta_dot, -1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.alpha, ALPHA, rtol=0, atol=1e-8)  # docs/physics.md prints 8 digits
    np.testing.assert_allclose(p.alpha, math.atan(-L_A / math.sqrt(4.0 - L_R**2)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.alpha_dot, 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.alpha_ddot, 0.0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p.u, U_CIRCLE, rtol=0, atol=5e-7)
    np.testing.assert_allclose(p.u, 2.0 * math.cos(math.asin(0.15)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.u_dot, 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.r, CircleTrajectory().evaluate(t)[0], atol=0)


@pytest.mark.parametrize("method", ["auto", "integrate"])
def test_circle_negative_omega_mirrors_the_pose(method):
    t = np.linspace(0.0, 20.0, 2001)
    cw = reference_pose(CircleTrajectory(omega=1.0), VEHICLE, t, method=method)
    ccw = reference_pose(CircleTrajectory(omega=-1.0), VEHICLE, t, method=method)
    np.testing.assert_allclose(ccw.theta, -cw.theta, atol=1e-9)  # heading mirrored about the x axis
    assert math.isclose(ccw.theta[0], -(math.pi / 2 + THETA0), abs_tol=1e-8)
    np.testing.assert_allclose(ccw.alpha, -ALPHA, atol=1e-8)  # left steer
    assert np.all(ccw.alpha > 0)
    np.testing.assert_allclose(ccw.u, cw.u, atol=1e-9)  # still forward


def test_circle_general_radius_and_rate():
    R, w = 3.0, -0.7
    t = np.linspace(0.0, 15.0, 1501)
    auto = reference_pose(CircleTrajectory(radius=R, omega=w), VEHICLE, t)
    integ = reference_pose(CircleTrajectory(radius=R, omega=w), VEHICLE, t, method="integrate")
    for name in ("theta", "theta_dot", "alpha", "alpha_dot", "u", "u_dot"):
        np.testing.assert_allclose(getattr(integ, name), getattr(auto, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(auto.u, R * abs(w) * math.sqrt(1 - (L_R / R) ** 2), atol=1e-12)
    np.testing.assert_allclose(np.tan(auto.alpha), L_A / math.sqrt(R**2 - L_R**2), atol=1e-12)


def test_circle_forward_branch_attracts_start_errors():
    """Spec §5b: θ(0) perturbed by ±0.3 or +2 rad decays at the rate u/l_r = 6.6 s⁻¹."""
    t = np.linspace(0.0, 10.0, 1001)
    exact = reference_pose(CircleTrajectory(), VEHICLE, t)
    for delta in (0.3, -0.3, 2.0):
        p = reference_pose(CircleTrajectory(), VEHICLE, t, theta0=exact.theta[0] + delta)
        err = np.abs(p.theta - exact.theta)
        assert err[0] == pytest.approx(abs(delta))
        assert err[-1] < 1e-9
        # linear rate u/l_r once small
        i1, i2 = np.searchsorted(t, [2.0, 3.0])
        rate = math.log(err[i1] / err[i2]) / (t[i2] - t[i1])
        assert rate == pytest.approx(U_CIRCLE / L_R, rel=1e-3)


# ---- line (docs/physics.md §5a) --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["auto", "integrate"])
@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
def test_line_from_rest_pose(method, heading):
    line = LineTrajectory(heading=heading, v0=0.0, accel=0.5)
    t = np.linspace(0.0, 10.0, 501)
    p = reference_pose(line, VEHICLE, t, method=method)
    np.testing.assert_allclose(p.theta, heading, atol=1e-12)
    for name in ("theta_dot", "alpha", "alpha_dot", "alpha_ddot"):  # rounding of cos/sin(heading) only
        np.testing.assert_allclose(getattr(p, name), 0.0, atol=1e-10, err_msg=name)
    np.testing.assert_allclose(p.u, 0.5 * t, atol=1e-12)
    np.testing.assert_allclose(p.u_dot, 0.5, atol=1e-12)
    np.testing.assert_allclose(p.r, line.evaluate(t)[0], atol=0)
    tangent, normal = path_frame(line, 0.0)  # at rest: the direction of r''
    np.testing.assert_allclose(tangent, [math.cos(heading), math.sin(heading)], atol=1e-15)
    np.testing.assert_allclose(normal, [-math.sin(heading), math.cos(heading)], atol=1e-15)


def test_line_start_error_converges_forward():
    line = LineTrajectory(v0=1.0)
    t = np.linspace(0.0, 8.0, 801)
    p = reference_pose(line, VEHICLE, t, theta0=0.4)
    # l_r θ̇ = -sin θ: θ(t) = 2 atan(tan(θ0/2) e^{-t/l_r})
    np.testing.assert_allclose(p.theta, 2 * np.arctan(math.tan(0.2) * np.exp(-t / L_R)), atol=1e-10)


# ---- spline (docs/physics.md §6.3) -----------------------------------------------------------------------

H = 1e-3


@pytest.fixture(scope="module")
def spline_pose() -> ReferencePose:
    # one integration over a fine uniform grid, through the straight continuation after 20 s
    return reference_pose(SplineTrajectory(), VEHICLE, np.arange(0.0, 24.0 + H / 2, H))


def test_spline_heading_satisfies_constraint_1(spline_pose):
    p = spline_pose
    keep = np.abs(p.t[2:-2] - 20.0) > 0.01  # θ''' jumps with r''' at T: the stencil is not exact there
    theta_fd = fd(p.theta, H)[keep]
    x_dot, y_dot = p.r_dot[2:-2, 0][keep], p.r_dot[2:-2, 1][keep]
    th = p.theta[2:-2][keep]
    residual = L_R * theta_fd - (-x_dot * np.sin(th) + y_dot * np.cos(th))  # (1) with the path's velocity
    assert np.abs(residual).max() < 1e-8
    np.testing.assert_allclose(theta_fd, p.theta_dot[2:-2][keep], rtol=0, atol=1e-8)


def test_spline_steering_satisfies_constraint_3(spline_pose):
    p = spline_pose
    np.testing.assert_allclose(L_A * p.theta_dot, p.u * np.tan(p.alpha), rtol=0, atol=1e-13)
    # and (3) as printed: l_f θ̇ cosα = ẋ sin(θ+α) − ẏ cos(θ+α)
    lhs = VEHICLE.l_f * p.theta_dot * np.cos(p.alpha)
    rhs = p.r_dot[:, 0] * np.sin(p.theta + p.alpha) - p.r_dot[:, 1] * np.cos(p.theta + p.alpha)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-13)


@pytest.mark.parametrize(
    "value, rate, rtol",
    [
        ("alpha", "alpha_dot", 1e-5),
        ("alpha_dot", "alpha_ddot", 1e-5),
        ("theta_dot", "theta_ddot", 1e-6),
        ("u", "u_dot", 1e-6),
    ],
)
def test_spline_rates_match_finite_differences(spline_pose, value, rate, rtol):
    p = spline_pose
    inside = (p.t[2:-2] > 0.01) & (np.abs(p.t[2:-2] - 20.0) > 0.01)  # r''' jumps at T = 20 s
    got = getattr(p, rate)[2:-2][inside]
    want = fd(getattr(p, value), H)[inside]
    scale = np.abs(got).max()
    assert scale > 1e-3  # not vacuous
    np.testing.assert_allclose(got, want, rtol=0, atol=rtol * scale)


def test_spline_straight_after_the_end_and_starts_straight(spline_pose):
    p = spline_pose
    assert p.theta[0] == 0.0 and p.alpha[0] == 0.0 and p.alpha_dot[0] == 0.0  # §9: α̇_d(0) = 0
    late = p.t > 23.0  # 3 s = 10 l_r/u after T: heading has settled onto the straight
    np.testing.assert_allclose(p.theta[late], 0.0, atol=1e-4)
    np.testing.assert_allclose(p.u[late], 1.0, atol=1e-8)
    assert np.all(np.diff(np.abs(p.theta[p.t > 20.5])) < 0)  # converging monotonically


def test_spline_matches_spec_6_3_peak_steering(spline_pose):
    """Spec §6.3 reports peak α 18.9° for λ = 1, 2 on this spline, set by the reference itself."""
    p = spline_pose
    assert math.degrees(np.abs(p.alpha).max()) == pytest.approx(18.9, abs=0.05)
    assert np.all(p.u > 0.95)


def test_spline_forward_branch_converges_from_a_perturbed_heading():
    t = np.linspace(0.0, 8.0, 801)
    s = SplineTrajectory()
    exact = reference_pose(s, VEHICLE, t)
    for delta in (0.5, -0.5):
        p = reference_pose(s, VEHICLE, t, theta0=delta)
        err = np.abs(p.theta - exact.theta)
        assert err[t >= 6.0].max() < 1e-7  # rate u/l_r ≈ 3.3 s⁻¹
        np.testing.assert_allclose(p.alpha[t >= 6.0], exact.alpha[t >= 6.0], atol=1e-6)


def test_initial_heading_formula_on_a_curving_start():
    """θ_d(t0) = ψ − asin(l_r ψ̇/|ṙ|) (docs/physics.md §9), checked at an interior time of the spline."""
    s = SplineTrajectory()
    t0 = 6.0
    _, v, a, _ = s.evaluate(np.array([t0]))[:, 0]
    psi = math.atan2(v[1], v[0])
    psi_dot = (v[0] * a[1] - v[1] * a[0]) / (v @ v)
    want = psi - math.asin(L_R * psi_dot / math.hypot(*v))
    assert initial_heading(s, VEHICLE, t0) == pytest.approx(want, abs=1e-14)
    p = reference_pose(s, VEHICLE, np.linspace(t0, t0 + 1.0, 11))
    assert p.theta[0] == pytest.approx(want, abs=1e-14)


# ---- path frame and input checks --------------------------------------------------------------


def test_path_frame_on_the_circle_gives_spec_offset_convention():
    tangent, normal = path_frame(CircleTrajectory(), 0.0)
    np.testing.assert_allclose(tangent, [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(normal, [-1.0, 0.0], atol=1e-15)
    # docs/physics.md §9: "lateral +0.3 m" on the circle is x0 = -0.3, radially outward
    np.testing.assert_allclose(0.3 * normal, [-0.3, 0.0], atol=1e-15)
    tangent, normal = path_frame(CircleTrajectory(omega=-1.0), 0.0)
    np.testing.assert_allclose(tangent, [0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(normal, [1.0, 0.0], atol=1e-15)  # inward for the mirrored circle


@pytest.mark.parametrize(
    "t, match",
    [
        (np.array([1.0, 0.5]), "sorted"),
        (np.zeros((2, 2)), "1-D"),
        (np.array([]), "non-empty"),
        (np.array([0.0, np.inf]), "finite"),
    ],
)
def test_bad_times_rejected(t, match):
    with pytest.raises(ValueError, match=match):
        reference_pose(CircleTrajectory(), VEHICLE, t)


def test_single_time_and_late_start():
    p = reference_pose(SplineTrajectory(), VEHICLE, np.array([3.0]))
    assert p.theta.shape == (1,) and np.isfinite(p.alpha_ddot).all()
    # θ_d(t[0]) is wrapped into (−π, π] by both methods, continuous after
    t = np.array([5.0, 6.0, 9.0])
    want = math.pi / 2 + math.asin(0.15) - t + 2 * math.pi
    for method in ("auto", "integrate"):
        late = reference_pose(CircleTrajectory(), VEHICLE, t, method=method)
        np.testing.assert_allclose(late.theta, want, atol=1e-9, err_msg=method)
    far = reference_pose(LineTrajectory(heading=10.0), VEHICLE, np.array([0.0, 1.0]))
    np.testing.assert_allclose(far.theta, 10.0 - 4 * math.pi, atol=1e-12)


# ---- property-based ---------------------------------------------------------------------------

finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None)
@given(
    radius=st.floats(0.4, 10.0, **finite),
    omega=st.floats(0.1, 2.0, **finite),
    sign=st.sampled_from([-1.0, 1.0]),
    l_r=st.floats(0.05, 0.35, **finite),
    l_f=st.floats(0.1, 1.0, **finite),
)
def test_random_circles_closed_form_equals_integration(radius, omega, sign, l_r, l_f):
    vehicle = VehicleParams(l_r=l_r, l_f=l_f)
    traj = CircleTrajectory(radius=radius, omega=sign * omega)
    t = np.linspace(0.0, 5.0, 51)
    a = reference_pose(traj, vehicle, t)
    b = reference_pose(traj, vehicle, t, method="integrate")
    for name in ("theta", "alpha", "u", "alpha_dot"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-8, err_msg=name)
    assert np.all(np.sign(a.alpha) == -sign)


@settings(max_examples=20, deadline=None)
@given(
    ys=st.lists(st.floats(-1.5, 1.5, **finite), min_size=1, max_size=4),
    speed=st.floats(0.5, 2.0, **finite),
)
def test_random_splines_pose_satisfies_constraints(ys, speed):
    pts = tuple((4.0 * (i + 1), y) for i, y in enumerate(ys))
    traj = SplineTrajectory(
        waypoints=((0.0, 0.0), *pts), times=None, speed=speed, start_velocity=None, end_velocity=None
    )
    t, h = np.linspace(0.0, traj.end_time_hint, 5001, retstep=True)  # stop at T, where r''' jumps
    p = reference_pose(traj, VEHICLE, t)
    assert all(np.all(np.isfinite(getattr(p, n))) for n in ("theta", "alpha", "alpha_dot", "alpha_ddot"))
    th = p.theta[2:-2]
    residual = L_R * fd(p.theta, h) - (-p.r_dot[2:-2, 0] * np.sin(th) + p.r_dot[2:-2, 1] * np.cos(th))
    assert np.abs(residual).max() < 1e-7 * (1 + speed)
    np.testing.assert_allclose(L_A * p.theta_dot, p.u * np.tan(p.alpha), atol=1e-12)
    scale = 1.0 + np.abs(p.alpha_ddot).max()
    np.testing.assert_allclose(p.alpha_ddot[2:-2], fd(p.alpha_dot, h), rtol=0, atol=1e-5 * scale)


def test_auto_uses_the_kinds_closed_form_and_integrates_without_one():
    """reference_pose knows no kind: a kind's ``closed_form_heading`` decides (None: eq. (18) integrated)."""

    class IntegratedCircle(CircleTrajectory):
        def closed_form_heading(self, vehicle, t):
            return None

    circle, t = CircleTrajectory(radius=2.0, omega=-0.8), np.linspace(0.0, 8.0, 801)
    closed = reference_pose(circle, VEHICLE, t)
    np.testing.assert_allclose(np.diff(closed.theta), 0.8 * np.diff(t), rtol=1e-12)  # exactly linear
    integrated = reference_pose(IntegratedCircle(radius=2.0, omega=-0.8), VEHICLE, t)
    np.testing.assert_allclose(integrated.theta, closed.theta, atol=1e-8)
    assert np.ptp(np.diff(integrated.theta) - 0.8 * np.diff(t)) > 0.0  # a numerical solution, not the formula
