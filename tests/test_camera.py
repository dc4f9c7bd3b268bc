"""The framing math and the per-tab camera director (app/scene/camera.py), without a browser."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.scene.camera import (
    FOLLOW_HZ,
    Box,
    CameraDirector,
    CameraPose,
    follow_pose,
    frame_box,
    needs_reframe,
    project,
)

FOV = math.radians(50.0)


def corners(box: Box) -> np.ndarray:
    return np.array([(x, y, 0.0) for x in (box.xmin, box.xmax) for y in (box.ymin, box.ymax)])


@pytest.mark.parametrize("aspect", [16 / 9, 0.7, 0.46, 2.5])
@pytest.mark.parametrize("plan", [False, True])
@pytest.mark.parametrize(
    "box",
    [Box(-2.3, 2.3, -2.3, 2.3), Box(-0.3, 20.0, -0.3, 0.3), Box(0.0, 20.0, -1.0, 1.0), Box(-18.0, 3.0, -2.0, 9.0)],
)
def test_the_framed_box_is_in_view_and_fills_it(box: Box, aspect: float, plan: bool) -> None:
    pose = frame_box(box, aspect, FOV, plan=plan)
    uv = project(pose, corners(box.grown(0.5)), aspect, FOV)
    assert np.all(np.abs(uv) <= 1.0 + 1e-9), uv  # every corner (and the tricycle beyond it) inside
    assert np.abs(uv).max() > 0.75  # and not lost in the middle: some corner near an edge


def test_a_long_path_runs_along_the_long_side_of_a_portrait_canvas() -> None:
    line = Box(0.0, 20.0, -0.3, 0.3)
    pose = frame_box(line, 0.7, FOV)
    uv = project(pose, np.array([(0.0, 0.0, 0.0), (20.0, 0.0, 0.0)]), 0.7, FOV)
    assert abs(uv[1, 1] - uv[0, 1]) > abs(uv[1, 0] - uv[0, 0])  # the line runs up the screen
    south = frame_box(line, 16 / 9, FOV)  # a wide canvas: from the south, the line across it
    uv = project(south, np.array([(0.0, 0.0, 0.0), (20.0, 0.0, 0.0)]), 16 / 9, FOV)
    assert abs(uv[1, 0] - uv[0, 0]) > abs(uv[1, 1] - uv[0, 1])


def test_plan_view_looks_straight_down_at_true_scale() -> None:
    pose = frame_box(Box(-2, 2, -2, 2), 1.0, FOV, plan=True)
    assert pose.position[:2] == pytest.approx(pose.look_at[:2])
    assert pose.position[2] > 0
    # True scale: equal ground lengths along x and y project to equal lengths.
    uv = project(pose, np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0)], float), 1.0, FOV)
    assert np.linalg.norm(uv[1] - uv[0]) == pytest.approx(np.linalg.norm(uv[2] - uv[0]), rel=1e-6)


def test_a_marked_change_of_extent_reframes_a_small_one_does_not() -> None:
    framed = Box(-2.3, 2.3, -2.3, 2.3)
    assert needs_reframe(None, framed)
    assert not needs_reframe(framed, Box(-2.35, 2.3, -2.3, 2.4))  # λ moved a little
    assert needs_reframe(framed, Box(-8.3, 8.3, -8.3, 8.3))  # R = 8 m
    assert needs_reframe(framed, Box(-2.3, 18.0, -2.3, 2.3))  # an open-loop drift of 18 m
    assert needs_reframe(framed, Box(-0.5, 0.5, -0.5, 0.5))  # much smaller


def test_follow_pose_keeps_the_robot_in_the_middle() -> None:
    for plan in (False, True):
        pose = follow_pose(3.0, -1.0, plan=plan)
        uv = project(pose, np.array([(3.0, -1.0, 0.0)]), 16 / 9, FOV)
        assert np.abs(uv).max() < 1e-9


class Camera:
    """The attributes of viser's CameraHandle the director uses."""

    def __init__(self, width: int = 1000, height: int = 1000) -> None:
        self.position = np.array([0.0, -5.0, 5.0])
        self.look_at = np.zeros(3)
        self.up_direction = np.array([0.0, 0.0, 1.0])
        self.fov = FOV
        self.image_width, self.image_height = width, height
        self.update_timestamp = 1.0


def test_director_frames_runs_follows_the_robot_and_yields_to_the_user() -> None:
    cam = Camera()
    d = CameraDirector(cam)
    circle = Box(-2.3, 2.3, -2.3, 2.3)
    assert d.show_run(circle) and d.moves == 1
    assert cam.look_at[:2] == pytest.approx([0.0, 0.0])
    assert not d.show_run(Box(-2.3, 2.31, -2.3, 2.3))  # no marked change: the view stays
    assert d.show_run(Box(-8.3, 8.3, -8.3, 8.3)) and d.moves == 2
    # The canvas changes size (docked panels land): framed again for the new aspect...
    cam.image_width = 600
    assert d.viewport_changed() and d.moves == 3
    # ...but not once the user moved the camera (after the client's messages settled).
    d._set_at -= 10.0
    cam.position = cam.position + np.array([3.0, 0.0, 0.0])
    cam.image_width = 800
    assert not d.viewport_changed() and d.moves == 3
    d.frame()  # "Frame path" always frames
    assert d.moves == 4
    # Follow robot: moves with the robot, at most FOLLOW_HZ times a second; runs do not reframe.
    d.set_follow(True)
    assert d.robot_at(1.0, 2.0, force=True)
    assert cam.look_at[:2] == pytest.approx([1.0, 2.0])
    assert not d.robot_at(1.1, 2.0)  # within 1/FOLLOW_HZ of the last move
    assert not d.show_run(Box(-30, 30, -30, 30))
    d.set_follow(False)  # back to the whole run
    assert cam.look_at[:2] == pytest.approx([0.0, 0.0])
    assert FOLLOW_HZ <= 30


def test_frame_box_tolerates_a_missing_or_odd_viewport() -> None:
    pose = frame_box(Box(0, 1, 0, 1), float("nan"), 0.0)
    assert all(math.isfinite(v) for v in pose.position)
    assert isinstance(pose, CameraPose)


def test_a_circle_is_framed_by_its_points_tighter_than_by_its_box() -> None:
    t = np.linspace(0, 2 * np.pi, 400)
    circle = np.column_stack([2 * np.cos(t), 2 * np.sin(t)])
    by_points = Box.around(circle)
    assert by_points.points is not None and len(by_points.points) <= 240
    corners_only = Box(by_points.xmin, by_points.xmax, by_points.ymin, by_points.ymax)
    for aspect in (0.7, 16 / 9):
        near = frame_box(by_points, aspect, FOV)
        far = frame_box(corners_only, aspect, FOV)
        d_near = np.linalg.norm(np.subtract(near.position, near.look_at))
        d_far = np.linalg.norm(np.subtract(far.position, far.look_at))
        # Portrait: the box's near corners bind, the circle does not reach them; wide: its top
        # and bottom touch the box's edges, so the two agree.
        assert d_near < 0.95 * d_far if aspect < 1 else d_near <= d_far + 1e-9
        uv = project(near, np.column_stack([circle, np.zeros(len(circle))]), aspect, FOV)
        assert np.all(np.abs(uv) <= 1.0) and np.abs(uv).max() > 0.6  # (the tricycle's reach around it)


@pytest.mark.parametrize("plan", [False, True])
def test_a_phone_frames_the_path_into_the_canvas_above_its_bottom_sheet(plan: bool) -> None:
    """On a phone the controls sheet covers the canvas's bottom; the path lands in the top 42 %."""
    t = np.linspace(0, 2 * np.pi, 400)
    circle = np.column_stack([2 * np.cos(t), 2 * np.sin(t), np.zeros_like(t)])
    aspect = 390 / 844
    pose = frame_box(Box.around(circle), aspect, FOV, plan=plan, visible=0.42)
    uv = project(pose, circle, aspect, FOV)
    top = 1 - 2 * 0.42  # the sheet's top edge in image coordinates (up positive)
    assert np.all(np.abs(uv[:, 0]) <= 1.0) and np.all(uv[:, 1] <= 1.0)
    assert np.all(uv[:, 1] >= top - 0.02), uv[:, 1].min()  # above the sheet
    assert pose.look_at[2] == pytest.approx(0.0, abs=1e-9)  # orbiting still turns about the ground
    # Follow robot too: the robot in the middle of the uncovered part.
    d = CameraDirector(Camera(390, 844), visible_top=lambda: 0.42)
    d.plan = plan
    d.set_follow(True)
    d.robot_at(1.0, 1.0, force=True)
    cam = d.camera
    follow = CameraPose(tuple(cam.position), tuple(cam.look_at), tuple(cam.up_direction))
    v = project(follow, np.array([(1.0, 1.0, 0.0)]), aspect, FOV)[0, 1]
    assert v == pytest.approx(1 - 0.42, abs=0.02)


def test_a_phone_keeps_a_long_line_inside_the_canvas_sideways() -> None:
    line = np.column_stack([np.linspace(0.0, 20.0, 100), np.zeros(100)])
    aspect = 390 / 844
    pose = frame_box(Box.around(line), aspect, FOV, visible=0.42)
    pts = np.array([(x, y, 0.0) for x in (-0.5, 20.5) for y in (-0.5, 0.5)])
    uv = project(pose, pts, aspect, FOV)
    assert np.all(np.abs(uv[:, 0]) <= 1.0), uv  # both ends and the tricycle's reach in view
    assert np.all(uv[:, 1] >= 1 - 2 * 0.42 - 0.02)
