"""Fixtures shared by the test modules. Each is function-scoped unless it holds nothing a test
can change: every test gets its own servers and sessions, so no test depends on which ran
before it (the suite can run shuffled: ``pytest -p random_order --random-order``)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
import viser

from labharness.browser import CHROMIUM

if TYPE_CHECKING:
    from app.server.lab import LabServer
    from app.tab.session import Session
    from tests.app_fakes import FakeClient
    from wmr_core import Scenario

#: Length of the short scenarios [s]: a real run takes milliseconds, not the default's tens.
SHORT_DURATION_S = 1.0

pytest_plugins = ["pytester"]  # runs a small suite in a subprocess (test isolation checks)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile (or load from numba's cache) every kernel once, before the first test: on a fresh
    clone with both cores busy that takes tens of seconds, which no test's deadline should pay
    (the first test of a shuffled run timed out on it). ``tests/test_warm_up.py`` and the
    read-only install tests check compiling itself, in processes of their own."""
    import numpy as np

    import wmr_core
    from app.views.simplify import rdp_keep

    wmr_core.warm_up()
    rdp_keep(np.arange(3.0), np.zeros(3), 0.1)  # the app's one kernel (app/views/simplify.py)


@pytest.fixture()
def viser_server() -> Iterator[viser.ViserServer]:
    """A fresh viser server on a free loopback port (a few ms to start)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture()
def other_viser_server() -> Iterator[viser.ViserServer]:
    """A second server, for a test with two tabs on ``FakeClient``\\ s: a fake tab draws into its
    server's shared scene, so two on one server would overwrite each other's nodes (a real tab
    has a scene of its own)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture()
def session(viser_server: viser.ViserServer) -> Iterator[Callable[..., tuple[Session, FakeClient]]]:
    """Factory of tabs: ``session(scenario=None, *, server=None, **kw)`` is
    :func:`tests.app_fakes.open_session` on ``server`` (default: this test's :func:`viser_server`),
    a real Session on a fake client with its first run done; every tab it opened is closed after
    the test. A test with a second tab on :func:`other_viser_server` names that fixture before
    this one, so the server outlives the tabs on it."""
    from tests.app_fakes import open_session

    opened: list[Session] = []

    def open_tab(
        scenario: Scenario | None = None, *, server: viser.ViserServer | None = None, **kw: Any
    ) -> tuple[Session, FakeClient]:
        tab, client = open_session(server if server is not None else viser_server, scenario, **kw)
        opened.append(tab)
        return tab, client

    yield open_tab
    for tab in opened:
        tab.close()


# -- viser's "already removed node" warning fails the run --------------------------------------
#: Tests in which viser warned that a node was removed twice. Two tabs sharing one scene, or a
#: close that removes what a parent's removal already took, show up here; pytest reports the
#: warnings only after an item's teardown, so the run, not the test, fails on them.
_DOUBLE_REMOVALS: list[str] = []


def pytest_warning_recorded(warning_message: Any, when: str, nodeid: str, location: Any) -> None:
    if "Attempted to remove already removed node" in str(warning_message.message):
        _DOUBLE_REMOVALS.append(nodeid)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _DOUBLE_REMOVALS:
        where = sorted(set(_DOUBLE_REMOVALS))
        terminalreporter.write_line(
            f"viser removed a scene node twice ({len(_DOUBLE_REMOVALS)} warnings) in: {', '.join(where)}", red=True
        )


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _DOUBLE_REMOVALS and exitstatus == 0:
        session.exitstatus = 1


@pytest.fixture()
def make_lab() -> Iterator[Callable[..., LabServer]]:
    """Factory of real ``LabServer``\\ s on free loopback ports, all stopped after the test.

    Keyword arguments go to ``LabServer``; ``warm_up`` defaults to False (the kernels are
    compiled once per process by the first run anyway)."""
    from app.server.lab import LabServer

    labs: list[LabServer] = []

    def make(**kw: Any) -> LabServer:
        kw.setdefault("warm_up", False)
        lab = LabServer("127.0.0.1", 0, **kw)
        labs.append(lab)
        return lab

    yield make
    for lab in labs:
        lab.stop()


@pytest.fixture()
def short_scenario() -> Scenario:
    """The default scenario cut to :data:`SHORT_DURATION_S`: real runs, fast."""
    from wmr_core import Scenario

    return Scenario(duration=SHORT_DURATION_S)


@pytest.fixture()
def short_lab(make_lab: Callable[..., LabServer], short_scenario: Scenario) -> LabServer:
    """A real ``LabServer`` on a free loopback port whose sessions start on :func:`short_scenario`
    and simulate with the real ``wmr_core.simulate``; stopped after the test."""
    return make_lab(scenario=short_scenario)


# -- the browser ---------------------------------------------------------------------------
def _playwright_sync():
    """playwright's sync API; on CI a missing browser or package fails, elsewhere it skips."""
    if os.environ.get("CI"):
        import playwright.sync_api as sync_api

        assert Path(CHROMIUM).exists(), f"CI needs Debian's chromium at {CHROMIUM} (make test installs it)"
        return sync_api
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():  # pragma: no cover
        pytest.skip(f"Debian's chromium is not installed at {CHROMIUM} (make test installs it)")
    return sync_api


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium context per module. It keeps no state a test relies on: each test
    opens its own pages (``new_page``) on its own server."""
    from labharness.browser import launch_chromium

    sync_api = _playwright_sync()
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = launch_chromium(p, profile, viewport={"width": 1400, "height": 900}, accept_downloads=True)
        # The lab saves each tab's scenario in localStorage (app/tab/store.py), per origin, and a later
        # test's server may get an earlier one's port: every new page starts with an empty
        # localStorage. sessionStorage survives a reload, so a reload still restores.
        ctx.add_init_script(
            "if (!sessionStorage.getItem('wmr-test-page')) {"
            " sessionStorage.setItem('wmr-test-page', '1'); localStorage.clear(); }"
        )
        yield ctx
        ctx.close()


@pytest.fixture()
def new_page(browser):
    """Factory of browser pages at a URL, all closed after the test."""
    pages = []

    def open_page(url: str):
        page = browser.new_page()
        pages.append(page)
        page.goto(url)
        return page

    yield open_page
    for page in pages:
        if not page.is_closed():
            page.close()
