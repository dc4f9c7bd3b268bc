"""The charts of :data:`app.views.charts.PLOTS` as PNG or SVG (matplotlib: the ``media`` extra).

The same content as on screen: one axes per plot spec, its title, ``t [s]`` and the y label with
its unit, each series in its colour and dash, from :func:`app.views.charts.plot_series` (the
chart's own decimation, so peaks survive). Fonts are large, for slides. Pinned runs (``pins``)
are drawn as the lab draws them: the series of :data:`~app.views.charts.PIN_SERIES` in their run's
hue family, named by what differs ("τ_f λ = 0.5"), thinner, under the current run.
"""

from __future__ import annotations

import importlib.util
import io
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from wmr_core import SimulationResult

from ..views import charts as chart_table
from ..views.charts import PIN_SERIES, TIME_LABEL, PlotSpec, SeriesSpec, plot_series
from .hints import media_hint

if TYPE_CHECKING:
    from .pins import ExportPin

__all__ = ["available", "pin_series_label", "render_charts"]

FONT_SIZE = 15


def available() -> bool:
    """True when matplotlib (the ``media`` extra) is installed."""
    return importlib.util.find_spec("matplotlib") is not None


def pin_series_label(series: SeriesSpec, pin_label: str) -> str:
    """A pinned run's series as the lab's charts name it: the quantity's symbol and what differs,
    ``"τ_f λ = 0.5"`` (app/panels/plots.py, ``PlotsPanel._render``)."""
    return f"{series.label.split(' ')[0]} {pin_label}"


def _figure(result: SimulationResult, pins: Sequence[ExportPin], plots: tuple[PlotSpec, ...]) -> Any:
    """A matplotlib figure of the charts (the Agg canvas: no display, safe off the main thread)."""
    from matplotlib.figure import Figure

    cols = 2 if len(plots) > 1 else 1
    rows = (len(plots) + cols - 1) // cols
    fig = Figure(figsize=(8.0 * cols, 5.0 * rows), layout="constrained")
    t_end = float(result.t[-1]) if len(result.t) else 1.0
    with _rc():
        for k, spec in enumerate(plots):
            ax = fig.add_subplot(rows, cols, k + 1)
            for pin in pins:
                theirs = plot_series(pin.result, spec)
                for i in PIN_SERIES.get(spec.key, ()):
                    s = spec.series[i].styled(pin.slot)
                    label = pin_series_label(s, pin.label)
                    ax.plot(theirs[0], theirs[1 + i], color=s.color, lw=1.6, ls="--" if s.dash else "-", label=label)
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
    pins: Sequence[ExportPin] = (),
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
        fig = _figure(result, pins, chart_table.PLOTS if plots is None else plots)
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()
