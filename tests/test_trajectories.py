"""Trajectories of docs/physics.md §9: closed forms, derivative consistency, the §6.3 spline, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import TypeAdapter, ValidationError

from wmr_core.params import VehicleParams
from wmr_core.trajectories import (
    MIN_SPEED,
    CircleTrajectory,
    LineTrajectory,
    ReferenceInvalid,
    SplineTrajectory,
    Trajectory,
)

VEHICLE = VehicleParams()
SPEC_WAYPOINTS = np.array([(0, 0), (4, 1), (8, -1), (12, 0.5), (16, -0.5), (20, 0)], dtype=float)
SPEC_TIMES = np.arange(0.0, 21.0, 4.0)


def fd_derivative(traj, t: np.ndarray, order: int, h: float) -> np.ndarray:
    """Fourth-order central difference of r^(order) (error h⁴ f⁽⁵⁾/30)."""
    f = lambda s: traj.evaluate(s)[order]  # noqa: E731 - a one-line derivative under test reads best as a lambda
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def assert_derivatives_consistent(traj, t: np.ndarray, h: float = 1e-3, rtol: float = 1e-7) -> None:
    d = traj.evaluate(t)
    for k in range(3):
        fd = fd_derivative(traj, t, k, h)
        scale = 1.0 + np.abs(d[k + 1]).max()
        np.testing.assert_allclose(fd, d[k + 1], rtol=0, atol=rtol * scale, err_msg=f"r^({k + 1}) vs FD of r^({k})")


# ---- circle (docs/physics.md §5b) ------------------------------------------------------------------------


def test_circle_default_is_paper_example_b():
    c = CircleTrajectory()
    assert (c.radius, c.omega) == (2.0, 1.0)
    t = np.linspace(0.0, 20.0, 401)
    r, r1, r2, r3 = c.evaluate(t)
    R = 2.0
    np.testing.assert_allclose(r[:, 0], R * (1 - np.cos(t)), atol=1e-14)
    np.testing.assert_allclose(r[:, 1], R * np.sin(t), atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(r - [R, 0.0], axis=1), R, atol=1e-14)  # centre (R, 0)
    np.testing.assert_allclose(np.linalg.norm(r1, axis=1), R, atol=1e-14)  # speed R|ω|
    np.testing.assert_allclose(r2, -(r - [R, 0.0]), atol=1e-14)  # centripetal, ω = 1
    np.testing.assert_allclose(r3, -r1, atol=1e-14)
    np.testing.assert_allclose(r[0], [0, 0], atol=0)
    np.testing.assert_allclose(r1[0], [0, R], atol=0)  # starts heading +y
    # clockwise: the centre is on the right of the velocity
    assert np.all(cross(r1, np.array([R, 0.0]) - r) < 0)


@pytest.mark.parametrize("radius, omega", [(2.0, 1.0), (0.5, 3.0), (5.0, -0.4), (2.0, -1.0)])
def test_circle_derivatives_match_finite_differences(radius, omega):
    assert_derivatives_consistent(CircleTrajectory(radius=radius, omega=omega), np.linspace(0.0, 20.0, 97))


def test_circle_negative_omega_mirrors_about_x_axis():
    t = np.linspace(0.0, 12.0, 200)
    cw = CircleTrajectory(radius=2.0, omega=1.3).evaluate(t)
    ccw = CircleTrajectory(radius=2.0, omega=-1.3).evaluate(t)
    np.testing.assert_allclose(ccw[..., 0], cw[..., 0], atol=1e-13)
    np.testing.assert_allclose(ccw[..., 1], -cw[..., 1], atol=1e-13)
    assert ccw[1, 0, 1] < 0  # heads -y
    np.testing.assert_allclose(np.linalg.norm(ccw[0] - [2.0, 0.0], axis=1), 2.0, atol=1e-14)  # same centre
    assert np.all(cross(ccw[1], np.array([2.0, 0.0]) - ccw[0]) > 0)  # counter-clockwise


@pytest.mark.parametrize("radius", [0.3, 0.2, 0.05])
def test_circle_not_wider_than_l_r_is_rejected(radius):
    with pytest.raises(ReferenceInvalid, match=r"R=.* must exceed l_r=0\.3 .*§5b"):
        CircleTrajectory(radius=radius).check_forward(20.0, VEHICLE)


def test_circle_valid_passes_check():
    CircleTrajectory(radius=0.31, omega=-2.0).check_forward(20.0, VEHICLE)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"omega": 0.0}, "omega: must be nonzero"),
        ({"omega": 1e200}, r"omega\n.*less than or equal to 100"),
        ({"radius": 1e300}, r"radius\n.*less than or equal to 10000"),
        (
            {"radius": 2.0, "omega": 30.0},
            r"R\|omega\| = 60 m/s must be within 0.001 to 50 m/s.*allowed \|omega\| is 0.0005 to 25 rad/s",
        ),
        ({"radius": 0.0}, "greater than 0"),
        ({"radius": -1.0}, "greater than 0"),
        ({"radius": float("nan")}, "finite"),
        ({"omega": float("inf")}, "finite"),
        ({"centre": (1, 2)}, "Extra inputs are not permitted"),
    ],
)
def test_circle_invalid_fields(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        CircleTrajectory(**kwargs)


# ---- line (docs/physics.md §5a) --------------------------------------------------------------------------


def test_line_from_rest_is_paper_example_a():
    line = LineTrajectory(v0=0.0, accel=0.5)
    t = np.linspace(0.0, 10.0, 101)
    r, r1, r2, r3 = line.evaluate(t)
    np.testing.assert_allclose(r[:, 0], 0.25 * t**2, atol=1e-13)
    np.testing.assert_allclose(r[:, 1], 0.0, atol=0)
    np.testing.assert_allclose(r1[:, 0], 0.5 * t, atol=1e-14)
    np.testing.assert_allclose(r2, np.tile([0.5, 0.0], (101, 1)), atol=0)
    np.testing.assert_allclose(r3, 0.0, atol=0)
    line.check_forward(20.0, VEHICLE)  # from rest with a > 0 is allowed


def test_line_general_and_derivatives():
    line = LineTrajectory(start=(1.0, -2.0), heading=2.1, v0=1.5, accel=-0.05)
    t = np.linspace(0.0, 20.0, 81)
    r = line.evaluate(t)[0]
    s = 1.5 * t - 0.025 * t**2
    np.testing.assert_allclose(r, np.c_[1 + s * math.cos(2.1), -2 + s * math.sin(2.1)], atol=1e-13)
    assert_derivatives_consistent(line, t)
    line.check_forward(20.0, VEHICLE)  # v(20) = 0.5 > 0


def test_line_that_stops_inside_the_run_is_rejected_with_the_time():
    line = LineTrajectory(v0=1.0, accel=-0.5)  # stops at t = 2 s
    with pytest.raises(ReferenceInvalid, match=r"stops at t=2 s"):
        line.check_forward(5.0, VEHICLE)
    with pytest.raises(ReferenceInvalid, match=r"stops at t=2 s"):
        line.check_forward(2.0, VEHICLE)
    line.check_forward(1.9, VEHICLE)


def test_line_that_never_gets_going_is_rejected():
    with pytest.raises(ReferenceInvalid, match=r"reaches only 1e-05 m/s by the end of the run \(t=10 s\)"):
        LineTrajectory(v0=0.0, accel=1e-6).check_forward(10.0, VEHICLE)


def test_line_at_rest_without_acceleration_is_rejected():
    with pytest.raises(ReferenceInvalid, match="starts from rest"):
        LineTrajectory(v0=0.0, accel=0.0).check_forward(1.0, VEHICLE)
    with pytest.raises(ReferenceInvalid, match="starts from rest"):
        LineTrajectory(v0=0.0, accel=-1.0).check_forward(1.0, VEHICLE)


def test_line_negative_v0_rejected():
    with pytest.raises(ValidationError, match="v0\n.*greater than or equal to 0"):
        LineTrajectory(v0=-1.0)


def test_bad_duration_is_a_value_error():
    with pytest.raises(ValueError, match="duration"):
        LineTrajectory().check_forward(float("nan"), VEHICLE)


def test_models_are_frozen():
    line = LineTrajectory()
    with pytest.raises(ValidationError, match="frozen"):
        line.v0 = 2.0  # type: ignore[misc]


def test_evaluate_shapes_and_bad_times():
    for traj in (LineTrajectory(), CircleTrajectory(), SplineTrajectory()):
        assert traj.evaluate(np.linspace(0, 25, 7)).shape == (4, 7, 2)
        assert traj.evaluate(3.0).shape == (4, 2)
        with pytest.raises(ValueError, match="finite"):
            traj.evaluate(np.array([0.0, np.nan]))


# ---- spline (docs/physics.md §6.3) -----------------------------------------------------------------------


def test_spline_default_is_spec_6_3():
    s = SplineTrajectory()
    np.testing.assert_array_equal(s.knot_times, SPEC_TIMES)
    r, r1, r2, _ = s.evaluate(SPEC_TIMES)
    np.testing.assert_allclose(r, SPEC_WAYPOINTS, atol=1e-12)
    for i in (0, -1):
        np.testing.assert_allclose(r1[i], [1.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(r2[i], [0.0, 0.0], atol=1e-12)
    s.check_forward(20.0, VEHICLE)
    s.check_forward(40.0, VEHICLE)


def test_spline_is_c3_at_interior_knots():
    s = SplineTrajectory()
    eps = 1e-8
    left, right = s.evaluate(SPEC_TIMES[1:-1] - eps), s.evaluate(SPEC_TIMES[1:-1] + eps)
    # A jump in any of r..r''' would be O(0.1-1); continuity bounds it by 2 eps max|r^(k+1)|.
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-6)
    # ... and the third derivative really varies (the check is not vacuous)
    assert np.abs(s.evaluate(SPEC_TIMES)[3]).max() > 0.1


def test_spline_continues_straight_after_last_knot():
    s = SplineTrajectory()
    t = np.array([20.0 + 1e-9, 21.0, 25.0, 40.0])
    r, r1, r2, r3 = s.evaluate(t)
    np.testing.assert_allclose(r, np.c_[t, np.zeros_like(t)], atol=1e-12)
    np.testing.assert_allclose(r1, np.tile([1.0, 0.0], (4, 1)), atol=1e-12)
    np.testing.assert_array_equal(r2, 0.0)
    np.testing.assert_array_equal(r3, 0.0)
    # r, r', r'' continuous across T (r''' may jump)
    a, b = s.evaluate(np.array([20.0 - 1e-8])), s.evaluate(np.array([20.0 + 1e-8]))
    np.testing.assert_allclose(a[:3], b[:3], atol=1e-7)


def test_spline_derivatives_match_finite_differences():
    s = SplineTrajectory()
    t = np.linspace(0.01, 19.99, 301)  # away from the r''' jump at T
    assert_derivatives_consistent(s, t)


def test_spline_knot_times_from_speed():
    pts = ((0.0, 0.0), (3.0, 4.0), (3.0, 10.0), (9.0, 18.0))  # chords 5, 6, 10
    s = SplineTrajectory(waypoints=pts, times=None, speed=2.0, start_velocity=None, end_velocity=None)
    np.testing.assert_allclose(s.knot_times, [0.0, 2.5, 5.5, 10.5])
    r, r1, r2, _ = s.evaluate(s.knot_times)
    np.testing.assert_allclose(r, pts, atol=1e-12)
    np.testing.assert_allclose(r1[0], 2.0 * np.array([0.6, 0.8]), atol=1e-12)  # speed × first chord direction
    np.testing.assert_allclose(r1[-1], 2.0 * np.array([0.6, 0.8]), atol=1e-12)
    np.testing.assert_allclose(r2[[0, -1]], 0.0, atol=1e-12)
    # neither times nor speed: 1 m/s
    s1 = SplineTrajectory(waypoints=pts, times=None)
    np.testing.assert_allclose(s1.knot_times, [0.0, 5.0, 11.0, 21.0])


def test_spline_default_velocity_from_mean_speed_with_times():
    pts = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0))
    s = SplineTrajectory(waypoints=pts, times=(0.0, 2.0, 4.0), start_velocity=None, end_velocity=None)
    v0, v1 = s.boundary_velocities
    np.testing.assert_allclose(v0, [2.0, 0.0])  # (8 m / 4 s) along +x
    np.testing.assert_allclose(v1, [0.0, 2.0])  # along +y


def test_spline_with_two_waypoints():
    s = SplineTrajectory(waypoints=((0, 0), (5, 0)), times=(0, 5))
    np.testing.assert_allclose(s.evaluate(np.linspace(0, 5, 11))[0][:, 0], np.linspace(0, 5, 11), atol=1e-12)
    s.check_forward(10.0, VEHICLE)


def test_spline_that_reverses_is_rejected():
    # goes out along +x and must come back through a point behind it in one second
    s = SplineTrajectory(waypoints=((0, 0), (2, 0), (0.5, 0.05)), times=(0, 2, 3), end_velocity=None)
    with pytest.raises(ReferenceInvalid, match=r"(reverses direction between t=\d|falls to .* at t=\d)"):
        s.check_forward(3.0, VEHICLE)


def test_spline_from_rest_is_rejected():
    s = SplineTrajectory(start_velocity=(0.0, 0.0))
    with pytest.raises(ReferenceInvalid, match=f"falls to .* at the start .*below {MIN_SPEED:g}"):
        s.check_forward(20.0, VEHICLE)


def test_spline_stop_found_between_samples():
    # zero end velocity: the reference stops at T and stays there
    s = SplineTrajectory(end_velocity=(0.0, 0.0))
    with pytest.raises(ReferenceInvalid, match=r"falls to .* at t=20 s"):
        s.check_forward(25.0, VEHICLE)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"waypoints": ((0, 0),), "times": (0,)}, "2 to 200 waypoints, got 1"),
        ({"waypoints": (), "times": None}, "2 to 200 waypoints, got 0"),
        ({"waypoints": ((0, 0), (1e300, 1))}, r"waypoints\.1\.0\n.*less than or equal to 10000"),
        ({"waypoints": ((0, 0), (1e-300, 0), (1, 0))}, r"waypoints 0 and 1 are 1e-300 m apart.*at least 0.001 m"),
        (
            {"waypoints": ((0, 0), (1, 0)), "times": (0, 1e-300)},
            r"times: waypoints 0 and 1 are 1 m apart.*allowed times\[1\] >= 0.02 s",
        ),
        ({"waypoints": ((0, 0), (1, 0)), "times": (0, 1e300)}, r"times\.1\n.*less than or equal to 86400"),
        (
            {"waypoints": ((0, 0), (1, 0)), "speed": 1e-300},
            r"speed: the knot times .* end at 1e\+300 s.*allowed speed >= 1.16e-05 m/s",
        ),
        ({"speed": 1e300}, r"speed\n.*less than or equal to 50"),
        ({"start_velocity": (40.0, 40.0)}, r"start_velocity: \|start_velocity\| = 56.57 m/s must be at most 50 m/s"),
        ({"waypoints": ((0, 0), (1, 1), (1, 1)), "times": (0, 1, 2)}, r"waypoints 1 and 2 are identical"),
        ({"waypoints": ((0, 0), (float("nan"), 1)), "times": (0, 1)}, r"waypoints\.1\.0\n.*finite number"),
        ({"waypoints": ((0, 0), (1, float("inf"))), "times": None}, "finite number"),
        ({"waypoints": ((0, 0), (1, 1)), "times": (0, 1, 2)}, "got 3 times for 2 waypoints"),
        ({"waypoints": ((0, 0), (1, 1)), "times": (1, 2)}, "times: must start at 0"),
        ({"waypoints": ((0, 0), (1, 1), (2, 0)), "times": (0, 2, 2)}, "strictly increasing"),
        ({"waypoints": ((0, 0), (1, 1), (2, 0)), "times": (0, 2, 1)}, "strictly increasing"),
        ({"times": None, "speed": 0.0}, "greater than 0"),
        ({"times": None, "speed": -1.0}, "greater than 0"),
        ({"waypoints": tuple((float(i), 0.0) for i in range(201)), "times": None}, "2 to 200 waypoints, got 201"),
        ({"start_velocity": (1.0, float("nan"))}, "finite"),
        ({"knots": 3}, "Extra inputs are not permitted"),
    ],
)
def test_spline_invalid_inputs(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        SplineTrajectory(**kwargs)


def test_model_copy_revalidates_and_rebuilds():
    s = SplineTrajectory()
    s.evaluate(np.array([1.0]))  # build and cache the spline
    moved = s.model_copy(update={"waypoints": ((0, 0), (4, 2), (8, -1), (12, 0.5), (16, -0.5), (20, 0))})
    t1 = moved.knot_times[1]
    np.testing.assert_allclose(moved.evaluate(np.array([t1]))[0, 0], [4.0, 2.0], atol=1e-12)  # no stale cache
    np.testing.assert_allclose(s.evaluate(np.array([4.0]))[0, 0], [4.0, 1.0], atol=1e-12)
    with pytest.raises(ValidationError, match="identical"):
        s.model_copy(update={"waypoints": ((0, 0), (0, 0), (8, -1), (12, 0.5), (16, -0.5), (20, 0))})
    with pytest.raises(ValidationError, match="2 times for 6 waypoints|6 times for 2 waypoints"):
        s.model_copy(update={"waypoints": ((0, 0), (1, 0)), "times": SPEC_TIMES.tolist()})  # given: kept, checked
    assert s.model_copy() == s and s.model_copy(update={}) == SplineTrajectory()


# ---- a user's waypoints without knot times (docs/physics.md §9) -------------------------------

USER_WAYPOINTS = [[0.0, 0.0], [3.0, 4.0], [9.0, 12.0]]  # chords 5 and 10 m, straight along (0.6, 0.8)


def assert_times_from_chords(spline: SplineTrajectory, pts, speed: float) -> None:
    """Knot times are cumulative chord lengths / speed, and the spline passes the points then."""
    chords = np.linalg.norm(np.diff(np.asarray(pts, dtype=float), axis=0), axis=1)
    want = np.concatenate([[0.0], np.cumsum(chords) / speed])
    np.testing.assert_allclose(spline.knot_times, want, rtol=1e-14)
    np.testing.assert_allclose(spline.evaluate(spline.knot_times)[0], pts, atol=1e-9)
    # the end velocities follow the end chords too (the default (1, 0) belongs to the §6.3 waypoints)
    v0, v1 = spline.boundary_velocities
    np.testing.assert_allclose(v0, speed * np.subtract(pts[1], pts[0]) / chords[0], atol=1e-14)
    np.testing.assert_allclose(v1, speed * np.subtract(pts[-1], pts[-2]) / chords[-1], atol=1e-14)


def test_three_waypoints_without_times_from_a_scenario_file():
    from wmr_core import Scenario, simulate

    for extra, speed in (({}, 1.0), ({"speed": 2.5}, 2.5)):
        data = {"trajectory": {"kind": "spline", "waypoints": USER_WAYPOINTS, **extra}, "duration": 2.0}
        scenario = Scenario.model_validate(data)
        assert scenario.trajectory.times is None
        assert_times_from_chords(scenario.trajectory, USER_WAYPOINTS, speed)
    result = simulate(scenario)  # it runs: the reference is tracked forward
    assert result.status == "completed"
    assert Scenario.model_validate_json(scenario.model_dump_json()) == scenario  # a saved file reads back


def test_waypoints_replaced_by_model_copy_as_the_gui_does():
    default = SplineTrajectory()
    moved = default.model_copy(update={"waypoints": USER_WAYPOINTS})
    assert moved.times is None
    assert_times_from_chords(moved, USER_WAYPOINTS, 1.0)
    # a second edit still derives (the first copy did not freeze the §6.3 times or velocities in)
    again = moved.model_copy(update={"waypoints": USER_WAYPOINTS[:2]})
    assert_times_from_chords(again, USER_WAYPOINTS[:2], 1.0)
    faster = default.model_copy(update={"speed": 2.0}).model_copy(update={"waypoints": USER_WAYPOINTS})
    assert_times_from_chords(faster, USER_WAYPOINTS, 2.0)
    # velocities the user gave are kept across waypoint edits
    kept = SplineTrajectory(waypoints=USER_WAYPOINTS, start_velocity=(0.0, 1.0)).model_copy(
        update={"waypoints": USER_WAYPOINTS[:2]}
    )
    np.testing.assert_array_equal(kept.boundary_velocities[0], [0.0, 1.0])


def test_the_default_spline_keeps_its_knot_times():
    for spline in (
        SplineTrajectory(),
        SplineTrajectory.model_validate({}),
        SplineTrajectory.model_validate({"speed": 1.0}),
    ):
        np.testing.assert_array_equal(spline.knot_times, SPEC_TIMES)  # the §6.3 tracking table depends on them
        np.testing.assert_array_equal(spline.boundary_velocities, [[1.0, 0.0], [1.0, 0.0]])


def test_cached_spline_is_not_shared_or_leaked():
    s = SplineTrajectory()
    s.evaluate(np.array([1.0]))
    assert s == SplineTrajectory() and hash(s) == hash(SplineTrajectory())  # the cache is not a field
    v = s.velocity(30.0)
    v[:] = 9.0
    np.testing.assert_array_equal(s.velocity(30.0), [1.0, 0.0])
    np.testing.assert_array_equal(s.evaluate(np.array([30.0]))[1, 0], [1.0, 0.0])
    np.testing.assert_allclose(s.velocity(7.3), s.evaluate(np.array([7.3]))[1, 0], atol=1e-15)


def test_discriminated_union_round_trip():
    adapter = TypeAdapter(Trajectory)
    for traj in (LineTrajectory(v0=0, accel=0.5), CircleTrajectory(radius=3, omega=-0.5), SplineTrajectory()):
        back = adapter.validate_json(adapter.dump_json(traj))
        assert type(back) is type(traj) and back == traj
    assert isinstance(adapter.validate_python({"kind": "circle"}), CircleTrajectory)
    with pytest.raises(ValidationError, match="union_tag_invalid|does not match any of the expected tags"):
        adapter.validate_python({"kind": "ellipse"})
    assert "discriminator" in str(adapter.json_schema())


# ---- property-based: random valid trajectories ------------------------------------------------

finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    radius=st.floats(0.35, 16.0, **finite),
    omega=st.floats(0.05, 3.0, **finite),  # R|ω| <= 48 m/s, within MAX_SPEED
    sign=st.sampled_from([-1.0, 1.0]),
    t=st.floats(0.0, 30.0, **finite),
)
def test_random_circles(radius, omega, sign, t):
    c = CircleTrajectory(radius=radius, omega=sign * omega)
    d = c.evaluate(np.array([t]))
    assert np.all(np.isfinite(d))
    np.testing.assert_allclose(np.linalg.norm(d[1, 0]), radius * omega, rtol=1e-12)
    assert_derivatives_consistent(c, np.array([t]), h=1e-3 / omega)
    c.check_forward(30.0, VEHICLE)


@settings(max_examples=40, deadline=None)
@given(
    x0=st.floats(-50, 50, **finite),
    y0=st.floats(-50, 50, **finite),
    heading=st.floats(-10, 10, **finite),
    v0=st.floats(0.0, 5.0, **finite),
    accel=st.floats(-1.0, 1.0, **finite),
    t=st.floats(0.0, 20.0, **finite),
)
def test_random_lines(x0, y0, heading, v0, accel, t):
    line = LineTrajectory(start=(x0, y0), heading=heading, v0=v0, accel=accel)
    d = line.evaluate(np.array([t]))
    assert np.all(np.isfinite(d))
    assert_derivatives_consistent(line, np.array([t]))
    stops = (v0 + accel * 20.0) < MIN_SPEED or (v0 == 0.0 and accel <= 0.0)
    if stops:
        with pytest.raises(ReferenceInvalid):
            line.check_forward(20.0, VEHICLE)
    else:
        line.check_forward(20.0, VEHICLE)


@st.composite
def random_splines(draw):
    n = draw(st.integers(2, 8))
    angles = draw(st.lists(st.floats(-1.2, 1.2, **finite), min_size=n - 1, max_size=n - 1))
    lengths = draw(st.lists(st.floats(0.5, 5.0, **finite), min_size=n - 1, max_size=n - 1))
    steps = np.c_[np.cos(np.cumsum(angles)) * lengths, np.sin(np.cumsum(angles)) * lengths]
    pts = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    use_times = draw(st.booleans())
    times = None
    if use_times:
        dts = draw(st.lists(st.floats(0.5, 5.0, **finite), min_size=n - 1, max_size=n - 1))
        times = tuple(np.concatenate([[0.0], np.cumsum(dts)]))
    speed = draw(st.one_of(st.none(), st.floats(0.2, 3.0, **finite)))
    return SplineTrajectory(
        waypoints=tuple(map(tuple, pts)), times=times, speed=speed, start_velocity=None, end_velocity=None
    )


@settings(max_examples=40, deadline=None)
@given(spline=random_splines(), frac=st.floats(0.001, 0.999, **finite))
def test_random_splines(spline, frac):
    T = spline.end_time_hint
    knots = spline.knot_times
    np.testing.assert_allclose(spline.evaluate(knots)[0], spline.waypoints, atol=1e-9 * (1 + T))
    t = np.array([frac * T, T + 1.0 + frac])
    d = spline.evaluate(t)
    assert np.all(np.isfinite(d))
    h = 1e-4 * min(1.0, float(np.diff(knots).min()))
    assert_derivatives_consistent(spline, t[:1], h=h, rtol=1e-6)
    np.testing.assert_array_equal(d[2:, 1], 0.0)  # straight past the end


# ---- the registry and the declared fields --------------------------------------------------


def test_the_trajectory_union_is_the_registry():
    from wmr_core.trajectories import TRAJECTORIES

    assert TRAJECTORIES.kinds() == ("line", "circle", "spline")
    assert TRAJECTORIES.classes() == (LineTrajectory, CircleTrajectory, SplineTrajectory)
    for cls in TRAJECTORIES.classes():
        assert isinstance(TypeAdapter(Trajectory).validate_python({"kind": cls().kind}), cls)


@pytest.mark.parametrize(
    "cls, name, model_range, gui_range",
    [
        (LineTrajectory, "v0", (0.0, 50.0), (0.0, 5.0)),
        (LineTrajectory, "accel", (-50.0, 50.0), (-1.0, 2.0)),
        (LineTrajectory, "heading", (-100.0, 100.0), (-math.pi, math.pi)),
        (CircleTrajectory, "radius", (0.0, 1e4), (0.1, 10.0)),
        (CircleTrajectory, "omega", (-100.0, 100.0), (-3.0, 3.0)),
        (SplineTrajectory, "speed", (0.0, 50.0), (0.1, 3.0)),
    ],
)
def test_numeric_fields_declare_their_model_and_gui_ranges(cls, name, model_range, gui_range):
    """The GUI builds each kind's controls from these (docs/physics.md §9): model range = what validates."""
    from wmr_core.fields import field_specs

    spec = field_specs(cls)[name]
    assert (spec.minimum, spec.maximum) == model_range and (spec.gui_min, spec.gui_max) == gui_range
    assert spec.label and spec.unit and spec.step
    with pytest.raises(ValidationError):
        cls(**{name: model_range[1] * 1.01 + 1.0})  # just past the declared maximum


def test_points_and_times_are_not_plain_gui_controls():
    from wmr_core.fields import field_specs

    assert list(field_specs(LineTrajectory)) == ["v0", "accel", "heading"]
    assert list(field_specs(CircleTrajectory)) == ["radius", "omega"]
    assert list(field_specs(SplineTrajectory)) == ["speed"]
    assert "R must exceed l_r" in field_specs(CircleTrajectory)["radius"].hint
