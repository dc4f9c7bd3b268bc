"""Presenter mode in real headless Chromium: one student tab follows a presenter, then stops.

The presenter is a websocket client (labharness/viser_ws.py) that gives the passcode and drives a
line while the student's own run is the default circle. Following, the student's canvas shows
the presenter's paths (drawn once into the broadcast scene under /presenter) instead of its own
and its ``Presenter run`` field the presenter's run; switching off gives the student's own picture
and session back unchanged. Software WebGL paints a few frames a second, so the checks poll
screenshots until the colours settle.
"""

from __future__ import annotations

import asyncio
import io
import threading
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.panels.presenter import FOLLOW_LABEL, PRESENT_LABEL, RUN_LABEL
from app.scene.view import ACTUAL_RGB, DESIRED_RGB
from labharness.viser_ws import ViserClient, parse_run_marker
from tests.helpers import wait_for
from tests.test_browser import Tab

pytestmark = pytest.mark.browser

CODE = "lecture-42"
ARTIFACTS = Path(__file__).parent / "artifacts"


class Loop:
    """An asyncio loop on a thread of its own, for the presenter's websocket client."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="presenter-ws", daemon=True)
        self.thread.start()

    def run(self, coro: Coroutine[Any, Any, Any], timeout: float = 60.0) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


def paths_mask(png: bytes, right: float) -> np.ndarray:
    """Pixels of either path colour, away from the canvas corners' overlays and the panel."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    mask = np.zeros(img.shape[:2], dtype=bool)
    for rgb in (DESIRED_RGB, ACTUAL_RGB):
        mask |= np.all(np.abs(img - np.array(rgb)) <= 45, axis=-1)
    h, _w = mask.shape
    mask[h - 110 :, :110] = False
    mask[:170, :340] = False
    mask[:, int(right) :] = False
    return mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


@pytest.fixture()
def lab(make_lab: Callable[..., Any]) -> Any:
    from wmr_core import Scenario

    return make_lab(scenario=Scenario(duration=4.0), presenter_code=CODE)


def test_follow_shows_the_presenters_paths_and_unfollow_gives_the_own_view_back(lab: Any, new_page: Any) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    tab = Tab(lab, new_page)
    own = tab.session
    own_marker, own_scenario = tab.run_marker(), own.form.scenario()
    page = tab.page
    canvas = page.locator("canvas").first
    box = canvas.bounding_box()
    right = page.get_by_text("Connected", exact=True).first.bounding_box()["x"] - 40 - box["x"]

    def settled(what: str, pred: Callable[[np.ndarray], bool], timeout: float = 60.0) -> np.ndarray:
        """A mask that ``pred`` accepts on two screenshots in a row (the picture has settled)."""
        last: list[np.ndarray] = []

        def check() -> tuple[np.ndarray] | None:
            m = paths_mask(canvas.screenshot(), right)
            ok = m.sum() > 300 and pred(m)
            stable = ok and bool(last) and iou(last[-1], m) > 0.9
            last[:] = [m] if ok else []
            return (m,) if stable else None

        return wait_for(check, timeout, what, 0.3)[0]

    before = settled("the own circle on the canvas", lambda m: True)
    page.screenshot(path=str(ARTIFACTS / "presenter_1_own.png"))

    loop = Loop()
    presenter = ViserClient(f"ws://127.0.0.1:{lab.port}", name="presenter")
    try:
        loop.run(presenter.connect())
        loop.run(presenter.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=60))
        loop.run(presenter.set_value("Passcode", CODE))
        loop.run(presenter.click(PRESENT_LABEL))
        wait_for(lambda: lab.presenter.presenter is not None, 30, "the presenter")
        ps = lab.presenter.presenter
        loop.run(presenter.set_value("Trajectory", "line"))
        wait_for(lambda: ps.current.scenario.trajectory.kind == "line", 60, "the presenter's line")

        # Follow: the presenter's line replaces the own circle; the field shows its run.
        page.get_by_text(FOLLOW_LABEL, exact=True).first.click()
        wait_for(lambda: lab.presenter.is_following(own), 30, "following")
        want = f"#{ps.current.n} "
        field = tab.row(RUN_LABEL).locator("input")
        wait_for(lambda: field.input_value().startswith(want), 30, "the Presenter run field")
        following = settled("the presenter's line on the canvas", lambda m: iou(m, before) < 0.3)
        page.screenshot(path=str(ARTIFACTS / "presenter_2_following.png"))
        assert tab.run_marker() == own_marker  # the tab's own Run is still its own run
        assert own.form.scenario() == own_scenario

        # Unfollow: the own circle and session come back unchanged.
        page.get_by_text(FOLLOW_LABEL, exact=True).first.click()
        wait_for(lambda: not lab.presenter.is_following(own), 30, "unfollowed")
        after = settled("the own circle again", lambda m: iou(m, before) > 0.6)
        page.screenshot(path=str(ARTIFACTS / "presenter_3_back.png"))
        assert iou(after, following) < 0.3
        assert tab.run_marker() == own_marker and own.form.scenario() == own_scenario
        assert not field.is_visible()
    finally:
        loop.run(presenter.close())
        loop.close()
        tab.close()


SHOTS = Path("/tmp/shots-h24r")

#: Open folders whose header (on the folder's border, with a background) covers the top of the
#: folder's first line of text: ``"Presenter: The lecturer is …"`` each.
FOLDER_FIRST_LINES_JS = """() => [...document.querySelectorAll('[data-wmr-folder][aria-expanded="true"]')].map(h => {
  const body = h.nextElementSibling; if (!body) return null;
  const walker = document.createTreeWalker(body, NodeFilter.SHOW_TEXT,
    {acceptNode: n => n.textContent.trim() ? NodeFilter.FILTER_ACCEPT : NodeFilter.FILTER_REJECT});
  const first = walker.nextNode(); if (!first) return null;
  const range = document.createRange(); range.selectNodeContents(first);
  const line = range.getClientRects()[0], head = h.getBoundingClientRect();
  if (!line || line.width === 0 || head.height === 0) return null;
  return line.top < head.bottom - 1 && line.left < head.right && line.right > head.left
    ? `${h.textContent.trim()}: ${first.textContent.trim().slice(0, 40)}` : null;
}).filter(x => x)"""
SIZES = ((1920, 1080), (1366, 768), (390, 844))


def test_a_followers_page_shows_the_presenters_pins_camera_and_whose_run(lab: Any, new_page: Any) -> None:
    """The presenter pins its run, changes λ and switches on Plan view; the student's page then
    shows the pin in its legend and chart legends, looks straight down, and says in words whose
    run is on screen (the presenter's, by number and λ) beside the student's own ``Run``."""
    SHOTS.mkdir(exist_ok=True)
    tab = Tab(lab, new_page)
    own = tab.session
    page = tab.page
    own_marker = tab.run_marker()
    loop = Loop()
    presenter = ViserClient(f"ws://127.0.0.1:{lab.port}", name="presenter")
    try:
        loop.run(presenter.connect())
        loop.run(presenter.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=60))
        loop.run(presenter.set_value("Passcode", CODE))
        loop.run(presenter.click(PRESENT_LABEL))
        wait_for(lambda: lab.presenter.presenter is not None, 30, "the presenter")
        ps = lab.presenter.presenter
        loop.run(presenter.click("Pin run"))
        wait_for(lambda: len(ps.pins.pinned(None)) == 1, 30, "the presenter's pin")
        loop.run(presenter.set_value("λ [1/s]", 4.0))
        wait_for(lambda: float(ps.current.scenario.controller.lam) == 4.0, 60, "the presenter's λ=4 run")
        loop.run(presenter.set_value("Plan view", True))
        wait_for(lambda: ps.camera.plan, 30, "the presenter's Plan view")
        pin = ps.pinned()[0]

        page.get_by_text(FOLLOW_LABEL, exact=True).first.click()
        wait_for(lambda: lab.presenter.is_following(own), 30, "following")
        want = f"#{ps.current.n} λ=4"
        field = tab.row(RUN_LABEL).locator("input")
        wait_for(lambda: field.input_value() == want, 30, "the Presenter run field")

        # Whose run, in words, next to Presenter run: the presenter's by number and λ, the own one.
        line = page.locator("p").filter(has_text="On screen:").first
        wait_for(lambda: line.is_visible() and "Plan view" in line.inner_text(), 30, "the whose-run line")
        text = line.inner_text()
        assert f"run {want} of the presenter (tab {ps.id})" in text, text
        assert f"Your own run {own_marker} stays in Run" in text, text
        assert tab.run_marker() == own_marker  # Run is still the tab's own run

        # The presenter's pin: in the 3D legend and in the charts' legends, by what differs.
        wait_for(lambda: page.get_by_text(f"pinned: {pin.label}", exact=True).first.is_visible(), 30, "the legend")
        legends = page.locator(".u-legend")
        wait_for(lambda: pin.label in " ".join(legends.all_inner_texts()), 30, "the pin in a chart legend")

        # The camera mode: the browser's camera looks straight down (it reports its pose back).
        def straight_down() -> bool:
            cam = own.client.camera
            try:
                pos, look = np.asarray(cam.position), np.asarray(cam.look_at)
            except AssertionError:  # no camera message from the browser yet
                return False
            return bool(np.allclose(pos[:2], look[:2], atol=1e-3) and pos[2] > look[2] + 0.5)

        wait_for(straight_down, 30, "the browser's camera in plan view")
        director = lab.presenter._followers[own.id].director

        # The presenter's comparison: its charts and table in the student's charts column.
        from app.panels.compare import CompareControllersPanel

        loop.run(presenter.click("Compare controllers"))
        compare = ps.panel(CompareControllersPanel)
        wait_for(lambda: compare.view is not None, 120, "the presenter's comparison")
        assert compare.view is not None
        titles = [c.title for c in compare.view.charts]
        shown = page.locator(".u-title")
        wait_for(lambda: set(titles) <= set(shown.all_inner_texts()), 30, "the comparison's charts on the page")
        first = page.locator(".uplot").filter(has=page.locator(".u-title", has_text=titles[0])).first
        wait_for(lambda: first.is_visible(), 30, "a comparison chart shown")
        table = page.locator("table").filter(has_text="Stanley").first
        wait_for(lambda: table.count() > 0 and "pure pursuit" in table.inner_text().lower(), 30, "its table")

        def framed_for_layout() -> bool:
            """Framed for the canvas's part the layout leaves uncovered (a phone's bottom sheet)."""
            return abs(director._set_visible - own.camera.visible_top()) < 0.02

        for w, h in SIZES:
            framings = director.frames
            page.set_viewport_size({"width": w, "height": h})
            # The presenter's view framed again for this canvas (the student did not move it).
            wait_for(
                lambda n=framings: director.frames > n and straight_down() and framed_for_layout(),
                30,
                f"the view framed for {w}x{h}",
            )
            page.screenshot(path=str(SHOTS / f"follower_{w}x{h}.png"))
            if w < 600:  # a phone's 44 px folder headers: the first line of each folder starts below its header
                covered = page.evaluate(FOLDER_FIRST_LINES_JS)
                assert covered == [], covered
    finally:
        loop.run(presenter.close())
        loop.close()
        tab.close()
