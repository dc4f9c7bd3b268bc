"""The one wait of the tests and the harness (labharness/wait.py): it returns the first truthy
value, counts an exception as "not yet", fails at its deadline naming what it waited for, and with
``fail=False`` ends on the last value instead; the async form lets the event loop run between polls."""

from __future__ import annotations

import asyncio
import itertools

import pytest

from tests.helpers import wait_for, wait_for_async


def test_it_returns_the_first_truthy_value_and_an_exception_is_not_yet():
    calls = itertools.count()

    def third_call():
        n = next(calls)
        if n == 0:
            raise KeyError("not built yet")
        return n if n >= 2 else 0

    assert wait_for(third_call, 5, interval=0) == 2


def test_at_the_deadline_it_fails_naming_what_and_the_last_value():
    with pytest.raises(AssertionError, match=r"timed out after 0.05 s waiting for the moon \(last: 0\)"):
        wait_for(lambda: 0, 0.05, "the moon")


def test_with_fail_false_it_ends_on_the_last_value():
    assert wait_for(lambda: [], 0.05, fail=False) == []
    assert wait_for(lambda: 1 / 0, 0.05, fail=False) is None  # the last call raised


def test_the_async_wait_lets_the_event_loop_run_between_polls():
    async def main() -> str:
        box: list[str] = []
        asyncio.get_running_loop().call_later(0.05, box.append, "set by the loop")
        return await wait_for_async(lambda: box and box[0], 5)

    assert asyncio.run(main()) == "set by the loop"
