"""The lecture screen's geometry: every width and chart height from the window's size; pure.

:func:`geometry_for` lays out a window of a given size (a plots column docked left, the controls
docked right, the 3D view between; a phone's bottom sheet; a phone on its side), and
:func:`chart_pixels_for` gives the area a chart's curves are drawn in, so the chart simplification
(app/views/simplify.py) and the panels read the same numbers. The charts' own pixel sizes (axes, padding,
the playhead strip, the tick font) are declared here once: the plots panel draws its charts with
them and the layout sizes the column from them. :func:`window_from_canvas` estimates the browser
window from the canvas size a client reports. No viser here: :class:`app.tab.layout.ScreenLayout`
applies a :class:`Geometry` to a client.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "PHONE_WIDTH",
    "LANDSCAPE_HEIGHT",
    "FIRST_CHARTS",
    "DEFAULT_WINDOW",
    "RUN_LAST_ORDER",
    "CHART_FONT_PX",
    "AXIS_LABEL_PX",
    "X_AXIS_TICKS_PX",
    "Y_AXIS_TICKS_PX",
    "CHART_PADDING",
    "PLAYHEAD_HEIGHT",
    "Geometry",
    "geometry_for",
    "chart_pixels_for",
    "window_from_canvas",
]

#: Below this window width [CSS px] (or in portrait) the screen is a phone.
PHONE_WIDTH = 600
#: The two charts that carry the paper's message: first in the column, fully visible.
FIRST_CHARTS = ("error", "torques")
#: The window assumed until a client reports its canvas (a 1080p projector).
DEFAULT_WINDOW = (1920, 1080)
#: The ``Run`` field's order in the lecture layout: last in the controls, out of the way.
RUN_LAST_ORDER = 1e9

# -- the charts' own pixels (CSS px; False: the desktop layout, True: the lecture layout) ---------
#: The charts' tick labels.
CHART_FONT_PX = {False: 13, True: 18}
#: An axis label's band beside its ticks.
AXIS_LABEL_PX = {False: 20, True: 28}
#: The time axis without its label.
X_AXIS_TICKS_PX = {False: 30, True: 36}
#: The y axis without its label: fixed, so the time axes of every chart and of the playhead strip line up.
Y_AXIS_TICKS_PX = {False: 46, True: 64}
#: uPlot's padding: top (room for the top tick's label), right, bottom, left.
CHART_PADDING = (12, 24, 0, 0)
#: The playhead strip's uPlot height: a 24 px strip above its time axis.
PLAYHEAD_HEIGHT = {False: 74, True: 88}
_PLAYHEAD_GAP = 14  # under the playhead strip, before the first chart

# Pixel budgets of the column around the charts, measured on viser 1.1.1's client in Chromium.
_PANEL_CHROME_X = 34  # the docked column's padding, the chart's border and a scrollbar
_PANEL_HEADER_Y = 52  # the column's header (its tab title)
_OPTIONS_Y = 76  # above the charts: the "Time window" dropdown and the "symlog torque axis" checkbox
_PLAYHEAD_Y = {lecture: PLAYHEAD_HEIGHT[lecture] + _PLAYHEAD_GAP for lecture in (False, True)}
_Y_AXIS = {lecture: Y_AXIS_TICKS_PX[lecture] + AXIS_LABEL_PX[lecture] for lecture in (False, True)}
_X_AXIS = {lecture: X_AXIS_TICKS_PX[lecture] + AXIS_LABEL_PX[lecture] for lecture in (False, True)}
_TOP_PAD, _RIGHT_PAD = CHART_PADDING[0], CHART_PADDING[1]
#: Around each chart: its title, legend (may wrap to two lines), enlarge button and gaps.
_CHART_CHROME_Y = {False: 118, True: 150}
#: Below this window height [CSS px] a window wider than a phone's is a phone on its side.
LANDSCAPE_HEIGHT = 500
_LANDSCAPE_TITLE_Y = 76  # measured: the column top to the first chart's plot, past the strip and title
_ENLARGED_CHROME_Y = 330  # an enlarged chart's column: its header, the strip, title, legend, button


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

    @property
    def enlarged_height(self) -> int:
        """The uPlot height of an enlarged chart: the column's height less its chrome (viser's docks
        do not widen a column reliably), at least 1.3 times the first charts' (a phone: that)."""
        grown = int(self.first_height * 1.3)
        return grown if self.phone else max(grown, self.window[1] - _ENLARGED_CHROME_Y)

    def drawn_height(self, key: str, top: Sequence[str] = (), enlarged: str | None = None) -> int:
        """The uPlot height chart ``key`` is drawn at: the enlarged chart's, a chart brought to the top
        (``top``: a preset's view) as the first charts are, on screen with them, else its own."""
        if key == enlarged:
            return self.enlarged_height
        return self.first_height if key in top else self.chart_height(key)

    def plot_area(self, key: str, top: Sequence[str] = (), enlarged: str | None = None) -> tuple[int, int]:
        """The pixels a curve of chart ``key`` is drawn in: the uPlot box (:meth:`drawn_height`, with
        the charts ``top`` and the ``enlarged`` one) minus its axes and padding."""
        return (
            max(self.chart_width - self.y_axis - _RIGHT_PAD, 1),
            max(self.drawn_height(key, top, enlarged) - self.x_axis - _TOP_PAD, 1),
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
        # The page keeps the charts in sight above the controls (app/server/page_assets/lab.js): each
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
    room = h - _PANEL_HEADER_Y - _OPTIONS_Y - _PLAYHEAD_Y[lecture] - 2 * chrome
    first = int(max(120, min(chart_w / 1.6, room / 2)))
    other = int(max(140, min(chart_w / 1.6, 0.75 * first)))
    return Geometry((w, h), lecture, False, plots, controls, chart_w, first, other)


def chart_pixels_for(window_width: float, window_height: float, key: str, lecture: bool = False) -> tuple[int, int]:
    """``(width, height)`` in pixels of the area the curves of chart ``key`` are drawn in, for a
    window of that size; pure. The chart simplification keeps each curve within half a pixel of
    these (app/views/simplify.py)."""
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
