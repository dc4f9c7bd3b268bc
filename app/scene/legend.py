"""The 3D view's legend: what each colour and dash means, always visible at a corner of the canvas.

It follows the colour rule of :mod:`app.views.colors`: the desired path r_d(t) and the reference pose in
the desired colour (dashed, translucent), the actual path of the mass centre c(t) of the run on
screen in ``RUN_HUES[0]`` (drawn wider), each pinned run in its hue, thinner, with the label of what
differs (:class:`app.scene.overlay.PinnedRun`), and beside pins the run on screen by its own values
of those fields (:func:`app.views.run_names.current_label`): a run is never named by its colour
alone. :func:`legend_html` is pure; :class:`Legend` shows it in a small floating viser panel
anchored to the canvas's top-right corner (viser re-resolves the anchor when docked panels or
the window change, so it stays clear of the docked columns).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from typing import TYPE_CHECKING

import viser

from wmr_core.contact import WHEELS

from ..views.colors import CONTACT, DESIRED_HEX, ERROR_HEX, RUN_HUES_HEX, SLIP, TAU_ALPHA, TAU_F, hex_of
from .overlay import PinnedRun

if TYPE_CHECKING:
    from ..views.run import RunView

__all__ = ["legend_html", "run_marks", "Legend", "LEGEND_WIDTH"]

#: Width of the floating legend [CSS px].
LEGEND_WIDTH = 290


def _swatch(color: str, style: str = "solid", width: int = 4) -> str:
    return (
        f'<span style="display:inline-block;width:30px;height:0;border-top:{width}px {style} {color};'
        f'vertical-align:middle;margin-right:8px"></span>'
    )


def _box(color: str, opacity: float) -> str:
    return (
        f'<span style="display:inline-block;width:22px;height:11px;background:{color};opacity:{opacity};'
        f'vertical-align:middle;margin:0 12px 0 4px;border-radius:2px"></span>'
    )


#: The force arrows' rows (app/scene/view.py's colours), shown while "Force arrows" is on.
FORCE_ROWS = (
    (hex_of(TAU_F), "drive torque τ<sub>f</sub> (arrow)"),
    (hex_of(TAU_ALPHA), "steering torque τ<sub>α</sub> (arrow)"),
    (hex_of(CONTACT), "ground's contact forces on the wheels"),
)


#: A legend row of a run's own marks: (the colour "#rrggbb", its words as HTML).
Mark = tuple[str, str]


def _dot(color: str) -> str:
    return (
        f'<span style="display:inline-block;width:12px;height:12px;border-radius:6px;background:{color};'
        f'vertical-align:middle;margin:0 17px 0 9px"></span>'
    )


def run_marks(view: RunView) -> tuple[Mark, ...]:
    """The marks the run on screen draws beyond its paths, one row each: where each wheel slid (the
    friction plant's dots, app/views/run.py) and each wheel that lifts (drawn in its colour while it
    is off the ground, app/scene/view.py)."""
    marks: list[Mark] = []
    slid = view.slid
    lifted = view.track.lifted
    lifts = [lifted is not None and bool(lifted[:, w].any()) for w in range(len(WHEELS))]
    for w, wheel in enumerate(WHEELS):
        if slid[w]:
            marks.append((hex_of(SLIP[w]), f"dots: where the {wheel} wheel slides"))
    for w, wheel in enumerate(WHEELS):
        if lifts[w]:
            marks.append((hex_of(SLIP[w]), f"{wheel} wheel lifted (tips)"))
    return tuple(marks)


def legend_html(
    pins: Sequence[PinnedRun] = (),
    *,
    font_px: int = 14,
    forces: bool = False,
    marks: Sequence[Mark] = (),
    current: str = "",
) -> str:
    """The legend's HTML: one line per colour on screen (the force arrows' too, when ``forces``;
    the run's own slide and lift marks, ``marks``), then one per pinned run; ``current``: the run
    on screen's name beside the pins ("λ = 2")."""
    actual = (
        f"actual path c(t), on screen: {html.escape(current)}" if current else "actual path of the mass centre c(t)"
    )
    rows = [
        (_swatch(DESIRED_HEX, "dashed"), "desired path r<sub>d</sub>(t)"),
        (_swatch(RUN_HUES_HEX[0]), actual),
        (_box(DESIRED_HEX, 0.3), "reference pose (ghost)"),
        (_swatch(ERROR_HEX, width=3), "error e = r<sub>d</sub> − c"),
    ]
    if forces:
        rows += [(_swatch(color, width=3), text) for color, text in FORCE_ROWS]
    rows += [(_dot(color), html.escape(text)) for color, text in marks]
    for pin in pins:
        rows.append((_swatch(pin.color, width=3), f"pinned: {html.escape(pin.label)}"))
    lines = "".join(f'<div style="white-space:nowrap;line-height:1.55">{sw}{text}</div>' for sw, text in rows)
    return f'<div style="font-size:{font_px}px;padding:2px 4px">{lines}</div>'


class Legend:
    """One tab's legend panel, floating at the canvas's top-right corner."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.panel = gui.add_panel()
        with self.panel.add_tab("Legend"):
            self.html = gui.add_html(legend_html())
        # Top-right: the far side of the oblique view (perspective leaves it mostly grid), clear of
        # the path's near end, where the tricycle starts, and of viser's notifications (top-left).
        self.panel.float(x=-12, y=12, width=LEGEND_WIDTH)
        self._content = self.html.content
        self._font_px = 14
        self._forces = False
        self._pins: Sequence[PinnedRun] = ()
        self._marks: tuple[Mark, ...] = ()
        self._current = ""

    def show(self, pins: Sequence[PinnedRun], current: str | None = None) -> None:
        """List ``pins``; ``current``: the run on screen's name beside them (None: as before)."""
        self._pins = pins
        if current is not None:
            self._current = current
        content = legend_html(
            pins, font_px=self._font_px, forces=self._forces, marks=self._marks, current=self._current
        )
        if content != self._content:
            self.html.content = content
            self._content = content

    def set_lecture(self, on: bool, pins: Sequence[PinnedRun] = ()) -> None:
        """Larger text in the lecture layout."""
        self._font_px = 18 if on else 14
        self.panel.set_width(LEGEND_WIDTH + (90 if on else 0))
        self.show(pins)

    def set_marks(self, marks: Sequence[Mark]) -> None:
        """List the run on screen's own marks (:func:`run_marks`)."""
        self._marks = tuple(marks)
        self.show(self._pins)

    def set_forces(self, on: bool) -> None:
        """List the force arrows (while "Force arrows" is on)."""
        self._forces = bool(on)
        self.show(self._pins)

    def remove(self) -> None:
        try:
            self.panel.remove()
        except Exception:  # noqa: BLE001 - already gone with the client
            pass
