"""Sweeps: many runs of one scenario with some fields varied, as a table of metrics.

>>> import numpy as np
>>> from wmr_core import Scenario, sweep
>>> table = sweep(Scenario(), {"controller.lam": np.linspace(0.5, 10, 20), "payload": [0, 5, 10]})
>>> table.to_csv("fan.csv")                                          # doctest: +SKIP
>>> sweep(Scenario(), {"n": 1000, "seed": 1, "fields": {"payload": {"kind": "uniform", "low": 0, "high": 10}}})

``grid_or_samples`` is a grid (dotted field path -> values) or a samples definition
(:class:`~wmr_core.sweep.definition.Samples`); the definition is refused as a whole before
anything runs when it is malformed, while each point is validated on its own and an invalid point
or a failed run is a row with its reason. See ``docs/sweeps.md`` for the engines (threads, serial,
Dask on one machine or a cluster), the metrics and the command line ``wmr-lab sweep``.

For a GUI: run on the lab's pool with ``executor=`` and a small ``max_concurrency`` so sliders
keep priority; :func:`start_sweep` runs in the background and returns a :class:`SweepRun` to
cancel or wait on; ``series=200`` keeps each run's decimated path for a fan; ``on_row`` streams
rows as they finish.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError
from ..scenario import Scenario
from .definition import MAX_POINTS, Choice, Linspace, Normal, Samples, SweepDefinition, Uniform, parse_definition
from .engines import ENGINES, MIN_BATCH, RowResult, run_dask, run_serial, run_threads
from .metrics import METRICS, Metric, ideal_settling_lambda_t, ideal_settling_time
from .table import SweepTable

__all__ = [
    "sweep",
    "run_definition",
    "start_sweep",
    "SweepRun",
    "SweepProgress",
    "SweepTable",
    "SweepDefinition",
    "parse_definition",
    "Samples",
    "Uniform",
    "Normal",
    "Choice",
    "Linspace",
    "METRICS",
    "Metric",
    "ENGINES",
    "MIN_BATCH",
    "MAX_POINTS",
    "ideal_settling_time",
    "ideal_settling_lambda_t",
]


@dataclass(frozen=True)
class SweepProgress:
    """How far a sweep is: ``done`` of ``total`` rows after ``elapsed`` s, ``eta`` s left (None at first)."""

    done: int
    total: int
    elapsed: float

    @property
    def rate(self) -> float:
        """Rows per second so far."""
        return self.done / self.elapsed if self.elapsed > 0 else 0.0

    @property
    def eta(self) -> float | None:
        """Seconds left at the rate so far; None before the first row."""
        return (self.total - self.done) / self.rate if self.done and self.rate > 0 else None


def _definition(base_scenario: Scenario | Mapping[str, Any], grid_or_samples: Any, **extra: Any) -> SweepDefinition:
    base = base_scenario.model_dump() if isinstance(base_scenario, Scenario) else dict(base_scenario)
    if isinstance(grid_or_samples, Samples):
        grid_or_samples = grid_or_samples.model_dump()
    if isinstance(grid_or_samples, Mapping) and "fields" in grid_or_samples and "n" in grid_or_samples:
        return parse_definition({"base": base, "samples": grid_or_samples, **extra})
    if isinstance(grid_or_samples, Mapping):
        return parse_definition({"base": base, "grid": dict(grid_or_samples), **extra})
    raise ScenarioError(
        "grid", f"must be a mapping of field paths to values, or samples; got {type(grid_or_samples).__name__}"
    )


def sweep(
    base_scenario: Scenario | Mapping[str, Any],
    grid_or_samples: Mapping[str, Any] | Samples,
    metrics: Iterable[str] | None = None,
    engine: str = "threads",
    *,
    series: int = 0,
    workers: int | None = None,
    executor: Executor | None = None,
    max_concurrency: int | None = None,
    nice: int = 0,
    scheduler: str | None = None,
    client: Any = None,
    batch_size: int | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    on_row: Callable[[RowResult], None] | None = None,
    cancel: threading.Event | None = None,
) -> SweepTable:
    """Run ``base_scenario`` at every point of a grid or of seeded samples; one row per point.

    Parameters
    ----------
    base_scenario : Scenario or dict
        What every point starts from.
    grid_or_samples : dict or Samples
        A grid ``{"controller.lam": [...], "payload": [0, 5, 10]}`` (values: lists, arrays or
        ``{"start", "stop", "num"}``), or samples ``{"n": 1000, "seed": 1, "fields": {path:
        {"kind": "uniform"|"normal"|"choice", ...}}}`` (:mod:`wmr_core.sweep.definition`).
    metrics : iterable of str, optional
        Metric names of :data:`METRICS` (default all: peak and final error, 2 % settling time,
        peak torques, energy used).
    engine : {"threads", "serial", "dask"}
        See :mod:`wmr_core.sweep.engines`.
    series : int
        Keep each run's path decimated to this many points (``table.series``); 0 keeps none.
    workers : int, optional
        Threads, or processes of a local Dask cluster (default: one per core).
    executor : Executor, optional
        ``"threads"`` only: run on this pool (the lab's) instead of a pool of the sweep's own.
    max_concurrency : int, optional
        ``"threads"`` only: at most this many runs in flight at once (interactive priority).
    nice : int
        Lower the priority of the sweep's own threads (Linux) or the Dask workers by this much.
    scheduler : str, optional
        ``"dask"``: a running scheduler's address (``"tcp://host:8786"``); default a ``LocalCluster``.
    client : distributed.Client, optional
        ``"dask"``: an existing client (its workers are used as they are).
    batch_size : int, optional
        ``"dask"``: runs per task (default about four tasks per worker, at least 25).
    progress : callable, optional
        Called with a :class:`SweepProgress` after each row (in the calling thread).
    on_row : callable, optional
        Called with ``(index, row, series)`` as each row finishes (in the calling thread).
    cancel : threading.Event, optional
        Set it to stop: no new run starts, the rows that finished are kept (``table.complete``
        is then False).

    Returns
    -------
    SweepTable
        Rows in point order.

    Raises
    ------
    ScenarioError or pydantic.ValidationError
        A malformed definition (unknown field path, empty range, ``n = 0``, unknown distribution
        or metric, unknown engine), before any run.
    """
    definition = _definition(
        base_scenario, grid_or_samples, metrics=None if metrics is None else list(metrics), series=series
    )
    return run_definition(
        definition,
        engine,
        workers=workers,
        executor=executor,
        max_concurrency=max_concurrency,
        nice=nice,
        scheduler=scheduler,
        client=client,
        batch_size=batch_size,
        progress=progress,
        on_row=on_row,
        cancel=cancel,
    )


def run_definition(
    definition: SweepDefinition,
    engine: str = "threads",
    *,
    workers: int | None = None,
    executor: Executor | None = None,
    max_concurrency: int | None = None,
    nice: int = 0,
    scheduler: str | None = None,
    client: Any = None,
    batch_size: int | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    on_row: Callable[[RowResult], None] | None = None,
    cancel: threading.Event | None = None,
) -> SweepTable:
    """:func:`sweep` of a parsed :class:`SweepDefinition` (a ``SWEEP.json``); same parameters."""
    if engine not in ENGINES:
        raise ScenarioError("engine", f"must be one of {', '.join(ENGINES)}, got {engine!r}")
    if workers is not None and not 1 <= workers <= 1024:
        raise ScenarioError("workers", f"must be between 1 and 1024, got {workers}")
    if max_concurrency is not None and max_concurrency < 1:
        raise ScenarioError("max_concurrency", f"must be at least 1, got {max_concurrency}")
    if not 0 <= nice <= 19:
        raise ScenarioError("nice", f"must be between 0 and 19, got {nice}")
    chosen = METRICS.select(definition.metrics)
    base_data = definition.base_scenario().model_dump()
    stop = cancel or threading.Event()
    table = SweepTable(
        parameters=definition.parameters,
        metrics=tuple(m.name for m in chosen),
        total=definition.size,
        engine=engine,
    )
    found: list[RowResult] = []
    started = time.perf_counter()

    def collect(result: RowResult) -> None:
        found.append(result)
        if on_row is not None:
            on_row(result)
        if progress is not None:
            progress(SweepProgress(len(found), table.total, time.perf_counter() - started))

    args = (base_data, definition.points(), chosen, definition.series, collect, stop)
    try:
        if engine == "serial":
            run_serial(*args)
        elif engine == "threads":
            run_threads(*args, workers=workers, executor=executor, max_concurrency=max_concurrency, nice=nice)
        else:
            points = list(definition.points())
            run_dask(
                base_data,
                points,
                chosen,
                definition.series,
                collect,
                stop,
                client=client,
                scheduler=scheduler,
                workers=workers,
                batch_size=batch_size,
                nice=nice,
            )
    finally:  # also on Ctrl+C: the table holds what finished
        found.sort(key=lambda r: r[0])
        table.rows = [{"index": i, **row} for i, row, _ in found]
        table.series = [s for _, _, s in found]
        table.elapsed = time.perf_counter() - started
    return table


class SweepRun:
    """A sweep running in a background thread (for a GUI): cancel it, wait for it, watch it.

    Parameters are those of :func:`sweep`; ``progress`` and ``on_row`` are called from the
    background thread.
    """

    def __init__(self, base_scenario: Scenario | Mapping[str, Any], grid_or_samples: Any, **kwargs: Any) -> None:
        self.cancel_event = threading.Event()
        self.progress: SweepProgress | None = None
        self.table: SweepTable | None = None
        self.error: BaseException | None = None
        user_progress = kwargs.pop("progress", None)
        self._done = threading.Event()

        def track(p: SweepProgress) -> None:
            self.progress = p
            if user_progress is not None:
                user_progress(p)

        # Malformed definitions are refused here, in the caller's thread, before the thread starts.
        self.definition = _definition(
            base_scenario,
            grid_or_samples,
            metrics=kwargs.pop("metrics", None),
            series=kwargs.pop("series", 0),
        )
        self._thread = threading.Thread(target=self._run, args=(kwargs, track), name="wmr-sweep-run", daemon=True)
        self._thread.start()

    def _run(self, kwargs: dict[str, Any], track: Callable[[SweepProgress], None]) -> None:
        try:
            self.table = run_definition(self.definition, progress=track, cancel=self.cancel_event, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through .error / wait()
            self.error = exc
        finally:
            self._done.set()

    def cancel(self) -> None:
        """Stop starting runs; the rows that finished stay in :attr:`table`."""
        self.cancel_event.set()

    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> SweepTable | None:
        """The table once finished (None if still running after ``timeout`` s); re-raises a failure."""
        if not self._done.wait(timeout):
            return None
        if self.error is not None:
            raise self.error
        return self.table


def start_sweep(base_scenario: Scenario | Mapping[str, Any], grid_or_samples: Any, **kwargs: Any) -> SweepRun:
    """:func:`sweep` in a background thread; returns its :class:`SweepRun` at once."""
    return SweepRun(base_scenario, grid_or_samples, **kwargs)
