"""The one wait of the tests and the harness: a condition polled until a deadline, never a fixed
sleep, so a slow or busy machine only makes a wait longer, not wrong. :func:`wait_for` blocks
the calling thread; :func:`wait_for_async` runs inside a coroutine, so the event loop (a websocket
client's reader) runs between the polls.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

__all__ = ["wait_for", "wait_for_async"]


class _Poll:
    """One wait's state: :meth:`done` calls the predicate once; once the deadline passed it raises,
    or with ``fail=False`` ends the wait on the last value."""

    def __init__(self, predicate: Callable[[], Any], timeout: float, what: str, fail: bool) -> None:
        self.predicate, self.timeout, self.what, self.fail = predicate, timeout, what, fail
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
        if time.monotonic() < self.deadline:
            return False
        if self.fail:
            raise AssertionError(f"timed out after {self.timeout:g} s waiting for {self.what} (last: {self.value!r})")
        if isinstance(self.value, Exception):
            self.value = None
        return True


def wait_for(
    predicate: Callable[[], Any],
    timeout: float = 10.0,
    what: str = "condition",
    interval: float = 0.02,
    *,
    fail: bool = True,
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
    fail
        False: at the deadline return the last value (falsy; None if the last call raised)
        instead of raising, for a caller that says itself what went wrong (a benchmark's
        report, a test's own assertions).

    Returns
    -------
    Any
        The first truthy value of ``predicate()`` (with ``fail=False``, the last one at the deadline).

    Raises
    ------
    AssertionError
        When the deadline passes first; the message names ``what`` and the last value seen.
    """
    poll = _Poll(predicate, timeout, what, fail)
    while not poll.done():
        time.sleep(interval)
    return poll.value


async def wait_for_async(
    predicate: Callable[[], Any],
    timeout: float = 10.0,
    what: str = "condition",
    interval: float = 0.02,
    *,
    fail: bool = True,
) -> Any:
    """:func:`wait_for` inside a coroutine: polls with ``asyncio.sleep``, so the event loop (a
    websocket client's reader) runs between the polls."""
    poll = _Poll(predicate, timeout, what, fail)
    while not poll.done():
        await asyncio.sleep(interval)
    return poll.value
