"""Runs prepared in a process of their own: the simulation and its view off the server's lock.

Under the class load (30 tabs dragging sliders) the lab's limit is its one interpreter lock, not
its cores: the websocket loop taking in every tab's changes, the runs' views and their publishing
all take turns on it, and a run waited for the lock most of its time (docs/performance-history.md,
"Last round (0dcf4a7)"). :class:`RunProcess` moves the part of a run that needs no
viser, :func:`prepare_in_worker` (simulate, the numbers, :func:`app.views.run.prepare_run`: the
charts' simplification, the paths, the playback track), to one worker process, so it runs on the
second core beside the loop and the publishing. The session then only publishes.

When it pays: only under load. A lone tab's run is prepared in the server's own thread, as
fast as without a worker: :meth:`RunProcess.prepare` sends a run to the worker only when
``load()`` (the lab's: the pool's running jobs plus its ready slots, this run's own job included)
is above one, i.e. when another session is running or waiting too. Then the GIL, not the cores,
is the limit, and the worker's core pays for the round trip (docs/performance.md).

What crosses: the scenario, the preset and the charts' pixel sizes out; back, a plain pickle
through the worker's own socket pair of the run's report and view: what the server publishes, already decimated
(the charts, the paths, the playback track, the force arrows' samples, which wheels slide, the share
fingerprint), about 0.6 MB for a 20 s run. The run itself does not cross: the view carries a
:class:`~app.views.run.LazyRun`, which simulates it again in the server the first time an export,
a pin or a share link asks for it (simulate is deterministic: the same arrays). With the run gone a
shared-memory segment no longer paid against the plain pickle, so there is none.
:class:`RunProcessStats` adds up each hop of the round trip (to the worker, the work, back) so
the hand-overs can be read off ``LabServer.stats()``, and the CPU the server's threads spend on it.

The run pool's thread that asks for a run writes it to a worker's socket (the one holding the
fewest runs) and reads the answer itself: no thread in between, in either process. ``concurrent.futures.ProcessPoolExecutor``,
which the lab used before, hands each job to a feeder thread and each answer to a manager thread;
those hand-overs were a third of the server's CPU for a worker's run (docs/performance.md
"Capacity: the next step").

A run that cannot go there runs in the server as before (:meth:`RunProcess.prepare` returns
None): until the worker has loaded its kernels, after it died (a new one is started), and for a
scenario with a kind declared outside ``wmr_core`` (an extension registered at run time, which
the worker's fresh interpreter does not have). A refused scenario comes back as a ``ValueError``
with the reason in words, as in the server. ``workers``: how many worker processes (one by
default; ``--run-workers`` of the lab, for measuring a pool of them).

The server starts no worker where numba cannot cache compiled code (a read-only install with no
writable temporary directory): it would compile every kernel again at each start.

The worker is started with the ``spawn`` method (a fresh interpreter: forking a process with
threads can deadlock the child) and with SIGINT blocked, so a Ctrl+C in the terminal reaches the
server, which stops the worker, and not the worker itself; on Linux the kernel ends the worker
when the server ends without stopping it (killed).
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import TYPE_CHECKING, Any

from wmr_core._jit import WORKER_ENV  # marks the worker's environment

if TYPE_CHECKING:
    from wmr_core import Scenario
    from wmr_core.presets import Preset

    from ..views.run import RunView
    from ..views.status import RunReport

__all__ = ["Prepared", "RunProcess", "RunProcessStats", "portable", "prepare_in_worker"]

log = logging.getLogger(__name__)

#: Chart key -> (width, height) px of its plot area, as the tab's layout has it.
Pixels = dict[str, tuple[int, int]]


def _end_with_parent(parent: int) -> None:
    """End this process when the server does (a server killed without its cleanup leaves no worker
    behind): on Linux the kernel does it when the starting thread ends; everywhere a watching thread
    does it within a second of the server's end."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the pool's own pipes end it, later
        pass
    if os.getppid() != parent:  # the server had gone already
        os._exit(0)

    def watch() -> None:  # and wherever the kernel does not do it: look once a second
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="wmr-run-worker-parent", daemon=True).start()


def _worker_start(parent: int) -> None:
    """In the worker: load the kernels before the first run asks for them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the server's to handle
    _end_with_parent(parent)
    import wmr_core

    from ..views.run import prepare_run

    wmr_core.warm_up()
    prepare_run(wmr_core.simulate(wmr_core.Scenario()), None, None, keep=False)  # the view's kernels too


def _serve(conn: Connection, parent: int) -> None:
    """The worker process: load the kernels, say so, then answer each run the server writes
    (:func:`prepare_in_worker`'s arguments) until the server closes its end or ends."""
    try:
        _worker_start(parent)
    except BaseException as exc:  # noqa: BLE001 - crosses to the server, which gives this start up
        conn.send(("failed", _crossing(exc)))
        return
    conn.send(("ready", None))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        try:
            reply: tuple[str, Any] = ("done", prepare_in_worker(*job))
        except BaseException as exc:  # noqa: BLE001 - raised in the server, as the run there would
            reply = ("raised", _crossing(exc))
        conn.send(reply)


def _crossing(exc: BaseException) -> BaseException:
    """``exc`` if it survives a pickle, else a ``RuntimeError`` with its type and words."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:  # noqa: BLE001 - any failure to cross: its words cross instead
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


@dataclass(frozen=True)
class Prepared:
    """A prepared run as it crosses back: the report and view, and the worker's ``time.monotonic()``
    (the system's clock, as the server's) when it took the run and when it had prepared it."""

    report: RunReport
    view: RunView
    started: float
    ended: float


#: In the worker: the last view it prepared, with its (lean) run. The next run, whichever tab's,
#: reuses what it shares with it (the desired path's segments, the ghost pose: a class drags λ on
#: one path), as a tab reuses its own view on screen; :func:`app.views.run.prepare_view` compares
#: value by value what it reuses, so a view never takes another run's parts.
_previous: RunView | None = None


def prepare_in_worker(scenario: Scenario, preset: Preset | None, pixels: Pixels | None) -> Prepared:
    """One run, simulated and prepared for the screen (in the worker process): a view without the
    run (module docstring), with the share fingerprint made here from it.

    Raises ``ValueError`` with the reason in words (:func:`wmr_core.errors.describe_error`) for a
    scenario the simulation refuses: a plain one, which crosses back whatever the original was."""
    from wmr_core import simulate
    from wmr_core.errors import describe_error

    from ..tab.share import fingerprint
    from ..views.run import prepare_run

    started = time.monotonic()
    try:
        result = simulate(scenario)
    except ValueError as exc:
        raise ValueError(describe_error(exc)) from None
    global _previous
    shapes = None if pixels is None else pixels.__getitem__
    report, view = prepare_run(result, preset, shapes, previous=_previous, keep=False)
    view = dataclasses.replace(view, fingerprint=fingerprint(result, view.error_ends))
    _previous = dataclasses.replace(view, run=result.lean())  # its run: the desired path is compared
    return Prepared(report, view, started, time.monotonic())


def portable(scenario: Scenario) -> bool:
    """True when every part of ``scenario`` is of a kind ``wmr_core`` declares (the worker, a
    fresh interpreter, knows those; an extension registered at run time it may not)."""
    parts = (scenario, scenario.trajectory, scenario.controller, scenario.plant, scenario.vehicle, scenario.initial)
    return all(type(p).__module__.split(".", 1)[0] == "wmr_core" for p in parts)


@dataclass
class RunProcessStats:
    prepared: int = 0  # runs the worker prepared
    declined: int = 0  # runs left to the server (worker not ready, not portable)
    restarts: int = 0  # workers started again after one died
    in_server: int = 0  # runs left to the server because it was idle (it pays only under load)
    # Seconds summed over the worker's runs, hop by hop (module docstring):
    out_s: float = 0.0  # submit -> the worker takes the run (waiting for an idle worker, pickle, socket, unpickle)
    work_s: float = 0.0  # simulate, prepare (in the worker)
    back_s: float = 0.0  # the worker's prepared run -> the server's thread has it (pickle, socket, unpickle)
    io_cpu_s: float = 0.0  # the server threads' CPU writing the runs and reading them back

    def per_run_ms(self) -> dict[str, float]:
        """The hops' mean milliseconds per run the worker prepared."""
        n = max(self.prepared, 1)
        hops = {"out": self.out_s, "work": self.work_s, "back": self.back_s}
        return {k: round(v * 1e3 / n, 3) for k, v in hops.items()}


class _Gone(Exception):
    """The workers were stopped, or one of them died: this run is the server's."""


#: Runs each worker holds at once: the one it prepares and one waiting in its socket, so it starts
#: the next the moment it has sent one back (a worker waiting for the server's thread to read its
#: answer and write the next run delivered a tenth fewer runs in the class).
QUEUED_PER_WORKER = 2


@dataclass
class _Lane:
    """A worker's end of its socket pair and the runs in it: answers come back in the order the
    runs were written, so each thread reads its own when its turn (``ticket``) comes."""

    conn: Connection
    written: int = 0  # runs written so far
    read: int = 0  # answers read so far

    @property
    def held(self) -> int:
        return self.written - self.read


class _Workers:
    """One start of the worker processes, each with its end of a socket pair; they are started,
    loaded and replaced together (:meth:`RunProcess._restart`), as a process pool is."""

    def __init__(self, count: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.processes: list[BaseProcess] = []
        self._lanes: list[_Lane] = []
        self._cond = threading.Condition()
        self._closed = False
        self._loaded = False
        self.ready: Future[bool] = Future()
        # The child inherits the signal mask of the thread that starts it: with SIGINT blocked
        # there, a Ctrl+C before it ignores SIGINT itself does not reach it. And the environment,
        # which marks it as the worker.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        os.environ[WORKER_ENV] = "1"
        try:
            for i in range(count):
                ours, theirs = ctx.Pipe(duplex=True)
                process = ctx.Process(
                    target=_serve, args=(theirs, os.getpid()), name=f"wmr-run-worker-{i}", daemon=True
                )
                process.start()
                theirs.close()
                self.processes.append(process)
                self._lanes.append(_Lane(ours))
        finally:
            del os.environ[WORKER_ENV]
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        threading.Thread(target=self._await_ready, name="wmr-run-worker-start", daemon=True).start()

    def _await_ready(self) -> None:
        """Each worker says when its kernels are loaded; then it takes runs."""
        try:
            for lane in self._lanes:
                kind, value = lane.conn.recv()
                if kind != "ready":
                    raise value
        except BaseException as exc:  # noqa: BLE001 - a worker that failed to start: never ready
            if isinstance(exc, (EOFError, OSError)):
                exc = RuntimeError("the run worker ended while it loaded its kernels")
            self.ready.set_exception(exc)
            return
        with self._cond:
            self._loaded = True
            self._cond.notify_all()
        self.ready.set_result(True)

    def _free_lane(self) -> _Lane | None:
        """The lane holding the fewest runs, if it has room (the caller holds the condition)."""
        lane = min(self._lanes, key=lambda lane: lane.held)
        return lane if self._loaded and lane.held < QUEUED_PER_WORKER else None

    @property
    def held(self) -> int:
        """Runs written to the workers and not yet read back (tests)."""
        with self._cond:
            return sum(lane.held for lane in self._lanes)

    def call(self, job: tuple[Any, ...]) -> tuple[Prepared, float]:
        """``prepare_in_worker(*job)`` in a worker (waiting while every worker holds
        :data:`QUEUED_PER_WORKER` runs), and the CPU this thread spent writing the job and reading
        the answer. Raises what the worker raised, or :class:`_Gone`."""
        with self._cond:
            self._cond.wait_for(lambda: self._closed or self._free_lane() is not None)
            lane = self._free_lane()
            if self._closed or lane is None:
                raise _Gone
            ticket = lane.written
            started = time.thread_time()
            # Under the condition: the runs enter the socket in ticket order. Any failure to write
            # or read (the worker died, or was stopped; an answer that does not unpickle) ends
            # these workers: the socket could no longer be trusted to be in step.
            try:
                lane.conn.send(job)
            except Exception as exc:
                self._close_soon()
                raise _Gone from exc
            cpu = time.thread_time() - started
            lane.written += 1
            self._cond.wait_for(lambda: self._closed or lane.read == ticket)
            if self._closed:
                raise _Gone
        started = time.thread_time()
        try:
            kind, value = lane.conn.recv()  # this thread's turn: the others wait for theirs
        except Exception as exc:
            self.close()
            raise _Gone from exc
        cpu += time.thread_time() - started
        with self._cond:
            lane.read += 1
            self._cond.notify_all()
        if kind != "done":
            raise value
        return value, cpu

    def _close_soon(self) -> None:
        """:meth:`close` from a thread that holds the condition: mark closed now, end the processes."""
        self._closed = True
        self._cond.notify_all()
        for process in self.processes:
            if process.is_alive():
                process.terminate()

    def close(self, timeout: float = 0.0) -> None:
        """No more runs; end the workers (also one still loading its kernels: no waiting for that)."""
        with self._cond:
            self._close_soon()
        for process in self.processes:
            process.join(timeout)


class RunProcess:
    """The run worker processes that prepare runs (module docstring); thread-safe."""

    def __init__(self, load: Callable[[], int] | None = None, workers: int = 1) -> None:
        """``load``: the runs the server has running or waiting, this one's included (module
        docstring; None: every run goes to the worker). ``workers``: worker processes."""
        self.stats = RunProcessStats()
        self.load = load
        self.workers = max(1, int(workers))
        self._lock = threading.Lock()
        self._stopped = False
        self._current: _Workers | None = _Workers(self.workers)

    @property
    def ready(self) -> bool:
        """True once the worker has started and loaded its kernels."""
        current = self._current
        if current is None or self._stopped or not current.ready.done():
            return False
        return current.ready.exception() is None

    def wait_ready(self, timeout: float = 120.0) -> bool:
        """Block until the worker is ready (tests, tools); False on timeout or failure."""
        current = self._current
        if current is None:
            return False
        try:
            return bool(current.ready.result(timeout))
        except Exception:  # noqa: BLE001 - a worker that failed to start: not ready
            return False

    @property
    def pid(self) -> int | None:
        """The (first) worker's process id (None once stopped)."""
        current = self._current
        return None if current is None else current.processes[0].pid

    def prepare(
        self, scenario: Scenario, preset: Preset | None, pixels: Pixels | None
    ) -> tuple[RunReport, RunView] | None:
        """The run's report and view from the worker, or None when the server should prepare it
        (idle: it pays only under load; not ready, not :func:`portable`, or the worker died: a new
        one is started). A refused scenario raises ``ValueError``."""
        load = self.load
        if load is not None and load() <= 1:
            self.stats.in_server += 1
            return None
        current = self._current
        if current is None or not self.ready or not portable(scenario):
            self.stats.declined += 1
            return None
        submitted = time.monotonic()
        try:
            prepared, io_cpu = current.call((scenario, preset, pixels))
        except _Gone as gone:
            if not self._stopped:
                self._restart(current, gone.__cause__)
            self.stats.declined += 1
            return None
        returned = time.monotonic()
        stats = self.stats
        stats.prepared += 1
        stats.out_s += prepared.started - submitted
        stats.work_s += prepared.ended - prepared.started
        stats.back_s += returned - prepared.ended
        stats.io_cpu_s += io_cpu
        return prepared.report, prepared.view

    def _restart(self, broken: _Workers, why: BaseException | None) -> None:
        with self._lock:
            if self._stopped or self._current is not broken:
                return  # stopping, or another thread restarted them already
            log.warning(
                "the run worker failed (%s); starting another, this run is prepared in the server", why or "it ended"
            )
            broken.close()
            self.stats.restarts += 1
            self._current = _Workers(self.workers)

    def stop(self, timeout: float = 5.0) -> None:
        """End the workers now (a run one was preparing is dropped: the server is stopping)."""
        with self._lock:
            self._stopped = True
            current, self._current = self._current, None
        if current is not None:
            current.close(timeout)
