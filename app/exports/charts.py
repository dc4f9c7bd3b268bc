"""The charts of :data:`app.panels.plots.PLOTS` as PNG or SVG (matplotlib: the ``media`` extra).

The same content as on screen: one axes per plot spec, its title, ``t [s]`` and the y label with
its unit, each series in its colour and dash, from :func:`app.panels.plots.plot_series` (the
chart's own decimation, so peaks survive). Fonts are large, for slides. Runs passed as
``overlays`` (pinned runs) are drawn thinner and lighter under the current run.
"""

from __future__ import annotations

import importlib.util
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from wmr_core import SimulationResult

from ..panels.plots import PLOTS, TIME_LABEL, PlotSpec, plot_series
from .hints import media_hint

__all__ = ["available", "ChartLayout", "render_charts", "chart_png_with_layout"]

FONT_SIZE = 15


def available() -> bool:
    """True when matplotlib (the ``media`` extra) is installed."""
    return importlib.util.find_spec("matplotlib") is not None


@dataclass(frozen=True)
class ChartLayout:
    """Where each chart's time axis sits in the image, as fractions of its width and height
    (from the top left), and the time span the axes show [s]; the replay's time marker reads it."""

    axes: tuple[tuple[float, float, float, float], ...]  # (left, right, top, bottom)
    t_end: float


def _figure(result: SimulationResult, overlays: Sequence[SimulationResult], plots: tuple[PlotSpec, ...]) -> Any:
    """A matplotlib figure of the charts (the Agg canvas: no display, safe off the main thread)."""
    from matplotlib.figure import Figure

    cols = 2 if len(plots) > 1 else 1
    rows = (len(plots) + cols - 1) // cols
    fig = Figure(figsize=(8.0 * cols, 5.0 * rows), layout="constrained")
    t_end = float(result.t[-1]) if len(result.t) else 1.0
    with _rc():
        for k, spec in enumerate(plots):
            ax = fig.add_subplot(rows, cols, k + 1)
            for other in overlays:
                arrays = plot_series(other, spec)
                for s, y in zip(spec.series, arrays[1:]):
                    ax.plot(arrays[0], y, color=s.color, lw=1.2, alpha=0.35, ls="--" if s.dash else "-")
            arrays = plot_series(result, spec)
            for s, y in zip(spec.series, arrays[1:]):
                ax.plot(arrays[0], y, color=s.color, lw=2.2, ls="--" if s.dash else "-", label=s.label)
            ax.set_title(spec.title, fontsize=FONT_SIZE + 1)
            ax.set_xlabel(TIME_LABEL, fontsize=FONT_SIZE)
            ax.set_ylabel(spec.y_label, fontsize=FONT_SIZE)
            ax.tick_params(labelsize=FONT_SIZE - 2)
            ax.set_xlim(0.0, max(t_end, 1e-9))
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=FONT_SIZE - 4, loc="best")
    return fig


def _rc() -> Any:
    """matplotlib's rc settings for one figure (SVG text kept as text, so it stays editable)."""
    import matplotlib

    return matplotlib.rc_context({"svg.fonttype": "none", "font.size": FONT_SIZE})


def render_charts(
    result: SimulationResult,
    fmt: str = "png",
    *,
    overlays: Sequence[SimulationResult] = (),
    plots: tuple[PlotSpec, ...] | None = None,
    dpi: int = 110,
) -> bytes:
    """The charts of ``result`` as ``fmt`` (``"png"`` or ``"svg"``) bytes.

    Raises
    ------
    ValueError
        An unknown format, or matplotlib is not installed (the message says what to install).
    """
    if fmt not in ("png", "svg"):
        raise ValueError(f"chart format must be png or svg, got {fmt!r}")
    if not available():
        raise ValueError(f"PNG/SVG charts need matplotlib: {media_hint()}")
    with _rc():
        fig = _figure(result, overlays, PLOTS if plots is None else plots)
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()


def chart_png_with_layout(result: SimulationResult, dpi: int = 70) -> tuple[bytes, ChartLayout]:
    """A PNG of the charts and where their time axes are (for the replay's moving time marker)."""
    with _rc():
        fig = _figure(result, (), PLOTS)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi)  # draws: the axes' positions are final now
        boxes = []
        for ax in fig.axes:
            pos = ax.get_position()
            boxes.append((float(pos.x0), float(pos.x1), float(1.0 - pos.y1), float(1.0 - pos.y0)))
    t_end = float(result.t[-1]) if len(result.t) else 1.0
    return buffer.getvalue(), ChartLayout(tuple(boxes), t_end)
