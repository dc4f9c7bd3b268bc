"""Pure pursuit and Stanley on the dynamic tricycle (docs/physics.md §12): closed-form steady states.

On a circle every frame point turns about the same centre (the instantaneous centre on the rear-axle
line). A law that holds its point on the path of radius R puts the mass centre c, at l_r ahead of the
rear axle, at a closed-form radius: pure pursuit (rear-axle midpoint on the path) √(R² + l_r²), Stanley
(front contact, l_a ahead of the axle, on the path) √(R² − l_a² + l_r²).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_core import simulate
from wmr_core.compare import trace
from wmr_core.params import VehicleParams
from wmr_core.scenario import Scenario
from wmr_core.trajectories import CircleTrajectory, LineTrajectory, SplineTrajectory, TrajectoryBase

R = 2.0
V = VehicleParams()


def _radius_of_c(result) -> np.ndarray:
    centre = np.array([R, 0.0])  # the default circle's centre
    return np.hypot(result.state[:, 0] - centre[0], result.state[:, 1] - centre[1])


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("pure_pursuit", math.sqrt(R**2 + V.l_r**2) - R),  # +22.4 mm: outside
        ("stanley", math.sqrt(R**2 - V.l_a**2 + V.l_r**2) - R),  # -102.6 mm: inside
    ],
)
def test_steady_circle_off_tracking_is_the_closed_form(kind: str, expected: float) -> None:
    result = simulate(Scenario(controller={"kind": kind}, duration=20.0))
    assert result.status == "completed"
    tr = trace(result)
    late = result.t > 15.0
    # each law holds its own point on the path (the table's chord bound is 6 µm)
    assert np.max(np.abs(tr.xte_reg[late])) < 1e-4
    # and c sits off the path by the geometric off-tracking (outside = larger radius)
    offset = _radius_of_c(result)[late] - R
    assert np.max(np.abs(offset - expected)) < 2e-4
    assert abs(expected) > 0.02  # the test distinguishes the laws from the paper's (c on the path)


def test_the_paper_law_ends_with_c_on_r_d() -> None:
    result = simulate(Scenario(controller={"kind": "tracking"}, duration=20.0))
    tr = trace(result)
    assert np.linalg.norm(result.state[-1, :2] - result.r_d[-1]) < 1e-6
    assert abs(tr.xte_c[-1]) < 1e-6 and abs(tr.timing[-1]) < 1e-6


@pytest.mark.parametrize("kind", ["pure_pursuit", "stanley"])
def test_speed_follows_the_reference_profile_from_rest(kind: str) -> None:
    # the paper's example (a): from rest on a line; the geometric laws start as the paper's law does
    line = LineTrajectory(v0=0.0, accel=0.5)
    result = simulate(Scenario(trajectory=line, controller={"kind": kind}, duration=10.0, initial={"lateral": 0.0}))
    assert result.status == "completed"
    speed_ref = np.hypot(*result.reference[1].T)
    assert np.max(np.abs(result.state[:, 4] - speed_ref)) < 1e-3
    assert abs(result.state[0, 4]) < 1e-12


@pytest.mark.parametrize("kind", ["pure_pursuit", "stanley"])
def test_spline_is_tracked(kind: str) -> None:
    result = simulate(Scenario(trajectory=SplineTrajectory(), controller={"kind": kind}, duration=20.0))
    assert result.status == "completed"
    tr = trace(result)
    assert np.max(np.abs(tr.xte_reg[result.t > 5.0])) < 0.05


@pytest.mark.parametrize("trajectory", [CircleTrajectory(), LineTrajectory(v0=0.0, accel=0.5), SplineTrajectory()])
def test_path_geometry_closed_forms_match_the_general_formulas(trajectory) -> None:
    t = np.linspace(0.0, 19.0, 37)
    base = TrajectoryBase  # the general formulas, from the kind's evaluate()
    np.testing.assert_allclose(trajectory.arc_length(t), base.arc_length(trajectory, t), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(trajectory.curvature(t[1:]), base.curvature(trajectory, t[1:]), atol=1e-9)
    d = np.cos(trajectory.tangent_angle(t[1:]) - base.tangent_angle(trajectory, t[1:]))
    np.testing.assert_allclose(d, 1.0, atol=1e-12)
    inner = t[1:]  # the circle is closed: near t = 0 its nearest point may lie at t < 0
    points = trajectory.evaluate(inner)[0] + 0.05 * np.array([0.6, -0.8])
    np.testing.assert_allclose(
        trajectory.nearest_time(points, inner + 0.01), base.nearest_time(trajectory, points, inner + 0.01), atol=1e-8
    )


def test_path_table_rows_lie_on_the_path_at_their_arc_length() -> None:
    circle = CircleTrajectory()
    table = circle.path_table(10.0)
    np.testing.assert_allclose(np.diff(table[:, 0]), 1.0 / 100.0, rtol=1e-6)  # 100 rows per metre
    np.testing.assert_allclose(np.hypot(table[:, 1] - R, table[:, 2]), R, atol=1e-12)
    np.testing.assert_allclose(table[:, 0], R * table[:, 5], atol=1e-12)  # s = R ω t
    np.testing.assert_allclose(table[:, 4], -1.0 / R)
