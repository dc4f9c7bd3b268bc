"""The lecture screen's layout: a plots column docked left, the controls docked right, the 3D view between.

viser 1.1.1 places panels only by imperative commands (``dock_left``, ``set_width``, ``minimize``)
and never reads a layout back, and the only size a client reports is its 3D canvas, in the
camera message (``client.camera.image_width`` / ``image_height``: the canvas's *drawing buffer*,
CSS pixels times the client's adaptive device-pixel ratio, which drops to 0.75x of
``window.devicePixelRatio`` on a slow (software WebGL) page). So the server:

* estimates the window from the canvas (:func:`app.views.geometry.window_from_canvas`), taking the
  widths it docked itself into account, and ignores a size change that scales both sides alike (a
  DPR change);
* takes every width and chart height from the window's :class:`~app.views.geometry.Geometry` (pure:
  app/views/geometry.py, which the chart simplification reads too) and docks and sizes the panels by it;
* re-lays out when the estimated window changes by more than :data:`RELAYOUT_FRACTION`.

A phone (:data:`app.views.geometry.PHONE_WIDTH`) gets nothing docked: viser shows its panels as
sections of a bottom sheet under the full-width 3D view. A phone on its side
(:data:`app.views.geometry.LANDSCAPE_HEIGHT`) shares the screen between the charts column and the 3D
view, the controls folded.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any, Protocol

import viser

from ..panels.form import set_value
from ..panels.plots import PlotsPanel
from ..views.geometry import (
    DEFAULT_WINDOW,
    PHONE_WIDTH,
    RUN_LAST_ORDER,
    Geometry,
    geometry_for,
    window_from_canvas,
)

__all__ = ["RELAYOUT_FRACTION", "PHONE_CSS", "ScreenLayout"]

log = logging.getLogger(__name__)

#: Re-lay out when the window's width or height changes by more than this fraction.
RELAYOUT_FRACTION = 0.08


class Resizable(Protocol):
    """What the layout drives in the plots panel (:class:`app.panels.plots.PlotsPanel`)."""

    window: viser.PanelHandle

    def apply_geometry(self, geometry: Geometry) -> None: ...

    def plot_area(self, key: str) -> tuple[int, int]: ...


class LectureSession(Protocol):
    """What :meth:`ScreenLayout.for_session` uses of :class:`app.tab.session.Session`."""

    client: viser.ClientHandle
    run_text: viser.GuiTextHandle
    panels: dict[Any, Any]

    def guard(self, fn: Any) -> Any: ...


#: On a phone (viser's breakpoint xs, 36em), viser's bottom sheet is a fixed 20em column at the
#: right; this widens it to the screen, so the controls and the plots under the 3D view are readable.
#: Matched by its inline style (the sheet has no class of its own); a page without it is unchanged.
PHONE_CSS = (
    "<style>@media (max-width: 36em) {"
    '.mantine-Paper-root[style*="bottom: 0"][style*="20em"]{width:100% !important;max-height:58% !important}'
    '.mantine-Paper-root[style*="bottom: 0"][style*="20em"] div[style*="width: 20em"]{width:100% !important}'
    '.mantine-Paper-root[style*="bottom: 0"][style*="20em"] .mantine-ScrollArea-content'
    "{display:block !important;min-width:0 !important;width:100% !important}"
    "}</style>"
)


class ScreenLayout:
    """The layout of one client: docks the plots column and the controls, sizes the charts, follows
    the client's canvas size and the lecture switch. Built by the session after its panels."""

    @classmethod
    def for_session(cls, session: LectureSession, *, lecture: bool = False) -> ScreenLayout:
        """The layout of ``session``'s tab with its "Lecture layout" checkbox (under ``Run``), which
        tells every panel (:meth:`app.panels.base.Panel.set_lecture`) and the layout."""
        plots = next(p for p in session.panels.values() if isinstance(p, PlotsPanel))
        layout = cls(session.client, plots, lecture=lecture)
        layout.session = session
        layout._run_order = float(session.run_text.order)
        layout.checkbox = session.client.gui.add_checkbox(
            "Lecture layout",
            lecture,
            order=layout._run_order + 1e-3,
            hint="big chart text, the controls a demo needs; the Run field moves to the end",
        )
        layout.checkbox.on_update(session.guard(lambda _e: layout.switch_lecture(bool(layout.checkbox.value))))
        session.client.gui.add_html(PHONE_CSS, order=layout._run_order + 2e-3)
        if lecture:
            layout.switch_lecture(True)
        return layout

    session: LectureSession | None = None
    checkbox: viser.GuiCheckboxHandle | None = None
    _run_order = 0.0

    def switch_lecture(self, on: bool) -> None:
        """The lecture layout on or off: every panel of the session, the charts' sizes, the Run field."""
        session = self.session
        if session is not None:
            for panel in session.panels.values():
                panel.set_lecture(on)
            session.run_text.order = RUN_LAST_ORDER if on else self._run_order
            if self.checkbox is not None and bool(self.checkbox.value) != on:
                set_value(self.checkbox, on)
        self.set_lecture(on)

    def __init__(
        self,
        client: viser.ClientHandle,
        plots: Resizable,
        *,
        lecture: bool = False,
        on_change: Callable[[Geometry], None] | None = None,
    ) -> None:
        self.client = client
        self.plots = plots
        self.lecture = lecture
        self._on_change = on_change
        self._lock = threading.Lock()
        self._canvas: tuple[int, int] | None = None
        self.window = DEFAULT_WINDOW
        self.geometry = geometry_for(*self.window, lecture)
        self._docked: tuple[int, int] | None = None
        self._minimized = False  # the controls folded by the landscape layout
        self.relayouts = 0
        canvas = self._read_canvas()
        if canvas is not None:
            self._canvas = canvas
            self.window = window_from_canvas(*canvas)
        self.apply()
        # No camera handler of its own: the session's calls follow_canvas() first, so the camera is
        # framed for the layout the new canvas makes (viser runs a client's handlers in turn).

    # -- the public API -------------------------------------------------------------------
    def chart_pixels(self, key: str) -> tuple[int, int]:
        """``(width, height)`` [px] of the area chart ``key``'s curves are drawn in, as laid out now
        (a chart a preset brought to the top, or the enlarged one, is drawn taller than its own size)."""
        return self.plots.plot_area(key)

    def set_lecture(self, on: bool) -> None:
        """Switch the lecture layout (bigger chart text: the charts' chrome grows) and re-lay out."""
        self.lecture = bool(on)
        self.apply()

    def apply(self) -> None:
        """Dock and size everything for the current window estimate."""
        with self._lock:
            g = geometry_for(*self.window, self.lecture)
            self.geometry = g
            self.relayouts += 1
            window = self.plots.window
            main = self.client.gui.main_panel
            docking = _docking(g)
            if docking is not None and docking[1] == 0:  # a phone on its side: the controls folded
                window.dock_left()
                window.set_width(docking[0])
                main.dock_right()
                main.minimize()
                self._minimized = True
            elif docking is not None:
                if self._minimized:
                    main.expand()
                    self._minimized = False
                window.dock_left()
                window.set_width(docking[0])
                main.dock_right()
                main.set_width(docking[1])
            self._docked = docking
            self.plots.apply_geometry(g)
        if self._on_change is not None:
            self._on_change(g)

    # -- the canvas size ------------------------------------------------------------------
    def _read_canvas(self) -> tuple[int, int] | None:
        try:
            cam = self.client.camera
            w, h = int(cam.image_width), int(cam.image_height)
        except (AssertionError, AttributeError, TypeError, ValueError):
            return None  # no camera message yet (or a test double)
        return (w, h) if w > 0 and h > 0 else None

    def follow_canvas(self) -> None:
        """Re-lay out for the canvas size of the client's newest camera message, if it changed (the
        session's camera handler calls this first, then frames for the layout)."""
        canvas = self._read_canvas()
        if canvas is None or canvas == self._canvas:
            return
        try:
            self.canvas_changed(canvas)
        except Exception:  # a layout problem must never break the client's camera updates
            log.exception("re-layout for client %s failed", getattr(self.client, "client_id", "?"))

    def canvas_changed(self, canvas: tuple[int, int]) -> bool:
        """The client reported a canvas of ``canvas`` buffer pixels; re-lay out if the window changed
        markedly. Returns whether it did."""
        old = self._canvas
        self._canvas = canvas
        if old is not None and _uniformly_scaled(old, canvas):
            return False  # the client's adaptive device-pixel ratio changed, not the window
        guesses = [window_from_canvas(*canvas, self._docked)]
        if self._docked is not None:  # a message sent before our docking reached the client
            bare = window_from_canvas(*canvas, None)
            # A phone on its side turned upright again: viser docks nothing below its phone
            # breakpoint, so the canvas is the whole window; the plots column docked beside it
            # would make a window no longer on its side, which this layout would not fold.
            folded = self._docked[1] == 0
            if folded and bare[0] < PHONE_WIDTH and not geometry_for(*guesses[0], self.lecture).landscape:
                guesses.insert(0, bare)
            else:
                guesses.append(bare)
        if any(_close(g, self.window) for g in guesses):
            return False
        self.window = guesses[0]
        self.apply()
        return True


def _docking(g: Geometry) -> tuple[int, int] | None:
    """The widths :meth:`ScreenLayout.apply` docks for ``g``: (plots, controls), the controls 0
    when folded (a phone on its side), None when nothing is docked (a phone)."""
    if g.landscape and g.plots_width is not None:
        return (g.plots_width, 0)
    if g.phone or g.plots_width is None or g.controls_width is None:
        return None
    return (g.plots_width, g.controls_width)


def _close(a: tuple[int, int], b: tuple[int, int]) -> bool:
    return all(abs(x - y) <= RELAYOUT_FRACTION * max(y, 1) for x, y in zip(a, b))


def _uniformly_scaled(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """``b`` is ``a`` scaled by one factor ≠ 1 in both directions (within a pixel or two)."""
    fw, fh = b[0] / max(a[0], 1), b[1] / max(a[1], 1)
    return abs(fw - 1.0) > 0.02 and abs(fw - fh) < 0.01
