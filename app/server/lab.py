"""LabServer: owns the ViserServer and one Session per connected client (no global state)."""

from __future__ import annotations

import json
import logging
import os
import threading
import time
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import viser

from wmr_core._jit import JIT_OPTIONS
from wmr_core.sweep.engines import lower_thread_priority

from ..panels.sweep import SWEEP_NICE, SweepPanel
from ..tab.presenter import PresenterHub
from ..tab.session import Session
from ..views.run import prepare_run
from .page import serving_lab_page
from .prompt_stop import install as install_prompt_stop
from .run_process import RunProcess
from .sockets import limit_unsent
from .thread_cpu import thread_cpu_by_role
from .trimmer import Trimmer, freeze_startup_objects
from .viser_speedups import install as install_viser_speedups
from .worker import SimPool

if TYPE_CHECKING:
    from wmr_core import Scenario, SimulationResult

__all__ = ["LabServer"]

log = logging.getLogger(__name__)


class LabServer:
    """The lab on one port. ``scenario``: what a new session starts with (default: Scenario()).

    The default scenario is simulated once here (compiling the kernel) and handed to every new
    session, so a tab shows a run immediately. A server re-simulates on every slider event, so it
    opts in to keeping freed memory for reuse (:func:`wmr_core.memory.keep_freed_memory`): the
    library itself never changes its host process's allocator.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        scenario: Scenario | None = None,
        *,
        simulate_fn: Callable[[Scenario], SimulationResult] | None = None,
        warm_up: bool = True,
        verbose: bool = False,
        workers: int | None = None,
        lecture: bool = False,
        presenter_code: str | None = None,
        run_process: bool = False,
        run_workers: int = 1,
    ) -> None:
        """``workers``: simulation threads shared by all sessions (default: one per core);
        0 gives every session its own thread instead. ``presenter_code``: the passcode that makes
        a tab the presenter (app/tab/presenter.py); None leaves presenter mode off. ``run_process``:
        prepare the runs in a worker process of their own (app/server/run_process.py; the command line's
        default on a machine with two cores or more) when more than one run is running or waiting;
        ``run_workers``: how many such processes."""
        import wmr_core
        import wmr_core.memory
        from wmr_core import Scenario

        wmr_core.memory.keep_freed_memory()  # before the first run, which then reuses its pages
        install_prompt_stop()  # a stop does not wait 10 s for a browser's idle preconnection
        install_viser_speedups()  # viser's handles evaluate their type hints once per class (app/server/viser_speedups.py)
        if simulate_fn is None:
            simulate_fn = wmr_core.simulate
        self.simulate_fn = simulate_fn
        self.lecture = lecture  # every new tab starts in the lecture layout (app/tab/layout.py)
        self.scenario = scenario if scenario is not None else Scenario()
        if warm_up:
            wmr_core.warm_up()
        t0 = time.perf_counter()
        self.initial_result = simulate_fn(self.scenario)  # raises for an impossible start scenario
        self.initial_run_s = time.perf_counter() - t0
        if warm_up:  # the view's kernels too (app/views/simplify.py), so the first tab compiles none
            prepare_run(self.initial_result, None, None, None)

        self.sessions: dict[int, Session] = {}
        # Every Session object still in memory (open, closing, or closed and not yet freed).
        self._session_objects: weakref.WeakSet[Session] = weakref.WeakSet()
        self._gone: set[int] = set()  # clients that left while their session was being built
        self._lock = threading.Lock()
        self.sessions_closed = 0
        self._closing = 0  # sessions whose client left and whose close() has not finished
        self._closed_totals = {"runs": 0, "stale_dropped": 0, "failed_runs": 0}
        self._stats_stop = threading.Event()
        self._stats_thread: threading.Thread | None = None
        self.pool = SimPool(workers) if workers != 0 else None
        # Every tab's sweep runs here, one run at a time, at a lower CPU priority: the pool's
        # threads stay free for sliders, and tabs' sweeps take turns (app/panels/sweep.py).
        self.sweep_lane = ThreadPoolExecutor(
            1, "wmr-sweep-lane", initializer=lower_thread_priority, initargs=(SWEEP_NICE,)
        )
        # frees closed sessions (also one a download still held when it closed) and returns freed heap to the OS
        self.trimmer = Trimmer(lingering=self._closed_session_lingers)
        # Started before viser's threads exist; it loads its kernels while the server starts. Not
        # where numba cannot cache: the worker would compile every kernel again at each start.
        cached = bool(JIT_OPTIONS["cache"])
        wanted = run_process and cached and simulate_fn is wmr_core.simulate
        self.run_process = RunProcess(self._run_load, run_workers) if wanted else None
        with serving_lab_page():  # the lab's title, stylesheet and script in viser's page (app/server/page.py)
            self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        self.server.gui.configure_theme(
            titlebar_content=None,
            control_width="large",
            show_share_button=False,
            brand_color=(30, 110, 255),
        )
        self.presenter = PresenterHub(self.server, presenter_code)
        # which thread is viser's event loop (it is unnamed): stats() tells its CPU apart
        self._loop_ident: int | None = None
        self.server.get_event_loop().call_soon_threadsafe(self._note_loop_thread)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        freeze_startup_objects()  # keeps the Trimmer's gc passes short

    def _note_loop_thread(self) -> None:
        self._loop_ident = threading.get_ident()

    def _run_load(self) -> int:
        """Runs in the pool's threads or waiting for one: the run worker's rule (run_process.py).
        Without a shared pool (``workers=0``) the server cannot tell: every run goes to the worker."""
        pool = self.pool
        return 2 if pool is None else pool.busy + pool.ready_len

    # -- clients --------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        # Superseded runs wait in viser's buffer (where a newer one replaces them), not in the
        # kernel's send buffer: a slow link then gets the newest run next (app/server/sockets.py).
        limit_unsent(self.server, client.client_id)
        try:
            session = Session(
                client,
                self.scenario,
                simulate_fn=self.simulate_fn,
                precomputed=(self.scenario, self.initial_result),
                pool=self.pool,
                sweep_executor=self.sweep_lane,
                lecture=self.lecture,
                presenter=self.presenter,
                run_process=self.run_process,
            )
        except Exception:
            log.exception("could not build a session for client %s", client.client_id)
            try:
                client.add_notification(
                    "Internal error", "The lab could not start this session; see the server log.", color="red"
                )
            except Exception:  # noqa: BLE001 - the client may be gone already; the log has the cause
                pass
            with self._lock:
                self._gone.discard(client.client_id)
            return
        cid = client.client_id
        with self._lock:
            self._session_objects.add(session)
            # The client may have left while the session was being built (a disconnect
            # callback can run before this one finishes): then close it at once.
            left = cid in self._gone or cid not in self.server.get_clients()
            self._gone.discard(cid)
            if not left:
                self.sessions[cid] = session
            else:
                self._closing += 1
        if left:
            session.close()
            self._count_closed(session)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is None:
                self._gone.add(client.client_id)
            else:
                self._closing += 1  # out of `sessions`, not yet closed: stats still count it
        if session is not None:
            try:
                session.close()
            except Exception:
                log.exception("cleanup of session %s failed", client.client_id)
            self._count_closed(session)

    def _count_closed(self, session: Session) -> None:
        with self._lock:
            self._closing -= 1
            self.sessions_closed += 1
            self._closed_totals["runs"] += session.run_count
            self._closed_totals["stale_dropped"] += session.stale_dropped
            self._closed_totals["failed_runs"] += session.failed_runs
        self.trimmer.request()

    def _closed_session_lingers(self) -> bool:
        """True while a closed session is still in memory (it waits for the cyclic collector)."""
        with self._lock:
            return len(self._session_objects) > len(self.sessions) + self._closing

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

    # -- counts ---------------------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Server-side counts for tools (load, soak) and operators; cheap, thread-safe.

        ``runs`` / ``stale_dropped`` / ``failed_runs`` are totals over the server's life (open
        and closed sessions); ``*_open`` over the open sessions only.
        """
        with self._lock:
            sessions = list(self.sessions.values())
            closed = dict(self._closed_totals)
            n_closed = self.sessions_closed
            closing = self._closing
            gone = len(self._gone)
        names = [t.name for t in threading.enumerate()]
        runs_open = sum(s.run_count for s in sessions)
        dropped_open = sum(s.stale_dropped for s in sessions)
        failed_open = sum(s.failed_runs for s in sessions)
        nodes = sum(s.node_count() for s in sessions)
        out = {
            "t": time.time(),
            "pid": os.getpid(),
            "sessions": len(sessions),
            "sessions_closed": n_closed,
            "sessions_closing": closing,
            "sessions_pending_close": gone,
            "session_objects": len(self._session_objects),  # back to 0 once closed ones are freed
            "viser_clients": len(self.server.get_clients()),
            "scene_nodes": nodes,  # the open sessions' own scene nodes (the shared ones are not counted)
            "threads": len(names),
            "pool_size": self.pool.size if self.pool is not None else 0,
            "pool_threads_alive": self.pool.threads_alive if self.pool is not None else 0,
            "pool_ready": self.pool.ready_len if self.pool is not None else 0,
            "pool_busy": self.pool.busy if self.pool is not None else 0,
            "sim_threads": sum(1 for n in names if n.startswith("wmr-sim-")),
            "play_threads": sum(1 for n in names if n.startswith("wmr-play-")),
            "sessions_with_threads": sum(1 for s in sessions if s.threads_alive),
            "sweeps_running": sum(1 for s in sessions if s.panel(SweepPanel).running),
            "memory_trims": self.trimmer.count,
            "runs": runs_open + closed["runs"],
            "stale_dropped": dropped_open + closed["stale_dropped"],
            "failed_runs": failed_open + closed["failed_runs"],
            "runs_open": runs_open,
            "runs_in_worker": self.run_process.stats.prepared if self.run_process is not None else 0,
            "runs_idle_in_server": self.run_process.stats.in_server if self.run_process is not None else 0,
            "run_worker_hops_ms": self.run_process.stats.per_run_ms() if self.run_process is not None else {},
            "run_worker_pid": self.run_process.pid if self.run_process is not None else None,
            "presenter_followers": self.presenter.follower_count,
            "presenter_frames": self.presenter.frames_broadcast,
            "stale_dropped_open": dropped_open,
            # seconds of CPU by thread role (app/server/thread_cpu.py): two snapshots' difference
            # over the runs delivered between them is a run's server-side cost, role by role
            "thread_cpu_s": thread_cpu_by_role(
                self._loop_ident, worker_io_s=self.run_process.stats.io_cpu_s if self.run_process is not None else 0.0
            ),
        }
        return out

    def write_stats_periodically(self, path: str, interval: float = 0.25) -> None:
        """Write :meth:`stats` as JSON to ``path`` every ``interval`` s (atomically, via a
        temporary file) on a daemon thread, until :meth:`stop`."""
        interval = max(0.05, float(interval))

        def loop() -> None:
            tmp = f"{path}.tmp"
            failing = False  # one log line when writing starts to fail, not four a second
            while True:
                try:
                    snap = self.stats()
                except Exception as exc:  # noqa: BLE001 - keep writing; say what failed
                    snap = {"t": time.time(), "error": repr(exc)}
                try:
                    with open(tmp, "w") as f:
                        json.dump(snap, f)
                    os.replace(tmp, path)
                    if failing:
                        log.warning("writing stats to %s again", path)
                    failing = False
                except OSError as exc:
                    if not failing:
                        log.warning("cannot write stats to %s: %s (retrying quietly)", path, exc.strerror or exc)
                    failing = True
                if self._stats_stop.wait(interval):
                    return

        self._stats_thread = threading.Thread(target=loop, name="wmr-stats", daemon=True)
        self._stats_thread.start()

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
        self._stats_stop.set()
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        self.presenter.stop()
        if self.pool is not None:
            self.pool.stop()
        self.sweep_lane.shutdown(wait=False, cancel_futures=True)
        if self.run_process is not None:
            self.run_process.stop()
        self.trimmer.stop()
        self.server.stop()
