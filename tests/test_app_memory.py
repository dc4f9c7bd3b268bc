"""A client that leaves takes its memory with it: the session drops its run on close, no pool
thread keeps it alive, and app.server.trimmer.release() frees the rest (real LabServer, real websocket
clients). The soak (tests/test_soak_short.py, scripts/soak.py) measures the same over time."""

from __future__ import annotations

import asyncio
import weakref

import pytest

import wmr_core.memory
from app.server.trimmer import Trimmer, release
from labharness.viser_ws import ViserClient, parse_run_marker
from tests.app_fakes import TimedSimulate
from tests.helpers import wait_for


def _all_closed(lab, n: int) -> bool:
    st = lab.stats()
    return st["sessions"] == 0 and st["sessions_closing"] == 0 and st["sessions_closed"] >= n


def test_a_client_that_left_is_freed_with_its_run(make_lab):
    lab = make_lab(simulate_fn=TimedSimulate())
    url = f"ws://127.0.0.1:{lab.port}"
    refs: list[tuple[weakref.ref, weakref.ref]] = []

    async def visit(lam: float) -> None:
        c = ViserClient(url, name=f"visitor-{lam}")
        await c.connect()
        await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=30)
        await c.set_value("λ [1/s]", lam)  # a run of its own, not the server's shared first run
        await c.wait_for_value("Run", lambda v: (parse_run_marker(v) or (0, 0))[1] == pytest.approx(lam), timeout=30)
        (session,) = lab.sessions.values()
        refs.append((weakref.ref(session), weakref.ref(session.current.result)))
        del session
        await c.close()

    async def visits() -> None:
        for lam in (2.5, 3.5, 4.5):  # more visitors than pool threads
            await visit(lam)

    asyncio.run(visits())
    wait_for(lambda: _all_closed(lab, 3), 15, "the three sessions to close")
    # close() let go of the run at once; the session itself is part of a reference cycle.
    assert all(result() is None for _, result in refs)

    # The disconnect callback's frame (its client handle, whose callbacks are the session's
    # methods) ends just after the counts say closed: collect until it has, within a deadline.
    def freed() -> bool:
        release()
        return all(session() is None for session, _ in refs)

    wait_for(freed, 10, "the three sessions freed")
    assert lab.stats()["session_objects"] == 0


def test_the_lab_server_opts_in_to_keeping_freed_memory(make_lab, monkeypatch):
    # The library leaves its host's allocator alone; the server asks for the setting itself,
    # with or without the warm-up.
    calls: list[tuple] = []
    real = wmr_core.memory.keep_freed_memory
    monkeypatch.setattr(wmr_core.memory, "keep_freed_memory", lambda *a, **k: calls.append(a) or real(*a, **k))
    make_lab(simulate_fn=TimedSimulate(), warm_up=False)
    assert calls, "LabServer did not call wmr_core.memory.keep_freed_memory()"


class _Cycle:
    """An object in a reference cycle: only the cyclic collector frees it."""

    def __init__(self) -> None:
        self.me = self


def test_the_trimmer_collects_a_closed_session_that_became_garbage_after_its_pass():
    """A session held by something else (an abandoned download) when its close asked for a pass
    becomes garbage later; while the owner says one lingers, the trimmer collects it unasked."""
    import gc

    held = [_Cycle()]
    alive = weakref.ref(held[0])
    trimmer = Trimmer(interval=0.05, min_gap=0.0, lingering=lambda: alive() is not None)
    gc.disable()  # only the trimmer's pass may free it, not one an allocation here triggers
    try:
        trimmer.request()  # the close's pass: the object is still held
        wait_for(lambda: trimmer.count >= 1, 10, "the pass the close asked for")
        assert alive() is not None
        held.clear()  # the download ends: now it is garbage, in a cycle
        wait_for(lambda: alive() is None and trimmer.count >= 2, 10, "the lingering object collected by a pass")
    finally:
        gc.enable()
        trimmer.stop()
