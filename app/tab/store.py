"""The tab's scenario kept in the browser, so it survives a reload and a reconnect.

After each good run the session saves the scenario's JSON in the browser's ``localStorage``
(viser's :attr:`viser.ClientHandle.local_storage`), at most once per :data:`SAVE_DELAY_S` while a
slider is dragged (the last value wins). When a tab connects, the session reads it back, off the
connect callback and with a timeout, and loads it (one run). Both a reload and viser's own
reconnect (the server restarted on the same port, the page left open) are a new connection, so
one mechanism restores both.

``localStorage`` is per origin: the browser's tabs share it, so a tab restores the scenario this
browser saved last. Until a tab's own restore has finished it saves nothing (its first run, the
server's start scenario, must not overwrite what it is about to read back). A stored text that is
not a valid scenario (an older lab, a hand edit) is dropped with one log line; the tab keeps the
server's start scenario. "Reset all" clears it.

A share link (app/tab/share.py) feeds the same restore: the page script puts a link's ``lab=`` value
under :data:`LINK_KEY` and the page's address under :data:`PAGE_KEY` before viser connects; the
reader takes the link first (and removes it, so a reload does not apply it again) and then does
not restore the saved scenario.
"""

from __future__ import annotations

import inspect
import logging
import threading
import time
import weakref
from collections.abc import Callable
from typing import Protocol

from wmr_core import Scenario
from wmr_core import io as wio

__all__ = [
    "STORAGE_KEY",
    "LINK_KEY",
    "PAGE_KEY",
    "SAVE_DELAY_S",
    "READ_TIMEOUT_S",
    "CLOSE_WAIT_S",
    "Storage",
    "MemoryStorage",
    "ScenarioStore",
    "encode",
    "decode",
]

log = logging.getLogger(__name__)

#: The localStorage key (viser prefixes it with its own namespace).
STORAGE_KEY = "wmr-lab.scenario"
#: A share link's ``lab=`` value, written by app/server/page_assets/share.js, read once and removed.
LINK_KEY = "wmr-lab.link"
#: The page's address as JSON ``{"base": ..., "secure": ...}`` (app/server/page_assets/share.js).
PAGE_KEY = "wmr-lab.page"
#: Debounce of the saves [s]: a drag saves once, after its last run.
SAVE_DELAY_S = 0.5
#: How long a connecting tab waits for its browser's answer [s] (a busy page with software WebGL can take
#: seconds); after that it keeps the start scenario.
READ_TIMEOUT_S = 30.0
#: How long closing waits for a read still in flight [s] (viser ends it 0.1 s after the client left).
CLOSE_WAIT_S = 1.0


class Storage(Protocol):
    """What the store needs of viser's :class:`~viser._viser.LocalStorageHandle`."""

    def get_item(self, key: str, timeout: float | None = None) -> str | None: ...

    def set_item(self, key: str, value: str) -> None: ...

    def remove_item(self, key: str) -> None: ...


class MemoryStorage:
    """A :class:`Storage` in this process, for a client without a browser (tests' fake clients)."""

    def __init__(self) -> None:
        self.items: dict[str, str] = {}

    def get_item(self, key: str, timeout: float | None = None) -> str | None:
        return self.items.get(key)

    def set_item(self, key: str, value: str) -> None:
        self.items[key] = value

    def remove_item(self, key: str) -> None:
        self.items.pop(key, None)


def encode(scenario: Scenario) -> str:
    """The scenario as stored: the same JSON as "Save scenario JSON" (compact)."""
    return scenario.model_dump_json()


def decode(text: str | None) -> Scenario | None:
    """The stored scenario, or None when nothing (or nothing valid) is stored."""
    if not text:
        return None
    try:
        return wio.scenario_from_json(text.encode("utf-8"))
    except (ValueError, UnicodeError) as exc:
        log.info("stored scenario ignored: %s", exc)
        return None


class ScenarioStore:
    """One tab's saved scenario: a debounced writer and a one-shot reader (see the module docstring).

    Parameters
    ----------
    storage : Storage
        The client's ``local_storage``.
    delay : float
        The save debounce [s].
    name : str
        Name of the reader and saver threads (for debugging).
    """

    def __init__(self, storage: Storage, *, delay: float = SAVE_DELAY_S, name: str = "wmr-store") -> None:
        self._storage = storage
        self._delay = delay
        self._name = name
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._saver: threading.Thread | None = None  # started with the first save; ends with the store
        self._due = 0.0  # when the pending scenario is written (time.monotonic)
        self._pending: str | None = None
        self._saved: str | None = None  # what the browser holds, as far as this tab knows
        self._closed = False
        self._reader: threading.Thread | None = None
        self._hold: str | None = None  # a scenario not to save (a bad link's start scenario)
        self.ready = threading.Event()  # set once the restore finished (saving allowed from then on)
        self.saves = 0  # writes sent to the browser

    # -- reading --------------------------------------------------------------------------
    def restore(
        self,
        on_found: Callable[[Scenario], None],
        timeout: float = READ_TIMEOUT_S,
        on_link: Callable[[str | None, str | None], bool] | None = None,
    ) -> threading.Thread:
        """Read the stored scenario on a thread of its own and hand a valid one to ``on_found``
        (on that thread); then allow saving. Never blocks the caller (the connect callback).

        With ``on_link``, the page's address and a share link are read first and handed to
        ``on_link(page, link)`` (the link removed from the browser); when it returns True (a link
        was there) the saved scenario is not restored.

        A bound method is held weakly: a tab that left while its browser never answered is freed
        at once, not when the read times out."""
        found: Callable[[], Callable[[Scenario], None] | None]
        if inspect.ismethod(on_found):
            found = weakref.WeakMethod(on_found)
        else:
            found = lambda: on_found  # noqa: E731 - a plain function: nothing to keep alive

        def read() -> None:
            linked = False
            try:
                if on_link is not None:
                    page = self._storage.get_item(PAGE_KEY, timeout=timeout)
                    link = self._storage.get_item(LINK_KEY, timeout=timeout)
                    if link is not None:
                        self._storage.remove_item(LINK_KEY)
                    linked = bool(on_link(page, link))
                text = self._storage.get_item(STORAGE_KEY, timeout=timeout)
            except (RuntimeError, TimeoutError) as exc:  # the tab left, or never answered
                log.info("no stored scenario read: %s", exc)
                text = None
            except Exception:
                log.exception("reading the stored scenario failed")
                text = None
            with self._lock:
                self._saved = text
            scenario = decode(text)
            try:
                callback = found()
                if scenario is not None and not self._closed and callback is not None and not linked:
                    callback(scenario)
            except Exception:
                log.exception("restoring the stored scenario failed")
            finally:
                self.ready.set()

        thread = threading.Thread(target=read, name=f"{self._name}-read", daemon=True)
        self._reader = thread
        thread.start()
        return thread

    # -- writing --------------------------------------------------------------------------
    def save_later(self, scenario: Scenario) -> None:
        """Save ``scenario`` after :attr:`delay` seconds unless a newer one comes first; nothing
        before the restore finished, nothing when the browser holds it already."""
        if self._closed or not self.ready.is_set():
            return
        text = encode(scenario)
        with self._lock:
            if text == self._hold or self._closed:
                return
            self._hold = None
            self._pending = text
            self._due = time.monotonic() + self._delay
            # One saver thread for the tab's life: a timer thread per run cost every run a thread's start.
            if self._saver is None:
                self._saver = threading.Thread(target=self._save_loop, name=f"{self._name}-save", daemon=True)
                self._saver.start()
            else:
                self._wake.notify()

    def _save_loop(self) -> None:
        """The saver: writes the pending scenario once :attr:`delay` has passed since the newest one,
        until the store closes."""
        while True:
            with self._lock:
                while not self._closed and (self._pending is None or time.monotonic() < self._due):
                    self._wake.wait(None if self._pending is None else max(self._due - time.monotonic(), 0.0))
                if self._closed:
                    return
                text = self._take()
            self._write(text)

    def _take(self) -> str | None:
        """The pending scenario's text to write, if the browser does not hold it (the caller holds the lock)."""
        text, self._pending = self._pending, None
        if text is None or text == self._saved or self._closed:
            return None
        self._saved = text
        return text

    def _write(self, text: str | None) -> None:
        if text is None:
            return
        try:
            self._storage.set_item(STORAGE_KEY, text)
            self.saves += 1
        except Exception:  # the tab is gone: nothing to keep
            log.debug("saving the scenario failed", exc_info=True)

    def hold(self, scenario: Scenario) -> None:
        """Save nothing while the tab shows ``scenario`` (until another is saved): a bad share
        link opens the start scenario and leaves the browser's saved one as it was."""
        with self._lock:
            self._hold = encode(scenario)

    def flush(self) -> None:
        """Write a pending save now (tests, and before a reset)."""
        with self._lock:
            text = self._take()
        self._write(text)

    def clear(self) -> None:
        """Forget the saved scenario in the browser ("Reset all") and any pending save."""
        with self._lock:
            self._pending, self._saved = None, None
        try:
            self._storage.remove_item(STORAGE_KEY)
        except Exception:
            log.debug("clearing the saved scenario failed", exc_info=True)

    def close(self, wait: float = CLOSE_WAIT_S) -> None:
        """Stop: no more saves (a pending one is dropped; the last written one stays in the browser).

        A read still waiting for the browser holds the client handle (and through its callbacks the
        tab's session): once the client has left, viser ends the read within 0.1 s, so wait up to
        ``wait`` seconds for it, and the tab is freed with its session."""
        with self._lock:
            self._closed = True
            self._pending = None
            self._wake.notify()
        reader = self._reader
        if reader is not None and reader is not threading.current_thread():
            reader.join(wait)
