"""The controls in real headless Chromium: the status line, presets, Reset all, an invalid value that
snaps back, and the scenario restored after a reload and after viser's own reconnect to a restarted
server on the same port (app/tab/store.py). Screenshots go to tests/artifacts/."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.tab.session import run_marker
from app.tab.store import STORAGE_KEY, decode
from tests.helpers import wait_for
from tests.test_browser import Tab

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).parent / "artifacts"


def shot(tab: Tab, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    tab.page.screenshot(path=str(ARTIFACTS / f"controls-{name}.png"))


@pytest.fixture()
def lab(make_lab):  # type: ignore[no-untyped-def]
    return make_lab()


@pytest.fixture(autouse=True)
def forget_saved_scenarios(browser, new_page):  # type: ignore[no-untyped-def]
    """After each test, its pages' origins forget the scenario they saved: the browser profile lives
    for the module, and a later lab that gets the same port must start from its own scenario."""
    yield
    for page in browser.pages:
        if not page.is_closed() and page.url.startswith("http"):
            try:
                page.evaluate("() => localStorage.clear()")
            except Exception:  # noqa: BLE001 - a page that is navigating or gone has nothing to forget
                pass


def lam_slider(tab: Tab):  # type: ignore[no-untyped-def]
    return tab.row("λ [1/s]").locator("div[role=slider]")


def nudge_lambda(tab: Tab, key: str = "ArrowRight") -> float:
    """Move λ one step with the keyboard; wait for its run in the page; return the new λ."""
    slider = lam_slider(tab)
    before = float(slider.get_attribute("aria-valuenow") or "nan")
    slider.focus()
    slider.press(key)
    lam = round(before + (0.1 if key == "ArrowRight" else -0.1), 6)
    session = tab.session
    wait_for(lambda: session.current.scenario.controller.lam == pytest.approx(lam), 20, f"a run at λ = {lam}")
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, lam), 20, "its Run marker")
    return lam


def wait_saved(tab: Tab, lam: float) -> None:
    """Until the browser holds a scenario with λ = ``lam`` (read back from the page's localStorage)."""

    def stored() -> bool:
        text = tab.page.evaluate(
            """(key) => { for (let i = 0; i < localStorage.length; i++) {
                   const k = localStorage.key(i); if (k.endsWith(key)) return localStorage.getItem(k); }
               return null; }""",
            STORAGE_KEY,
        )
        scenario = decode(text)
        return scenario is not None and scenario.controller.lam == pytest.approx(lam)

    wait_for(stored, 20, f"the page's localStorage holding λ = {lam}")


def status_text(tab: Tab) -> str:
    """The status line as the page shows it (a markdown paragraph starting "Status:")."""
    return str(tab.page.locator("p", has_text="Status:").first.inner_text())


def next_session(lab, before: set[int]):  # type: ignore[no-untyped-def]
    return wait_for(lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 40, "a new session")


def test_status_line_in_the_page(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    wait_for(lambda: "tracking: |e| < 1 mm after" in status_text(tab), 20, "the status line in plain words")
    assert "5.83/λ = 2.9 s" in status_text(tab)
    # the numbers: round-off prints as "≈ 0" and the exact value is the hover hint
    zero = tab.page.locator("span[title^='exactly']").first
    assert zero.inner_text() == "≈ 0 m" and "round-off" in (zero.get_attribute("title") or "")
    shot(tab, "status")


def test_reload_restores_the_scenario(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    lam = nudge_lambda(tab)
    wait_saved(tab, lam)
    before = set(lab.sessions)
    tab.page.reload()
    tab.session = next_session(lab, before)
    session = tab.session
    wait_for(lambda: session.current is not None and session.current.scenario.controller.lam == lam, 60, "restored")
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, lam), 30, "the restored run's marker")
    wait_for(lambda: lam_slider(tab).get_attribute("aria-valuenow") == f"{lam:g}", 20, "the page's λ slider")
    shot(tab, "reload-restored")


def test_reconnect_after_a_server_restart_restores_the_scenario(make_lab, new_page) -> None:  # type: ignore[no-untyped-def]
    from app.server.lab import LabServer

    first = make_lab()
    tab = Tab(first, new_page)
    lam = nudge_lambda(tab, "ArrowLeft")
    wait_saved(tab, lam)
    port = first.port
    first.stop()
    second = LabServer("127.0.0.1", port, warm_up=False)  # the same origin: the page reconnects by itself
    try:
        tab.lab = second
        tab.session = next_session(second, set())
        session = tab.session
        wait_for(lambda: session.current is not None and session.current.scenario.controller.lam == lam, 60, "restored")
        wait_for(lambda: tab.run_marker() == run_marker(session.current.n, lam), 30, "the restored run's marker")
        wait_for(lambda: lam_slider(tab).get_attribute("aria-valuenow") == f"{lam:g}", 20, "the page's λ slider")
        shot(tab, "reconnect-restored")
    finally:
        second.stop()


def test_reset_all_returns_to_the_start_and_forgets_the_saved_one(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    lam = nudge_lambda(tab)
    wait_saved(tab, lam)
    session = tab.session
    tab.page.get_by_role("button", name="Reset all").click()
    wait_for(lambda: session.current.scenario == session.start_scenario, 20, "the start scenario's run")
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, 2.0), 20, "its marker")
    assert lam_slider(tab).get_attribute("aria-valuenow") == "2"


def test_a_preset_from_the_menu(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    session = tab.session
    tab.page.get_by_role("combobox", name="Preset").click()
    tab.page.get_by_role("option", name="λ fast (λ = 8)").click()
    tab.page.get_by_role("button", name="Load preset").click()
    wait_for(lambda: session.current.scenario.controller.lam == 8.0, 20, "the preset's run")
    wait_for(lambda: tab.run_marker() == run_marker(session.current.n, 8.0), 20, "its marker")
    wait_for(lambda: lam_slider(tab).get_attribute("aria-valuenow") == "8", 20, "the λ slider at 8")
    wait_for(lambda: "5.83/λ = 0.7 s" in status_text(tab), 20, "the status line of λ = 8")
    shot(tab, "preset-lambda-fast")


def test_an_invalid_radius_snaps_back_with_the_notification(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    session = tab.session
    good = session.current
    radius = session.trajectory.param("circle", "radius")
    # R's slider starts above l_r, so the page cannot drag it below: send the value a hand-made
    # message (or an older page) would, through viser's own receive path.
    tab.send_ws({"type": "GuiUpdateMessage", "uuid": radius._impl.uuid, "updates": {"value": 0.2}})
    note = tab.page.get_by_text("must exceed l_r", exact=False).first
    note.wait_for(timeout=20_000)
    assert "radius" in note.inner_text()
    row = tab.row("Radius R [m]").locator("div[role=slider]")
    wait_for(lambda: row.get_attribute("aria-valuenow") == "2", 20, "the R slider back at 2 m in the page")
    assert session.current is good and session.form.scenario() == good.scenario
    assert float(row.get_attribute("aria-valuemin") or 0) > good.scenario.vehicle.l_r
    shot(tab, "invalid-radius")


def test_lecture_layout_keeps_the_controls_a_demo_needs(lab, new_page) -> None:  # type: ignore[no-untyped-def]
    tab = Tab(lab, new_page)
    page = tab.page
    tab.row("k_s [1/s]").wait_for(timeout=20_000)

    def shown(text: str) -> int:
        found = page.get_by_text(text, exact=True)
        return sum(found.nth(i).is_visible() for i in range(found.count()))

    assert shown("Initial error") == 1  # the folder (the teaching notes' mention is folded away)
    tab.row("Lecture layout").locator("input").check()

    def label_count(label: str) -> int:
        return int(page.locator(f"xpath=//label[normalize-space(.)='{label}']").count())

    wait_for(lambda: label_count("k_s [1/s]") == 0, 20, "k_s hidden in the lecture layout")
    wait_for(lambda: shown("Initial error") == 0, 20, "the Initial error folder hidden")
    for label in ("λ [1/s]", "Trajectory", "Controller type", "Preset"):
        assert tab.row(label).is_visible(), label
    assert page.get_by_role("button", name="Reset all").is_visible()
    assert page.get_by_role("button", name="Play", exact=True).is_visible()
    tab.expand("Vehicle")  # collapsed by default: inside, only the payload is left
    tab.row("Payload [kg]").wait_for(timeout=20_000)
    assert page.get_by_text("Masses", exact=True).count() == 0 and label_count("Plant type") == 0
    status = page.locator("p", has_text="Status:").first
    wait_for(lambda: "1.35em" in (status.get_attribute("style") or ""), 20, "the larger status line")
    shot(tab, "lecture")
