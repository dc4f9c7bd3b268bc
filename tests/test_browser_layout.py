"""The lecture screen in a real headless Chromium, measured from the page (DOM boxes, the uPlot
instances' own scales and fonts), not from the server's numbers.

One page per window size and layout serves the module's tests of that size (a page of the lab
takes tens of seconds to settle in software WebGL): a test that changes what the others read (the
lecture switch, the y-axis lock) puts it back, and a test that reads a run loads its own first.
Screenshots of every state go to tests/artifacts/ (ignored by git) for a reviewer.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.helpers import wait_for

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parent / "artifacts"

#: Every chart as the page has it: title, box, scales, axis font, legend font, data extremes.
CHARTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(w => {
  const u = w.chart, r = u.root.getBoundingClientRect();
  const title = u.root.querySelector('.u-title'), legend = u.root.querySelector('.u-legend');
  let lo = Infinity, hi = -Infinity;
  for (let i = 1; i < u.data.length; i++) for (const v of u.data[i]) {
    if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
  return {title: title ? title.textContent : '', x: r.x, y: r.y, w: r.width, h: r.height,
          xMin: u.scales.x.min, xMax: u.scales.x.max,
          yMin: u.scales.y ? u.scales.y.min : null, yMax: u.scales.y ? u.scales.y.max : null,
          yTicks: u.axes[1] && u.axes[1]._values ? u.axes[1]._values.map(String) : null,
          axisPx: u.axes.map(a => (Array.isArray(a.font) ? a.font[1] : parseFloat(a.font))),
          legendPx: legend ? parseFloat(getComputedStyle(legend).fontSize) : null,
          titlePx: title ? parseFloat(getComputedStyle(title).fontSize) : null,
          dataLo: lo, dataHi: hi, n: u.data[0].length, visible: r.width > 0 && r.height > 0};
})"""

#: The 3D view: the largest canvas that is not a chart's.
CANVAS_JS = """() => { let best = null;
  for (const c of document.querySelectorAll('canvas')) { if (c.closest('.uplot')) continue;
    const r = c.getBoundingClientRect();
    if (!best || r.width * r.height > best.w * best.h) best = {x: r.x, y: r.y, w: r.width, h: r.height}; }
  return best; }"""

ERROR_TITLE = "Tracking error [m]"
TORQUE_TITLE = "Torques [N m]"


class Screen:
    """One page of a given window size and its server-side session."""

    def __init__(self, lab, browser, size: tuple[int, int]) -> None:
        self.lab = lab
        self.size = size
        before = set(lab.sessions)
        self.page = browser.new_page()
        self.page.set_viewport_size({"width": size[0], "height": size[1]})
        self.page.goto(lab.url)
        self.session = wait_for(
            lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 30, "a new session"
        )
        wait_for(lambda: self.session.current is not None, 30, "the first run")
        self.page.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
        wait_for(lambda: len(self.charts()) >= 6, 60, "the charts and the playhead strip in the page")

    def charts(self) -> list[dict[str, Any]]:
        return list(self.page.evaluate(CHARTS_JS))

    def chart(self, title: str) -> dict[str, Any]:
        found = [c for c in self.charts() if c["title"] == title]
        assert found, f"no chart titled {title!r} in the page"
        return found[0]

    def canvas(self) -> dict[str, float]:
        return dict(self.page.evaluate(CANVAS_JS))

    def shot(self, name: str) -> Path:
        ARTIFACTS.mkdir(exist_ok=True)
        path = ARTIFACTS / f"layout-{name}.png"
        self.page.screenshot(path=str(path))
        return path

    def close(self) -> None:
        self.page.close()


def poll(measure, ok, timeout: float = 90.0, interval: float = 0.5):
    """The last of ``measure()`` once ``ok`` holds (or at the deadline: the caller's asserts say why)."""
    last = []

    def accepted():
        last[:] = [measure()]
        return ok(last[0])

    wait_for(accepted, timeout, "the layout", interval, fail=False)
    return last[0] if last else measure()  # a measure() that always raised raises here


def inside(box: dict[str, Any], size: tuple[int, int]) -> bool:
    return (
        box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["w"] <= size[0] + 0.5
        and box["y"] + box["h"] <= size[1] + 0.5
    )


Config = tuple[int, int, bool]  # window width and height, the lab's lecture layout


@pytest.fixture(scope="module")
def screens(browser) -> Iterator[Callable[[Config], Screen]]:
    """The module's pages, one per configuration, each on a lab of its own, opened at first use."""
    from app.server.lab import LabServer

    opened: dict[Config, Screen] = {}

    def get(config: Config) -> Screen:
        if config not in opened:
            width, height, lecture = config
            lab = LabServer("127.0.0.1", 0, warm_up=False, lecture=lecture)
            try:
                opened[config] = Screen(lab, browser, (width, height))
            except BaseException:
                lab.stop()
                raise
        return opened[config]

    yield get
    for s in opened.values():
        s.close()
        s.lab.stop()


@pytest.fixture()
def screen(screens, request) -> Screen:
    """The page of ``request.param = (width, height, lecture)``."""
    return screens(request.param)


# -- layout ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("screen", "min_width"),
    [((1920, 1080, False), 600), ((1366, 768, False), 400), ((1920, 1080, True), 600), ((1366, 768, True), 400)],
    indirect=["screen"],
    ids=["1920x1080", "1366x768", "1920x1080-lecture", "1366x768-lecture"],
)
def test_error_and_torque_charts_are_big_and_fully_visible(screen, min_width):
    size = screen.size

    def measure():
        return screen.chart(ERROR_TITLE), screen.chart(TORQUE_TITLE), screen.canvas()

    def ok(got):
        err, tau, canvas = got
        return all(c["w"] >= min_width and inside(c, size) for c in (err, tau)) and canvas["w"] >= size[0] / 3

    err, tau, canvas = poll(measure, ok)
    screen.shot(f"{size[0]}x{size[1]}{'-lecture' if screen.lab.lecture else ''}")
    for c in (err, tau):
        assert c["w"] >= min_width, f"{c['title']}: {c['w']:.0f} px wide, want ≥ {min_width}"
        assert inside(c, size), f"{c['title']} not fully in the {size} window: {c}"
    assert err["y"] < tau["y"], "the error chart comes first"
    assert canvas["w"] >= size[0] / 3, f"3D view {canvas['w']:.0f} px of {size[0]}"
    # the playhead strip: one small strip on the charts' time axis
    strip = [c for c in screen.charts() if c["title"] == ""]
    assert len(strip) == 1 and strip[0]["h"] <= 90
    assert abs(strip[0]["w"] - err["w"]) <= 2 and abs(strip[0]["x"] - err["x"]) <= 2


@pytest.mark.parametrize("screen", [(1920, 1080, True)], indirect=True, ids=["1920x1080-lecture"])
def test_lecture_layout_has_big_chart_text_and_keeps_the_run_field(screen):
    page = screen.page

    def big(charts):
        mine = [c for c in charts if c["title"]]
        return len(mine) >= 5 and all(
            min(c["axisPx"]) >= 18 and c["legendPx"] >= 18 and c["titlePx"] >= 18 for c in mine
        )

    charts = poll(screen.charts, big)
    screen.shot("lecture-text")
    for c in charts:
        if c["title"]:
            assert min(c["axisPx"]) >= 18, f"{c['title']}: axis font {c['axisPx']}"
            assert c["legendPx"] >= 18, f"{c['title']}: legend {c['legendPx']} px"
            assert c["titlePx"] >= 18, f"{c['title']}: title {c['titlePx']} px"
    assert page.get_by_label("Lecture layout").is_checked()
    run = page.locator("xpath=//label[normalize-space(.)='Run']")
    assert run.count() == 1, "the Run field stays in the page for tools"
    # out of the way: below every folder of the controls
    assert (
        run.bounding_box() is None
        or run.bounding_box()["y"] > page.get_by_text("Path", exact=True).first.bounding_box()["y"]
    )

    # switching it off in the page gives the normal text back, and on again the big text
    page.get_by_label("Lecture layout").uncheck()
    small = poll(screen.charts, lambda cs: all(max(c["axisPx"]) < 18 for c in cs if c["title"]), 30)
    assert all(max(c["axisPx"]) < 18 for c in small if c["title"])
    page.get_by_label("Lecture layout").check()
    assert big(poll(screen.charts, big, 30)), "the lecture layout did not come back"


# -- honest scales ------------------------------------------------------------------------------
@pytest.mark.parametrize("screen", [(1920, 1080, False)], indirect=True, ids=["1920x1080"])
@pytest.mark.parametrize(
    ("preset", "torque_level"),
    [("paper-example-2", 0.0), ("paper-example-1", 2.95)],
)
def test_paper_examples_draw_flat_curves(screen, preset, torque_level):
    session = screen.session
    n = session.current.n
    session.load_preset(preset)
    wait_for(lambda: session.current.n > n and session.current.scenario.duration > 0, 30, f"the run of {preset}")
    duration = float(session.current.result.t[-1])
    plots = session.current.plots
    want_err = float(np.nanmax(plots.error[1]))
    want_tau = float(np.nanmax(np.concatenate([plots.torques[1], plots.torques[2]])))

    def measure():
        return screen.chart(ERROR_TITLE), screen.chart(TORQUE_TITLE)

    def ok(got):  # the page shows this preset's run
        err, tau = got
        return (
            all(c["xMax"] == pytest.approx(duration) for c in got)
            and err["dataHi"] == pytest.approx(want_err, rel=1e-9, abs=1e-15)
            and tau["dataHi"] == pytest.approx(want_tau, rel=1e-9, abs=1e-15)
        )

    err, tau = poll(measure, ok)
    screen.shot(preset)
    assert ok((err, tau)), f"the page never showed the run of {preset}: {err}, {tau}"
    # the error: round-off (< 1e-9 m) on an axis of at least 1 mm from 0: flat at zero
    assert err["yMin"] == 0.0 and err["yMax"] - err["yMin"] >= 1e-3 - 1e-12
    assert err["yMin"] <= err["dataLo"] and err["dataHi"] <= err["yMax"]
    assert err["dataHi"] < 1e-3 * (err["yMax"] - err["yMin"])
    # and its tick labels are distinct numbers (uPlot prints three decimals: a finer step read "0, 0, 0")
    assert err["yTicks"] and len(set(err["yTicks"])) == len(err["yTicks"]), err["yTicks"]
    # the torques: flat at 0 (example 2), τ_f flat at 2.95 N m (example 1), on at least 0.1 N m
    assert tau["yMax"] - tau["yMin"] >= 0.1 - 1e-12
    assert tau["yMin"] <= tau["dataLo"] and tau["dataHi"] <= tau["yMax"]
    assert tau["dataHi"] == pytest.approx(torque_level, abs=0.01)


@pytest.mark.parametrize("screen", [(1920, 1080, False)], indirect=True, ids=["1920x1080"])
def test_lock_y_axes_keeps_the_range_across_a_lambda_change(screen):
    session = screen.session

    def rerun(lam: float) -> dict[str, Any]:
        n = session.current.n
        session.form.set(("controller", "lam"), lam)
        wait_for(lambda: session.current.n > n and session.current.scenario.controller.lam == lam, 30, f"λ = {lam}")
        want = float(np.nanmax(np.abs(session.current.plots.torques[1])))
        return poll(lambda: screen.chart(TORQUE_TITLE), lambda c: abs(max(abs(c["dataLo"]), c["dataHi"]) - want) < 1e-6)

    session.reset_all()  # from the start scenario, whichever run the page showed before
    before = rerun(4.0)
    unlocked = rerun(1.0)
    assert (unlocked["yMin"], unlocked["yMax"]) != (before["yMin"], before["yMax"]), "λ = 1 and 4 differ unlocked"
    screen.page.get_by_label("lock y-axes").check()
    from app.panels.plots import PlotsPanel

    wait_for(lambda: session.panel(PlotsPanel).lock.value, 15, "the lock checkbox on the server")
    locked = rerun(4.0)
    again = rerun(0.5)
    screen.shot("locked")
    assert (again["yMin"], again["yMax"]) == (locked["yMin"], locked["yMax"]), "the y range moved while locked"
    assert again["yMin"] <= again["dataLo"] and again["dataHi"] <= again["yMax"]
    screen.page.get_by_label("lock y-axes").uncheck()  # as the page was, for the next test
    wait_for(lambda: not session.panel(PlotsPanel).lock.value, 15, "the lock unchecked on the server")


# -- enlarge ------------------------------------------------------------------------------------
@pytest.mark.parametrize("screen", [(1366, 768, False)], indirect=True, ids=["1366x768"])
def test_every_chart_has_a_visible_enlarge_button_that_enlarges_it(screen):
    from app.views.charts import PLOTS

    page = screen.page
    for spec in PLOTS:
        button = page.get_by_role("button", name=f"Enlarge {spec.short}")
        assert button.count() == 1 and button.is_visible(), spec.short
    before = screen.chart(TORQUE_TITLE)
    page.get_by_role("button", name="Enlarge torques").click()
    big = poll(
        lambda: screen.chart(TORQUE_TITLE),
        lambda c: c["h"] > before["h"] * 1.5,
    )
    screen.shot("enlarged")
    assert big["h"] > before["h"] * 1.5 and big["w"] >= before["w"] - 2, (before, big)
    assert inside(big, screen.size), big
    assert screen.canvas()["w"] > 0
    assert not [c for c in screen.charts() if c["title"] == ERROR_TITLE and c["visible"]], "others hidden"
    page.get_by_role("button", name="Show all charts").click()
    back = poll(lambda: screen.chart(TORQUE_TITLE), lambda c: abs(c["h"] - before["h"]) < 2)
    assert abs(back["h"] - before["h"]) < 2
    assert [c for c in screen.charts() if c["title"] == ERROR_TITLE and c["visible"]]


# -- phone -----------------------------------------------------------------------------------
@pytest.mark.parametrize("screen", [(390, 844, False)], indirect=True, ids=["390x844"])
def test_phone_puts_the_3d_view_on_top(screen):
    page = screen.page
    canvas = poll(screen.canvas, lambda c: c and c["w"] >= 380)
    screen.shot("phone")
    assert canvas["y"] <= 1 and canvas["w"] >= 380, canvas
    # the controls and the plots below it, in viser's bottom sheet: the sheet leaves the top third free
    connected = page.get_by_text("Connected", exact=True).first.bounding_box()
    assert connected is not None and connected["y"] > 844 / 3
    assert page.get_by_text("Plots", exact=True).count() >= 1


#: The sticky charts pane's bottom and the top of the first folder title below it, in the sheet.
PANE_JS = """() => { const pane = document.querySelector('[data-wmr-plots-pane][data-wmr-scrolled]');
  if (!pane) return null;
  const bottom = pane.getBoundingClientRect().bottom;
  const tops = [...document.querySelectorAll('[data-wmr-folder]')].map(e => e.getBoundingClientRect().top)
    .filter(t => t >= bottom - 40);
  return {bottom, title: tops.length ? Math.min(...tops) : null}; }"""


def test_phone_3d_strip_shows_the_scene_down_to_the_sheet_and_titles_clear_the_charts(browser):
    from app.server.lab import LabServer

    # a lab with a presenter code: its Presenter folder is the first thing below the charts
    lab = LabServer("127.0.0.1", 0, warm_up=False, presenter_code="strip")
    try:
        screen = Screen(lab, browser, (390, 844))
        try:
            _phone_strip(screen)
        finally:
            screen.close()
    finally:
        lab.stop()


def _phone_strip(screen: Screen) -> None:
    from PIL import Image

    page = screen.page
    seen: list[Any] = [None]

    def settled(p: Any) -> bool:  # the same twice, half a second apart: the pane has opened
        steady, seen[0] = p == seen[0], p
        return steady and p is not None and p["title"] is not None

    pane = poll(lambda: page.evaluate(PANE_JS), settled)
    assert pane and pane["title"] is not None, "the charts pane never opened and scrolled to the error chart"
    # the first folder's title (drawn half above its border) starts below the sticky charts, not under them
    assert pane["title"] >= pane["bottom"] - 0.5, pane
    sheet = page.get_by_text("Connected", exact=True).first.bounding_box()
    assert sheet is not None
    image = np.asarray(Image.open(screen.shot("phone-strip")).convert("L"))
    # every row of the strip above the sheet crosses the grid or the paths: a row of white alone is
    # something painted over the 3D view (the charts' background showed there as a white band)
    strip = image[20 : int(sheet["y"]) - 30]
    blank = [20 + i for i, row in enumerate(strip) if int(row.min()) >= 250]
    assert not blank, f"rows {blank[0]}..{blank[-1]} of the 3D strip are blank white"


# -- the λ lesson: named runs, the runs' table, the symlog torque axis ---------------------------
#: Each chart's legend as the page shows it (its series' label cells, the time axis left out).
LEGENDS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(w => {
  const u = w.chart, title = u.root.querySelector('.u-title');
  return {title: title ? title.textContent : '',
          labels: Array.from(u.root.querySelectorAll('.u-legend .u-series .u-label')).map(e => e.textContent)};
})"""


@pytest.mark.parametrize("screen", [(1920, 1080, False)], indirect=True, ids=["1920x1080"])
def test_pinned_lambdas_are_named_tabled_and_read_on_a_symlog_torque_axis(screen):
    from app.panels import ControllerPanel
    from app.panels.form import set_value

    session, page = screen.session, screen.page
    lam = session.panel(ControllerPanel).control("lam")

    def run_with(value: float) -> None:
        n = session.current.n
        set_value(lam, value)
        wait_for(lambda: session.current.n > n, 60, f"the run of λ = {value}")
        session.wait_idle(30)

    def pin(count: int) -> None:
        page.get_by_role("button", name="Pin run").first.click()
        wait_for(lambda: len(session.pins) == count, 10, f"{count} pins")

    try:
        _pinned_lambdas(screen, run_with, pin)
    finally:  # the module's page is shared: the next test (in any order) starts without pins or symlog
        page.get_by_label("symlog torque axis").uncheck()
        session.clear_pins()
        wait_for(lambda: len(session.pins) == 0, 10, "no pins")


def _pinned_lambdas(screen: Screen, run_with: Callable[[float], None], pin: Callable[[int], None]) -> None:
    from app.views.run_table import run_row

    session, page = screen.session, screen.page
    run_with(0.5)
    pin(1)
    run_with(8.0)
    pin(2)
    run_with(2.0)
    assert [p.label for p in session.pinned()] == ["λ = 0.5", "λ = 8"]

    def legends() -> dict[str, list[str]]:
        return {c["title"]: c["labels"] for c in page.evaluate(LEGENDS_JS)}

    want = ["τ_f λ = 2", "τ_α λ = 2", "τ_f λ = 0.5", "τ_α λ = 0.5", "τ_f λ = 8", "τ_α λ = 8"]
    got = poll(legends, lambda g: g.get(TORQUE_TITLE) == want, 60)
    assert got.get(TORQUE_TITLE) == want, got
    assert got[ERROR_TITLE] == ["|e| λ = 2", "ideal e(t) (19)", "|e| λ = 0.5", "|e| λ = 8"]
    # the 3D legend names the run on screen too
    page.get_by_text("actual path c(t), on screen: λ = 2").first.wait_for(timeout=30_000)
    for label in ("λ = 0.5", "λ = 8"):
        assert page.get_by_text(f"pinned: {label}").first.is_visible()
    # the table: one row per run, its figures those of the runs (recomputed), ⚠ on λ = 8 (it tips)
    page.get_by_text("Runs on screen").first.wait_for(timeout=30_000)
    rows = {}
    for tr in page.locator("table").filter(has_text="2 % settling").first.locator("tbody tr").all():
        cells = [c.inner_text().strip() for c in tr.locator("td").all()]
        rows[cells[0]] = cells
    fast = run_row(next(p for p in session.pinned() if p.label == "λ = 8").view.result)
    assert set(rows) == {"λ = 2 (on screen)", "λ = 0.5", "λ = 8"}, rows
    assert rows["λ = 8"][1] == "8" and rows["λ = 8"][4] == f"{fast.peak_tau_f:.3g} N m"
    assert rows["λ = 8"][3] == f"{5.83 / 8:.3g} s" and rows["λ = 8"][6] == "⚠ tips"
    assert rows["λ = 0.5"][6] == "ok" and rows["λ = 2 (on screen)"][6] == "ok"
    # the symlog torque axis: ticks a decade apart, both signs, 25 N m and 0.28 N m on one axis
    page.get_by_label("symlog torque axis").check()

    def ticks():
        return screen.chart(TORQUE_TITLE)

    tau = poll(ticks, lambda c: c["yMax"] == 100.0 and c["yMin"] == -100.0, 60)
    screen.shot("symlog-torques")
    assert (tau["yMin"], tau["yMax"]) == (-100.0, 100.0), tau
    labels = [t for t in tau["yTicks"] if t not in ("", "null")]
    values = sorted(float(t.replace(",", "").replace("−", "-")) for t in labels)
    positive = [v for v in values if v > 0]
    assert len(positive) >= 3 and all(b / a >= 9.99 for a, b in zip(positive, positive[1:], strict=False)), labels
    assert any(v < 0 for v in values) and positive[-1] >= 10.0 and positive[0] <= 0.1, labels
