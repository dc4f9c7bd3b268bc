"""The server's export queue: one worker process for every tab, at a low priority, outside the simulation pool.

Exports (an HTML replay, a video, chart images) take hundreds of milliseconds to seconds of CPU,
most of it Python code (Pillow drawing, matplotlib, viser's serializer) that holds the GIL. On a
thread of the server's process such an export takes the GIL from the threads that answer sliders
every switch interval (5 ms), and a lowered thread priority cannot help with that (bench_export
measures the slider latency beside exports; the figures are in docs/performance-history.md).
So exports run one at a time in one worker process of their own (``spawn``: nothing of the server's
threads is copied), which lowers its own priority (``os.nice``); the server's threads keep the GIL
and the cores' first call. The job and its arguments are pickled: submit a module-level function
(:func:`app.exports.export_run`) and picklable arguments (a SimulationResult, a Scenario).

``ExportQueue(processes=False)`` runs the jobs on one low-priority thread instead (Linux lowers
that thread only), for a job that cannot be pickled. The queue falls back to that thread by itself
when its worker process cannot start (``spawn`` re-imports the main module: a server started
from a script on stdin has none), so exports still work, only not beside the GIL.
"""

from __future__ import annotations

import collections
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, TypeVar

__all__ = ["EXPORT_NICE", "ExportQueue", "JobSpan", "export_queue"]

log = logging.getLogger(__name__)

T = TypeVar("T")

#: How much the export worker lowers its priority (0..19; 19 is the lowest).
EXPORT_NICE = 10
#: How many finished jobs' spans the queue keeps (for the benchmark and the tests).
SPAN_HISTORY = 100


@dataclass(frozen=True)
class JobSpan:
    """When one job ran and where: ``time.monotonic()`` at its start and end (system-wide on Linux,
    so comparable between the server and the worker process), the worker's pid and niceness."""

    start: float
    end: float
    pid: int
    nice: int | None


def _lower_priority(increment: int) -> None:
    """Lower this worker's priority (a process's, or on Linux a thread's); a no-op without ``nice``."""
    nice = getattr(os, "nice", None)
    if nice is None or increment <= 0:
        return
    try:
        nice(increment)
    except OSError:  # not permitted in this container or OS: run at normal priority
        log.debug("os.nice(%d) failed; exports run at normal priority", increment)


def _niceness() -> int | None:
    """This thread's niceness (Linux: per thread), None where the OS cannot tell."""
    getpriority = getattr(os, "getpriority", None)
    if getpriority is None:
        return None
    try:
        return int(getpriority(os.PRIO_PROCESS, threading.get_native_id()))
    except OSError:
        return None


def _ready() -> int:
    """The first job of every worker process: it started and can run jobs."""
    return os.getpid()


def _call(fn: Callable[..., T], args: tuple[Any, ...], kwargs: dict[str, Any]) -> tuple[T, JobSpan]:
    """Run one job in the worker and say when it ran."""
    start = time.monotonic()
    value = fn(*args, **kwargs)
    return value, JobSpan(start, time.monotonic(), os.getpid(), _niceness())


class ExportQueue:
    """Submitted jobs run one at a time, in order, in one low-priority worker.

    Parameters
    ----------
    nice : int
        Priority decrease of the worker (:data:`EXPORT_NICE`).
    processes : bool
        True: the worker is a process of its own (the jobs and their arguments must pickle);
        False: a thread of this process.
    """

    def __init__(self, nice: int = EXPORT_NICE, *, processes: bool = True) -> None:
        self._nice = nice
        self._processes = processes
        self._lock = threading.Lock()
        self._executor: Executor | None = None
        self._unfinished = 0
        self.done = 0  # jobs finished (with a result or an error)
        self.spans: collections.deque[JobSpan] = collections.deque(maxlen=SPAN_HISTORY)
        self._never_started: set[int] = set()  # id() of worker processes whose first job failed

    @property
    def processes(self) -> bool:
        """True while the jobs run in a worker process (False after a fallback to a thread)."""
        return self._processes

    def _start(self) -> Executor:
        """A new worker (call with the lock held); a process's first job is :func:`_ready`."""
        if not self._processes:
            return ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="wmr-export", initializer=_lower_priority, initargs=(self._nice,)
            )
        executor = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_lower_priority,
            initargs=(self._nice,),
        )
        executor.submit(_ready).add_done_callback(lambda f: self._probed(f, executor))
        return executor

    def _probed(self, probe: Future[int], executor: Executor) -> None:
        """A worker process that could not run its first job never will: use a thread from now on."""
        if probe.cancelled() or probe.exception() is None:
            return
        log.warning("the export worker process did not start (%s); exports run on a thread", probe.exception())
        with self._lock:
            self._processes = False
            if self._executor is executor:
                self._executor = None
            self._never_started.add(id(executor))

    def _submit(self, job: tuple[Callable[..., Any], tuple[Any, ...], dict[str, Any]], future: Future[Any]) -> None:
        fn, args, kwargs = job
        with self._lock:
            if self._executor is None:
                self._executor = self._start()
            try:
                inner = self._executor.submit(_call, fn, args, kwargs)
            except BrokenProcessPool:  # the worker died since the last job: start another one
                self._executor = self._start()
                inner = self._executor.submit(_call, fn, args, kwargs)
            executor = self._executor
        inner.add_done_callback(lambda f: self._finish(f, future, job, executor))

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        """Queue ``fn(*args, **kwargs)``; its future holds the result or the exception. The worker
        starts on first use, and again after it died (the job it was running fails)."""
        future: Future[T] = Future()
        with self._lock:
            self._unfinished += 1
        self._submit((fn, args, kwargs), future)
        return future

    def _finish(
        self,
        inner: Future[tuple[T, JobSpan]],
        future: Future[T],
        job: tuple[Callable[..., Any], tuple[Any, ...], dict[str, Any]],
        executor: Executor,
    ) -> None:
        exc = None if inner.cancelled() else inner.exception()
        if isinstance(exc, BrokenProcessPool) and id(executor) in self._never_started:
            self._submit(job, future)  # it never ran: the worker died before its first job
            return
        with self._lock:
            self._unfinished -= 1
            self.done += 1
            if isinstance(exc, BrokenProcessPool) and self._executor is executor:
                self._executor = None  # the next job starts a new worker
        if inner.cancelled():  # the queue stopped before the job ran
            future.cancel()
            return
        if not future.set_running_or_notify_cancel():
            return
        if exc is not None:
            future.set_exception(exc)
            return
        value, span = inner.result()
        self.spans.append(span)
        future.set_result(value)

    @property
    def pending(self) -> int:
        """Jobs waiting (not counting the one running)."""
        with self._lock:
            return max(self._unfinished - 1, 0)

    def stop(self, timeout: float = 5.0) -> None:
        """Let the queued jobs finish (waiting up to ``timeout`` s), then end the worker."""
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is None:
            return
        deadline = time.monotonic() + timeout
        while self._unfinished and time.monotonic() < deadline:
            time.sleep(0.01)  # polled until a deadline: shutdown(wait=True) has no timeout
        executor.shutdown(wait=False, cancel_futures=True)


_SHARED: ExportQueue | None = None
_SHARED_LOCK = threading.Lock()


def export_queue() -> ExportQueue:
    """The process's one export queue (shared by every tab of every server)."""
    global _SHARED
    with _SHARED_LOCK:
        if _SHARED is None:
            _SHARED = ExportQueue()
        return _SHARED
