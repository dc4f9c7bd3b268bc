"""The share link in real headless Chromium (app/tab/share.py, app/panels/share.py,
app/server/page_assets/share.js): a link copied on a LAN-like address (no clipboard API) reopens the run
and its pin in a fresh browser with the same fingerprint; on localhost Copy link fills the
clipboard; a link of another version opens the default scenario with one line and leaves the
browser's saved scenario alone.

A LAN address without leaving loopback: Chromium counts every 127.x address and "localhost" as a
secure context (the clipboard API is there), but not a host name, so the sender's browser maps
the name ``lab.test`` to 127.0.0.1 (``--host-resolver-rules``) and opens ``http://lab.test:<port>/``.
Two tests, one lab each; screenshots go to tests/artifacts/.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from app.tab import share
from app.tab.run_marker import run_marker
from app.tab.store import STORAGE_KEY
from tests.helpers import wait_for
from wmr_core import Scenario

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).parent / "artifacts"
LAN_HOST = "lab.test"  # resolved to 127.0.0.1 by the browser alone: not a secure context


@pytest.fixture(scope="module")
def chromium() -> Iterator[Callable[..., Any]]:
    """Factory of fresh browser contexts (each its own profile: nothing shared between them)."""
    from labharness.browser import CHROMIUM, CHROMIUM_FLAGS
    from tests.conftest import _playwright_sync

    sync_api = _playwright_sync()
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as root:
        contexts: list[Any] = []

        def make(**options: Any) -> Any:
            profile = tempfile.mkdtemp(dir=root)
            args = [*CHROMIUM_FLAGS, f"--host-resolver-rules=MAP {LAN_HOST} 127.0.0.1"]
            ctx = p.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, args=args, headless=True, viewport={"width": 1920, "height": 1080}
            )
            contexts.append(ctx)
            return ctx

        yield make
        for ctx in contexts:
            ctx.close()


def field(page: Any, label: str) -> str:
    """The value of the text box in the GUI row labelled ``label`` ('' until it is there)."""
    return str(
        page.evaluate(
            """(name) => { for (const l of document.querySelectorAll('.mantine-Text-root > label[for]')) {
                 if (l.textContent.trim() !== name) continue;
                 const row = l.closest('.mantine-Text-root').parentElement.parentElement;
                 const i = row && row.querySelector('input'); if (i) return i.value; } return ''; }""",
            label,
        )
    )


@contextmanager
def tab(lab: Any, ctx: Any, url: str) -> Iterator[tuple[Any, Any]]:
    """A page of ``ctx`` at ``url`` and its session, once its first run is on screen."""
    before = set(lab.sessions)
    page = ctx.new_page()
    try:
        page.goto(url)
        session = wait_for(
            lambda: next((lab.sessions[k] for k in lab.sessions if k not in before), None), 40, "a new session"
        )
        wait_for(lambda: session.current is not None and session.store.ready.is_set(), 40, "the first run, restored")
        wait_for(lambda: field(page, "Run").startswith("#"), 30, "the Run marker in the page")
        yield page, session
    finally:
        page.close()


def test_a_link_copied_on_a_lan_address_reopens_the_run_in_a_fresh_browser(make_lab, chromium) -> None:  # type: ignore[no-untyped-def]
    from app.panels.share import SharePanel

    lab = make_lab(scenario=Scenario(duration=1.0))
    sender_ctx = chromium()
    with tab(lab, sender_ctx, f"http://{LAN_HOST}:{lab.port}/") as (page, session):
        panel = session.panel(SharePanel)
        assert page.evaluate("() => isSecureContext") is False and page.evaluate("() => !navigator.clipboard")
        session.pin_run()  # the start run, pinned
        session.form.set(("controller", "lam"), 3.0)
        wait_for(lambda: session.current.scenario.controller.lam == 3.0, 30, "the run at λ = 3")
        run = session.current
        wait_for(lambda: field(page, "Run") == run_marker(run.n, 3.0), 30, "its Run marker")
        wait_for(lambda: field(page, "Share link") == panel.url and "lab=1." in field(page, "Share link"), 20, "link")
        fp = field(page, "Fingerprint")
        assert fp == share.fingerprint(run.result) and len(fp) == 8
        # The keyboard reaches Copy link (a named button) in a few Tabs; Enter copies.
        assert page.get_by_role("button", name="Copy link").is_visible()
        assert page.get_by_role("textbox", name="Share link").is_visible()
        page.evaluate("() => document.activeElement && document.activeElement.blur()")
        for _presses in range(15):
            page.keyboard.press("Tab")
            if page.evaluate("() => document.activeElement.textContent.trim()") == "Copy link":
                break
        else:
            pytest.fail("Copy link is not reached by 15 Tab presses")
        page.keyboard.press("Enter")
        # No clipboard API here: the box's text is selected (and handed to the browser's copy).
        box = wait_for(
            lambda: page.evaluate(
                """() => { const b = wmrLab.share.linkBox();
                     return document.activeElement === b && b.readOnly && b.selectionStart === 0
                       && b.selectionEnd === b.value.length && b.value; }"""
            ),
            10,
            "the link selected in its box",
        )
        wait_for(lambda: [t for t, _ in session.notifications] == ["Copy the link"], 10, "the line")
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "share-sender-1920x1080.png"))
        link = str(box)
        assert link.startswith(f"http://{LAN_HOST}:{lab.port}/?lab=1.")

    receiver_ctx = chromium()  # a fresh browser: nothing saved
    with tab(lab, receiver_ctx, link) as (page, other):
        wait_for(lambda: other.current.scenario == run.scenario, 40, "the link's run")
        wait_for(lambda: field(page, "Fingerprint") == f"{fp} (same as the link's)", 30, "the same fingerprint")
        wait_for(lambda: field(page, "Run") == run_marker(other.current.n, 3.0), 30, "its Run marker")
        wait_for(lambda: len(other.pinned()) == 1, 30, "the link's pin")
        assert other.pinned()[0].view.result.scenario == Scenario(duration=1.0)
        assert "lab=" not in page.url  # gone from the address bar: a reload does not apply it again
        assert not page.evaluate("() => Object.keys(localStorage).some(k => k.endsWith('wmr-lab.link'))")
        page.screenshot(path=str(ARTIFACTS / "share-receiver-1920x1080.png"))


def test_on_localhost_the_clipboard_gets_the_link_and_a_bad_link_opens_the_default(make_lab, chromium) -> None:  # type: ignore[no-untyped-def]
    lab = make_lab(scenario=Scenario(duration=1.0))
    ctx = chromium()
    base = f"http://127.0.0.1:{lab.port}/"
    ctx.grant_permissions(["clipboard-read", "clipboard-write"], origin=base.rstrip("/"))
    with tab(lab, ctx, base) as (page, session):
        session.form.set(("controller", "lam"), 2.5)
        wait_for(lambda: field(page, "Run") == run_marker(session.current.n, 2.5), 30, "the run at λ = 2.5")
        wait_for(lambda: "lab=1." in field(page, "Share link"), 20, "its link")
        saved = wait_for(
            lambda: page.evaluate(f"() => localStorage.getItem('viser-user:{STORAGE_KEY}')"), 20, "the saved scenario"
        )
        assert Scenario.model_validate_json(saved).controller.lam == 2.5
        page.get_by_role("button", name="Copy link").click()
        wait_for(lambda: page.evaluate("() => wmrLab.share.copied") == "Link copied", 10, "the copy")
        assert page.evaluate("() => navigator.clipboard.readText()") == field(page, "Share link")
        wait_for(lambda: [t for t, _ in session.notifications] == ["Link copied"], 10, "the line")

    bad = base + "?lab=" + share.encode(Scenario(duration=5.0)).replace("1.", "0.", 1)  # another version
    with tab(lab, ctx, bad) as (page, session):
        wait_for(lambda: page.get_by_text("Share link not opened").is_visible(), 20, "the notification")
        assert [t for t, _ in session.notifications] == ["Share link not opened"]
        body = session.notifications[0][1]
        assert "format version 0; this lab opens version 1 only" in body and "\n" not in body
        assert session.current.scenario == Scenario(duration=1.0)  # the start scenario
        assert field(page, "Run") == run_marker(session.current.n, 2.0)
        assert page.evaluate(f"() => localStorage.getItem('viser-user:{STORAGE_KEY}')") == saved  # left alone
        assert "lab=" not in page.url
