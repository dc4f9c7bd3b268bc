"""The Dask engine of wmr_core.sweep on a LocalCluster of 2 worker processes: the same rows as
the threads engine, batches of at least 25 runs, cancellation keeps what finished."""

from __future__ import annotations

import math
import threading

import pytest

pytest.importorskip(
    "distributed", reason='the Dask engine needs the distributed extra: pip install -e ".[distributed]"'
)

from distributed import Client, LocalCluster

from wmr_core import Scenario
from wmr_core.sweep import sweep
from wmr_core.sweep.engines import MIN_BATCH, batch_size_for, warm_workers

pytestmark = pytest.mark.slow

SHORT = Scenario(duration=1.0)
SAMPLES = {
    "n": 120,
    "seed": 3,
    "fields": {
        "controller.lam": {"kind": "uniform", "low": 0.5, "high": 10.0},
        "payload": {"kind": "uniform", "low": 0.0, "high": 10.0},
        "steering_limit": {"kind": "choice", "values": [1.55, 0.01, -1.0]},
    },
}


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with Client(cluster) as c:
        warm_workers(c)
        yield c
    cluster.close()


def _same_rows(a: list[dict], b: list[dict]) -> bool:
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if ra.keys() != rb.keys():
            return False
        for key in ra:
            x, y = ra[key], rb[key]
            if not (x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))):
                return False
    return True


def test_dask_rows_equal_threads_rows(client) -> None:
    dask = sweep(SHORT, SAMPLES, engine="dask", client=client)
    threads = sweep(SHORT, SAMPLES, engine="threads")
    assert dask.complete and len(dask) == 120
    assert {"completed", "steering_limit", "invalid"} <= set(dask.counts())  # good, failed and invalid points
    assert _same_rows(dask.rows, threads.rows)
    assert dask.to_csv() == threads.to_csv()


def test_dask_on_a_scheduler_address(client) -> None:
    """The path of ``--scheduler tcp://host:8786``: a Client of the sweep's own to that address."""
    address = client.scheduler.address
    table = sweep(SHORT, {"payload": [0.0, 5.0]}, engine="dask", scheduler=address, series=20)
    assert table.complete and [r["status"] for r in table.rows] == ["completed", "completed"]
    assert all(s is not None and s["x"].size <= 20 for s in table.series)


def test_batches_hold_at_least_25_runs_and_cancel_keeps_rows(client) -> None:
    assert batch_size_for(1000, 2) >= MIN_BATCH and batch_size_for(30, 8) == MIN_BATCH
    cancel = threading.Event()
    seen: list[int] = []

    def stop_after_first(result) -> None:
        seen.append(result[0])
        cancel.set()

    table = sweep(
        SHORT,
        {"payload": [i * 0.01 for i in range(400)]},
        engine="dask",
        client=client,
        batch_size=25,
        on_row=stop_after_first,
        cancel=cancel,
    )
    assert not table.complete and 25 <= len(table) < 400 and len(table) % 25 == 0
    assert all(r["status"] == "completed" for r in table.rows)


def _freed_bytes_kept_after_a_10_mb_array() -> int:
    """In this process: allocate and free a 10 MB array, return the free bytes glibc kept (mallinfo2)."""
    import ctypes

    import numpy as np

    class MallInfo2(ctypes.Structure):
        _fields_ = [
            (name, ctypes.c_size_t)
            for name in (
                "arena",
                "ordblks",
                "smblks",
                "hblks",
                "hblkhd",
                "usmblks",
                "fsmblks",
                "uordblks",
                "fordblks",
                "keepcost",
            )
        ]

    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = MallInfo2
    a = np.ones(10 * 2**20 // 8)
    del a
    return int(libc.mallinfo2().fordblks)


def test_workers_keep_freed_memory(client) -> None:
    """A Dask nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536; the sweep's workers opt in to
    keeping freed memory all the same (a run then reuses the last one's pages: 45 % faster)."""
    sweep(SHORT, {"payload": [0.0, 5.0]}, engine="dask", client=client)
    kept = client.run(_freed_bytes_kept_after_a_10_mb_array)
    assert len(kept) == 2
    assert all(v >= 10 * 2**20 for v in kept.values()), kept
