"""The server process's CPU by what its threads do: where a run's server-side cost goes.

A class's CPU per run delivered (docs/performance.md "Capacity: the next step") is the run worker's
and the server's; the server's is spread over threads whose names say little (viser's event loop
thread is unnamed). :func:`thread_cpu_by_role` sums each thread's own CPU
clock (``pthread_getcpuclockid``) into a few roles, so ``LabServer.stats()`` can say, and a
benchmark can difference two snapshots of it:

* ``event_loop``: viser's websocket loop (taking in every tab's changes, sending every message);
* ``pool``: the lab's run pool (the runs a tab prepares itself, and every run's publishing);
* ``worker_io``: handing runs to the run worker and reading them back: the pool's threads do it
  themselves (app/server/run_process.py), which count that CPU, so it is moved out of ``pool``;
* ``other``: the rest (players, stores, viser's callback threads, the main thread's start-up).

A thread that ended took its CPU with it: the roles only ever count the threads alive now. On a
platform without per-thread CPU clocks every role reads 0.
"""

from __future__ import annotations

import threading
import time

__all__ = ["ROLES", "thread_cpu_by_role"]

ROLES = ("event_loop", "pool", "worker_io", "other")


def _role(thread: threading.Thread, loop_ident: int | None, pool_prefix: str) -> str:
    if thread.ident is not None and thread.ident == loop_ident:
        return "event_loop"
    if thread.name.startswith(pool_prefix):
        return "pool"
    return "other"


def _cpu_s(ident: int) -> float:
    try:
        return time.clock_gettime(time.pthread_getcpuclockid(ident))
    except (AttributeError, OSError):  # no per-thread clocks here, or the thread has just ended
        return 0.0


def thread_cpu_by_role(
    loop_ident: int | None, pool_prefix: str = "wmr-pool", worker_io_s: float = 0.0
) -> dict[str, float]:
    """Seconds of CPU the process's live threads have used, summed by role (module docstring);
    ``loop_ident``: the event loop thread's ``threading.get_ident()`` (None: not known yet);
    ``worker_io_s``: the pool threads' seconds of it that were the run worker's input and output."""
    out = dict.fromkeys(ROLES, 0.0)
    for thread in threading.enumerate():
        if thread.ident is not None:
            out[_role(thread, loop_ident, pool_prefix)] += _cpu_s(thread.ident)
    moved = min(max(worker_io_s, 0.0), out["pool"])
    out["pool"] -= moved
    out["worker_io"] += moved
    return out
