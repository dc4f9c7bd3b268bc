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
through the pipe of the run's report and view: what the server publishes, already decimated
(the charts, the paths, the playback track, the force arrows' samples, which wheels slide, the share
fingerprint), about 0.6 MB for a 20 s run. The run itself does not cross: the view carries a
:class:`~app.views.run.LazyRun`, which simulates it again in the server the first time an export,
a pin or a share link asks for it (simulate is deterministic: the same arrays). With the run gone a
shared-memory segment no longer paid against the plain pickle, so there is none.
:class:`RunProcessStats` adds up each hop of the round trip (to the worker, the work, back) so
the hand-overs can be read off ``LabServer.stats()``.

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
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import CancelledError, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING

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


def _ready() -> bool:
    return True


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
    out_s: float = 0.0  # submit -> the worker takes the run (executor thread, feeder, pipe, unpickle)
    work_s: float = 0.0  # simulate, prepare (in the worker)
    back_s: float = 0.0  # the worker's prepared run -> the server's thread has it (pickle, pipe, unpickle)

    def per_run_ms(self) -> dict[str, float]:
        """The hops' mean milliseconds per run the worker prepared."""
        n = max(self.prepared, 1)
        hops = {"out": self.out_s, "work": self.work_s, "back": self.back_s}
        return {k: round(v * 1e3 / n, 3) for k, v in hops.items()}


class RunProcess:
    """One worker process that prepares runs (module docstring); thread-safe."""

    def __init__(self, load: Callable[[], int] | None = None, workers: int = 1) -> None:
        """``load``: the runs the server has running or waiting, this one's included (module
        docstring; None: every run goes to the worker). ``workers``: worker processes."""
        self.stats = RunProcessStats()
        self.load = load
        self.workers = max(1, int(workers))
        self._lock = threading.Lock()
        self._stopped = False
        self._executor: ProcessPoolExecutor | None = None
        self._ready: Future[bool] | None = None
        self._start()

    def _start(self) -> None:
        """A new worker (the caller holds the lock, or is the constructor)."""
        ctx = multiprocessing.get_context("spawn")
        executor = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_worker_start, initargs=(os.getpid(),))
        # The child inherits the signal mask of the thread that starts it (at this first submit):
        # with SIGINT blocked there, a Ctrl+C before its initializer runs does not reach it. And
        # the environment, which marks it as the worker.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        os.environ[WORKER_ENV] = "1"
        try:
            ready = executor.submit(_ready)
        finally:
            del os.environ[WORKER_ENV]
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        self._executor, self._ready = executor, ready

    @property
    def ready(self) -> bool:
        """True once the worker has started and loaded its kernels."""
        ready = self._ready
        return ready is not None and ready.done() and ready.exception() is None and not self._stopped

    def wait_ready(self, timeout: float = 120.0) -> bool:
        """Block until the worker is ready (tests, tools); False on timeout or failure."""
        ready = self._ready
        if ready is None:
            return False
        try:
            return bool(ready.result(timeout))
        except Exception:  # noqa: BLE001 - a worker that failed to start: not ready
            return False

    @property
    def pid(self) -> int | None:
        """The worker's process id (None before it started)."""
        executor = self._executor
        processes = getattr(executor, "_processes", None) or {}
        return next(iter(processes), None)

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
        executor = self._executor
        if executor is None or not self.ready or not portable(scenario):
            self.stats.declined += 1
            return None
        submitted = time.monotonic()
        try:
            prepared = executor.submit(prepare_in_worker, scenario, preset, pixels).result()
        except BrokenProcessPool:
            log.warning("the run worker died; starting another, this run is prepared in the server")
            self._restart(executor)
            self.stats.declined += 1
            return None
        except (RuntimeError, CancelledError):  # shut down meanwhile (the server is stopping)
            self.stats.declined += 1
            return None
        returned = time.monotonic()
        stats = self.stats
        stats.prepared += 1
        stats.out_s += prepared.started - submitted
        stats.work_s += prepared.ended - prepared.started
        stats.back_s += returned - prepared.ended
        return prepared.report, prepared.view

    def _restart(self, broken: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._stopped or self._executor is not broken:
                return  # stopping, or another thread restarted it already
            broken.shutdown(wait=False, cancel_futures=True)
            self.stats.restarts += 1
            self._start()

    def stop(self, timeout: float = 5.0) -> None:
        """End the worker now (a run it was preparing is dropped: the server is stopping)."""
        with self._lock:
            self._stopped = True
            executor, self._executor = self._executor, None
        if executor is None:
            return
        processes = list((getattr(executor, "_processes", None) or {}).values())
        for process in processes:  # also one still loading its kernels: do not wait for that
            process.terminate()
        executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(timeout)
