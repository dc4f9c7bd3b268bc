"""The page for every student in real headless Chromium (app/server/page.py, app/server/page_assets/lab.js):
axe-core finds no serious or critical violation in the desktop, lecture and phone layouts; a
keyboard alone opens every folder, changes λ (arrows, PageUp, a typed value that runs on Enter),
plays and pauses, and the status line is a polite live region in the accessibility tree; on a
phone λ and the error chart are on screen together.

One lab server and one page for the module (each test sets the window size, layout and folders
it needs), so the module costs one session's start. Screenshots go to tests/artifacts/.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.server.page import TITLE
from app.tab.session import run_marker
from tests.helpers import wait_for

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).parent / "artifacts"
LAM = "λ [1/s]"
CODE = "a11y-code"
#: (window, lecture layout): the layouts the issue names.
LAYOUTS = [
    ((1920, 1080), False),
    ((1920, 1080), True),
    ((1366, 768), False),
    ((1366, 768), True),
    ((390, 844), False),
]
PHONE = (390, 844)


class Page:
    """The module's one page and its session."""

    def __init__(self, lab: Any, browser: Any, size: tuple[int, int], *, controls: bool = True) -> None:
        """``controls``: wait for the Run marker in the page (a folded control panel shows none)."""
        self.lab = lab
        before = set(lab.sessions)
        self.page = browser.new_page()
        self.page.set_viewport_size({"width": size[0], "height": size[1]})
        self.page.goto(lab.url)
        self.session = wait_for(
            lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 40, "a new session"
        )
        wait_for(lambda: self.session.current is not None, 30, "the first run")
        if controls:
            wait_for(lambda: self.run_text().startswith("#"), 30, "the Run marker in the page")
        wait_for(lambda: self.page.evaluate("() => !!(window.wmrLab && window.wmrLab.ready)"), 20, "the lab's script")

    def run_text(self) -> str:
        return str(
            self.page.evaluate(
                "() => { const i = [...document.querySelectorAll('input')].find(i => /^#\\d+ /.test(i.value));"
                " return i ? i.value : ''; }"
            )
        )

    def shot(self, name: str) -> None:
        ARTIFACTS.mkdir(exist_ok=True)
        self.page.screenshot(path=str(ARTIFACTS / f"a11y-{name}.png"))

    def lam(self) -> float:
        return float(self.session.form.scenario().controller.lam)

    def wait_run(self, lam: float, what: str) -> None:
        session = self.session
        wait_for(
            lambda: session.current.scenario.controller.lam == pytest.approx(lam), 30, f"a run at λ = {lam} ({what})"
        )
        wait_for(lambda: self.run_text() == run_marker(session.current.n, lam), 30, f"its Run marker ({what})")

    def set_layout(self, size: tuple[int, int], lecture: bool) -> None:
        """The window size and the lecture switch, and wait until the server laid the tab out so."""
        self.page.set_viewport_size({"width": size[0], "height": size[1]})
        layout = self.session.layout
        if layout.lecture != lecture:
            self.page.get_by_label("Lecture layout").click()
        phone = size[0] < 600

        def laid_out() -> bool:
            g = layout.geometry
            return (
                layout.lecture == lecture
                and g.phone == phone
                and (phone or abs(g.window[0] - size[0]) <= 0.08 * size[0])
            )

        wait_for(laid_out, 30, f"the {size} {'lecture ' if lecture else ''}layout")
        # The click leaves the pointer on the switch, whose hint then fades in as a tooltip (it
        # stays while the pointer is there): axe measures a tooltip caught mid-fade as low
        # contrast, so wait for its fade to end.
        wait_for(self.tooltips_settled, 10, "tooltips shown in full or gone")

    def pointer_away(self, size: tuple[int, int]) -> None:
        """Move the pointer onto the 3D view's top, where no control is, and wait until no hint is
        shown: a hint fading out after the pointer left (lab.js releases a clicked control's) is
        what axe would measure as low contrast."""
        self.page.mouse.move(size[0] // 2, 40)
        self.page.mouse.move(size[0] // 2 + 5, 45)
        wait_for(
            lambda: (
                not self.page.evaluate(
                    "() => [...document.querySelectorAll('[role=tooltip]')].some(e => e.getClientRects().length)"
                )
            ),
            10,
            "no hint on screen",
        )

    def tooltips_settled(self) -> bool:
        """No tooltip (Mantine's, role=tooltip) is mid-transition: each one on the page is opaque."""
        return bool(
            self.page.evaluate(
                "() => [...document.querySelectorAll('[role=tooltip]')].filter(e => e.getClientRects().length)"
                ".every(e => getComputedStyle(e).opacity === '1')"
            )
        )

    def folders(self, expanded: bool | None = None) -> list[str]:
        """The visible folder headers' names (those open or closed only, when asked)."""
        sel = "[data-wmr-folder]:not([aria-disabled])"
        if expanded is not None:
            sel += f"[aria-expanded={'true' if expanded else 'false'}]"
        return list(
            self.page.evaluate(
                "(sel) => [...document.querySelectorAll(sel)].filter(e => e.getClientRects().length)"
                ".map(e => e.textContent.trim())",
                sel,
            )
        )

    def folders_marked(self) -> bool:
        """Every folder header on the page has been made a focusable button by lab.js's last pass."""
        return bool(
            self.page.evaluate(
                "() => [...document.querySelectorAll('.mantine-Paper-root > svg.tabler-icon-chevron-up,"
                " .mantine-Paper-root > svg.tabler-icon-chevron-down')]"
                ".map(c => c.parentElement)"
                ".filter(h => h.parentElement && h.parentElement.classList.contains('mantine-Paper-root'))"
                ".every(h => h.hasAttribute('data-wmr-folder'))"
            )
        )

    def click_folders(self, expanded: bool) -> None:
        """Set every visible folder open (or closed) with clicks (set-up, not what a test checks);
        a folder's inner folders show when it opens, so this goes round until none is left.

        One folder at a time, by its chevron (viser's own state), waiting for the chevron to turn
        before the next: aria-expanded is lab.js's, told in a pass after the page changed, and on a
        busy machine a second round read a folder clicked already as still to click, and clicked it
        back."""
        want = "chevron-up" if expanded else "chevron-down"
        click_one = (
            "(want) => { const h = [...document.querySelectorAll('[data-wmr-folder]:not([aria-disabled])')]"
            ".find(e => e.getClientRects().length && !e.querySelector(':scope > svg.tabler-icon-' + want));"
            " if (!h) return false; h.setAttribute('data-wmr-clicked', '1'); h.click(); return true; }"
        )
        turned = (
            "(want) => { const h = document.querySelector('[data-wmr-clicked]');"
            " if (!h || !h.isConnected || h.querySelector(':scope > svg.tabler-icon-' + want)) {"
            " if (h) h.removeAttribute('data-wmr-clicked'); return true; } return false; }"
        )
        for _ in range(100):
            if not self.page.evaluate(click_one, want):
                break
            wait_for(lambda: self.page.evaluate(turned, want), 20, "the clicked folder's chevron turned", 0.05)
        wait_for(self.folders_marked, 20, "every folder header marked")
        wait_for(
            lambda: self.folders(expanded=not expanded) == [],
            20,
            f"every folder told {'open' if expanded else 'closed'}",
            interval=0.2,
        )

    def folder_content_shown(self) -> bool:
        """The focused folder header's content (its Paper's other child) is laid out with a height."""
        return bool(
            self.page.evaluate(
                "() => { const h = document.activeElement, p = h && h.parentElement; if (!p) return false;"
                " return [...p.children].some(c => c !== h && c.getClientRects().length > 0"
                " && c.getBoundingClientRect().height > 0); }"
            )
        )

    def named(self) -> bool:
        """The lab's script has named every slider (its pass runs after each change of the page)."""
        return bool(
            self.page.evaluate(
                "() => [...document.querySelectorAll('[role=slider]')].every(s => s.getAttribute('aria-label'))"
            )
        )

    def focused(self) -> dict[str, str]:
        """The focused element's role, name, aria-expanded, whether it is a folder, whether its
        chevron shows it open (``shown``: what lab.js's pass makes aria-expanded say), and how many
        visible folders are closed (one round trip per Tab press)."""
        return dict(
            self.page.evaluate(
                """() => { const e = document.activeElement || document.body;
                   return {role: e.getAttribute('role') || e.tagName.toLowerCase(),
                           name: e.getAttribute('aria-label')
                                 || (e.labels && e.labels.length ? e.labels[0].textContent.trim() : '')
                                 || e.textContent.trim().slice(0, 80),
                           expanded: e.getAttribute('aria-expanded') || '',
                           folder: e.hasAttribute('data-wmr-folder') ? '1' : '',
                           shown: (() => { const c = e.querySelector(':scope > svg.tabler-icon-chevron-up');
                                           return c && c.style.display !== 'none' ? 'true' : 'false'; })(),
                           closed: String([...document.querySelectorAll(
                               '[data-wmr-folder][aria-expanded=false]:not([aria-disabled])')]
                               .filter(f => f.getClientRects().length).length)}; }"""
            )
        )


@pytest.fixture(scope="module")
def lab() -> Iterator[Any]:
    from app.server.lab import LabServer

    lab = LabServer("127.0.0.1", 0, warm_up=False, presenter_code=CODE)
    yield lab
    lab.stop()


@pytest.fixture(scope="module")
def desktop(lab: Any, browser: Any) -> Iterator[Page]:
    t = Page(lab, browser, (1366, 768))
    yield t
    t.page.close()


@pytest.fixture(scope="module")
def phone(lab: Any, browser: Any) -> Iterator[Page]:
    """A page that opens on a phone (the server tells a phone from the canvas a page reports at first:
    a desktop window shrunk to a phone's width is laid out as a narrow desktop)."""
    t = Page(lab, browser, PHONE)
    yield t
    t.page.close()


@pytest.fixture()
def tab(request: Any, size: tuple[int, int]) -> Page:
    return request.getfixturevalue("phone" if size == PHONE else "desktop")


def serious(results: Any) -> list[str]:
    return [
        f"{v['id']} ({v['impact']}, {len(v['nodes'])} nodes): {v['nodes'][0]['html'][:160]}"
        for v in results.response["violations"]
        if v["impact"] in ("serious", "critical")
    ]


@pytest.mark.parametrize(
    ("size", "lecture"), LAYOUTS, ids=[f"{w}x{h}{'-lecture' if lec else ''}" for (w, h), lec in LAYOUTS]
)
def test_axe_finds_no_serious_or_critical_violation(tab: Page, size: tuple[int, int], lecture: bool) -> None:
    from axe_playwright_python.sync_playwright import Axe

    tab.set_layout(size, lecture)
    tab.click_folders(expanded=True)
    wait_for(tab.named, 20, "every slider named")
    assert tab.page.title() == TITLE
    tab.pointer_away(size)  # the clicks' hints gone, not caught mid-fade
    results = Axe().run(tab.page)
    tab.shot(f"axe-{size[0]}x{size[1]}{'-lecture' if lecture else ''}")
    assert serious(results) == []


def test_keyboard_alone_opens_every_folder_changes_lambda_and_plays(desktop: Page) -> None:
    tab = desktop
    page, session = tab.page, tab.session
    tab.set_layout((1366, 768), False)
    tab.click_folders(expanded=False)  # the set-up; from here on only keys
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    # lab.js marks folder headers focusable in a pass after the DOM changed (closing folders changed
    # it): a header not yet marked is not a Tab stop, and the walk would meet its folder a lap late.
    wait_for(tab.folders_marked, 10, "every folder header focusable")

    # Tab through the page, opening each folder on the way (Enter and Space, by turns).
    stops: list[dict[str, str]] = []
    opened = 0
    for _ in range(700):
        page.keyboard.press("Tab")
        f = tab.focused()
        if f["folder"] and f["expanded"] != f["shown"]:
            # lab.js's pass after a change of the page has not yet told this header's state (on a busy
            # machine it runs late): a screen reader hears it once it has, and so does the walk
            wait_for(lambda: (g := tab.focused())["expanded"] == g["shown"], 10, f"the {f['name']} state told")
            f = tab.focused()
        if stops and f["name"] == stops[0]["name"] and f["closed"] == "0":
            break  # round the page once, nothing left closed
        stops.append(f)
        if f["folder"] and f["expanded"] == "false":
            page.keyboard.press("Enter" if opened % 2 == 0 else " ")
            wait_for(lambda: tab.focused()["expanded"] == "true", 10, f"the {f['name']} folder open")
            # its chevron turns at once, its content shows a frame or more later (on a busy machine much
            # later): a Tab before that skips the content, where a person would wait to see it
            wait_for(tab.folder_content_shown, 10, f"the {f['name']} folder's content")
            # lab.js makes a folder header focusable in its pass 120 ms after the DOM changed: the
            # next Tab waits for the folders the opening showed, as a person's next key would.
            wait_for(tab.folders_marked, 10, f"the folders inside {f['name']} focusable")
            # the same pass names the sliders the opening showed: one met before it is heard without
            # its name, and a person hears the name before the next key
            wait_for(tab.named, 10, f"the sliders inside {f['name']} named")
            opened += 1
    assert tab.folders(False) == []
    assert opened >= 8, stops  # Presenter's Lecturer, Initial error, Vehicle, Robustness, Sweep, ...
    names = [s["name"] for s in stops]
    first_chart_button = min(i for i, n in enumerate(names) if n.startswith(("Enlarge", "Data table")))
    assert LAM in names and names.index(LAM) < first_chart_button, f"the controls before the chart buttons: {stops}"
    assert all(s["name"] for s in stops), [s for s in stops if not s["name"]]
    assert page.get_by_label("Passcode").get_attribute("type") == "password"

    # λ: one step, ten steps, a typed value that runs once, on Enter
    lam = tab.lam()
    for _ in range(700):
        if tab.focused()["name"] == LAM:
            break
        page.keyboard.press("Tab")
    page.keyboard.press("ArrowRight")
    tab.wait_run(round(lam + 0.1, 6), "ArrowRight")
    page.keyboard.press("PageUp")
    tab.wait_run(round(lam + 1.1, 6), "PageUp: ten steps")
    page.keyboard.press("Tab")
    assert tab.focused()["name"] == f"{LAM}, typed value"
    counts = (session.run_count, session.invalid_inputs, session.failed_runs)
    page.keyboard.press("Control+a")
    page.keyboard.type("0.5", delay=60)  # "0" and "0." on the way: no run, no "Invalid scenario"
    page.keyboard.press("Enter")
    tab.wait_run(0.5, "typed 0.5 and Enter")
    assert (session.run_count, session.invalid_inputs, session.failed_runs) == (counts[0] + 1, *counts[1:])

    # the shortcuts: play and pause, λ one step, the help; never while typing in a box
    page.keyboard.press("k")
    assert not session.player.playing, "a shortcut fired while typing in a box"
    page.keyboard.press("Shift+Tab")
    assert tab.focused()["name"] == LAM
    page.keyboard.press("k")
    wait_for(lambda: session.player.playing, 10, "playing")
    page.keyboard.press("k")
    wait_for(lambda: not session.player.playing, 10, "paused")
    page.keyboard.press("]")
    tab.wait_run(0.6, "] steps λ up")
    page.keyboard.press("?")
    help_dialog = page.get_by_role("dialog", name="Keyboard help")
    help_dialog.wait_for(timeout=5_000)
    tab.shot("keyboard-help")
    page.keyboard.press("Escape")
    help_dialog.wait_for(state="detached", timeout=5_000)
    assert tab.focused()["name"] == LAM

    # the status line, read from the accessibility tree: a polite live region with the run's outcome
    status = page.get_by_role("status").filter(has_text="Status:")
    assert status.get_attribute("aria-live") == "polite"
    wait_for(lambda: "Status:" in status.aria_snapshot(), 10, "the status line in the accessibility tree")
    tab.shot("keyboard")


def test_a_clicked_controls_hint_goes_once_the_pointer_leaves(desktop: Page) -> None:
    """Clicking "Lecture layout" focuses it and rebuilds the controls under the pointer: its hint
    (a Mantine tooltip, shown on hover and on focus) used to stay over the Run field after the
    pointer left. Now it goes; a keyboard focus would keep it (lab.js: :focus-visible)."""
    tab = desktop
    page = tab.page
    tab.set_layout((1366, 768), False)
    hint = "big chart text"

    def tips() -> list[str]:
        return list(
            page.evaluate(
                "() => [...document.querySelectorAll('[role=tooltip]')].filter(e => e.getClientRects().length)"
                ".map(e => e.textContent)"
            )
        )

    for lecture in (True, False):  # on (the controls rebuilt), then off again (the Run field moves back)
        box = page.get_by_label("Lecture layout")
        box.hover()
        wait_for(lambda: any(hint in t for t in tips()), 10, "the switch's hint on hover")
        box.click()
        wait_for(lambda lecture=lecture: tab.session.layout.lecture == lecture, 30, "the layout switched")
        page.mouse.move(700, 400)  # into the 3D view
        page.mouse.move(720, 420)
        wait_for(lambda: not any(hint in t for t in tips()), 10, "the hint gone once the pointer left")


def test_charts_and_the_3d_view_have_text_alternatives(desktop: Page) -> None:
    tab = desktop
    page = tab.page
    tab.set_layout((1366, 768), False)
    error = page.get_by_role("img", name="Tracking error [m]")
    wait_for(lambda: error.count() == 1, 20, "the error chart's summary")
    assert "|e| simulated from 0.3" in (error.get_attribute("aria-label") or "")
    view = page.get_by_role("img", name="3D view of the run")
    assert "Status:" in (view.get_attribute("aria-label") or "")
    button = page.get_by_role("button", name="Data table: Tracking error [m]")
    button.focus()
    page.keyboard.press("Enter")
    table = page.get_by_role("dialog", name="Data: Tracking error [m]").get_by_role("table")
    table.wait_for(timeout=5_000)
    assert table.get_by_role("columnheader").all_inner_texts()[:2] == ["t [s]", "|e| simulated"]
    assert table.get_by_role("row").count() > 5
    page.keyboard.press("Escape")
    table.wait_for(state="detached", timeout=5_000)


MEASURE_PHONE = """(lam) => {
  const thumb = [...document.querySelectorAll('[role=slider]')].find(s => s.getAttribute('aria-label') === lam);
  const title = [...document.querySelectorAll('.u-title')].find(t => t.textContent.startsWith('Tracking error'));
  const root = title && title.closest('.uplot');
  const canvas = root && root.querySelector('canvas');
  if (!thumb || !canvas) return null;
  const seen = (el, inside) => { const r = el.getBoundingClientRect();
    const hit = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
    return !!hit && (inside.contains(hit) || hit.contains(el)); };
  const box = (el) => { const r = el.getBoundingClientRect(); return {top: r.top, bottom: r.bottom, h: r.height}; };
  const small = [...document.querySelectorAll(
      'button, input:not([type=hidden]), [role=button], [data-wmr-folder], .mantine-Slider-root')]
    .filter(e => e.getClientRects().length && !e.closest('.wmr-sr-button, .mantine-NumberInput-controls'))
    .filter(e => { const r = e.getBoundingClientRect(); return r.width > 0 && r.height > 0 && r.height < 44; })
    .map(e => (e.getAttribute('aria-label') || e.textContent.trim().slice(0, 30) || e.className.slice(0, 40))
         + ' ' + Math.round(e.getBoundingClientRect().height) + ' px');
  return {lam: box(thumb), chart: box(canvas), lamSeen: seen(thumb, thumb), chartSeen: seen(canvas, root),
          height: window.innerHeight, small};
}"""


def test_a_phone_shows_lambda_beside_the_error_chart(phone: Page) -> None:
    """390x844: the charts stick above the controls in viser's bottom sheet, so when λ is reached
    (focus scrolls the sheet to it) the error chart is on screen too, a few hundred pixels above;
    every touch target is at least 44 px high."""
    page = phone.page
    page.get_by_role("slider", name=LAM).focus()

    def both_on_screen() -> Any:
        m = page.evaluate(MEASURE_PHONE, LAM)
        return m if m and m["lamSeen"] and m["chartSeen"] and m["chart"]["h"] >= 120 else None

    m = wait_for(both_on_screen, 20, "λ and the error chart on screen together")
    phone.shot("phone-lambda")
    gap = m["lam"]["top"] - m["chart"]["bottom"]
    assert 0 <= gap < 300, m  # the chart above λ, within one thumb's reach
    assert m["chart"]["top"] >= 0 and m["lam"]["bottom"] <= m["height"], m
    assert m["small"] == []


def test_a_phone_on_its_side_gives_the_3d_view_and_one_chart_the_screen(lab: Any, browser: Any) -> None:
    side = Page(lab, browser, (844, 390), controls=False)
    try:
        page = side.page
        wait_for(lambda: side.session.layout.geometry.landscape, 20, "the landscape layout")

        def shown() -> Any:
            return page.evaluate(
                """() => {
                  const view = [...document.querySelectorAll('canvas')].find(c => !c.closest('.uplot') && c.width);
                  const title = [...document.querySelectorAll('.u-title')].find(t => t.textContent.startsWith('Tracking error'));
                  const chart = title && title.closest('.uplot').querySelector('canvas');
                  if (!view || !chart) return null;
                  const v = view.getBoundingClientRect(), c = chart.getBoundingClientRect();
                  return {view: v.width, chart: c.height, chartBottom: c.bottom, height: window.innerHeight};
                }"""
            )

        m = wait_for(lambda: (s := shown()) and s["view"] >= 380 and s["chart"] >= 150 and s, 30, "the wide 3D view")
        side.shot("landscape")
        assert m["chartBottom"] <= m["height"] + 1, m  # the error chart's plot fully on screen
        assert not page.get_by_text("Run", exact=True).first.is_visible()  # the controls folded
    finally:
        side.page.close()
