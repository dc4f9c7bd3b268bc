"""The Sweep folder in a real headless Chromium, measured from the page (DOM boxes, the uPlot
instances' own data, scales and axes), not from the server's numbers.

A small λ sweep puts a colour bar with round ticks (its ends and the values between) over the 3D
view beside the fan, labels both axes of every metric chart with the swept value and the metric,
keeps every chart's top y-tick label inside its canvas, and marks the runs where a wheel lifts as
"⚠ tipping" in the friction chart. A Monte Carlo study draws its samples as points that no line
joins, and a chart of the lateral offset each sample drew. Screenshots go to tests/artifacts/.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import pytest

from app.panels import SweepPanel
from app.panels.sweep import MODES
from app.views.colors import series_hex
from app.views.sweep import CHARTS, TIPPING_LABEL, colorbar_ticks
from tests.helpers import wait_for
from tests.test_browser_layout import CANVAS_JS, poll
from wmr_core import Scenario

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
TITLES = {spec.title: spec for spec in CHARTS}

#: Each chart: title, axis labels, the top y tick's label box against the canvas, the points and
#: gaps of each series, and how each series is drawn.
SWEEP_CHARTS_JS = """([wanted, colors]) => Object.values((window.__viserTestpoints || {}).uplots || {}).filter(w => {
  const t = w.chart.root.querySelector('.u-title'); return t && t.textContent === wanted; }).map(w => {
  const u = w.chart; u.root.scrollIntoView({block: 'center'});
  const r = u.root.getBoundingClientRect(), y = u.axes[1];
  const title = u.root.querySelector('.u-title'), legend = u.root.querySelector('.u-legend');
  const splits = (y._splits || []).filter(v => v >= u.scales.y.min && v <= u.scales.y.max);
  const top = splits.length ? Math.max(...splits) : null;
  const px = parseFloat(Array.isArray(y.font) ? y.font[1] : y.font) || 13;
  const over = u.over.getBoundingClientRect(), canvas = u.root.querySelector('canvas').getBoundingClientRect();
  const topCentre = top === null ? null : over.top + u.valToPos(top, 'y');
  // what the canvas shows halfway between two neighbouring samples of a series (at least 24
  // canvas px apart): a line of the series' colour there means the samples are joined
  const ctx = u.ctx, xs = u.data[0];
  const near = (p, rgb) => Math.abs(p[0] - rgb[0]) + Math.abs(p[1] - rgb[1]) + Math.abs(p[2] - rgb[2]) < 60;
  const series = u.series.slice(1).map((s, i) => {
    const d = u.data[i + 1], rgb = (colors || {})[s.label]; let pts = 0, mids = 0, lined = 0, prev = -1;
    for (let j = 0; j < d.length; j++) { if (!Number.isFinite(d[j])) continue; pts++;
      if (rgb && prev >= 0) {
        const ax = u.valToPos(xs[prev], 'x', true), ay = u.valToPos(d[prev], 'y', true);  // canvas px, plot offset included
        const bx = u.valToPos(xs[j], 'x', true), by = u.valToPos(d[j], 'y', true);
        if (Math.hypot(bx - ax, by - ay) >= 24) { mids++;
          const px = ctx.getImageData(Math.round((ax + bx) / 2), Math.round((ay + by) / 2), 1, 1).data;
          if (near(px, rgb)) lined++; } }
      prev = j; }
    return {label: s.label, points: pts, mids: mids, lined: lined, width: s.width,
            showPoints: !!(s.points && s.points.show)};
  });
  return {title: title ? title.textContent : '', w: r.width, h: r.height,
          xLabel: u.axes[0].label || '', yLabel: y.label || '',
          topTick: top, topLabelTop: topCentre === null ? null : topCentre - px / 2, canvasTop: canvas.top,
          legend: legend ? legend.textContent : '', series: series};
}).filter(c => c.w > 0 && c.h > 0)"""

#: The colour bar: its box, its ticks' texts and centres, and the gradient's box.
COLORBAR_JS = """() => { const bar = document.querySelector('.wmr-cbar');
  if (!bar) return null; const b = bar.getBoundingClientRect();
  const ticks = [...bar.querySelectorAll('.wmr-cbar-tick')].map(t => { const r = t.getBoundingClientRect();
    return {text: t.textContent.trim(), x: r.x + r.width / 2, w: r.width}; });
  const grad = bar.querySelector('.wmr-cbar-title').nextElementSibling.getBoundingClientRect();
  return {x: b.x, y: b.y, w: b.width, h: b.height, title: bar.querySelector('.wmr-cbar-title').textContent,
          ticks: ticks, gx: grad.x, gw: grad.width, visible: b.width > 0 && b.height > 0}; }"""


def _rgb(hex_color: str) -> list[int]:
    return [int(hex_color[k : k + 2], 16) for k in (1, 3, 5)]


def sweep_charts(page, colors: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """Every sweep chart on the page, each measured once it is scrolled into view and drawn;
    ``colors`` (series label: hex) says which series to look for lines of between their samples."""
    rgb = {label: _rgb(c) for label, c in (colors or {}).items()}
    out = []
    for title in TITLES:
        if page.evaluate(SWEEP_CHARTS_JS, [title, rgb]):
            out.append(
                poll(
                    lambda t=title: page.evaluate(SWEEP_CHARTS_JS, [t, rgb])[0], lambda c: c["topTick"] is not None, 15
                )
            )
    return out


@pytest.fixture()
def sweep_page(make_lab, browser):
    """A lab on a short default scenario, one page at 1920x1080 and its Sweep panel."""
    lab = make_lab(scenario=Scenario(duration=4.0))
    page = browser.new_page()
    page.set_viewport_size({"width": 1920, "height": 1080})
    page.goto(lab.url)
    session = wait_for(lambda: next(iter(lab.sessions.values()), None), 30, "a session")
    wait_for(lambda: session.current is not None, 60, "the first run")
    page.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
    try:
        yield page, session.panel(SweepPanel)
    finally:
        page.close()


def shot(page, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"sweep-{name}.png"))


def test_lambda_sweep_colour_bar_ticks_axis_labels_and_tipping(sweep_page):
    page, panel = sweep_page
    page.get_by_text("Sweep", exact=True).first.click()  # open the folder as a user would
    panel.mode.value = MODES[0]
    panel.parameter.value = panel.parameters["controller.lam"].option
    panel.low.value, panel.high.value, panel.runs.value = 1.0, 6.0, 6
    run = page.get_by_role("button", name="Run sweep")
    run.wait_for(timeout=30_000)
    run.click()
    wait_for(lambda: panel.view is not None and not panel.running, 120, "the sweep")
    view = panel.view
    assert view is not None

    canvas = page.evaluate(CANVAS_JS)

    def over_the_view(b: dict[str, Any] | None) -> bool:
        return bool(b and b["visible"] and b["ticks"] and b["y"] + b["h"] <= canvas["y"] + canvas["h"] + 1)

    bar = poll(lambda: page.evaluate(COLORBAR_JS), over_the_view, 30)  # the panel floats into place
    shot(page, "lambda-1920x1080")
    charts = poll(lambda: sweep_charts(page), lambda cs: len(cs) >= 6 and all(c["topTick"] is not None for c in cs))
    shot(page, "lambda-charts-1920x1080")

    # the colour bar: over the 3D view (beside the fan), titled by the swept value, ticked with round values
    assert canvas["x"] <= bar["x"] and bar["x"] + bar["w"] <= canvas["x"] + canvas["w"] + 1, (bar, canvas)
    assert canvas["y"] <= bar["y"] and bar["y"] + bar["h"] <= canvas["y"] + canvas["h"] + 1, (bar, canvas)
    assert "λ" in bar["title"]
    texts = [t["text"] for t in bar["ticks"]]
    assert texts == [text for _, text in colorbar_ticks(1.0, 6.0)] and texts[0] == "1" and texts[-1] == "6"
    assert len(texts) >= 4, texts
    centres = [t["x"] for t in bar["ticks"]]
    assert centres == sorted(centres)
    for (at, _), x in zip(colorbar_ticks(1.0, 6.0), centres, strict=True):  # each under its value
        assert abs(x - (bar["gx"] + at * bar["gw"])) <= 2, (x, at, bar)

    for c in charts:
        spec = TITLES[c["title"]]
        assert c["xLabel"] == panel.parameters["controller.lam"].title, c
        assert c["yLabel"] == spec.y_label and c["yLabel"], c
        assert c["topLabelTop"] is not None, repr(c)
        assert c["topLabelTop"] >= c["canvasTop"] - 0.5, f"{c['title']}: top tick {c['topTick']} clipped: {c}"
        lines = [s for s in c["series"] if s["label"] != TIPPING_LABEL]
        assert all(s["width"] > 0 for s in lines), c  # a grid's metrics are lines

    # the runs where a wheel lifts are marked "⚠ tipping" (points only), not drawn as a friction peak
    friction = next(c for c in charts if c["title"] == next(s.title for s in CHARTS if s.key == "friction"))
    tipping = next(s for s in friction["series"] if s["label"] == TIPPING_LABEL)
    tipped = sum(1 for row in panel.table.rows if row["min_load_fraction"] <= 0)
    assert tipped >= 1 and tipping["points"] == tipped and tipping["width"] == 0 and tipping["showPoints"]
    assert TIPPING_LABEL in friction["legend"] and "⚠ tipping" in panel.status.content


def test_monte_carlo_samples_are_points_with_the_lateral_offset(sweep_page):
    page, panel = sweep_page
    page.get_by_text("Sweep", exact=True).first.click()
    panel.mode.value = MODES[1]
    panel.payload_max.value, panel.lateral_std.value, panel.runs.value = 8.0, 0.1, 8
    run = page.get_by_role("button", name="Run sweep")
    run.wait_for(timeout=30_000)
    run.click()
    wait_for(lambda: panel.view is not None and not panel.running, 120, "the Monte Carlo study")

    colors = {"lateral offset [m]": series_hex(0, 0), "energy used": series_hex(0, 0)}
    charts = poll(lambda: sweep_charts(page, colors), lambda cs: any(c["title"].startswith("lateral") for c in cs))
    shot(page, "monte-carlo-1920x1080")
    lateral = next(c for c in charts if c["title"] == next(s.title for s in CHARTS if s.key == "lateral"))
    assert lateral["xLabel"] == "Payload [kg]" and lateral["yLabel"] == "lateral offset [m]"
    assert lateral["series"][0]["points"] == 8
    for c in charts:
        assert c["xLabel"] == "Payload [kg]", c
        assert c["topLabelTop"] >= c["canvasTop"] - 0.5, c
        for s in c["series"]:
            if s["label"].startswith(("limit", "lifts", "ideal")):
                continue
            # each sample a point, none joined by a line: no stroke, and nothing drawn between samples
            assert s["showPoints"] and s["width"] == 0 and s["lined"] == 0, (c["title"], s)
    for title in ("lateral start offset drawn [m]", "energy used [J]"):
        drawn = next(c for c in charts if c["title"] == title)["series"][0]
        assert drawn["points"] == 8 and drawn["mids"] >= 2, drawn  # the pixel check looked somewhere


def test_the_pixel_check_sees_the_lines_of_a_grid(sweep_page):
    """The check above can fail: a grid's energy curve is a line, and it finds it between samples."""
    page, panel = sweep_page
    panel.mode.value = MODES[0]
    panel.parameter.value = panel.parameters["controller.lam"].option
    panel.low.value, panel.high.value, panel.runs.value = 1.0, 6.0, 4
    panel.start()
    wait_for(lambda: panel.view is not None and not panel.running, 120, "the sweep")
    page.get_by_text("Sweep", exact=True).first.click()
    charts = poll(
        lambda: sweep_charts(page, {"energy used": series_hex(0, 0)}),
        lambda cs: any(c["title"] == "energy used [J]" for c in cs),
    )
    energy = next(c for c in charts if c["title"] == "energy used [J]")["series"][0]
    assert energy["mids"] >= 2 and energy["lined"] == energy["mids"], repr(energy)


#: The colour bar's text sizes and whether anything is drawn over its ticks.
COLORBAR_TEXT_JS = """() => { const bar = document.querySelector('.wmr-cbar'); if (!bar) return null;
  bar.scrollIntoView({block: 'center'});
  const px = e => parseFloat(getComputedStyle(e).fontSize);
  const ticks = [...bar.querySelectorAll('.wmr-cbar-tick')].map(t => { const r = t.getBoundingClientRect();
    const hit = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
    return {left: r.left, right: r.right, top: r.top, bottom: r.bottom, px: px(t), seen: !!hit && bar.contains(hit)}; });
  return {title_px: px(bar.querySelector('.wmr-cbar-title')), ticks: ticks, vw: window.innerWidth, vh: window.innerHeight}; }"""


def test_the_colour_bar_is_readable_on_a_phone(sweep_page):
    """390x844: viser folds the floating "Sweep colours" panel into the phone's bottom sheet, at the foot
    of the sticky charts; the page opens it once (app/server/page_assets/lab.js), so scrolling the
    charts down shows the colour bar: its ticks on screen, apart, 12 px or more and not covered."""
    page, panel = sweep_page
    page.set_viewport_size({"width": 390, "height": 844})
    page.get_by_text("Sweep", exact=True).first.click()  # open the folder as a user would
    panel.mode.value = MODES[0]
    panel.parameter.value = panel.parameters["controller.lam"].option
    panel.low.value, panel.high.value, panel.runs.value = 1.0, 6.0, 4
    panel.start()
    wait_for(lambda: panel.view is not None and not panel.running, 120, "the sweep")
    # until every tick is laid out and uncovered: on a busy machine the bottom sheet can still be
    # scrolling and laying out when the ticks first appear
    bar = poll(
        lambda: page.evaluate(COLORBAR_TEXT_JS),
        lambda b: bool(b and b["ticks"] and all(t["right"] > t["left"] and t["seen"] for t in b["ticks"])),
        30,
    )
    shot(page, "lambda-390x844")
    ticks = bar["ticks"]
    assert all(t["left"] >= 0 and t["right"] <= bar["vw"] and t["top"] >= 0 and t["bottom"] <= bar["vh"] for t in ticks)
    assert all(a["right"] <= b["left"] for a, b in itertools.pairwise(ticks)), ticks
    assert bar["title_px"] >= 12 and all(t["px"] >= 12 for t in ticks), bar
    assert all(t["seen"] for t in ticks), ticks
