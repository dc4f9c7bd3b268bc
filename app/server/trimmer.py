"""The periodic trimmer: hand the memory of closed sessions and finished runs back to the OS.

Two things keep memory that is no longer used:

* **Reference cycles.** A session and its GUI handles refer to each other (the handles' callbacks
  are the session's methods), so a closed session is freed only by Python's cyclic garbage
  collector. Left to itself, the collector's full pass came every two minutes or so in the soak,
  and by then some sixty closed sessions (even after ``Session.close`` has dropped its run) had
  piled up: a sawtooth of memory. So :func:`release` runs the collector first. The server
  freezes its start-up objects (:func:`freeze_startup_objects`), which makes a full pass cheap
  (figures: docs/performance-history.md).
* **glibc's heaps.** The lab server opts in to keeping freed heap for reuse
  (:func:`wmr_core.memory.keep_freed_memory`: a run pays no fresh page faults). In a long-running server with many threads every malloc arena keeps its own
  high-water mark, so :func:`release` then calls ``malloc_trim`` (a no-op outside glibc).

The :class:`Trimmer` runs the collector only after a session closes (throttled): a full pass
with 30 live sessions holds the interpreter lock long enough (docs/performance-history.md) to be
a stall every session's runs wait through, and between closes it finds nothing to free. A closed
session that something still held when that pass ran (an abandoned download still encoding)
becomes garbage later, with no close left to ask for a pass: while its owner says one lingers, the
trimmer runs the collector again every interval. It hands
free heap pages back every few seconds (``malloc_trim`` releases the lock), so a run pays at most
one round of page faults per interval.
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Callable

from wmr_core.memory import release_freed_memory

__all__ = ["freeze_startup_objects", "release", "Trimmer"]


def freeze_startup_objects() -> int:
    """Move every object alive now (modules, compiled kernels, the warm-up run) out of the cyclic
    collector's reach for good: they never become garbage, and later full passes then only walk
    what sessions allocate. Process-wide: an object frozen here is never collected, so call it at
    start-up, once the long-lived objects exist (``LabServer`` does). Returns how many were frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def release() -> None:
    """Free unreachable cycles (closed sessions) now, then return free heap pages to the OS."""
    gc.collect()
    release_freed_memory()


class Trimmer:
    """On a daemon thread: :func:`release` on request (a session closed; at most every ``min_gap``
    s), and free heap pages back to the OS every ``interval`` s. ``lingering``: True while a closed
    session is still in memory; each interval then runs :func:`release` as if requested."""

    def __init__(
        self, interval: float = 10.0, min_gap: float = 1.0, lingering: Callable[[], bool] | None = None
    ) -> None:
        self.interval = interval
        self.min_gap = min_gap
        self._lingering = lingering
        self.count = 0
        self._last = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._collect = False  # a session closed since the last release: its cycles are garbage
        self._thread = threading.Thread(target=self._loop, name="wmr-trim", daemon=True)
        self._thread.start()

    def request(self) -> None:
        """Collect closed sessions' cycles soon (and return the heap)."""
        self._collect = True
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
            if not self._collect and not (self._lingering is not None and self._lingering()):
                release_freed_memory()
                continue
            gap = self.min_gap - (time.monotonic() - self._last)
            if gap > 0 and self._stop.wait(gap):
                return
            self._collect = False
            release()
            self._last = time.monotonic()
            self.count += 1
