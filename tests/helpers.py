"""Helpers shared by the app tests (imported by ``tests/conftest.py`` and the test modules).

Every wait in the tests is :func:`wait_for` (or :func:`wait_for_async` inside a coroutine), the
harness's one wait (``labharness/wait.py``): a condition polled until a deadline, never a fixed
sleep, so a slow or busy machine only makes a test slower, not wrong.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from labharness.wait import wait_for, wait_for_async

__all__ = ["lab_at_baseline", "own_make_env", "wait_for", "wait_for_async"]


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


def own_make_env(**env: str) -> dict[str, str]:
    """This environment for a ``make`` a test starts, plus ``env``, without what a surrounding
    ``make test ARGS=...`` hands its recipes: its flags and its command-line variables, which GNU
    make exports (an ``ARGS`` or ``VENV`` from outside would win over the Makefile's ``?=``)."""
    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    outer = {"MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES", *re.findall(r"^(\w+) \?=", makefile, re.M)}
    return {**{k: v for k, v in os.environ.items() if k not in outer}, **env}
