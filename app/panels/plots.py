"""Plots panel: the one table of plot specifications (:data:`PLOTS`) and the uPlot charts drawn from it.

Each plot is one :class:`PlotSpec` entry: its title, axis labels with units, its series (label,
unit, colour, dash, and the result field that feeds it) and the series that drive its decimation.
The charts (:class:`PlotsPanel`), the decimation (:func:`plot_series`, :func:`plot_data_from_result`)
and the exports (:func:`plotted_series_csv`) all read the table, so adding a plot is one entry in
:data:`PLOTS`.

Each run sends a *decimated* copy of its series (min/max per bucket of the driving series, so peaks
survive) within a point budget. The series are evaluated on ``result.subsample(idx)`` only: derived
series (the multipliers, the ideal error curve) are never computed at full length for a chart. The
playback time is shown by a separate, tiny "playhead" chart with the same x range, so moving the
marker sends 4 numbers and never resends the data of the big charts.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser
import viser.uplot as uplot

from wmr_core import SimulationResult
from wmr_core.contact import WHEELS, contact_samples

from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..view import RunView

__all__ = [
    "Source",
    "Demand",
    "Constant",
    "Commanded",
    "Feed",
    "SeriesSpec",
    "PlotSpec",
    "PLOTS",
    "POINT_BUDGET",
    "FORCE_SIGNS",
    "MULTIPLIER_LABELS",
    "decimate_indices",
    "plot_series",
    "PlotData",
    "plot_data_from_result",
    "plotted_series_csv",
    "PlotsPanel",
]

POINT_BUDGET = 2000  # points per series sent to the browser
TIME_LABEL = "t [s]"
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd")


@dataclass(frozen=True)
class Source:
    """Which result field feeds a series: ``scale * result.<field>[:, column]`` (``column`` None: 1-D)."""

    field: str
    column: int | None = None
    scale: float = 1.0

    def __call__(self, result: SimulationResult) -> np.ndarray:
        a = np.asarray(getattr(result, self.field), dtype=np.float64)
        if self.column is not None:
            a = a[:, self.column]
        return a * self.scale if self.scale != 1.0 else a


@dataclass(frozen=True)
class Demand:
    """A wheel's friction demand ``|F|/(μN)`` at every sample of ``result`` (docs/physics.md §10).

    :func:`wmr_core.contact.contact_samples`, compiled and pointwise: on a chart's subsample it is
    evaluated at the kept samples only. A lifted wheel's infinite demand becomes a gap (NaN).
    """

    wheel: int  # index into wmr_core.contact.WHEELS

    def __call__(self, result: SimulationResult) -> np.ndarray:
        return contact_samples(result).demand[self.wheel]


@dataclass(frozen=True)
class Constant:
    """A horizontal line at ``value`` (a limit drawn beside the series it bounds)."""

    value: float

    def __call__(self, result: SimulationResult) -> np.ndarray:
        return np.full(np.asarray(result.t).shape, self.value)


@dataclass(frozen=True)
class Commanded:
    """The torque the controller commanded (column 0: τ_f, 1: τ_α) where an actuator limit is set,
    else a gap: without limits it is the applied torque, drawn already (docs/physics.md §11)."""

    column: int

    def __call__(self, result: SimulationResult) -> np.ndarray:
        if not np.isfinite(result.scenario.robustness.limits()).any():
            return np.full(np.asarray(result.t).shape, np.nan)
        return np.asarray(result.commanded_tau, dtype=np.float64)[:, self.column]


#: What feeds a series: a recorded or derived field (:class:`Source`) or a computed one.
Feed = Callable[[SimulationResult], np.ndarray]


@dataclass(frozen=True)
class SeriesSpec:
    """One curve of a plot: its legend label, unit, colour, dash and what feeds it."""

    label: str
    unit: str
    source: Feed
    color: str
    dash: bool = False

    @property
    def column(self) -> str:
        """The export's column name: the label with its unit (once, if the label already has it)."""
        suffix = f"[{self.unit}]"
        return self.label if not self.unit or self.label.endswith(suffix) else f"{self.label} {suffix}"


@dataclass(frozen=True)
class PlotSpec:
    """One chart.

    Parameters
    ----------
    key : str
        Its name in :class:`PlotData` (``data.torques``) and the session's handles.
    title : str
        The chart's title (with the y unit).
    y_label : str
        The y axis with its unit (exports; the x axis is always :data:`TIME_LABEL`).
    series : tuple of SeriesSpec
        Its curves, in legend order.
    drivers : tuple of Source
        Recorded (cheap) series whose per-bucket extremes decide which samples are kept; empty: the
        plot's own series. A derived series follows its drivers' extremes (the multipliers jump where
        the torques and accelerations jump).
    budget : int
        Points of the decimation by the drivers.
    uniform : int
        Extra points on a uniform grid (for series that are smooth between the drivers' extremes).
    """

    key: str
    title: str
    y_label: str
    series: tuple[SeriesSpec, ...]
    drivers: tuple[Feed, ...] = ()
    budget: int = POINT_BUDGET
    uniform: int = 0
    aspect: float = 1.6

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(s.label for s in self.series)


def _series(specs: tuple[tuple[str, str, Feed], ...], dashed: tuple[int, ...] = ()) -> tuple[SeriesSpec, ...]:
    """SeriesSpecs with the palette's colours in order."""
    return tuple(
        SeriesSpec(label, unit, source, COLORS[i % len(COLORS)], dash=i in dashed)
        for i, (label, unit, source) in enumerate(specs)
    )


# The chart shows the contact forces, not the bare multipliers: the ground's force is −Aᵀλ, so
# each force is ± its multiplier (docs/physics.md §2 "Signs of the multipliers"). Sign and label
# sit in one table so that they cannot drift apart; CSV/JSON exports of the run keep the multipliers λ.
MULTIPLIER_SERIES = (
    (-1.0, "front traction −λ1, along e_w [N]"),
    (+1.0, "front lateral λ2, along e_wn (left +) [N]"),
    (-1.0, "right rear rolling −λ3, along e_t [N]"),
    (-1.0, "left rear rolling −λ4, along e_t [N]"),
    (-1.0, "rear lateral −λ5, along e_n (left +) [N]"),
)
MULTIPLIER_LABELS = tuple(label for _, label in MULTIPLIER_SERIES)
#: Multiply the columns of ``SimulationResult.multipliers`` by these to get the plotted forces.
FORCE_SIGNS = np.array([sign for sign, _ in MULTIPLIER_SERIES])

#: Every chart of the lab, in display order. Adding a plot is one entry here.
PLOTS: tuple[PlotSpec, ...] = (
    PlotSpec(
        "torques",
        "Torques [N m]",
        "torque [N m]",
        # applied (solid) and, where an actuator limit is set, commanded (dashed) torques
        _series((("τ_f drive", "N m", Source("tau", 0)), ("τ_α steering", "N m", Source("tau", 1))))
        + (
            SeriesSpec("τ_f commanded", "N m", Commanded(0), COLORS[0], dash=True),
            SeriesSpec("τ_α commanded", "N m", Commanded(1), COLORS[1], dash=True),
        ),
        # decimated by the applied torques, as before the limits (same samples when none is set)
        drivers=(Source("tau", 0), Source("tau", 1)),
    ),
    PlotSpec(
        "error",
        "Tracking error [m]",
        "|e| [m]",
        # The ideal curve (19) is a smooth closed form in t: derived on the kept samples only.
        _series(
            (("|e| simulated", "m", Source("error_norm")), ("ideal e(t) (19)", "m", Source("ideal_error_norm"))),
            dashed=(1,),
        ),
        drivers=(Source("error_norm"),),
    ),
    PlotSpec(
        "multipliers",
        "Contact forces from the multipliers λ1..λ5 [N]",
        "force [N]",
        _series(
            tuple((label, "N", Source("multipliers", i, sign)) for i, (sign, label) in enumerate(MULTIPLIER_SERIES))
        ),
        # Closed forms on q, q_dot, q_ddot: a uniform grid plus the extremes of what they follow
        # (the accelerations, the torques and the steering rate), derived there only.
        drivers=(
            Source("nu_dot", 0),
            Source("nu_dot", 1),
            Source("tau", 0),
            Source("tau", 1),
            Source("nu", 1),
        ),
        budget=POINT_BUDGET // 2,
        uniform=POINT_BUDGET // 2,
    ),
    PlotSpec(
        "steering",
        "Steering angle α [rad] and speed u [m/s]",
        "α [rad], u [m/s]",
        _series((("α steering [rad]", "rad", Source("q", 3)), ("u speed [m/s]", "m/s", Source("nu", 0)))),
    ),
    PlotSpec(
        "demand",
        "Friction demand |F|/(μN)",
        "|F|/(μN) [1]",
        # Each wheel's demand against the limit 1 (docs/physics.md §10); like the forces it follows
        # the accelerations, torques and steering rate, so it is decimated by them.
        # (dimensionless: the export's columns carry the unit "1")
        _series(tuple((f"{wheel} |F|/(μN)", "1", Demand(i)) for i, wheel in enumerate(WHEELS)))
        + (SeriesSpec("limit 1 (slides above)", "1", Constant(1.0), "#555555", dash=True),),
        drivers=(
            Source("nu_dot", 0),
            Source("nu_dot", 1),
            Source("tau", 0),
            Source("tau", 1),
            Source("nu", 1),
        ),
        budget=POINT_BUDGET // 2,
        uniform=POINT_BUDGET // 2,
    ),
)


def decimate_indices(t: np.ndarray, ys: list[np.ndarray], budget: int = POINT_BUDGET) -> np.ndarray:
    """Sorted sample indices (at most ~``budget``) keeping each bucket's first sample and each
    series' min and max in that bucket, plus the last sample. Non-finite values are ignored."""
    n = int(len(t))
    if n <= budget:
        return np.arange(n)
    per_bucket = 1 + 2 * max(len(ys), 1)
    buckets = max(budget // per_bucket, 2)
    size = int(np.ceil(n / buckets))
    m = (n // size) * size
    idx = [np.arange(0, n, size), np.array([n - 1])]
    base = np.arange(0, m, size)
    for y in ys:
        y = np.asarray(y, dtype=np.float64)
        block = np.where(np.isfinite(y[:m]), y[:m], 0.0).reshape(-1, size)
        idx.append(base + np.argmin(block, axis=1))
        idx.append(base + np.argmax(block, axis=1))
    return np.unique(np.concatenate(idx))


def _clean(a: np.ndarray) -> np.ndarray:
    """float64, with non-finite values replaced by NaN (shown as gaps)."""
    a = np.asarray(a, dtype=np.float64).copy()
    a[~np.isfinite(a)] = np.nan
    return a


def kept_indices(result: SimulationResult, spec: PlotSpec) -> np.ndarray:
    """The samples a chart of ``spec`` keeps: its drivers' extremes per bucket, plus its uniform grid."""
    t = np.asarray(result.t, dtype=np.float64)
    drivers: tuple[Feed, ...] = spec.drivers or tuple(s.source for s in spec.series)
    idx = decimate_indices(t, [d(result) for d in drivers], spec.budget)
    if spec.uniform and len(t) > spec.uniform:
        idx = np.union1d(idx, np.linspace(0, len(t) - 1, spec.uniform).astype(np.intp))
    return idx


def plot_series(
    result: SimulationResult, spec: PlotSpec, *, decimate: bool = True, indices: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """The arrays a chart of ``spec`` draws: ``(t, series_1, ..., series_k)``, non-finite as NaN.

    Decimated as the chart is (``decimate=False``: every sample; ``indices``: its kept samples,
    already found). Each series is evaluated on ``result.subsample(idx)``, so a derived series is
    computed on the kept samples only.
    """
    if decimate and indices is None:
        indices = kept_indices(result, spec)
    sub = result.subsample(indices) if decimate and indices is not None else result
    return (np.asarray(sub.t, dtype=np.float64).copy(),) + tuple(_clean(s.source(sub)) for s in spec.series)


@dataclass(frozen=True)
class PlotData:
    """Decimated arrays of every chart of one run (prepared off the GUI, sent together).

    ``series[key]`` (also ``data.<key>``) is ``(t, y_1, ..., y_k)`` of the plot ``key`` of :data:`PLOTS`.
    """

    series: dict[str, tuple[np.ndarray, ...]]
    duration: float
    n_points: int  # largest series length sent

    def all(self) -> dict[str, tuple[np.ndarray, ...]]:
        return self.series

    def __getattr__(self, key: str) -> tuple[np.ndarray, ...]:
        try:
            return self.__dict__["series"][key]
        except KeyError:
            raise AttributeError(key) from None


def plot_data_from_result(result: SimulationResult, plots: tuple[PlotSpec, ...] | None = None) -> PlotData:
    """Decimated chart data of one run, one entry per plot of the table (default :data:`PLOTS`).

    The multipliers chart holds the contact forces ``FORCE_SIGNS * λ`` (front traction −λ1, front
    lateral λ2, rear rolling −λ3, −λ4, rear lateral −λ5), each labelled with its sign.
    """
    # Plots decimated alike (the forces and the friction demand follow the same drivers) share one search.
    kept: dict[tuple[object, ...], np.ndarray] = {}
    series = {}
    for spec in PLOTS if plots is None else plots:
        key = (spec.drivers, spec.budget, spec.uniform) if spec.drivers else (spec.key,)
        if key not in kept:
            kept[key] = kept_indices(result, spec)
        series[spec.key] = plot_series(result, spec, indices=kept[key])
    t = np.asarray(result.t)
    duration = float(t[-1]) if len(t) else 0.0
    return PlotData(series, duration, max((len(a[0]) for a in series.values()), default=0))


def plotted_series_csv(result: SimulationResult, plots: tuple[PlotSpec, ...] | None = None) -> str:
    """Every plotted series (default: of :data:`PLOTS`) at every sample, one column each, named by
    the table's labels with units."""
    columns = [TIME_LABEL]
    data = [np.asarray(result.t, dtype=np.float64)]
    for spec in PLOTS if plots is None else plots:
        arrays = plot_series(result, spec, decimate=False)
        columns += [s.column for s in spec.series]
        data += list(arrays[1:])
    buffer = io.StringIO()
    header = ",".join(f'"{c}"' if "," in c else c for c in columns)
    np.savetxt(buffer, np.column_stack(data), delimiter=",", header=header, comments="", fmt="%.12g")
    return buffer.getvalue()


def _uplot_series(spec: PlotSpec) -> tuple[uplot.Series, ...]:
    out = [uplot.Series(label=TIME_LABEL)]
    for s in spec.series:
        entry = uplot.Series(label=s.label, stroke=s.color, width=2)
        if s.dash:
            entry["dash"] = (6.0, 4.0)
        out.append(entry)
    return tuple(out)


_EMPTY2 = (np.array([0.0, 1.0]),)


def _x_scale(duration: float) -> dict[str, uplot.Scale]:
    """The charts' time axis: seconds, from 0 to the run's end."""
    return {"x": uplot.Scale(time=False, auto=False, range=(0.0, float(duration)))}


class PlotsPanel(Panel):
    """The uPlot charts of one client (one per entry of :data:`PLOTS`) in a "Plots" folder."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        self.plots = PLOTS  # read when built: the table as it is now
        # An explicit x range (the run's time span), not an auto one: viser's client keeps an auto
        # x range *relative* to the data, and a chart re-created after a layout change could keep
        # showing the placeholder's [0, 1] window of a 20 s run.
        x_scale = _x_scale(1.0)
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        with gui.add_folder("Plots"):
            for spec in self.plots:
                self.handles[spec.key] = gui.add_uplot(
                    data=_EMPTY2 + tuple(np.zeros(2) for _ in spec.series),
                    series=_uplot_series(spec),
                    title=spec.title,
                    scales=x_scale,
                    legend=uplot.Legend(show=True),
                    aspect=spec.aspect,
                )
            self._duration = 1.0
            self.playhead = gui.add_uplot(
                data=(np.array([0.0, 0.0]), np.array([0.0, 1.0])),
                series=(
                    uplot.Series(label=TIME_LABEL),
                    uplot.Series(label="playback time", stroke="#e03131", width=3),
                ),
                title="Playback time",
                scales={"x": uplot.Scale(time=False, range=(0.0, 1.0)), "y": uplot.Scale(range=(0.0, 1.0))},
                legend=uplot.Legend(show=False),
                height=70,
            )

    def show(self, view: RunView) -> None:
        data = view.plots
        new_span = data.duration != self._duration and data.duration > 0
        for key, arrays in data.all().items():
            handle = self.handles.get(key)
            if handle is None:
                continue
            if new_span:
                handle.scales = _x_scale(data.duration)
            handle.data = arrays
        if new_span:
            self._duration = data.duration
            self.playhead.scales = {
                "x": uplot.Scale(time=False, range=(0.0, float(data.duration))),
                "y": uplot.Scale(range=(0.0, 1.0)),
            }

    def set_time(self, t: float, *, scrubbed: bool = False) -> None:
        """Move the playback marker: a 2-point vertical line (4 floats on the wire)."""
        t = float(t)
        self.playhead.data = (np.array([t, t]), np.array([0.0, 1.0]))
