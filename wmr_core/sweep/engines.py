"""Where a sweep's runs execute: serially, on threads, or on a Dask cluster.

Every engine calls the same pure function, :func:`run_batch` (one point -> one row), and hands the
rows back through ``on_row`` as they finish, so progress, cancellation and partial results work the
same everywhere:

* ``"serial"``: one loop in the calling thread (the yardstick, and for tests);
* ``"threads"``: a thread pool, by default one thread per core. The compiled kernel releases the
  GIL, so runs overlap; the Python around it (validating the point, sampling the reference, the
  metrics) holds it, which bounds the speed-up (``bench/bench_sweep.py`` measures the share).
  ``executor=`` runs on a pool the caller owns (the lab's), ``max_concurrency`` bounds the runs in
  flight, so a sweep leaves room for interactive work;
* ``"dask"``: Dask distributed (``pip install -e ".[distributed]"``), on a ``LocalCluster`` of
  worker processes or on a running scheduler. Runs go in batches of 25 or more: Dask's per-task
  overhead (a few ms) is close to one run's cost. Each worker process loads the compiled kernel
  from numba's cache once, on its first batch.

Cancellation is a ``threading.Event``: no new run starts once it is set; the runs in flight finish
(a run is a few ms; a Dask batch well under a second) and their rows are kept.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ThreadPoolExecutor, wait
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..errors import ScenarioError, describe_error
from ..memory import keep_freed_memory
from ..results import SimulationResult
from ..scenario import Scenario
from ..simulation import simulate
from ..warm import warm_up
from .definition import Point, point_data
from .metrics import Metric

__all__ = [
    "ENGINES",
    "MIN_BATCH",
    "RowResult",
    "run_point",
    "run_batch",
    "decimate",
    "ensure_warm",
    "prepare_worker",
    "run_serial",
    "run_threads",
    "run_dask",
    "lower_thread_priority",
]

ENGINES = ("threads", "serial", "dask")
#: Fewest runs per Dask task (its per-task overhead is a few ms, about one run).
MIN_BATCH = 25

#: What one point gives: its index, its row (varied values, status, reason, metrics) and its
#: decimated series (None unless asked for, or when it did not run).
RowResult = tuple[int, dict[str, Any], dict[str, np.ndarray] | None]

_warm_lock = threading.Lock()
_warm = False
_worker_ready = False  # this process opted in to keeping freed memory (prepare_worker)


def ensure_warm() -> None:
    """Load the compiled kernel in this process once (:func:`wmr_core.warm_up`), thread-safely."""
    global _warm
    if _warm:
        return
    with _warm_lock:
        if not _warm:
            warm_up()
            _warm = True


def decimate(result: SimulationResult, points: int) -> dict[str, np.ndarray]:
    """At most ``points`` evenly spaced samples of the path: ``t``, ``x``, ``y`` (first and last kept)."""
    n = result.t.size
    idx = np.unique(np.linspace(0, n - 1, min(points, n)).round().astype(np.intp))
    return {"t": result.t[idx], "x": result.state[idx, 0], "y": result.state[idx, 1]}


def _nan_metrics(metrics: Sequence[Metric]) -> dict[str, float]:
    return {m.name: math.nan for m in metrics}


def run_point(base_data: Mapping[str, Any], point: Point, metrics: Sequence[Metric], series: int = 0) -> RowResult:
    """Validate and run one point; never raises.

    The row's ``status`` is the run's (``completed``, ``reversed``, ``not_finite``,
    ``steering_limit``; :data:`wmr_core.results.STATUSES`), ``"invalid"`` for a point whose
    scenario is refused (by validation or by :func:`~wmr_core.simulate`'s checks), or ``"error"``
    for anything else that went wrong (a bug: its reason names the exception). ``reason`` is the
    one-line why (``""`` for a completed run); metrics are ``nan`` where there is no run.
    """
    index, values = point
    row: dict[str, Any] = dict(values)
    try:
        scenario = Scenario.model_validate(point_data(base_data, values))
        result = simulate(scenario)
    except (ValidationError, ScenarioError, ValueError) as exc:
        row.update(status="invalid", reason=describe_error(exc), **_nan_metrics(metrics))
        return index, row, None
    except Exception as exc:  # noqa: BLE001 - one bad run is a row with its reason, never the sweep's crash
        row.update(status="error", reason=f"{type(exc).__name__}: {exc}", **_nan_metrics(metrics))
        return index, row, None
    row.update(status=result.status, reason=result.reason or "")
    for metric in metrics:
        try:
            row[metric.name] = metric(result)
        except Exception as exc:  # noqa: BLE001 - a failing metric marks its row, the others still count
            row[metric.name] = math.nan
            row["status"] = "error"
            row["reason"] = f"metric {metric.name}: {type(exc).__name__}: {exc}"
    return index, row, decimate(result, series) if series else None


def run_batch(
    base_data: Mapping[str, Any], points: Sequence[Point], metrics: Sequence[Metric], series: int = 0
) -> list[RowResult]:
    """:func:`run_point` for each point, after loading the kernel once in this process (a Dask task).

    A Dask worker process exists to run simulations, so it also opts in to keeping freed memory for
    reuse (:func:`wmr_core.keep_freed_memory`), as the lab server does: each run then reuses the last
    one's pages instead of faulting fresh ones in.
    """
    prepare_worker()
    return [run_point(base_data, p, metrics, series) for p in points]


def lower_thread_priority(nice: int) -> None:
    """Lower the calling thread's CPU priority by ``nice`` (Linux: a thread's own nice value).

    On Linux ``setpriority(PRIO_PROCESS, tid)`` applies to one thread, so a sweep's own threads
    yield to the lab's sliders without touching the rest of the process; elsewhere it is skipped.
    """
    if nice <= 0 or not hasattr(os, "setpriority"):
        return
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except OSError:  # not permitted or not supported: run at the normal priority
        pass


OnRow = Callable[[RowResult], None]


def run_serial(
    base_data: Mapping[str, Any],
    points: Iterable[Point],
    metrics: Sequence[Metric],
    series: int,
    on_row: OnRow,
    cancel: threading.Event,
) -> None:
    """Every point in the calling thread, stopping before the next point once ``cancel`` is set."""
    ensure_warm()
    for point in points:
        if cancel.is_set():
            return
        on_row(run_point(base_data, point, metrics, series))


def run_threads(
    base_data: Mapping[str, Any],
    points: Iterable[Point],
    metrics: Sequence[Metric],
    series: int,
    on_row: OnRow,
    cancel: threading.Event,
    *,
    workers: int | None = None,
    executor: Executor | None = None,
    max_concurrency: int | None = None,
    nice: int = 0,
) -> None:
    """The points on a thread pool, at most ``max_concurrency`` in flight (default: the workers).

    With ``executor`` the runs go to that pool (the lab's), interleaved with its other work since
    only ``max_concurrency`` of them are queued at a time; otherwise a pool of ``workers`` threads
    (default ``os.cpu_count()``), each lowered by ``nice``, lives for this sweep. Rows are handed
    to ``on_row`` in the calling thread, in the order they finish.
    """
    ensure_warm()
    n_workers = workers or os.cpu_count() or 1
    own = executor is None
    pool = executor or ThreadPoolExecutor(n_workers, "wmr-sweep", initializer=lower_thread_priority, initargs=(nice,))
    limit = max(1, max_concurrency or n_workers)
    pending: set[Future[RowResult]] = set()
    todo = iter(points)
    try:
        while True:
            while len(pending) < limit and not cancel.is_set():
                point = next(todo, None)
                if point is None:
                    break
                pending.add(pool.submit(run_point, base_data, point, metrics, series))
            if not pending:
                return
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                on_row(future.result())
    finally:
        for future in pending:  # cancelled or interrupted: keep the rows of the runs in flight
            if not future.cancel():
                on_row(future.result())
        if own:
            pool.shutdown(wait=True)


def _batches(points: Iterable[Point], size: int) -> Iterable[list[Point]]:
    batch: list[Point] = []
    for point in points:
        batch.append(point)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def batch_size_for(total: int, workers: int, requested: int | None = None) -> int:
    """Runs per Dask task: ``requested``, else about four tasks per worker but never below 25."""
    if requested is not None:
        return max(1, requested)
    return max(MIN_BATCH, math.ceil(total / max(1, 4 * workers)))


def prepare_worker() -> None:
    """Make this process a simulation worker, once: keep freed memory for reuse, load the kernel.

    A Dask nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``, so without the opt-in
    every run hands its arrays' pages back to the system and faults them in again, and a worker
    ran a batch markedly slower than the same rows in one process (docs/performance-history.md).
    """
    global _worker_ready
    if not _worker_ready:
        keep_freed_memory()
        _worker_ready = True
    ensure_warm()


def warm_workers(client: Any, nice: int = 0) -> None:
    """Prepare every worker of ``client`` now (:func:`prepare_worker`; and lower their priority by ``nice``)."""
    client.run(prepare_worker)
    if nice > 0:
        client.run(os.nice, nice)


def connect(client_class: Any, scheduler: str) -> Any:
    """A ``Client`` of the scheduler at ``scheduler``; one that cannot be reached (after Dask's
    connect timeout, ``distributed.comm.timeouts.connect``, 30 s by default) or a malformed
    address is a :class:`ScenarioError` naming ``--scheduler``."""
    try:
        return client_class(scheduler)
    except (OSError, ValueError, TimeoutError) as exc:  # "Timed out trying to connect ...", "missing port number"
        reason = str(exc).replace("\n", " ") or type(exc).__name__
        raise ScenarioError("--scheduler", f"cannot reach the Dask scheduler at {scheduler!r}: {reason}") from None


def run_dask(
    base_data: Mapping[str, Any],
    points: Sequence[Point],
    metrics: Sequence[Metric],
    series: int,
    on_row: OnRow,
    cancel: threading.Event,
    *,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    nice: int = 0,
) -> None:
    """The points in batches on Dask: ``client``, else a scheduler at ``scheduler``
    (``"tcp://host:8786"``), else a ``LocalCluster`` of ``workers`` single-threaded processes
    (default one per core) that lives for this sweep.

    A script that starts a ``LocalCluster`` needs the ``if __name__ == "__main__":`` guard (its
    worker processes import the main module).
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ScenarioError("engine", "'dask' needs the distributed extra: pip install -e \".[distributed]\"") from None
    closers: list[Any] = []
    try:
        if client is None:
            if scheduler is not None:
                client = connect(Client, scheduler)
            else:
                n = workers or os.cpu_count() or 1
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
                closers.append(cluster)
                client = Client(cluster)
            closers.insert(0, client)
            warm_workers(client, nice)
        elif nice > 0:
            client.run(os.nice, nice)
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = batch_size_for(len(points), n_workers, batch_size)
        futures = [
            client.submit(run_batch, base_data, batch, metrics, series, pure=False) for batch in _batches(points, size)
        ]
        consumed: set[str] = set()
        for future in as_completed(futures):
            for row in future.result():
                on_row(row)
            consumed.add(future.key)
            if cancel.is_set():
                client.cancel([f for f in futures if not f.done()])
                for other in futures:  # finished meanwhile: their rows are kept too
                    if other.key not in consumed and other.status == "finished":
                        for row in other.result():
                            on_row(row)
                return
    finally:
        for closer in closers:
            closer.close()
