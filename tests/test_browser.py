"""The lab in a real headless Chromium (Debian's package) against the real LabServer.

Waits are on conditions (server state, DOM), never fixed sleeps. Software WebGL renders at a
few frames per second, so pixel checks poll screenshots until the colours appear.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np
import pytest

from app.tab.session import run_marker
from tests.helpers import wait_for

pytestmark = pytest.mark.browser


# -- fixtures (the browser and the page factory are in tests/conftest.py) ------------------
@pytest.fixture()
def lab(make_lab):
    """This test's own real LabServer (real simulate) on a free loopback port."""
    return make_lab()


class Tab:
    """One page and its server-side session."""

    def __init__(self, lab, new_page):
        self.lab = lab
        before = set(lab.sessions)
        self.page = new_page(lab.url)
        self.session = wait_for(
            lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 30, "a new session"
        )
        wait_for(lambda: self.session.current is not None, 20, "the first run")
        self.row("Run").wait_for(timeout=30_000)
        wait_for(lambda: self.run_marker().startswith("#"), 20, "the Run marker in the page")

    def row(self, label: str):
        """The GUI row whose label is exactly ``label`` (viser: <label for=...> in a Flex row)."""
        xpath = f"//label[normalize-space(.)='{label}']/ancestor::div[contains(@class,'mantine-Flex-root')][1]"
        return self.page.locator(f"xpath={xpath}").first

    def run_marker(self) -> str:
        return self.row("Run").locator("input").input_value()

    def expand(self, folder: str) -> None:
        self.page.get_by_text(folder, exact=True).first.click()

    def uplot_series(self, title: str = "Torques [N m]") -> list[list[float]]:
        """The data of the chart titled ``title`` (the playhead strip, which has none, is registered first)."""
        return self.page.evaluate(
            """(t) => { const w = Object.values(window.__viserTestpoints.uplots).find(
                          w => (w.chart.root.querySelector('.u-title') || {}).textContent === t);
                        return w.chart.data.map(a => Array.from(a).slice(0, 400)); }""",
            title,
        )

    def send_ws(self, message: dict) -> None:
        """Deliver the bytes the browser would send over its websocket, through viser's own
        decoding and dispatch (what ``handle_incoming`` in viser/infra/_infra.py does with
        every received frame). viser's client keeps its socket inside a web worker, out of
        the page's reach, so the bytes enter at the server's receive step."""
        import asyncio

        import msgspec
        from viser.infra._messages import Message

        decoded = Message.deserialize(msgspec.msgpack.encode(message))
        server = self.lab.server
        client = self.session.client
        loop = server._event_loop
        for target in (server._websock_server, client._websock_connection):
            asyncio.run_coroutine_threadsafe(target._handle_incoming_message(client.client_id, decoded), loop).result(
                10
            )

    def close(self) -> None:
        """Close the page and wait until the server has closed its session and its threads ended."""
        self.page.close()
        wait_for(
            lambda: self.session.id not in self.lab.sessions and self.session.closed and not self.session.threads_alive,
            15,
            "the session's cleanup",
        )


@pytest.fixture()
def tab(lab, new_page):
    t = Tab(lab, new_page)
    yield t
    t.close()


def colour_mask(png: bytes, rgb, tol=40, right=None):
    """Pixels of colour ``rgb``, ignoring the overlays in the canvas corners (the axes widget
    bottom left, the software-rendering toast top left)."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    mask = np.all(np.abs(img - np.array(rgb)) <= tol, axis=-1)
    h, w = mask.shape
    mask[h - 110 :, :110] = False
    mask[:170, :340] = False
    if right is not None:  # the control panel floats over the canvas
        mask[:, int(right) :] = False
    return mask


# -- tests ------------------------------------------------------------------------------
def test_page_shows_tricycle_paths_folders_and_plots(tab):
    from app.scene.view import ACTUAL_RGB, DESIRED_RGB

    page = tab.page
    for folder in (
        "Numbers",
        "Path",
        "Controller",
        "Initial error",
        "Vehicle",
        "Playback",
        "Plots",
        "Teaching",
        "Export",
    ):
        assert page.get_by_text(folder, exact=True).first.is_visible(), folder
    wait_for(lambda: page.locator(".uplot").count() >= 5, 20, "five uPlot charts")
    assert page.locator("canvas").first.is_visible()

    canvas = page.locator("canvas").first
    box = canvas.bounding_box()
    right = page.get_by_text("Connected", exact=True).first.bounding_box()["x"] - 40 - box["x"]

    def painted():
        png = canvas.screenshot()
        # The desired colour is near-black (app/views/colors.py): a tight tolerance keeps text out.
        blue, orange = colour_mask(png, DESIRED_RGB, 20, right), colour_mask(png, ACTUAL_RGB, 45, right)
        grey = colour_mask(png, (90, 95, 110), 25, right)  # the tricycle's frame
        # The legend's swatches and text are path colours (the desired one is near-black, like
        # text): leave out the legend (its tab, rows and pins around the "reference pose" row).
        legend = page.get_by_text("reference pose (ghost)").bounding_box()
        if legend is not None:
            top, bottom = max(int(legend["y"] - box["y"]) - 110, 0), int(legend["y"] - box["y"]) + 130
            for m in (blue, orange, grey):
                m[top:bottom, max(int(legend["x"] - box["x"]) - 60, 0) : int(legend["x"] - box["x"]) + 330] = False
        return (blue.sum() > 200 and orange.sum() > 200 and grey.sum() > 50) and (blue, orange, grey)

    blue, orange, grey = wait_for(
        painted, 40, "desired (blue) and actual (orange) paths and the tricycle on the canvas", 0.3
    )
    # Where they should be: the paths overlap (the robot converges onto the path), and the
    # tricycle (at the start, 0.3 m outside the circle) sits next to them.
    by, bx = np.nonzero(blue)
    oy, ox = np.nonzero(orange)
    gy, gx = np.nonzero(grey)
    # (bounding boxes: the thin actual path is drawn over the wide desired one)
    for a, b, size in ((bx, ox, right), (by, oy, box["height"])):
        assert abs(np.percentile(a, 2) - np.percentile(b, 2)) < 0.06 * size
        assert abs(np.percentile(a, 98) - np.percentile(b, 98)) < 0.06 * size
    assert bx.min() - 0.1 * right < np.median(gx) < bx.max() + 0.1 * right


def test_every_chart_spans_the_whole_run(tab):
    """The charts' time axis runs from 0 to the run's end, also after runs that replace each other
    while the page is still laying out (it once kept the placeholder's 0..1 s window)."""
    session = tab.session
    session.trajectory.kind.value = "line"
    session.wait_idle(20)
    session.form.changed()
    session.wait_idle(20)
    # (the charts are in a column of their own, always open: app/tab/layout.py)
    duration = float(session.current.result.t[-1])

    def spans():
        got = tab.page.evaluate(
            "() => Object.values(window.__viserTestpoints.uplots).map(w => [w.chart.scales.x.min, w.chart.scales.x.max])"
        )
        return len(got) >= 5 and all(lo == 0 and hi == pytest.approx(duration) for lo, hi in got) and got

    wait_for(spans, 20, f"every chart's x axis spanning 0..{duration} s")


def test_lambda_slider_from_browser_resimulates(tab):
    session = tab.session
    before_n = session.current.n
    before_data = tab.uplot_series()
    slider = tab.row("λ [1/s]").locator("div[role=slider]")
    assert slider.get_attribute("aria-valuenow") == "2"
    slider.focus()
    slider.press("ArrowRight")
    wait_for(lambda: session.current.scenario.controller.lam == pytest.approx(2.1), 15, "a run with λ = 2.1")
    assert session.current.n > before_n
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, 2.1), 15, "the Run marker of the new run")
    wait_for(lambda: tab.uplot_series() != before_data, 15, "new torque data in the plot")
    assert slider.get_attribute("aria-valuenow") == "2.1"


def test_spline_choice_then_waypoint_message_changes_paths(tab):
    session = tab.session
    page = tab.page
    circle_paths = session.current.paths.desired.copy()
    tab.page.get_by_role("combobox", name="Trajectory").click()
    page.get_by_role("option", name="spline").click()
    wait_for(lambda: session.current.scenario.trajectory.kind == "spline", 15, "a spline run")
    spline_paths = session.current.paths.desired.copy()
    assert spline_paths.shape != circle_paths.shape or not np.allclose(spline_paths, circle_paths)
    wait_for(lambda: len(session.scene.waypoint_handles) == 6, 10, "six waypoint gizmos")

    # Move waypoint 2 through the message the browser sends while a gizmo is dragged.
    n = session.current.n
    tab.send_ws(
        {
            "type": "TransformControlsUpdateMessage",
            "name": "/waypoints/wp2",
            "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": [8.0, -2.5, 0.0],
            "owner": session.client.scene._owner_id,
        }
    )
    wait_for(
        lambda: session.current.n > n and tuple(session.current.scenario.trajectory.waypoints[2]) == (8.0, -2.5),
        15,
        "a run with the moved waypoint",
    )
    assert not np.allclose(
        session.current.paths.desired[:, :, :2].min(axis=(0, 1)), spline_paths[:, :, :2].min(axis=(0, 1))
    )
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, 2.0), 10, "the Run marker")


def test_dragging_a_waypoint_gizmo_with_the_mouse(tab):
    session = tab.session
    page = tab.page
    tab.page.get_by_role("combobox", name="Trajectory").click()
    page.get_by_role("option", name="spline").click()
    wait_for(
        lambda: session.current.scenario.trajectory.kind == "spline" and len(session.scene.waypoint_handles) == 6,
        15,
        "a spline run with gizmos",
    )
    # The spline's run and its framing (app/scene/camera.py) done first: on a busy machine a run
    # published after our camera move framed the path again, and the drag missed the gizmo.
    assert session.wait_idle(30)
    x0, y0 = session.trajectory.waypoints[1]
    # Look straight down on waypoint 1 so world -> pixel is a plain scale.
    height = 6.0
    cam = session.client.camera
    canvas = page.locator("canvas").first

    def gray() -> np.ndarray:
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("L"), dtype=float)

    before = gray()

    def look_down() -> None:
        cam.up_direction = (0.0, 1.0, 0.0)
        cam.position = (x0, y0, height)
        cam.look_at = (x0, y0, 0.0)

    shots: list[np.ndarray] = []

    def from_above() -> bool:
        """The view from above, repainted (nothing like the oblique start view) and still."""
        # The lab frames the run again when the canvas changes size soon after its own framing
        # (app/scene/camera.py): on a busy machine that can come after our move; then look down again.
        if np.linalg.norm(np.subtract(cam.position, (x0, y0, height))) > 1e-6:
            look_down()
            shots.clear()
            return False
        shots.append(gray())
        new = shots[-1].shape == before.shape and np.mean(np.abs(shots[-1] - before)) > 3.0
        return new and len(shots) >= 2 and np.mean(np.abs(shots[-1] - shots[-2])) < 1.0

    look_down()
    wait_for(from_above, 20, "the canvas repainted from the new camera, and still", 0.3)
    box = page.locator("canvas").first.bounding_box()
    px_per_m = (box["height"] / 2) / (height * math.tan(cam.fov / 2))
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    scale = 0.6  # SceneView's gizmo scale (world units)
    moved = None
    for frac in (0.75, 0.55, 0.9, 0.4):  # grab the gizmo's x arrow somewhere along its length
        shots.clear()
        wait_for(from_above, 20, "the view from above before a drag", 0.3)
        gx = cx + frac * scale * px_per_m
        page.mouse.move(gx, cy)
        page.mouse.down()
        page.mouse.move(gx + 40, cy, steps=4)
        page.mouse.move(gx + 80, cy, steps=4)
        page.mouse.up()
        try:
            moved = wait_for(
                lambda: session.trajectory.waypoints[1][0] > x0 + 0.05 and session.trajectory.waypoints[1], 4, "drag"
            )
            break
        except AssertionError:
            continue
    assert moved, f"the gizmo did not move under the mouse (camera at {cam.position}, looking at {cam.look_at})"
    assert moved[1] == pytest.approx(y0, abs=0.05)  # dragged along x only
    wait_for(
        lambda: session.current.scenario.trajectory.waypoints[1][0] > x0 + 0.05, 15, "a run with the dragged waypoint"
    )


def test_two_pages_are_independent_sessions(lab, new_page, tab):
    other = Tab(lab, new_page)
    try:
        assert other.session is not tab.session
        n_other = other.session.current.n
        slider = tab.row("λ [1/s]").locator("div[role=slider]")
        slider.focus()
        slider.press("ArrowLeft")
        wait_for(lambda: tab.session.current.scenario.controller.lam == pytest.approx(1.9), 15, "tab 1 at λ = 1.9")
        wait_for(lambda: tab.run_marker() == run_marker(tab.session.current.n, 1.9), 10, "tab 1's marker")
        assert other.session.current.n == n_other
        assert other.session.current.scenario.controller.lam == 2.0
        assert other.run_marker() == run_marker(n_other, 2.0)
        assert other.row("λ [1/s]").locator("div[role=slider]").get_attribute("aria-valuenow") == "2"
    finally:
        other.close()  # waits until its session is closed and its threads are gone
    assert other.session.closed and not other.session.threads_alive


def test_export_csv_download_matches_run(tab):
    from wmr_core import io as wio

    tab.expand("Export")
    button = tab.page.get_by_role("button", name="Download run CSV")
    button.wait_for()
    with tab.page.expect_download(timeout=20_000) as info:
        button.click()
    text = Path(info.value.path()).read_text()
    expected = wio.result_to_csv(tab.session.current.result)
    got_rows, exp_rows = text.strip().splitlines(), expected.strip().splitlines()
    data_rows = [row for row in got_rows if not row.startswith("#")]  # after the header block of # lines
    assert len(data_rows) == len(tab.session.current.result.t) + 1  # a header, then one row per sample
    assert got_rows == exp_rows


def test_broken_upload_notifies_and_keeps_run(tab, tmp_path):
    session = tab.session
    before = session.current
    marker = tab.run_marker()
    tab.expand("Export")
    bad = tmp_path / "broken.json"
    bad.write_text('{"trajectory": {"kind": "circle", "radius": ')
    tab.page.locator("input[type=file]").set_input_files(str(bad))
    tab.page.get_by_text(re.compile("not a valid scenario")).first.wait_for(timeout=15_000)
    assert session.current is before
    assert tab.run_marker() == marker


def test_controller_type_rebuilds_the_folder_in_the_page(tab):
    """Choosing another controller kind replaces the folder's controls by that kind's own, in place."""
    session = tab.session
    page = tab.page
    tab.row("k_s [1/s]").wait_for(timeout=15_000)
    page.get_by_role("combobox", name="Controller type").click()
    page.get_by_role("option", name="open-loop plan (paper §4)").click()  # the plain name of open_loop
    wait_for(lambda: session.current.scenario.controller.kind == "open_loop", 15, "an open-loop run")
    wait_for(lambda: tab.page.locator("xpath=//label[normalize-space(.)='k_s [1/s]']").count() == 0, 15, "k_s gone")
    assert tab.row("λ [1/s]").is_visible() and tab.row("Control rate [Hz]").is_visible()
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, 2.0), 10, "the Run marker of the open-loop run")


def test_export_plotted_series_csv(tab):
    tab.expand("Export")
    button = tab.page.get_by_role("button", name="Download plotted series (CSV)")
    button.wait_for()
    with tab.page.expect_download(timeout=20_000) as info:
        button.click()
    header = Path(info.value.path()).read_text().splitlines()[0]
    assert header.startswith("t [s],τ_f drive [N m]")
