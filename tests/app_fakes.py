"""Test doubles for the app's unit tests.

``FakeClient`` implements what a :class:`app.tab.session.Session` uses of ``viser.ClientHandle``
(``client_id``, ``gui``, ``scene``, ``camera``, ``atomic``, ``flush``, ``add_notification``,
``send_file_download``) on a real ViserServer's shared API, with no browser; :func:`open_session`
is the one way the tests open a tab on one (a real Session, its first run done). ``TimedSimulate``
is the real :func:`wmr_core.simulate` with a controllable delay or gate and a call record, for
the tests of timing (latest-wins, leaving mid-run); it returns real SimulationResults.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import viser

from wmr_core import Scenario, SimulationResult, simulate

if TYPE_CHECKING:
    from app.tab.session import Session
    from app.tab.store import Storage


@dataclass
class TimedSimulate:
    """Real simulate() with an optional delay or gate (each run waits for it), recording its calls."""

    delay: float = 0.0
    gate: threading.Event | None = None
    calls: list[Scenario] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    run: Callable[[Scenario], SimulationResult] = simulate

    def __call__(self, scenario: Scenario) -> SimulationResult:
        with self.lock:
            self.calls.append(scenario)
        if self.gate is not None:
            self.gate.wait(10)
        if self.delay:
            time.sleep(self.delay)  # the run's length is what the test is about
        return self.run(scenario)


class FakeCamera:
    """The attributes of ``viser.CameraHandle`` a session sets (and the browser tests read)."""

    def __init__(self) -> None:
        self.up_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
        self.position: tuple[float, float, float] = (0.0, 0.0, 1.0)
        self.look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.fov: float = 1.3


class FakeClient:
    """What a Session uses of ``viser.ClientHandle``, on a real ViserServer's shared API."""

    _next_id = 1000

    def __init__(self, server: viser.ViserServer) -> None:
        FakeClient._next_id += 1
        self.client_id = FakeClient._next_id
        self.gui = server.gui
        self.scene = server.scene
        self.camera = FakeCamera()
        self._server = server
        self.notifications: list[tuple[str, str]] = []
        self.downloads: list[tuple[str, bytes]] = []

    def add_notification(self, title: str, body: str, **_kw: object) -> None:
        self.notifications.append((title, body))

    def send_file_download(self, filename: str, content: bytes, **_kw: object) -> None:
        self.downloads.append((filename, content))

    def atomic(self) -> AbstractContextManager[None]:
        return self._server.atomic()

    def flush(self) -> None:
        self._server.flush()


def open_session(
    server: viser.ViserServer,
    scenario: Scenario | None = None,
    *,
    storage: Storage | None = None,
    wait: float | None = 20.0,
    **kw: Any,
) -> tuple[Session, FakeClient]:
    """A real :class:`app.tab.session.Session` on a :class:`FakeClient` of ``server``: ``scenario``
    (default: the default scenario), ``storage`` as the browser's ``localStorage``, the other
    keywords to ``Session``; its first run finished within ``wait`` seconds (None: not waited
    for). One tab per server at a time: a fake tab draws into the server's shared scene."""
    from app.tab.session import Session

    client = FakeClient(server)
    if storage is not None:
        client.local_storage = storage  # type: ignore[attr-defined]
    session = Session(cast(viser.ClientHandle, client), scenario if scenario is not None else Scenario(), **kw)
    if wait is not None:
        assert session.wait_idle(wait), "the tab's first run did not finish"
    return session, client
