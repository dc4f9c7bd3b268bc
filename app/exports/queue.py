"""The server's export queue: one thread for every tab, at a low priority, outside the simulation pool.

Exports (an HTML replay, a video, chart images) take hundreds of milliseconds of CPU each. They run
one at a time on this thread, never on a GUI callback and never in the simulation pool, and the
thread lowers its own priority (``os.nice`` on Linux lowers the calling thread only), so that
sliders and runs of every tab stay responsive while exports run back to back.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

__all__ = ["EXPORT_NICE", "ExportQueue", "export_queue"]

log = logging.getLogger(__name__)

T = TypeVar("T")

#: How much the export thread lowers its priority (0..19; 19 is the lowest).
EXPORT_NICE = 10


def _lower_priority(increment: int) -> None:
    """Lower this thread's priority (Linux: per thread); a no-op where the OS has no ``nice``."""
    nice = getattr(os, "nice", None)
    if nice is None or increment <= 0:
        return
    try:
        nice(increment)
    except OSError:  # not permitted in this container or OS: run at normal priority
        log.debug("os.nice(%d) failed; exports run at normal priority", increment)


class ExportQueue:
    """One worker thread running submitted jobs in order, at a lower priority.

    Parameters
    ----------
    nice : int
        Priority decrease of the worker thread (:data:`EXPORT_NICE`).
    """

    def __init__(self, nice: int = EXPORT_NICE) -> None:
        self._nice = nice
        self._jobs: queue.Queue[tuple[Callable[[], Any], Future[Any]] | None] = queue.Queue()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.done = 0  # jobs finished (with a result or an error)

    def submit(self, fn: Callable[[], T]) -> Future[T]:
        """Queue ``fn``; its future holds the result or the exception. Starts the thread on first use."""
        future: Future[T] = Future()
        with self._lock:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="wmr-export", daemon=True)
                self._thread.start()
            self._jobs.put((fn, future))
        return future

    @property
    def pending(self) -> int:
        """Jobs waiting (not counting the one running)."""
        return self._jobs.qsize()

    def _run(self) -> None:
        _lower_priority(self._nice)
        while True:
            item = self._jobs.get()
            if item is None:
                return
            fn, future = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(fn())
            except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
                future.set_exception(exc)
            finally:
                self.done += 1

    def stop(self, timeout: float = 5.0) -> None:
        """Let the queued jobs finish, then end the thread."""
        with self._lock:
            thread = self._thread
            if thread is None:
                return
            self._jobs.put(None)
        thread.join(timeout)
        with self._lock:
            self._thread = None


_SHARED: ExportQueue | None = None
_SHARED_LOCK = threading.Lock()


def export_queue() -> ExportQueue:
    """The process's one export queue (shared by every tab of every server)."""
    global _SHARED
    with _SHARED_LOCK:
        if _SHARED is None:
            _SHARED = ExportQueue()
        return _SHARED
