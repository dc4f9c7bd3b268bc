"""The standalone HTML replay, opened from file:// in headless Chromium with every other request
blocked: it plays, the tricycle moves in the 3D view, the page is titled after the run, and the
charts are the lab's uPlot charts with the pinned run: y tick labels that are not clipped, legends
naming every series, text of 12 px or more as displayed, and a time marker that moves."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from app.exports import ExportPin, export_run
from app.exports.charts import pin_series_label
from app.exports.replay import replay_title
from app.views.charts import PIN_SERIES, PLOTS
from app.views.colors import DESIRED, RUN_HUES, series_color
from tests.helpers import wait_for
from wmr_core import Scenario, simulate

pytestmark = [pytest.mark.browser, pytest.mark.slow]

#: The smallest chart text a lecturer's hand-out may have, as displayed [CSS px].
MIN_TEXT_PX = 12.0


def _shot(page, clip: dict) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB")).astype(int)


# What each chart shows, read from the page: uPlot's own instances (window.__wmrCharts), the
# y axis's tick labels as uPlot drew them, the axis fonts' CSS sizes, the legend and title as laid out.
_READ_CHARTS = """() => window.__wmrCharts.map(u => {
  const y = u.axes[1], x = u.axes[0];
  u.ctx.font = y.font[0];
  const widest = Math.max(...y._values.map(v => u.ctx.measureText(String(v)).width)) / devicePixelRatio;
  const canvas = u.ctx.canvas.getBoundingClientRect();
  const px = el => parseFloat(getComputedStyle(el).fontSize);
  return {
    title: u.root.querySelector('.u-title').textContent,
    title_px: px(u.root.querySelector('.u-title')),
    y_ticks: y._values.map(String),
    y_tick_px: y.font[2], y_label_px: y.labelFont[2], x_tick_px: x.font[2],
    y_label: y.label, widest_tick: widest, y_axis_size: y._size, tick_size: y.ticks.size, gap: y.gap,
    legend: Array.from(u.root.querySelectorAll('.u-legend .u-label')).map(e => e.textContent),
    legend_px: Math.min(...Array.from(u.root.querySelectorAll('.u-legend .u-label')).map(px)),
    scale: canvas.width / u.width,
  };
})"""


def test_html_replay_plays_offline_with_the_lab_charts_and_pins_titled_after_the_run(browser, tmp_path):
    # 20 s of replay: on a busy machine a screenshot can take seconds, and the player stops at the
    # end (a 6 s run could end between the two screenshots and never advance again).
    scenario = Scenario(duration=20.0)
    result = simulate(scenario)
    slow = scenario.model_copy(update={"controller": scenario.controller.model_copy(update={"lam": 0.5})})
    pin = ExportPin("λ = 0.5", 1, simulate(slow).lean())
    path = tmp_path / "run.html"
    path.write_bytes(export_run("html", result, 3, pins=(pin,)).data)
    page = browser.new_page()
    blocked: list[str] = []
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    try:
        page.route("**", route)
        page.goto(path.as_uri())
        # titled after the run: the tab's title and the page's heading
        title = replay_title(result.scenario, 3)
        assert "λ = 2" in title and "run 3" in title and "circle" in title
        assert title in page.title() and "pinned λ = 0.5" in page.title()
        heading = page.locator("#wmr-title h1")
        assert title in heading.inner_text()
        assert "pinned: λ = 0.5" in page.locator("#wmr-title").inner_text()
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

        # the charts: uPlot's, one per plot, each with its title, y ticks, legend and readable text
        charts = page.evaluate(_READ_CHARTS)
        specs = {spec.title: spec for spec in PLOTS}
        assert sorted(c["title"] for c in charts) == sorted(specs)
        for c in charts:
            spec = specs[c["title"]]
            assert c["y_label"] == spec.y_label
            ticks = [float(v.replace(",", "").replace("−", "-")) for v in c["y_ticks"]]
            assert len(ticks) >= 3 and len(set(ticks)) == len(ticks), (c["title"], c["y_ticks"])
            # never clipped: the axis is as wide as its widest label, with its tick and gap
            assert c["widest_tick"] + c["tick_size"] + c["gap"] <= c["y_axis_size"], c
            assert abs(c["scale"] - 1.0) < 0.02, "the chart is drawn at its displayed size"
            for key in ("y_tick_px", "y_label_px", "x_tick_px", "title_px", "legend_px"):
                assert c[key] >= MIN_TEXT_PX, (c["title"], key, c[key])
            drawn = [s.label for s in spec.series]
            assert c["legend"][0] in drawn and set(c["legend"]) >= {drawn[0]}
            theirs = [pin_series_label(spec.series[i], pin.label) for i in PIN_SERIES.get(spec.key, ())]
            assert [name for name in c["legend"] if "λ = 0.5" in name] == theirs, c["legend"]

        # one screenshot of the charts: the y tick labels drawn (dark text left of the first chart's
        # plot area), the curves in the lab's colours (the run's hue, the ideal curve's, the pinned run's)
        body = page.locator("#wmr-charts-body").bounding_box()
        over = page.locator("#wmr-charts .wmr-chart .u-over").first.bounding_box()
        root = page.locator("#wmr-charts .wmr-chart").first.bounding_box()
        img = _shot(page, {"x": body["x"], "y": body["y"], "width": body["width"], "height": body["height"]})
        top, left = int(over["y"] - body["y"]), int(root["x"] - body["x"])
        axis = img[top : top + int(over["height"]), left : int(over["x"] - body["x"])]
        assert (axis.sum(axis=2) < 300).sum() > 40, "no y tick labels drawn"
        for rgb in (RUN_HUES[0], DESIRED, series_color(1, 0)):
            assert np.all(np.abs(img - np.array(rgb)) < 40, axis=2).sum() > 20, f"no chart curve in {rgb}"
        # a time marker per chart, where the player's time is (it played well past 0 by now)
        off = page.evaluate(
            """() => window.__wmrCharts.map((u, k) => Math.abs(
                 parseFloat(document.querySelectorAll('.wmr-time-marker')[k].style.left)
                 - u.valToPos(window.__wmrTime, 'x')))"""
        )
        assert len(off) == len(PLOTS) and max(off) < 20, off
        assert page.evaluate("window.__wmrTime") > 1.0
        assert blocked == [], f"the replay asked the network for {blocked[:3]}"
        assert errors == [], errors
    finally:
        page.close()
