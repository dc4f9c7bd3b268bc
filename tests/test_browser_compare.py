"""Compare controllers in a real headless Chromium (docs/physics.md §12), measured from the page.

One page, one comparison: its charts take the wide charts column (the run's charts covered), every
y-tick label fits its axis (measured with the axis's own font), legends name the controllers at
12 px or more instead of "--" values, both axes are labelled, unticking the open-loop route refits
the y ticks to the other three, and "Show the run's charts" brings the run's back.
Screenshots go to tests/artifacts/ (ignored by git).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from app.panels import CompareControllersPanel
from app.views.compare import CHARTS, LABELS
from tests.helpers import wait_for
from tests.test_browser_layout import CANVAS_JS, poll

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parent / "artifacts"

#: Each chart: title, box, y ticks, whether each label fits the y axis, axis labels, legend.
COMPARE_JS = """() => { const cv = document.createElement('canvas').getContext('2d');
  return Object.values((window.__viserTestpoints || {}).uplots || {}).map(w => {
    const u = w.chart, r = u.root.getBoundingClientRect(), y = u.axes[1];
    const title = u.root.querySelector('.u-title'), legend = u.root.querySelector('.u-legend');
    cv.font = Array.isArray(y.font) ? y.font[0] : y.font;
    const room = y._size - (y.ticks && y.ticks.show !== false ? y.ticks.size : 0) - y.gap;
    const labels = (y._values || []).map(String);
    return {title: title ? title.textContent : '', x: r.x, y: r.y, w: r.width, h: r.height,
            ticks: labels, widest: Math.max(0, ...labels.map(s => cv.measureText(s).width)), room: room,
            xLabel: u.axes[0].label || '', yLabel: y.label || '',
            legend: legend ? legend.textContent : '',
            legendPx: legend ? parseFloat(getComputedStyle(legend).fontSize) : 0,
            shown: u.series.slice(1).map(s => s.show !== false)};
  }); }"""

TITLES = {spec.title for spec in CHARTS}


def compare_charts(page) -> list[dict[str, Any]]:
    return [c for c in page.evaluate(COMPARE_JS) if c["title"] in TITLES and c["w"] > 0]


def test_comparison_fills_the_chart_column_with_readable_ticks(make_lab, browser):
    lab = make_lab()
    page = browser.new_page()
    try:
        page.set_viewport_size({"width": 1920, "height": 1080})
        page.goto(lab.url)
        session = wait_for(lambda: next(iter(lab.sessions.values()), None), 30, "a session")
        wait_for(lambda: session.current is not None, 60, "the first run")
        page.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
        panel = session.panel(CompareControllersPanel)
        panel.start()
        assert panel.wait(120) and panel.view is not None

        charts = poll(lambda: compare_charts(page), lambda cs: len(cs) == len(CHARTS) and all(c["ticks"] for c in cs))
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "compare-1920x1080.png"))
        canvas = page.evaluate(CANVAS_JS)
        assert len(charts) == len(CHARTS), [c["title"] for c in charts]
        for c in charts:
            # in the charts column, left of the 3D view, and wide (not the 345 px control column)
            assert c["x"] + c["w"] <= canvas["x"] + 1 and c["w"] >= 600, c
            assert c["widest"] <= c["room"], f"{c['title']}: tick {c['ticks']} clipped ({c['widest']} > {c['room']})"
            assert c["xLabel"] == "t [s]" and c["yLabel"], c
            assert "--" not in c["legend"] and all(label in c["legend"] for label in LABELS.values())
            assert c["legendPx"] >= 12, c
        # the open-loop route's drift on a log axis: its 15 m and the others' 100 mm both labelled
        err = next(c for c in charts if c["title"] == CHARTS[1].title)
        assert "10,000" in err["ticks"] and "100" in err["ticks"] and "(log)" in err["yLabel"]
        assert not page.get_by_text("Tracking error [m]", exact=True).is_visible()  # the run's charts covered

        # untick the open-loop route with the keyboard: the axis refits to the other three, linear
        box = page.get_by_role("checkbox", name=LABELS["open_loop"])
        box.focus()
        page.keyboard.press("Space")
        refit = poll(
            lambda: compare_charts(page),
            lambda cs: any(c["title"] == CHARTS[1].title and "10,000" not in c["ticks"] for c in cs),
            30,
        )
        err = next(c for c in refit if c["title"] == CHARTS[1].title)
        assert "10,000" not in err["ticks"] and "(log)" not in err["yLabel"] and err["widest"] <= err["room"]
        assert err["shown"] == [k != "open_loop" for k in ("tracking", "open_loop", "pure_pursuit", "stanley")]

        # back to the run's charts, and the comparison again
        back = page.get_by_role("button", name="Show the run's charts")
        back.focus()
        page.keyboard.press("Enter")
        page.get_by_text("Tracking error [m]", exact=True).wait_for(timeout=30_000)
        wait_for(lambda: not compare_charts(page), 30, "the comparison's charts to go")
        show = page.get_by_role("button", name="Show the comparison")
        if not show.is_visible():  # in the Compare controllers folder, folded at first
            page.get_by_text("Compare controllers", exact=True).first.click()
        show.click()
        wait_for(lambda: len(compare_charts(page)) == len(CHARTS), 30, "the comparison's charts again")
    finally:
        page.close()
