"""LabServer: owns the ViserServer and one Session per connected client (no global state)."""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

import viser

from .session import Session

__all__ = ["LabServer"]

log = logging.getLogger(__name__)


class LabServer:
    """The lab on one port. ``scenario``: what a new session starts with (default: Scenario()).

    The default scenario is simulated once here (compiling the kernel) and handed to every new
    session, so a tab shows a run immediately.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        scenario=None,
        *,
        simulate_fn: Callable | None = None,
        warm_up: bool = True,
        verbose: bool = False,
    ) -> None:
        import wmr_core
        from wmr_core import Scenario

        if simulate_fn is None:
            simulate_fn = wmr_core.simulate
        self.simulate_fn = simulate_fn
        self.scenario = scenario if scenario is not None else Scenario()
        if warm_up and hasattr(wmr_core, "warm_up"):
            wmr_core.warm_up()
        t0 = time.perf_counter()
        self.initial_result = simulate_fn(self.scenario)  # raises for an impossible start scenario
        self.initial_run_s = time.perf_counter() - t0

        self.sessions: dict[int, Session] = {}
        self._gone: set[int] = set()  # clients that left while their session was being built
        self._lock = threading.Lock()
        self.sessions_closed = 0
        self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        self.server.gui.configure_theme(
            titlebar_content=None,
            control_width="large",
            show_share_button=False,
            brand_color=(30, 110, 255),
        )
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    # -- clients --------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        try:
            session = Session(client, self.scenario, simulate_fn=self.simulate_fn,
                              precomputed=(self.scenario, self.initial_result))
        except Exception:  # noqa: BLE001 - never lose it; the server stays up
            log.exception("could not build a session for client %s", client.client_id)
            try:
                client.add_notification("Internal error", "The lab could not start this session; see the server log.", color="red")
            except Exception:  # noqa: BLE001
                pass
            with self._lock:
                self._gone.discard(client.client_id)
            return
        cid = client.client_id
        with self._lock:
            # The client may have left while the session was being built (a disconnect
            # callback can run before this one finishes): then close it at once.
            left = cid in self._gone or cid not in self.server.get_clients()
            self._gone.discard(cid)
            if not left:
                self.sessions[cid] = session
        if left:
            session.close()
            with self._lock:
                self.sessions_closed += 1

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is None:
                self._gone.add(client.client_id)
        if session is not None:
            try:
                session.close()
            except Exception:  # noqa: BLE001
                log.exception("cleanup of session %s failed", client.client_id)
            with self._lock:
                self.sessions_closed += 1

    def session(self, client_id: int) -> Session | None:
        with self._lock:
            return self.sessions.get(client_id)

    def wait_for_sessions(self, count: int, timeout: float = 30.0) -> list[Session]:
        """Block until at least ``count`` sessions exist (tests, tools)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if len(self.sessions) >= count:
                    return list(self.sessions.values())
            time.sleep(0.02)
        raise TimeoutError(f"expected {count} sessions, have {len(self.sessions)}")

    # -- server ---------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        return f"http://{host}:{self.port}/"

    def stop(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        self.server.stop()
