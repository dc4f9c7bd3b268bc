"""The 3D view in a real headless Chromium at 1920x1080, measured from pixels (issue 10: camera,
colour rule, pins, the tricycle).

Where a check needs to know where something *should* be on the canvas, it projects world points
with the camera the browser itself reports (``client.camera``: position, look-at, field of view,
canvas size) through :func:`app.scene.camera.project`, then looks at the pixels there. Software WebGL
paints a few frames a second, so every pixel check polls screenshots until it holds or its
deadline passes. Screenshots are saved under ``tests/artifacts/``.

One page serves the tests of one tab (a page of the lab takes tens of seconds to settle in software
WebGL): each starts from :meth:`Screen.restart`, the state a fresh page opens in; the pins and the
two tabs of Frame path get pages of their own.
"""

from __future__ import annotations

import io
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from app.panels import ControllerPanel, ViewPanel
from app.panels.form import set_value
from app.scene.camera import CameraPose, project
from app.scene.view import BODY_RGB, FRONT_WHEEL_RGB, STOP_RGB, STOP_Z
from app.views.colors import DESIRED, RUN_HUES
from tests.helpers import wait_for

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
SIZE = {"width": 1920, "height": 1080}


@pytest.fixture(scope="module")
def hd():
    """One headless Chromium context at 1920x1080 for this module."""
    from labharness.browser import launch_chromium
    from tests.conftest import _playwright_sync

    sync_api = _playwright_sync()
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = launch_chromium(p, profile, viewport=SIZE)
        yield ctx
        ctx.close()


@pytest.fixture()
def lab(make_lab):
    return make_lab()


class Screen:
    """One page at 1920x1080 and its session; pixel helpers on its 3D canvas."""

    def __init__(self, lab, ctx) -> None:
        before = set(lab.sessions)
        self.page = ctx.new_page()
        self.page.goto(lab.url)
        self.session = wait_for(
            lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 30, "a new session"
        )
        wait_for(lambda: self.session.current is not None, 30, "the first run")
        self.page.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
        self.close_toasts()

    def close_toasts(self) -> None:
        for button in self.page.locator("button.mantine-Notification-closeButton").all():
            try:
                button.click(timeout=2000)
            except Exception:  # noqa: BLE001 - a toast that closed by itself
                pass

    def wait_run(self, n_before: int) -> None:
        wait_for(
            lambda: self.session.current is not None and self.session.current.n > n_before, 30, "a new run on screen"
        )
        self.session.wait_idle(30)

    @property
    def canvas_box(self) -> dict:
        return self.page.locator("canvas").first.bounding_box()

    def shot(self, name: str | None = None) -> np.ndarray:
        """The page as an RGB array (and saved to tests/artifacts/<name>.png)."""
        from PIL import Image

        png = self.page.screenshot()
        if name is not None:
            ARTIFACTS.mkdir(exist_ok=True)
            (ARTIFACTS / f"{name}.png").write_bytes(png)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def canvas_mask(self, img: np.ndarray, rgb, tol: int) -> np.ndarray:
        """Pixels of colour ``rgb`` on the 3D canvas, the legend and the toasts left out."""
        mask = np.all(np.abs(img - np.array(rgb)) <= tol, axis=-1)
        box = self.canvas_box
        keep = np.zeros_like(mask)
        x0, y0 = int(box["x"]), int(box["y"])
        keep[y0 : y0 + int(box["height"]), x0 : x0 + int(box["width"])] = True
        legend = self.page.get_by_text("reference pose (ghost)").bounding_box()
        if legend is not None:  # the legend's swatches are path colours
            top, bottom = max(int(legend["y"]) - 110, 0), int(legend["y"]) + 130  # its tab, rows, pins
            keep[top:bottom, int(legend["x"]) - 60 : int(legend["x"]) + 330] = False
        for toast in self.page.locator(".mantine-Notification-root").all():
            b = toast.bounding_box()
            if b is not None:
                keep[int(b["y"]) : int(b["y"] + b["height"]) + 4, int(b["x"]) - 8 : int(b["x"] + b["width"]) + 4] = (
                    False
                )
        return mask & keep

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """Page pixel coordinates ``(N, 2)`` of world points, through the camera the browser reports."""
        cam = self.session.client.camera
        pose = CameraPose(tuple(cam.position), tuple(cam.look_at), tuple(cam.up_direction))  # type: ignore[arg-type]
        box = self.canvas_box
        uv = project(pose, np.asarray(points, float), box["width"] / box["height"], float(cam.fov))
        return np.column_stack(
            (box["x"] + (uv[:, 0] + 1) / 2 * box["width"], box["y"] + (1 - uv[:, 1]) / 2 * box["height"])
        )

    def inside_canvas(self, px: np.ndarray, margin: float = 2.0) -> bool:
        b = self.canvas_box
        return bool(
            np.all(px[:, 0] >= b["x"] + margin)
            and np.all(px[:, 0] <= b["x"] + b["width"] - margin)
            and np.all(px[:, 1] >= b["y"] + margin)
            and np.all(px[:, 1] <= b["y"] + b["height"] - margin)
        )

    def click(self, name: str, role: str = "button") -> None:
        """Click a GUI control by its label (scrolled into view; a busy machine paints slowly)."""
        target = self.page.get_by_role(role, name=name) if role else self.page.get_by_text(name, exact=True).first
        target.scroll_into_view_if_needed(timeout=60_000)
        target.click(timeout=60_000)

    def restart(self) -> None:
        """Back to what a fresh page shows: the start scenario's run framed, no pins, Follow robot
        off, the playhead at 0 s."""
        session = self.session
        if len(session.pins):
            session.clear_pins()
        session.scrub(0.0)
        if session.current is None or session.current.scenario != session.start_scenario:
            n = session.current.n if session.current is not None else 0
            session.reset_all()
            self.wait_run(n)
        session.frame_path()  # Follow robot off too
        self.close_toasts()

    def close(self) -> None:
        self.page.close()


@pytest.fixture(scope="module")
def shared_screen(hd):
    """The module's page, on a lab of its own."""
    from app.server.lab import LabServer

    lab = LabServer("127.0.0.1", 0, warm_up=False)
    try:
        s = Screen(lab, hd)
    except BaseException:
        lab.stop()
        raise
    yield s
    s.close()
    lab.stop()


@pytest.fixture()
def screen(shared_screen):
    shared_screen.restart()
    return shared_screen


@pytest.fixture()
def fresh_screen(lab, hd):
    """A page of its own, for a test whose pixels depend on the order the page drew its nodes in."""
    s = Screen(lab, hd)
    yield s
    s.close()


def tricycle_length_px(screen: Screen, img: np.ndarray) -> float:
    """The on-screen length of the tricycle: the diagonal of the box holding 98 % of the pixels of
    its slate frame and its amber front wheel (a few stray pixels left out)."""
    mask = screen.canvas_mask(img, BODY_RGB, 22) | screen.canvas_mask(img, FRONT_WHEEL_RGB, 30)
    ys, xs = np.nonzero(mask)
    if len(xs) < 30:
        return 0.0
    w = np.percentile(xs, 99) - np.percentile(xs, 1)
    h = np.percentile(ys, 99) - np.percentile(ys, 1)
    return float(math.hypot(w, h))


def near(mask: np.ndarray, px: np.ndarray, r: int) -> np.ndarray:
    """For each pixel position, whether ``mask`` has a pixel within ``r`` of it."""
    out = []
    for x, y in np.rint(px).astype(int):
        win = mask[max(y - r, 0) : y + r + 1, max(x - r, 0) : x + r + 1]
        out.append(bool(win.any()))
    return np.array(out)


# -- the tricycle ------------------------------------------------------------------------------
def test_tricycle_is_at_least_80px_long_on_the_default_circle_and_in_follow_robot(screen):
    session = screen.session
    assert session.current.scenario.trajectory.kind == "circle"

    def length(name):
        def measured():
            got = tricycle_length_px(screen, screen.shot(name))
            return got >= 80 and got

        return measured

    got = wait_for(length("scene-circle-1920x1080"), 40, "a tricycle at least 80 px long on the circle", 0.5)
    assert got >= 80
    # Follow robot, from the GUI, at t = 5 s: the tricycle is big and in the middle of the canvas.
    screen.click("Follow robot", role="")
    wait_for(lambda: session.camera.follow, 10, "Follow robot on")
    session.scrub(5.0)
    q = session.current.view.track.q[session.current.view.track.index(5.0)]
    wait_for(
        lambda: np.allclose(session.client.camera.look_at[:2], q[:2], atol=0.05),
        20,
        "the camera on the robot at t = 5 s",
    )
    got = wait_for(length("scene-follow-1920x1080"), 40, "a tricycle at least 80 px long in Follow robot", 0.5)
    ys, xs = np.nonzero(screen.canvas_mask(screen.shot(), BODY_RGB, 22))
    box = screen.canvas_box
    assert abs(np.median(xs) - (box["x"] + box["width"] / 2)) < 0.2 * box["width"]
    assert abs(np.median(ys) - (box["y"] + box["height"] / 2)) < 0.2 * box["height"]


# -- the camera frames the long paths ------------------------------------------------------
@pytest.mark.parametrize("kind", ["line", "spline"])
def test_whole_path_in_view_and_the_start_error_labelled(screen, kind):
    session = screen.session
    n = session.current.n
    set_value(session.trajectory.kind, kind)  # as the dropdown would
    screen.wait_run(n)
    paths = session.current.paths
    ends = np.array([paths.desired[0, 0], paths.desired[-1, 1], paths.actual[0, 0], paths.actual[-1, 1]], float)
    start_error = session.scene.start_label
    assert start_error.visible and start_error.text == "e0 = 0.3 m"

    def framed():
        img = screen.shot(f"scene-{kind}-1920x1080")
        px = screen.to_pixels(ends)
        if not screen.inside_canvas(px):
            return False
        # The path's pixels are there at both ends (the desired colour or the run's hue).
        path = screen.canvas_mask(img, DESIRED, 45) | screen.canvas_mask(img, RUN_HUES[0], 45)
        label_at = screen.to_pixels(np.array([session.scene.start_label.position]))
        dark_text = screen.canvas_mask(img, (0, 0, 0), 90)  # the label's text
        return bool(near(path, px, 14).all() and near(dark_text, label_at, 30).all())

    wait_for(framed, 40, f"both ends of the {kind} and the start-error label in view", 0.5)


# -- the colour rule -------------------------------------------------------------------------
def test_both_path_colours_visible_along_a_converged_stretch(screen):
    """On the default circle the robot has converged after 5 s (|e| < 1 mm after about 4 s): along
    the rest of the lap the desired and the actual path coincide, and both colours must show."""
    session = screen.session
    result = session.current.result
    idx = np.flatnonzero((result.t > 6.0) & (result.t < 6.0 + 2 * math.pi))[::50]
    pts = np.column_stack([np.asarray(result.r_d)[idx, :2], np.full(len(idx), 0.01)])

    def both():
        img = screen.shot("scene-colours-1920x1080")
        px = screen.to_pixels(pts)
        inside = (px[:, 0] > screen.canvas_box["x"]) & (px[:, 1] > 0)
        dark, hue = screen.canvas_mask(img, DESIRED, 40), screen.canvas_mask(img, RUN_HUES[0], 40)
        # Each spot is dashed (half of them fall in a gap): the desired colour within a dash's length.
        has_hue = near(hue, px[inside], 4)
        has_dark = near(dark, px[inside], 14)
        return (
            inside.sum() > 20 and has_hue.mean() > 0.9 and has_dark.mean() > 0.8 and (has_hue.mean(), has_dark.mean())
        )

    wait_for(both, 40, "the actual path's hue and the dashed desired colour along the converged lap", 0.5)


# -- pins -------------------------------------------------------------------------------------
def test_pinning_two_runs_shows_both_hues_in_the_3d_view_and_the_charts(fresh_screen):
    # A pinned path lies on the run's path where both converged; on a page that drew pins before,
    # the first pin's hue was found hidden under the run's.
    screen = fresh_screen
    session = screen.session
    lam = session.panel(ControllerPanel).control("lam")
    screen.click("Pin run")
    wait_for(lambda: len(session.pins) == 1, 10, "one pin")
    n = session.current.n
    set_value(lam, 0.5)
    screen.wait_run(n)
    screen.click("Pin run")
    wait_for(lambda: len(session.pins) == 2, 10, "two pins")
    n = session.current.n
    set_value(lam, 6.0)
    screen.wait_run(n)
    labels = [p.label for p in session.pinned()]
    assert labels == ["λ = 2", "λ = 0.5"]

    def hues():
        img = screen.shot("scene-pins-1920x1080")
        a, b = screen.canvas_mask(img, RUN_HUES[1], 30), screen.canvas_mask(img, RUN_HUES[2], 30)
        return a.sum() > 150 and b.sum() > 150 and (int(a.sum()), int(b.sum()))

    wait_for(hues, 40, "both pinned hues in the 3D view", 0.5)
    # The legend names them.
    for label in labels:
        assert screen.page.get_by_text(f"pinned: {label}").first.is_visible()
    # The charts carry each pin's series (app/panels/plots.py PlotsPanel.show_pins).
    series = screen.page.evaluate(
        "() => Object.values(window.__viserTestpoints.uplots).flatMap(w => w.chart.series.map(s => s.label))"
    )
    assert any("λ = 0.5" in str(s) for s in series) and any("λ = 2" in str(s) for s in series)
    screen.click("Clear pins")
    wait_for(lambda: len(session.pins) == 0, 10, "no pins")

    def gone():
        img = screen.shot()
        return screen.canvas_mask(img, RUN_HUES[2], 30).sum() < 20

    wait_for(gone, 40, "the pinned hues gone after Clear pins", 0.5)


# -- Frame path, per tab ------------------------------------------------------------------
def test_frame_path_works_per_tab(lab, hd):
    a, b = Screen(lab, hd), Screen(lab, hd)
    try:
        for s in (a, b):
            wait_for(lambda s=s: s.session.camera.moves >= 1, 20, "a framed camera")
        b_pos = np.array(b.session.client.camera.position)
        framed = np.array(a.session.client.camera.position)
        # Tab a's view is moved far away (as a user's orbit would); tab b's stays.
        a.session.client.camera.position = framed + np.array([15.0, 10.0, 20.0])
        wait_for(
            lambda: np.linalg.norm(np.array(a.session.client.camera.position) - framed) > 10, 10, "tab a's camera moved"
        )
        a.click("Frame path")
        wait_for(
            lambda: np.linalg.norm(np.array(a.session.client.camera.position) - framed) < 0.05,
            20,
            "tab a framed again by its Frame path button",
        )
        assert np.linalg.norm(np.array(b.session.client.camera.position) - b_pos) < 1e-6  # tab b untouched
        assert a.session.panel(ViewPanel).frame.label == "Frame path"
        a.shot("scene-frame-path-tab-a")
    finally:
        a.close()
        b.close()


# -- an early end --------------------------------------------------------------------------
def test_an_early_end_marks_where_it_stopped_and_keeps_the_whole_desired_path(screen):
    session = screen.session
    n = session.current.n
    session.form.load(session.form.scenario().model_copy(update={"steering_limit": 0.4}))
    screen.wait_run(n)
    assert session.current.result.ended_early
    assert session.scene.stop_label.visible and session.scene.stop_label.text.startswith("stopped at 0.1 s")
    desired = session.current.paths.desired.reshape(-1, 3)
    assert np.ptp(desired[:, 0]) > 3.9  # the whole circle, not the 0.1 s the run lasted

    def marked():
        img = screen.shot("scene-early-end-1920x1080")
        stop = session.current.paths.stop
        at = screen.to_pixels(np.array([(stop.x, stop.y, STOP_Z)]))
        red = screen.canvas_mask(img, STOP_RGB, 45)
        far_side = screen.to_pixels(desired[[int(np.argmax(desired[:, 0]))]])
        return bool(near(red, at, 12).all() and near(screen.canvas_mask(img, DESIRED, 45), far_side, 20).all())

    wait_for(marked, 40, "the stop marker and the far side of the desired circle on screen", 0.5)
