"""The five presets that hid their point, in real headless Chromium at 1920x1080: what the page
shows once each is loaded from the presets menu. The status words, the error chart's log axis and
its ticks, the transient window, the lifted wheel's label and the legend's marks, the rigid run
pinned beside wheel-slides. Screenshots go to tests/artifacts/ (ignored by git)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from app.views.status import error_floor, format_length
from tests.helpers import wait_for
from tests.test_browser import Tab
from wmr_core.presets import PRESETS

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).parent / "artifacts"

#: The tracking-error chart as the page draws it: its scales, y ticks and title.
ERROR_CHART_JS = """() => { const w = Object.values((window.__viserTestpoints || {}).uplots || {}).find(
    w => (w.chart.root.querySelector('.u-title') || {}).textContent === 'Tracking error [m]');
  if (!w) return null; const u = w.chart;
  return {distr: u.scales.y.distr, ymin: u.scales.y.min, ymax: u.scales.y.max,
          xmin: u.scales.x.min, xmax: u.scales.x.max, ticks: (u.axes[1]._values || []).map(String),
          legend: (u.root.querySelector('.u-legend') || {}).textContent || ''}; }"""


@pytest.fixture()
def lab(make_lab):  # type: ignore[no-untyped-def]
    return make_lab()


def load(tab: Tab, name: str) -> None:
    """Choose the preset in the menu and press Load preset; wait until its run is on the page."""
    preset = PRESETS.get(name)
    tab.page.get_by_role("combobox", name="Preset").click()
    tab.page.get_by_role("option", name=preset.title).click()
    tab.page.get_by_role("button", name="Load preset").click()
    session = tab.session
    wait_for(lambda: session.current.scenario == preset.scenario, 30, f"{name}'s run")
    wait_for(lambda: tab.run_marker().startswith(f"#{session.current.n} "), 20, "its Run marker")


def status_text(tab: Tab) -> str:
    return str(tab.page.locator("p", has_text="Status:").first.inner_text())


def legend_text(tab: Tab) -> str:
    """The 3D view's legend (a floating panel whose rows name the desired path)."""
    # "reference pose", not "actual path of the mass centre": beside pins that row names the run on screen
    rows = tab.page.locator("div", has_text="desired path r").filter(has_text="reference pose (ghost)")
    return str(rows.last.inner_text())  # the innermost block holding every row


def error_chart(tab: Tab, ok: Any) -> dict[str, Any]:
    """The error chart once ``ok(chart)`` holds (the page redraws after the run arrives)."""
    return wait_for(
        lambda: (lambda c: c if c is not None and ok(c) else None)(tab.page.evaluate(ERROR_CHART_JS)),
        20,
        "the error chart as expected",
    )


def shot(tab: Tab, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    tab.page.screenshot(path=str(ARTIFACTS / f"presets-{name}.png"))


@pytest.fixture()
def tab(lab, new_page) -> Tab:  # type: ignore[no-untyped-def]
    t = Tab(lab, new_page)
    t.page.set_viewport_size({"width": 1920, "height": 1080})
    return t


@pytest.mark.parametrize("name", ["noisy-encoders", "unknown-payload"])
def test_a_floor_preset_says_its_floor_and_draws_it_on_a_log_axis(tab, name) -> None:  # type: ignore[no-untyped-def]
    load(tab, name)
    floor = error_floor(tab.session.current.result)
    assert floor is not None
    words = f"hovers at a floor of {format_length(floor.median)}"
    wait_for(lambda: words in status_text(tab), 20, "the floor in the status line")
    assert "< 1 mm after" not in status_text(tab)
    chart = error_chart(tab, lambda c: c["distr"] == 3)
    # whole decades from below the floor to above the 0.3 m start: the floor sits mid-axis
    assert chart["ymin"] < floor.median < chart["ymax"] and chart["ymax"] >= 0.3
    assert chart["ymax"] / chart["ymin"] >= 1e3 and len(chart["ticks"]) >= 3
    assert tab.page.get_by_role("checkbox", name="log error axis").is_checked()
    shot(tab, name)


def test_lambda_fast_is_feasible_and_framed_on_its_transient(tab) -> None:  # type: ignore[no-untyped-def]
    load(tab, "lambda-fast")
    wait_for(lambda: "|e| < 1 mm after 0.8 s" in status_text(tab), 20, "the status of λ = 8")
    assert "tip" not in status_text(tab) and "⚠" not in status_text(tab)
    chart = error_chart(tab, lambda c: c["xmax"] < 1.0)
    assert chart["xmin"] == 0.0 and chart["xmax"] == pytest.approx(6.0 / 8.0) and chart["distr"] == 1
    shot(tab, "lambda-fast")


def lifted_pixels(tab: Tab) -> int:
    """Pixels of the 3D view (its legend blanked) in the right rear wheel's lifted colour."""
    import io

    import numpy as np
    from PIL import Image

    from app.views.colors import SLIP

    box = tab.page.locator("canvas").first.bounding_box()
    legend = tab.page.get_by_text("desired path r", exact=False).last.bounding_box()
    assert box is not None and legend is not None
    img = np.asarray(Image.open(io.BytesIO(tab.page.screenshot())).convert("RGB")).astype(np.int32).copy()
    x0, y0 = int(legend["x"]) - 20, int(legend["y"]) - 60  # the legend panel, its title and rows
    img[max(y0, 0) : y0 + 400, max(x0, 0) : x0 + 420] = 255
    view = img[int(box["y"]) : int(box["y"] + box["height"]), int(box["x"]) : int(box["x"] + box["width"])]
    return int((np.abs(view - np.array(SLIP[1])).sum(axis=2) < 90).sum())


def test_tips_over_draws_the_lifted_wheel_and_names_it(tab) -> None:  # type: ignore[no-untyped-def]
    assert lifted_pixels(tab) < 20  # the default run: no wheel in the lifted colour
    load(tab, "tips-over")
    wait_for(lambda: "robot would tip at 0.0 s: right rear wheel lifts" in status_text(tab), 20, "the tip")
    wait_for(lambda: "right rear wheel lifted (tips)" in legend_text(tab), 20, "the legend row")
    wait_for(lambda: lifted_pixels(tab) > 40, 30, "the lifted wheel drawn in its colour in the 3D view", 0.5)
    label = tab.session.scene.nodes["/tricycle/lift_label_1"]
    assert label.visible and label.text == "right rear wheel lifted"  # drawn on the canvas (not in the DOM)
    shot(tab, "tips-over")


def test_wheel_slides_leads_with_the_slide_beside_the_pinned_rigid_run(tab) -> None:  # type: ignore[no-untyped-def]
    load(tab, "wheel-slides")
    wait_for(lambda: status_text(tab).startswith("Status: ⚠ in the plant: front wheel slides"), 20, "the slide first")
    wait_for(lambda: "dots: where the front wheel slides" in legend_text(tab), 20, "the slide dots in the legend")
    pinned = [p.label for p in tab.session.pinned()]
    assert len(pinned) == 1 and "rigid" in pinned[0]
    wait_for(lambda: f"pinned: {pinned[0]}" in legend_text(tab), 20, "the rigid run in the legend")
    current = tab.session.current_name()  # the run on screen, named beside its rigid pin
    assert current and f"actual path c(t), on screen: {current}" in legend_text(tab)
    chart = error_chart(tab, lambda c: pinned[0] in c["legend"] and c["xmax"] < 1.0)
    assert chart["xmax"] == pytest.approx(0.6)  # the transient, 6/λ
    assert tab.page.get_by_role("checkbox", name="Plan view").is_checked()
    shot(tab, "wheel-slides")


#: The friction-demand chart (the wheels' loads: a lift is drawn there) as the page lays it out.
DEMAND_CHART_JS = """() => { const w = Object.values((window.__viserTestpoints || {}).uplots || {}).find(
    w => (w.chart.root.querySelector('.u-title') || {}).textContent === 'Friction demand |F|/(μN)');
  if (!w) return null; const u = w.chart, over = u.root.querySelector('.u-over');
  const r = over.getBoundingClientRect(), mid = [r.left + r.width / 2, r.top + r.height / 2];
  const hit = document.elementFromPoint(mid[0], mid[1]);
  const error = Object.values(window.__viserTestpoints.uplots).find(
    w => (w.chart.root.querySelector('.u-title') || {}).textContent === 'Tracking error [m]');
  return {top: r.top, bottom: r.bottom, left: r.left, right: r.right, width: r.width, height: r.height,
          seen: !!hit && u.root.contains(hit), vw: window.innerWidth, vh: window.innerHeight,
          above_error: !!error && r.top < error.chart.root.querySelector('.u-over').getBoundingClientRect().top,
          legend: (u.root.querySelector('.u-legend') || {}).textContent || ''}; }"""


#: The boxes of the toast titled ``title`` and of the 3D legend (the floating panel naming the
#: desired path), and whether each box's centre shows that element (nothing drawn over it).
BOXES_JS = """(title) => {
  const toast = [...document.querySelectorAll('.mantine-Notification-root')].find(
    n => (n.textContent || '').includes(title));
  const rows = [...document.querySelectorAll('div')].filter(
    d => (d.textContent || '').includes('desired path r') && (d.textContent || '').includes('reference pose'));
  const legend = rows[rows.length - 1];
  if (!toast || !legend) return null;
  const box = e => { const r = e.getBoundingClientRect();
    const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
    return {left: r.left, top: r.top, right: r.right, bottom: r.bottom, seen: !!hit && e.contains(hit)}; };
  return {toast: box(toast), legend: box(legend), vw: window.innerWidth, vh: window.innerHeight};
}"""


def toast_and_legend_apart(tab: Tab, title: str) -> None:
    """The toast titled ``title`` and the 3D legend both on screen, their boxes apart: viser puts the
    toasts at the view's top-left, the lab its legend at the top-right, and at 1366x768 the canvas is
    narrower than both (the page's CSS moves the toasts to the view's foot, app/server/page_assets)."""
    boxes = wait_for(
        lambda: (lambda b: b if b is not None and b["toast"]["bottom"] > b["toast"]["top"] + 20 else None)(
            tab.page.evaluate(BOXES_JS, title)
        ),
        20,
        f"the {title!r} toast and the legend",
    )
    toast, legend = boxes["toast"], boxes["legend"]
    apart = (
        toast["right"] <= legend["left"]
        or legend["right"] <= toast["left"]
        or toast["bottom"] <= legend["top"]
        or legend["bottom"] <= toast["top"]
    )
    assert apart, f"the toast {toast} covers the legend {legend}"
    for name, b in (("toast", toast), ("legend", legend)):
        assert b["left"] >= 0 and b["top"] >= 0 and b["right"] <= boxes["vw"] and b["bottom"] <= boxes["vh"], name
        assert b["seen"], f"the {name} is covered"


@pytest.mark.parametrize("size", [(1920, 1080), (1366, 768), (390, 844)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_tips_over_opens_with_the_load_chart_on_screen_naming_the_lift(tab, size) -> None:  # type: ignore[no-untyped-def]
    """The lift is where the eye is: the demand chart (each wheel's load, the lift drawn from the time
    a load crosses zero) opens at the top of the column, its plot area on screen without scrolling
    on a desktop (above the error chart, reachable by scrolling the column on a phone), its legend
    naming the lifted wheel and when it lifted. On a desktop the "Robot would tip" toast leaves the 3D
    legend readable."""
    tab.page.set_viewport_size({"width": size[0], "height": size[1]})
    load(tab, "tips-over")
    lifts = tab.session.current.result.contact.wheels[1].lifts_at
    assert lifts is not None
    words = f"⚠ right rear wheel lifted (load < 0) from {lifts:.2f} s"
    chart = wait_for(
        lambda: (lambda c: c if c is not None and words in c["legend"] and c["above_error"] else None)(
            tab.page.evaluate(DEMAND_CHART_JS)
        ),
        20,
        "the demand chart above the error chart, naming the lift",
    )
    shot(tab, f"tips-over-{size[0]}x{size[1]}")
    assert "front wheel lifted" not in chart["legend"] and "left rear wheel lifted" not in chart["legend"]
    if size[0] >= 1000:
        assert chart["height"] > 80 and chart["width"] > 200
        assert (
            chart["top"] >= 0
            and chart["bottom"] <= chart["vh"]
            and chart["left"] >= 0
            and chart["right"] <= chart["vw"]
        )
        assert chart["seen"], "the plot area is covered"
        toast_and_legend_apart(tab, "Robot would tip")
