"""Helpers shared by the app tests (imported by ``tests/conftest.py`` and the test modules).

Every wait in the tests is :func:`wait_for` (or :func:`wait_for_async` inside a coroutine): a
condition polled until a deadline, never a fixed sleep, so a slow or busy machine only makes a
test slower, not wrong.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any


class _Poll:
    """One wait's state: :meth:`done` calls the predicate once, and raises once the deadline passed."""

    def __init__(self, predicate: Callable[[], Any], timeout: float, what: str) -> None:
        self.predicate, self.timeout, self.what = predicate, timeout, what
        self.deadline = time.monotonic() + timeout
        self.value: Any = None

    def done(self) -> bool:
        try:
            self.value = self.predicate()
        except Exception as exc:  # noqa: BLE001 - retried until the deadline, then reported
            self.value = exc
        else:
            if self.value:
                return True
        if time.monotonic() >= self.deadline:
            raise AssertionError(f"timed out after {self.timeout:g} s waiting for {self.what} (last: {self.value!r})")
        return False


def wait_for(
    predicate: Callable[[], Any], timeout: float = 10.0, what: str = "condition", interval: float = 0.02
) -> Any:
    """Poll ``predicate`` until it returns something truthy, and return that.

    Parameters
    ----------
    predicate
        Called repeatedly; an exception counts as "not yet" (state that is still being built,
        a DOM node not yet there) and is shown if the deadline passes.
    timeout
        Seconds until the wait fails.
    what
        What is waited for, for the failure message.
    interval
        Seconds between polls.

    Returns
    -------
    Any
        The first truthy value of ``predicate()``.

    Raises
    ------
    AssertionError
        When the deadline passes first; the message names ``what`` and the last value seen.
    """
    poll = _Poll(predicate, timeout, what)
    while not poll.done():
        time.sleep(interval)
    return poll.value


async def wait_for_async(
    predicate: Callable[[], Any], timeout: float = 10.0, what: str = "condition", interval: float = 0.02
) -> Any:
    """:func:`wait_for` inside a coroutine: polls with ``asyncio.sleep``, so the event loop (a
    websocket client's reader) runs between the polls."""
    poll = _Poll(predicate, timeout, what)
    while not poll.done():
        await asyncio.sleep(interval)
    return poll.value


def lab_at_baseline(stats: dict) -> bool:
    """True when a LabServer's ``stats()`` show no session left: none open, closing or still in
    memory, no viser client, scene node, session thread or queued simulation."""
    return (
        stats["sessions"] == 0
        and stats["sessions_closing"] == 0
        and stats["viser_clients"] == 0
        and stats["scene_nodes"] == 0
        and stats["sessions_with_threads"] == 0
        and stats["pool_ready"] == 0
        and stats["pool_busy"] == 0
        and stats["session_objects"] == 0
    )
