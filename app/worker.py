"""A latest-wins background worker: one thread, at most one pending job.

While a job runs, new submissions replace the pending one (the replaced job is counted as
``dropped`` and never runs), so a dragged slider never builds a queue of stale simulations.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["LatestWinsWorker", "WorkerStats"]

log = logging.getLogger(__name__)


@dataclass
class WorkerStats:
    submitted: int = 0
    started: int = 0
    completed: int = 0
    failed: int = 0
    dropped: int = 0  # replaced while pending: stale, never computed


class LatestWinsWorker:
    """Run ``handler(job)`` on a dedicated thread, newest job first, stale ones dropped.

    ``handler`` exceptions are passed to ``on_error(job, exc)`` (and logged), never lost.
    """

    def __init__(
        self,
        handler: Callable[[Any], None],
        on_error: Callable[[Any, BaseException], None] | None = None,
        name: str = "wmr-worker",
    ) -> None:
        self._handler = handler
        self._on_error = on_error
        self._cond = threading.Condition()
        self._pending: Any = None
        self._has_pending = False
        self._busy = False
        self._stopped = False
        self.stats = WorkerStats()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    # -- public ---------------------------------------------------------------------------
    def submit(self, job: Any) -> None:
        with self._cond:
            if self._stopped:
                return
            if self._has_pending:
                self.stats.dropped += 1
            self._pending = job
            self._has_pending = True
            self.stats.submitted += 1
            self._cond.notify_all()

    def has_pending(self) -> bool:
        with self._cond:
            return self._has_pending

    def idle(self) -> bool:
        with self._cond:
            return not self._has_pending and not self._busy

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until nothing is pending or running; True if that happened in time."""
        with self._cond:
            return self._cond.wait_for(
                lambda: self._stopped or (not self._has_pending and not self._busy), timeout
            )

    def stop(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._stopped = True
            self._has_pending = False
            self._pending = None
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # -- thread ---------------------------------------------------------------------------
    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._stopped or self._has_pending)
                if self._stopped:
                    self._cond.notify_all()
                    return
                job = self._pending
                self._pending = None
                self._has_pending = False
                self._busy = True
                self.stats.started += 1
            try:
                self._handler(job)
                ok = True
            except BaseException as exc:  # noqa: BLE001 - reported, never lost
                ok = False
                log.exception("worker job failed")
                if self._on_error is not None:
                    try:
                        self._on_error(job, exc)
                    except Exception:  # noqa: BLE001
                        log.exception("worker error handler failed")
            with self._cond:
                self._busy = False
                if ok:
                    self.stats.completed += 1
                else:
                    self.stats.failed += 1
                self._cond.notify_all()
