"""Hand freed memory back to the operating system now and then (glibc ``malloc_trim``).

``wmr_core.warm_up()`` asks glibc to keep freed heap for reuse (a run is ~1.9 ms faster without
fresh page faults; see ``wmr_core.memory``). In a long-running server with many threads (viser's
pool, the simulation pool) every malloc arena keeps its own high-water mark, so the lab also
releases free pages every few seconds and after a session closes (throttled): a run pays at most
one round of page faults per interval. Outside glibc this is a no-op.
"""

from __future__ import annotations

import threading
import time

from wmr_core.memory import release_freed_memory as trim

__all__ = ["trim", "Trimmer"]


class Trimmer:
    """``trim()`` every ``interval`` s on a daemon thread, and on request (at most every
    ``min_gap`` s)."""

    def __init__(self, interval: float = 10.0, min_gap: float = 1.0) -> None:
        self.interval = interval
        self.min_gap = min_gap
        self.count = 0
        self._last = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="wmr-trim", daemon=True)
        self._thread.start()

    def request(self) -> None:
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self.interval)
            self._wake.clear()
            if self._stop.is_set():
                return
            gap = self.min_gap - (time.monotonic() - self._last)
            if gap > 0 and self._stop.wait(gap):
                return
            trim()
            self._last = time.monotonic()
            self.count += 1
