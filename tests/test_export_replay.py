"""The standalone HTML replay, opened from file:// in headless Chromium with every other request
blocked: it plays, the tricycle moves in the 3D view, and the charts with their time marker show."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from app.exports import export_run
from app.panels.plots import PLOTS
from tests.helpers import wait_for
from wmr_core import Scenario, simulate

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def _shot(page, clip: dict) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB")).astype(int)


def test_html_replay_plays_offline_from_file(browser, tmp_path):
    # 20 s of replay: on a busy machine a screenshot can take seconds, and the player stops at the
    # end (a 6 s run could end between the two screenshots and never advance again).
    result = simulate(Scenario(duration=20.0))
    path = tmp_path / "run.html"
    path.write_bytes(export_run("html", result, 1).data)
    page = browser.new_page()
    blocked: list[str] = []

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    try:
        page.route("**", route)
        page.goto(path.as_uri())
        assert wait_for(lambda: page.evaluate("window.__wmrTime || 0") > 0.5, timeout=60), "the player never played"
        # The whole 3D view above the playback bar, the charts folded away and their header masked:
        # the tricycle goes round the whole screen (a half of it, say, it leaves within seconds).
        page.click("#wmr-charts > div")
        assert wait_for(lambda: not page.locator("#wmr-charts-body").is_visible(), timeout=10)
        vw, vh = page.viewport_size["width"], page.viewport_size["height"]
        scene = {"x": 0, "y": 0, "width": vw, "height": vh - 80}
        header = page.locator("#wmr-charts").bounding_box()
        assert header is not None and header["height"] < 80, header

        def shot_3d() -> np.ndarray:
            img = _shot(page, scene)
            x0, y0 = int(header["x"]), int(header["y"])
            img[max(y0 - 2, 0) : y0 + int(header["height"]) + 2, max(x0 - 2, 0) : x0 + int(header["width"]) + 2] = 0
            return img

        first = shot_3d()
        t0 = page.evaluate("window.__wmrTime")
        assert t0 < 19.0, f"the replay reached its end ({t0:.1f} s) before the second screenshot"
        assert wait_for(lambda: page.evaluate("window.__wmrTime") > t0 + 0.5, timeout=60), "the player stopped"
        second = shot_3d()
        assert np.abs(first - second).sum(axis=2).astype(bool).mean() > 0.001, "the 3D view did not change"
        page.click("#wmr-charts > div")  # the charts back
        assert wait_for(lambda: page.locator("#wmr-charts-body").is_visible(), timeout=10)
        # the charts: an image that loaded, with the series' colours, and a marker per chart that moves
        assert page.evaluate("document.getElementById('wmr-charts-img').naturalWidth") > 300
        box = page.locator("#wmr-charts-img").bounding_box()
        charts = _shot(page, {"x": box["x"], "y": box["y"], "width": box["width"], "height": box["height"]})
        from app.colors import DESIRED, RUN_HUES

        for rgb in (RUN_HUES[0], DESIRED):  # the run's hue and the ideal error curve's (app/colors.py)
            assert np.all(np.abs(charts - np.array(rgb)) < 40, axis=2).sum() > 20, f"no chart curve in {rgb}"
        lefts = page.evaluate("Array.from(document.querySelectorAll('.wmr-time-marker')).map(m => m.style.left)")
        assert len(lefts) == len(PLOTS) and all(lefts)
        assert blocked == [], f"the replay asked the network for {blocked[:3]}"
    finally:
        page.close()
