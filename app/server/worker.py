"""Latest-wins simulation workers: at most one pending job per session.

While a job runs, new submissions replace the pending one (the replaced job is counted as
``dropped`` and never runs), so a dragged slider never builds a queue of stale simulations.

``SimPool`` + ``SessionSlot``: the server's shared, bounded pool (one thread per core by default)
serving every session's latest-wins slot (one pending job at most). The ready list holds each
session at most once (so it is bounded by the number of sessions), and a session never runs two
jobs at once (its runs are published in order).

Which ready session runs next: **settled first**. Each ready slot has a due time, the time of its
newest submission, but at most :data:`MAX_DEFER_S` after it entered the ready list; the slot
with the earliest due time runs first. A slot whose value has stopped changing (a slider
released: the value the student now waits for) keeps its due time, while one still being dragged
moves its own due time on with every change, so a class of dragging students gets its released
values answered first and the drags' intermediate runs from the time left over; no slot waits
more than :data:`MAX_DEFER_S` behind newer ones, so a long drag still shows runs as it goes
(docs/performance-history.md "Shared link"). A session's newest request always runs eventually: a
pending job keeps its session in the ready list (or re-enters it when the running job ends).
``LatestWinsWorker``: one session's slot on a one-thread pool of its own (tests, tools).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["MAX_DEFER_S", "LatestWinsWorker", "SessionSlot", "SimPool", "WorkerStats"]

log = logging.getLogger(__name__)

#: The longest a ready slot whose job keeps being replaced (a slider being dragged) is put behind
#: slots whose job has settled: after this long in the ready list it takes its turn by the time
#: it entered. Longer than the shared-link benchmark's drags (1-2.5 s): with 1 s, the dragging
#: slots, all deferred the full second under load, went before the released ones again
#: (docs/performance-history.md "Shared link").
MAX_DEFER_S = 3.0


@dataclass
class WorkerStats:
    submitted: int = 0
    started: int = 0
    completed: int = 0
    failed: int = 0
    dropped: int = 0  # replaced while pending: stale, never computed


Handler = Callable[[Any], None]
ErrorHandler = Callable[[Any, BaseException], None]


def _call(handler: Handler, on_error: ErrorHandler | None, job: Any) -> bool:
    """Run one job; an exception goes to ``on_error`` (and the log), never lost. True if it ran."""
    try:
        handler(job)
        return True
    except BaseException as exc:
        log.exception("worker job failed")
        if on_error is not None:
            try:
                on_error(job, exc)
            except Exception:
                log.exception("worker error handler failed")
        return False


class SessionSlot:
    """One session's latest-wins slot in a :class:`SimPool`: holds at most one pending job.

    A job submitted while another is pending replaces it (counted in ``stats.dropped``).
    """

    def __init__(self, pool: SimPool, handler: Handler, on_error: ErrorHandler | None = None, name: str = "") -> None:
        self._pool = pool
        self._cond = pool._cond
        self._handler = handler
        self._on_error = on_error
        self.name = name
        self._pending: Any = None
        self._has_pending = False
        self._busy = False
        self._queued = False
        self._queued_at = 0.0  # when the slot entered the ready list (the pool's clock)
        self._submitted_at = 0.0  # when its pending job was submitted
        self._stopped = False
        self.stats = WorkerStats()

    def _due(self) -> float:
        """When this ready slot is due (:data:`MAX_DEFER_S`): its newest submission, at most
        ``max_defer_s`` after it entered the ready list."""
        return min(self._submitted_at, self._queued_at + self._pool.max_defer_s)

    def submit(self, job: Any) -> None:
        """Make ``job`` the pending one (replacing any other) and queue the slot for a thread."""
        with self._cond:
            if self._stopped or self._pool._stopped:
                return
            if self._has_pending:
                self.stats.dropped += 1
            self._pending = job
            self._has_pending = True
            self._submitted_at = self._pool.clock()
            self.stats.submitted += 1
            if not self._busy and not self._queued:
                self._pool._enqueue(self)
            self._cond.notify_all()

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no job is pending or running (or the slot stopped); False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: self._stopped or (not self._has_pending and not self._busy), timeout)

    def stop(self, timeout: float = 5.0) -> None:
        """Drop the pending job, leave the ready list, wait (bounded) for a running job to end."""
        with self._cond:
            self._stopped = True
            self._has_pending = False
            self._pending = None
            if self._queued:
                self._queued = False
                try:
                    self._pool._ready.remove(self)
                except ValueError:
                    pass
            self._cond.notify_all()
            if threading.current_thread() not in self._pool._threads:
                self._cond.wait_for(lambda: not self._busy, timeout)

    @property
    def alive(self) -> bool:
        """True while this slot can still run jobs (not stopped) or one is running."""
        with self._cond:
            return not self._stopped or self._busy


class SimPool:
    """A bounded pool of simulation threads shared by every session of a server, serving the
    settled slots first (module docstring; ``max_defer_s``: :data:`MAX_DEFER_S`; ``clock``: the
    seconds the due times are read on, a test's own)."""

    def __init__(
        self,
        size: int | None = None,
        name: str = "wmr-pool",
        *,
        max_defer_s: float = MAX_DEFER_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.size = max(1, int(size or os.cpu_count() or 2))
        self.max_defer_s = float(max_defer_s)
        self.clock = clock
        self._cond = threading.Condition()
        self._ready: list[SessionSlot] = []
        self._stopped = False
        self.busy = 0
        self._threads = [threading.Thread(target=self._loop, name=f"{name}-{i}", daemon=True) for i in range(self.size)]
        for t in self._threads:
            t.start()

    def slot(self, handler: Handler, on_error: ErrorHandler | None = None, name: str = "") -> SessionSlot:
        """A new session's latest-wins slot served by this pool's threads."""
        return SessionSlot(self, handler, on_error, name)

    @property
    def ready_len(self) -> int:
        """Slots waiting for a thread (each at most once)."""
        with self._cond:
            return len(self._ready)

    @property
    def threads_alive(self) -> int:
        """The pool's threads still running (all of them until :meth:`stop`)."""
        return sum(1 for t in self._threads if t.is_alive())

    def stop(self, timeout: float = 5.0) -> None:
        """End the threads once their running jobs return; pending jobs never run."""
        with self._cond:
            self._stopped = True
            for q in self._ready:
                q._queued = False
            self._ready.clear()
            self._cond.notify_all()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(timeout)

    def _enqueue(self, slot: SessionSlot) -> None:
        """Put ``slot`` in the ready list (the caller holds the condition)."""
        slot._queued = True
        slot._queued_at = self.clock()
        self._ready.append(slot)

    def _next_ready(self) -> SessionSlot:
        """Take the ready slot due first (the caller holds the condition; the list is not empty).
        A scan: the list holds each session at most once."""
        i = min(range(len(self._ready)), key=lambda k: self._ready[k]._due())
        return self._ready.pop(i)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._stopped or self._ready)
                if self._stopped:
                    return
                q = self._next_ready()
                q._queued = False
                job = q._pending
                q._pending = None
                q._has_pending = False
                q._busy = True
                q.stats.started += 1
                self.busy += 1
            ok = _call(q._handler, q._on_error, job)
            del job
            with self._cond:
                self.busy -= 1
                q._busy = False
                if ok:
                    q.stats.completed += 1
                else:
                    q.stats.failed += 1
                if q._has_pending and not q._stopped and not q._queued and not self._stopped:
                    self._enqueue(q)
                self._cond.notify_all()
            del q  # an idle thread must not keep the last session alive (it holds its handler)


class LatestWinsWorker(SessionSlot):
    """Run ``handler(job)`` on a dedicated thread, newest job first, stale ones dropped.

    One session's slot on a pool of its own with one thread (``--workers 0``, tests, tools), so
    the latest-wins rules are the pool's. ``handler`` exceptions go to ``on_error(job, exc)`` (and
    the log), never lost.
    """

    def __init__(
        self,
        handler: Handler,
        on_error: ErrorHandler | None = None,
        name: str = "wmr-worker",
    ) -> None:
        super().__init__(SimPool(1, name=name), handler, on_error, name)

    def stop(self, timeout: float = 5.0) -> None:
        super().stop(timeout)
        self._pool.stop(timeout)

    @property
    def alive(self) -> bool:
        """True while the worker's thread runs."""
        return self._pool.threads_alive > 0
