"""The lecture screen's layout: a plots column docked left, the controls docked right, the 3D view between.

viser 1.1.1 places panels only by imperative commands (``dock_left``, ``set_width``, ``minimize``)
and never reads a layout back, and the only size a client reports is its 3D canvas, in the
camera message (``client.camera.image_width`` / ``image_height``: the canvas's *drawing buffer*,
CSS pixels times the client's adaptive device-pixel ratio, which drops to 0.75x of
``window.devicePixelRatio`` on a slow (software WebGL) page). So the server:

* estimates the window from the canvas (:func:`window_from_canvas`), taking the widths it docked
  itself into account, and ignores a size change that scales both sides alike (a DPR change);
* computes every width and chart height from the window in one pure function
  (:func:`geometry_for`), so the chart simplification (:func:`chart_pixels_for`) and the panels
  read the same numbers;
* re-lays out when the estimated window changes by more than :data:`RELAYOUT_FRACTION`.

A window narrower than :data:`PHONE_WIDTH` (or portrait) is a phone: viser shows its panels as
sections of a bottom sheet under the full-width 3D view, so nothing is docked. A window lower than
:data:`LANDSCAPE_HEIGHT` is a phone on its side: the charts column and the 3D view share the
screen, the controls folded.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import viser

from .form import set_value

__all__ = [
    "PHONE_WIDTH",
    "LANDSCAPE_HEIGHT",
    "FIRST_CHARTS",
    "Geometry",
    "geometry_for",
    "chart_pixels_for",
    "window_from_canvas",
    "ScreenLayout",
]

log = logging.getLogger(__name__)

#: Below this window width [CSS px] (or in portrait) the screen is a phone.
PHONE_WIDTH = 600
#: The two charts that carry the paper's message: first in the column, fully visible.
FIRST_CHARTS = ("error", "torques")
#: Re-lay out when the window's width or height changes by more than this fraction.
RELAYOUT_FRACTION = 0.08
#: The window assumed until a client reports its canvas (a 1080p projector).
DEFAULT_WINDOW = (1920, 1080)

# Pixel budgets, measured on viser 1.1.1's client in Chromium (CSS px).
_PANEL_CHROME_X = 34  # the docked column's padding, the chart's border and a scrollbar
_PANEL_HEADER_Y = 52  # the column's header (its tab title)
_PLAYHEAD_Y = {False: 88, True: 102}  # the playback-time strip above the charts, with its gap
_Y_AXIS = {False: 66, True: 92}  # fixed y-axis width [px], so every chart's time axis aligns
_X_AXIS = {False: 50, True: 64}  # the time axis with its label
_RIGHT_PAD = 24  # uPlot padding right (viser's default)
_TOP_PAD = 12  # uPlot padding top (app/panels/plots.py CHART_PADDING)
#: Around each chart: its title, legend (may wrap to two lines), enlarge button and gaps.
_CHART_CHROME_Y = {False: 118, True: 150}
#: Below this window height [CSS px] a window wider than a phone's is a phone on its side.
LANDSCAPE_HEIGHT = 500
_LANDSCAPE_TITLE_Y = 76  # measured: the column top to the first chart's plot, past the strip and title


@dataclass(frozen=True)
class Geometry:
    """Where everything goes for one window (all CSS pixels).

    ``plots_width`` / ``controls_width`` are the docked columns (None on a phone: nothing docked);
    ``chart_width`` is the uPlot width of every chart in the column, ``first_height`` the uPlot
    height (plot area plus time axis) of the error and torque charts, ``other_height`` of the rest.
    """

    window: tuple[int, int]
    lecture: bool
    phone: bool
    plots_width: int | None
    controls_width: int | None
    chart_width: int
    first_height: int
    other_height: int
    landscape: bool = False  # a phone on its side: the controls folded (controls_width None)

    @property
    def view_width(self) -> int:
        """The 3D view's width between the docked columns."""
        return self.window[0] - (self.plots_width or 0) - (self.controls_width or 0)

    @property
    def y_axis(self) -> int:
        return _Y_AXIS[self.lecture]

    @property
    def x_axis(self) -> int:
        return _X_AXIS[self.lecture]

    def chart_height(self, key: str) -> int:
        return self.first_height if key in FIRST_CHARTS else self.other_height

    def plot_area(self, key: str) -> tuple[int, int]:
        """The pixels a curve of chart ``key`` is drawn in: the uPlot box minus its axes and padding."""
        return (
            max(self.chart_width - self.y_axis - _RIGHT_PAD, 1),
            max(self.chart_height(key) - self.x_axis - _TOP_PAD, 1),
        )


def geometry_for(window_width: float, window_height: float, lecture: bool = False) -> Geometry:
    """The layout of a ``window_width`` x ``window_height`` window (CSS px); pure.

    Desktop: the controls take 384 px (320 px below 1600 px), the plots column 40 % of the width
    (at most 800 px), shrunk if the 3D view would get less than a third; the error and torque charts
    share the height left after the header, the playhead strip and their titles, legends and buttons,
    so both are fully visible without scrolling, and are never taller than wide / 1.6.
    """
    w = max(int(round(window_width)), 200)
    h = max(int(round(window_height)), 200)
    chrome = _CHART_CHROME_Y[lecture]
    if w < PHONE_WIDTH or h > 1.25 * w:
        # The page keeps the charts in sight above the controls (app/page_assets/lab.js): each
        # chart is short enough that the error chart and λ share the bottom sheet.
        chart_w = w - 24
        first = int(min(chart_w / 2.2, 180))
        return Geometry((w, h), lecture, True, None, None, chart_w, first, first)
    if h < LANDSCAPE_HEIGHT:
        # A phone on its side: the 3D view and the error chart get the screen; the controls are
        # folded to their header at the right (the user opens them), the charts column takes 45 %
        # and its first chart the column's height below the playhead strip (its legend scrolls).
        plots = max(300, int(0.45 * w))
        chart_w = plots - _PANEL_CHROME_X
        first = int(max(120, h - _PANEL_HEADER_Y - _PLAYHEAD_Y[lecture] - _LANDSCAPE_TITLE_Y))
        other = int(max(120, min(chart_w / 1.6, first)))
        return Geometry((w, h), lecture, False, plots, None, chart_w, first, other, landscape=True)
    controls = 384 if w >= 1600 else 320
    plots = min(800, int(0.40 * w))
    plots = min(plots, w - controls - (w // 3 + 12))  # the 3D view keeps a third
    plots = max(plots, 300)
    chart_w = plots - _PANEL_CHROME_X
    room = h - _PANEL_HEADER_Y - _PLAYHEAD_Y[lecture] - 2 * chrome
    first = int(max(120, min(chart_w / 1.6, room / 2)))
    other = int(max(140, min(chart_w / 1.6, 0.75 * first)))
    return Geometry((w, h), lecture, False, plots, controls, chart_w, first, other)


def chart_pixels_for(window_width: float, window_height: float, key: str, lecture: bool = False) -> tuple[int, int]:
    """``(width, height)`` in pixels of the area the curves of chart ``key`` are drawn in, for a
    window of that size; pure. The chart simplification keeps each curve within half a pixel of
    these (app/simplify.py)."""
    return geometry_for(window_width, window_height, lecture).plot_area(key)


def window_from_canvas(
    image_width: int,
    image_height: int,
    docked: tuple[int, int] | None = None,
    dpr: float | None = None,
) -> tuple[int, int]:
    """The browser window (CSS px) behind a canvas of ``image_width`` x ``image_height`` drawing-buffer
    pixels, with the columns ``docked = (plots, controls)`` beside it (None: nothing docked).

    ``dpr`` None guesses the device-pixel ratio: 2 for a buffer at least 1500 px high (a HiDPI
    laptop; a 4K screen at ratio 1 is then laid out as 1080p, which still fits), else 1.
    """
    if dpr is None:
        dpr = 2.0 if image_height >= 1500 else 1.0
    w = image_width / dpr
    h = image_height / dpr
    if docked is not None:
        w += docked[0] + docked[1]
    return int(round(w)), int(round(h))


class Resizable(Protocol):
    """What the layout drives in the plots panel (:class:`app.panels.plots.PlotsPanel`)."""

    window: viser.PanelHandle

    def apply_geometry(self, geometry: Geometry) -> None: ...


class LectureSession(Protocol):
    """What :meth:`ScreenLayout.for_session` uses of :class:`app.session.Session`."""

    client: viser.ClientHandle
    run_text: viser.GuiTextHandle
    panels: dict[Any, Any]

    def guard(self, fn: Any) -> Any: ...


#: The ``Run`` field's order in the lecture layout: last in the controls, out of the way.
RUN_LAST_ORDER = 1e9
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
        from .panels.plots import PlotsPanel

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
        on_update = getattr(getattr(client, "camera", None), "on_update", None)
        if on_update is not None:
            on_update(self._camera_moved)

    # -- the public API -------------------------------------------------------------------
    def chart_pixels(self, key: str) -> tuple[int, int]:
        """``(width, height)`` [px] of the area chart ``key``'s curves are drawn in, as laid out now."""
        return self.geometry.plot_area(key)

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
            if g.landscape and g.plots_width is not None:
                window.dock_left()
                window.set_width(g.plots_width)
                main.dock_right()
                main.minimize()
                self._minimized = True
                self._docked = (g.plots_width, 0)
            elif g.phone or g.plots_width is None or g.controls_width is None:
                self._docked = None
            else:
                if self._minimized:
                    main.expand()
                    self._minimized = False
                window.dock_left()
                window.set_width(g.plots_width)
                main.dock_right()
                main.set_width(g.controls_width)
                self._docked = (g.plots_width, g.controls_width)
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

    def _camera_moved(self, _camera: Any) -> None:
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
            guesses.append(window_from_canvas(*canvas, None))
        if any(_close(g, self.window) for g in guesses):
            return False
        self.window = guesses[0]
        self.apply()
        return True


def _close(a: tuple[int, int], b: tuple[int, int]) -> bool:
    return all(abs(x - y) <= RELAYOUT_FRACTION * max(y, 1) for x, y in zip(a, b))


def _uniformly_scaled(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """``b`` is ``a`` scaled by one factor ≠ 1 in both directions (within a pixel or two)."""
    fw, fh = b[0] / max(a[0], 1), b[1] / max(a[1], 1)
    return abs(fw - 1.0) > 0.02 and abs(fw - fh) < 0.01
