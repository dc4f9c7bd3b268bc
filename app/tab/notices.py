"""A tab's notifications: at most one visible toast per title, its text the newest.

Why: a run that earns a notice (a wheel would slide, the robot would tip, a run ended early)
does so on every λ change of a drag, twenty a second. Adding a new notification each time
stacks toasts in the browser and, for a client that stopped reading its socket, leaves one
``NotificationShowMessage`` per run in viser's buffer for that client: each has its own uuid, so
viser cannot replace a superseded one: they pile up without end (docs/performance-history.md,
"Stuck clients"). Updating the toast that is still showing sends a ``NotificationUpdateMessage``
carrying the whole notification, which viser does replace (latest wins per notification).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ["AUTO_CLOSE_S", "Notices"]

#: How long a toast stays (viser closes it in the browser by itself).
AUTO_CLOSE_S = 10.0
#: A toast younger than this is updated instead of stacked. Nothing relies on the browser
#: restarting a toast's auto-close when its text changes, so the newest text stays up at least
#: AUTO_CLOSE_S - REUSE_S = 5 s; a stuck client's buffer gains one toast per title per 5 s.
REUSE_S = 5.0


class Notices:
    """Shows notifications on one client, reusing the live toast of the same title."""

    def __init__(self, client: Any, *, clock: Callable[[], float] = time.monotonic) -> None:
        self._client = client
        self._clock = clock
        self._live: dict[str, tuple[Any, float]] = {}  # title -> (handle, when it was shown)

    def show(self, title: str, body: str, color: Any = "red") -> None:
        now = self._clock()
        live = self._live.get(title)
        if live is not None and now - live[1] < REUSE_S:
            handle = live[0]
            if handle.body != body or handle.color != color:
                handle.body = body  # each assignment sends the whole notification (latest wins)
                handle.color = color
            return
        handle = self._client.add_notification(title, body, auto_close_seconds=AUTO_CLOSE_S, color=color)
        if handle is not None and hasattr(handle, "body"):  # a real viser handle (test fakes return None)
            self._live[title] = (handle, now)
        # Forget toasts the browser has closed by now (a tab has a handful of titles).
        for t in [t for t, (_, shown) in self._live.items() if now - shown >= AUTO_CLOSE_S]:
            del self._live[t]
