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

import functools
import hashlib
import io
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
import viser.uplot as uplot

from wmr_core import SimulationResult
from wmr_core.contact import WHEELS

from ..colors import DESIRED_HEX, LIMIT_HEX, RUN_HUES_HEX, series_hex
from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..overlay import PinnedRun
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
    "tint",
    "RUN_STYLES",
    "nice_step",
    "y_range",
    "union_range",
    "x_window",
    "merge_on_union",
    "axes_for",
    "WINDOWS",
    "PIN_SERIES",
    "decimate_indices",
    "plot_series",
    "PlotData",
    "plot_data_from_result",
    "plotted_series_csv",
    "PlotsPanel",
]

POINT_BUDGET = 2000  # points per series sent to the browser
TIME_LABEL = "t [s]"
#: The run on screen's hue (app/colors.py): its first series in every chart.
RUN_HEX = RUN_HUES_HEX[0]
DASH = (8.0, 5.0)
DOT = (2.0, 4.0)
DASH_DOT = (10.0, 4.0, 2.0, 4.0)
LONG_DASH = (16.0, 6.0)


def tint(color: str, amount: float) -> str:
    """``color`` (``"#rrggbb"``) mixed with white by ``amount`` (0: itself, 1: white): a lighter
    shade of the same hue, for a run's second and third quantities in one chart."""
    rgb = [int(color[i : i + 2], 16) for i in (1, 3, 5)]
    return "#" + "".join(f"{round(c + (255 - c) * amount):02x}" for c in rgb)


#: How the series of one run in one chart are told apart (app/colors.py): series ``k`` is drawn in
#: member ``k`` of the run's hue family (:func:`app.colors.series_color`) with style ``k`` here:
#: (dash pattern or None: solid, line width).
RUN_STYLES: tuple[tuple[tuple[float, ...] | None, float], ...] = (
    (None, 2.5),
    (DASH, 2.0),
    (DOT, 2.5),
    (DASH_DOT, 2.0),
    (LONG_DASH, 2.0),
)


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

    :attr:`~wmr_core.SimulationResult.contact_at_samples` (compiled, pointwise, once for the three
    wheels): on a chart's subsample it is evaluated at the kept samples only. A lifted wheel's
    infinite demand becomes a gap (NaN).
    """

    wheel: int  # index into wmr_core.contact.WHEELS

    def __call__(self, result: SimulationResult) -> np.ndarray:
        return result.contact_at_samples.demand[self.wheel]


@dataclass(frozen=True)
class Used:
    """The share of its grip a wheel used in a friction run, ``|F|/(μN)`` with the plant's own forces
    and loads (docs/physics.md §11): at most 1 at every wheel. ``wheels`` more than one: the larger
    share at each sample. A rolling run has none (NaN: no curve)."""

    wheels: tuple[int, ...]  # indices into wmr_core.contact.WHEELS

    def __call__(self, result: SimulationResult) -> np.ndarray:
        used = result.friction_used
        return np.full(result.t.size, np.nan) if used is None else used[:, list(self.wheels)].max(axis=1)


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
    pattern: tuple[float, ...] = DASH  # the dash pattern [px] when ``dash``
    width: float = 2.0
    style: int | None = None  # series index of its run: RUN_STYLES and family member (None: a fixed colour)

    def styled(self, run: int) -> SeriesSpec:
        """This series drawn for run ``run`` (0: the run on screen, 1..4: a pinned run's slot): the
        member of that run's hue family for this series, the same dash."""
        if self.style is None:
            return self
        pattern, width = RUN_STYLES[self.style % len(RUN_STYLES)]
        return SeriesSpec(
            self.label,
            self.unit,
            self.source,
            series_hex(run, self.style),
            pattern is not None,
            pattern or DASH,
            width,
            self.style,
        )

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
    short: str = ""  # the name on its enlarge button ("Enlarge torques")
    min_span: float = 0.0  # the y axis never spans less (round-off draws flat, not as noise)
    nonneg: bool = False  # the y axis starts at 0 (a norm, a ratio)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(s.label for s in self.series)


def _series(specs: tuple[tuple[str, str, Feed], ...], first: int = 0) -> tuple[SeriesSpec, ...]:
    """SeriesSpecs of the run on screen's quantities, series ``first + i`` of the chart each: a member
    of the run's hue family and a dash of :data:`RUN_STYLES` of its own (app/colors.py)."""
    return tuple(
        SeriesSpec(label, unit, source, "", style=first + i).styled(0) for i, (label, unit, source) in enumerate(specs)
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
        "τ [N m]",
        # applied torques (solid, dashed) and, where an actuator limit is set, the commanded ones
        _series((("τ_f drive", "N m", Source("tau", 0)), ("τ_α steering", "N m", Source("tau", 1))))
        # where an actuator limit is set, the commanded torques (dotted, dash-dot)
        + _series((("τ_f commanded", "N m", Commanded(0)), ("τ_α commanded", "N m", Commanded(1))), first=2),
        # decimated by the applied torques, as before the limits (same samples when none is set)
        drivers=(Source("tau", 0), Source("tau", 1)),
        short="torques",
        min_span=0.1,
    ),
    PlotSpec(
        "error",
        "Tracking error [m]",
        "|e| [m]",
        # The ideal curve (19) is a smooth closed form in t: derived on the kept samples only.
        # the run in its hue; what is asked for (the ideal curve) in the desired colour, dashed
        _series((("|e| simulated", "m", Source("error_norm")),))
        + (SeriesSpec("ideal e(t) (19)", "m", Source("ideal_error_norm"), DESIRED_HEX, dash=True, width=2.0),),
        drivers=(Source("error_norm"),),
        short="tracking error",
        min_span=1e-3,
        nonneg=True,
    ),
    PlotSpec(
        "multipliers",
        "Contact forces from the multipliers λ1..λ5 [N]",
        "F [N]",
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
        short="contact forces",
        min_span=1.0,
    ),
    PlotSpec(
        "steering",
        "Steering angle α [rad] and speed u [m/s]",
        "α [rad], u [m/s]",
        _series((("α steering [rad]", "rad", Source("q", 3)), ("u speed [m/s]", "m/s", Source("nu", 0)))),
        short="steering and speed",
        min_span=0.1,
    ),
    PlotSpec(
        "demand",
        "Friction demand |F|/(μN)",
        "|F|/(μN) [1]",
        # Each wheel's demand against the limit 1 (docs/physics.md §10); like the forces it follows
        # the accelerations, torques and steering rate, so it is decimated by them.
        # (dimensionless: the export's columns carry the unit "1")
        # A friction run also draws the friction the wheels used in the plant (their circles: at most
        # 1), at each sample the most used wheel's: the demand is then what rolling would have needed
        # for its motion (docs/physics.md §11). (One series: member 4 of a run's hue family is too
        # close to the limit's colour, app/colors.py.)
        _series(tuple((f"{wheel} |F|/(μN)", "1", Demand(i)) for i, wheel in enumerate(WHEELS)))
        + (SeriesSpec("limit 1 (slides above)", "1", Constant(1.0), LIMIT_HEX, dash=True),)
        + _series((("friction used (most used wheel)", "1", Used((0, 1, 2))),), first=3),
        drivers=(
            Source("nu_dot", 0),
            Source("nu_dot", 1),
            Source("tau", 0),
            Source("tau", 1),
            Source("nu", 1),
        ),
        budget=POINT_BUDGET // 2,
        uniform=POINT_BUDGET // 2,
        short="friction demand",
        min_span=0.1,
        nonneg=True,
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
    from ..simplify import sorted_unique

    return sorted_unique(np.concatenate(idx))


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


# -- honest scales (pure) -----------------------------------------------------------------
#: The x-window of "transient": the first TRANSIENT_FACTOR / λ seconds (the ideal error
#: e0(1+λt)e^(−λt) is below 2 % of e0 after 5.83/λ s, docs/physics.md §6).
TRANSIENT_FACTOR = 6.0
WINDOWS = ("whole run", "transient (first 6/λ s)")


def nice_step(span: float) -> float:
    """A round tick step (1, 2 or 5 times a power of ten) giving about five ticks over ``span``."""
    raw = max(float(span), 1e-300) / 5.0
    power = 10.0 ** np.floor(np.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * power >= raw:
            return float(m * power)
    return float(10.0 * power)


def y_range(
    ys: tuple[np.ndarray, ...] | list[np.ndarray], min_span: float, nonneg: bool = False
) -> tuple[float, float]:
    """The y axis of a chart drawing ``ys``: the data with a little margin, never narrower than
    ``min_span`` (so 1e-13 m of round-off draws as a flat line at zero, not as a diverging curve),
    from 0 when ``nonneg``, its ends rounded to a tick step. NaNs (gaps) are ignored."""
    finite = [np.asarray(y, dtype=np.float64) for y in ys]
    finite = [y[np.isfinite(y)] for y in finite]
    finite = [y for y in finite if y.size]
    lo_d = min((float(y.min()) for y in finite), default=0.0)
    hi_d = max((float(y.max()) for y in finite), default=0.0)
    if nonneg:
        lo_d = min(lo_d, 0.0)
    span = max(hi_d - lo_d, min_span, 1e-300)
    mid = 0.5 * (lo_d + hi_d)
    half = 0.5 * span * (1.08 if hi_d - lo_d >= min_span else 1.0)
    lo, hi = mid - half, mid + half
    if nonneg and lo_d >= 0.0:
        lo, hi = 0.0, max(hi_d * 1.08, min_span)
    step = nice_step(hi - lo)
    lo = float(f"{np.floor(lo / step + 1e-9) * step:.12g}")  # 0.6, not 0.6000000000000001
    hi = float(f"{np.ceil(hi / step - 1e-9) * step:.12g}")
    if nonneg and lo_d >= 0.0:
        lo = 0.0
    return (lo, hi if hi > lo else lo + max(min_span, 1e-300))


def union_range(a: tuple[float, float] | None, b: tuple[float, float]) -> tuple[float, float]:
    """The smallest range holding both (the "lock y-axes" range only grows: a locked axis never
    hides a curve that leaves it)."""
    return b if a is None else (min(a[0], b[0]), max(a[1], b[1]))


def x_window(
    duration: float,
    mode: str,
    lam: float = 0.0,
    t: np.ndarray | None = None,
    err: np.ndarray | None = None,
) -> tuple[float, float]:
    """The time axis: the whole run, or its transient: the first 6/λ s, or for a controller
    without λ the time until |e| stays below 2 % of its peak, plus a fifth (never past the end)."""
    end = max(float(duration), 1e-9)
    if mode != WINDOWS[1]:
        return (0.0, end)
    if lam > 0:
        return (0.0, min(end, TRANSIENT_FACTOR / lam))
    if t is None or err is None or len(t) == 0:
        return (0.0, end)
    e = np.nan_to_num(np.abs(np.asarray(err, dtype=np.float64)), nan=0.0)
    above = np.nonzero(e > 0.02 * float(e.max()))[0] if e.max() > 0 else np.array([], dtype=int)
    if above.size == 0:
        return (0.0, end)
    settle = float(np.asarray(t)[min(int(above[-1]) + 1, len(t) - 1)])
    return (0.0, min(end, max(1.2 * settle, end / 50)))


def merge_on_union(runs: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    """One x array for several runs' ``(t, y_1, ...)``: the union of their times, each series
    linearly interpolated there (exact for the drawn polylines) and a gap outside its run."""
    if len(runs) == 1:
        return runs[0]
    x = runs[0][0]
    for r in runs[1:]:
        x = np.union1d(x, r[0])
    out: list[np.ndarray] = [x]
    for r in runs:
        t = r[0]
        for y in r[1:]:
            y = np.asarray(y, dtype=np.float64)
            ok = np.isfinite(y)
            if ok.sum() < 2:
                out.append(np.full(x.shape, np.nan))
                continue
            v = np.interp(x, t[ok], y[ok], left=np.nan, right=np.nan)
            # gaps stay gaps: a point between two samples of which one is NaN is NaN
            j = np.clip(np.searchsorted(t, x), 0, len(t) - 1)
            v[~ok[j]] = np.nan
            out.append(v)
    return tuple(out)


# -- the charts -----------------------------------------------------------------------------
#: Series of a pinned run drawn in each chart (indices into the chart's series).
PIN_SERIES: dict[str, tuple[int, ...]] = {"error": (0,), "torques": (0, 1), "steering": (0, 1)}
#: The order of the charts in the column: the two that carry the paper's message first.
DISPLAY_ORDER = ("error", "torques", "steering", "multipliers", "demand")
PLAYHEAD_HEX = "#e03131"
#: The playhead strip's uPlot height [px]: a 24 px strip above its time axis (app/layout.py sizes).
PLAYHEAD_HEIGHT = {False: 74, True: 88}
CHART_PADDING = (12, 24, 0, 0)  # top (room for the top tick's label), right, bottom, left
LECTURE_CSS = (
    "<style>.uplot .u-legend{font-size:19px !important;margin:0 !important}"
    ".uplot .u-title{font-size:21px !important}</style>"
)


#: The y axes' tick steps: 1, 2, 5 x 10^k from 1e-3 up. uPlot prints tick values with at most three
#: decimals, so a finer step would label every tick of a 1 mm span "0" (the round-off look).
Y_INCRS = tuple(float(f"{m * 10.0**k:.12g}") for k in range(-3, 7) for m in (1, 2, 5))


def axes_for(y_label: str, lecture: bool, *, y_visible: bool = True) -> tuple[uplot.Axis, uplot.Axis]:
    """The time and y axes with their labels and units; fixed sizes (app/layout.py) so the time
    axes of every chart and of the playhead strip line up; 18 px and more in the lecture layout."""
    px = 18 if lecture else 13
    font = f"{px}px system-ui, sans-serif"
    label_font = f"bold {px}px system-ui, sans-serif"
    label_size = 28 if lecture else 20
    x = uplot.Axis(label=TIME_LABEL, font=font, labelFont=label_font, labelSize=label_size, size=36 if lecture else 30)
    y = uplot.Axis(label=y_label, font=font, labelFont=label_font, labelSize=label_size, size=64 if lecture else 46)
    y["incrs"] = Y_INCRS
    if not y_visible:
        y["stroke"] = "rgba(0,0,0,0)"
        y["grid"] = {"show": False}
        y["ticks"] = {"show": False}
    return x, y


def uplot_series(specs: list[SeriesSpec] | tuple[SeriesSpec, ...]) -> tuple[uplot.Series, ...]:
    out = [uplot.Series(label=TIME_LABEL)]
    for s in specs:
        # no point markers: a simplified curve has few points, and markers would hide its shape
        entry = uplot.Series(label=s.label, stroke=s.color, width=s.width, points={"show": False})
        if s.dash:
            entry["dash"] = tuple(s.pattern)
        out.append(entry)
    return tuple(out)


def _digest(value: object) -> bytes:
    """A fingerprint of what a chart property would send (arrays by content)."""
    h = hashlib.blake2b(digest_size=16)
    if isinstance(value, tuple) and value and isinstance(value[0], np.ndarray):
        for a in value:
            a = np.ascontiguousarray(a, dtype=np.float64)
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
    else:
        h.update(repr(value).encode())
    return h.digest()


_EMPTY2 = (np.array([0.0, 1.0]),)


def _same_pins(a: tuple[PinnedRun, ...], b: tuple[PinnedRun, ...]) -> bool:
    """The same pinned runs, labels and colours (each run's view by identity: it never changes)."""
    return len(a) == len(b) and all(
        p.view is q.view and (p.label, p.slot, p.color) == (q.label, q.slot, q.color) for p, q in zip(a, b, strict=True)
    )


class PlotsPanel(Panel):
    """The charts of one client in a column of their own (a viser panel, tab "Plots"), sized by
    :class:`app.layout.ScreenLayout`: one uPlot chart per entry of :data:`PLOTS`, a playhead strip
    on the charts' time axis, an enlarge button per chart, "lock y-axes" and "Time window"."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        self.plots = PLOTS  # read when built: the table as it is now
        self.specs = {spec.key: spec for spec in self.plots}
        order = [k for k in DISPLAY_ORDER if k in self.specs] + [k for k in self.specs if k not in DISPLAY_ORDER]
        self.lecture = False
        self.geometry: Any = None  # app.layout.Geometry once laid out
        self.enlarged: str | None = None
        self._view: RunView | None = None
        self._pins: tuple[PinnedRun, ...] = ()
        self._locked: dict[str, tuple[float, float]] = {}
        self._sent: dict[tuple[str, str], bytes] = {}
        self._y_sent: dict[str, tuple[float, float]] = {}
        self._duration = 1.0
        self._x = (0.0, 1.0)
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        self.enlarge_buttons: dict[str, viser.GuiButtonHandle] = {}
        self.covered = False  # another view (the controller comparison) has the column: see cover()
        self.window = gui.add_panel()
        self.tab = self.window.add_tab("Plots", viser.Icon.CHART_LINE)  # other views may add to the column
        with self.tab:
            self.lecture_css = gui.add_html(LECTURE_CSS, visible=False)
            x_axis, y_axis = axes_for("", False, y_visible=False)
            self.playhead = gui.add_uplot(
                data=(np.array([0.0, 0.0]), np.array([0.0, 1.0])),
                series=(
                    uplot.Series(label=TIME_LABEL),
                    uplot.Series(label="playback time", stroke=PLAYHEAD_HEX, width=4),
                ),
                scales={
                    "x": uplot.Scale(time=False, auto=False, range=(0.0, 1.0)),
                    "y": uplot.Scale(auto=False, range=(0.0, 1.0)),
                },
                axes=(x_axis, y_axis),
                legend=uplot.Legend(show=False),
                height=PLAYHEAD_HEIGHT[False],
                padding=CHART_PADDING,
            )
            for n, key in enumerate(order):
                spec = self.specs[key]
                # An explicit x range (the run's time span), not an auto one: viser's client keeps an
                # auto x range *relative* to the data, and a chart re-created after a layout change
                # could keep showing the placeholder's [0, 1] window of a 20 s run.
                self.handles[key] = gui.add_uplot(
                    data=_EMPTY2 + tuple(np.zeros(2) for _ in spec.series),
                    series=uplot_series(spec.series),
                    title=spec.title,
                    scales=self._scales((0.0, 1.0), (0.0, max(spec.min_span, 1e-3))),
                    axes=axes_for(spec.y_label, False),
                    legend=uplot.Legend(show=True, live=False),
                    aspect=spec.aspect,
                    padding=CHART_PADDING,
                )
                button = gui.add_button(f"Enlarge {spec.short or spec.title}", icon=viser.Icon.MAXIMIZE, color="gray")
                button.on_click(ctx.guard(functools.partial(self._enlarge_clicked, key)))
                self.enlarge_buttons[key] = button
                if n == 1:  # under the two charts that carry the paper's message
                    self._add_options(gui)
            if len(order) < 2:
                self._add_options(gui)

    def _add_options(self, gui: viser.GuiApi) -> None:
        self.lock = gui.add_checkbox(
            "lock y-axes",
            False,
            hint="keep each chart's y range when a control changes (it only grows), so runs compare by eye",
        )
        self.lock.on_update(self.ctx.guard(lambda _e: self._lock_changed()))
        self.time_window = gui.add_dropdown(
            "Time window",
            WINDOWS,
            initial_value=WINDOWS[0],
            hint="the whole run, or its transient: the first 6/λ s (where the error decays)",
        )
        self.time_window.on_update(self.ctx.guard(lambda _e: self._render()))

    # -- scales -------------------------------------------------------------------------
    @staticmethod
    def _scales(x: tuple[float, float], y: tuple[float, float]) -> dict[str, uplot.Scale]:
        return {
            "x": uplot.Scale(time=False, auto=False, range=(float(x[0]), float(x[1]))),
            "y": uplot.Scale(auto=False, range=(float(y[0]), float(y[1]))),
        }

    def _lock_changed(self) -> None:
        if not self.lock.value:
            self._locked.clear()
        self._render()

    def y_ranges(self) -> dict[str, tuple[float, float]]:
        """Each chart's y range as last sent (tests and tools)."""
        return dict(self._y_sent)

    # -- what the session calls -----------------------------------------------------------
    def close(self) -> None:
        """The tab closed: let go of the run and the pinned runs now (the session itself waits for
        the cyclic collector, app/trimmer.py)."""
        self._view = None
        self._pins = ()

    def show(self, view: RunView) -> None:
        self._view = view
        self._render()

    def show_pins(self, pins: tuple[PinnedRun, ...]) -> None:
        """Draw each pinned run's curves (error, torques, steering) in its colour, labelled with its
        label, on the union of its and the current run's times."""
        pins = tuple(pins)
        if _same_pins(pins, self._pins):  # a run's publish asks every time; its show() then draws
            return
        self._pins = pins
        self._render()

    def set_time(self, t: float, *, scrubbed: bool = False) -> None:
        """Move the playback marker: a 2-point vertical line (4 floats on the wire)."""
        t = float(t)
        self.playhead.data = (np.array([t, t]), np.array([0.0, 1.0]))

    def set_lecture(self, on: bool) -> None:
        """Chart text at 18 px and more (axes on the canvas, legends and titles by CSS)."""
        self.lecture = bool(on)
        self.lecture_css.visible = self.lecture
        self._put_prop(self.playhead, "playhead", "axes", axes_for("", self.lecture, y_visible=False))
        self._put_prop(self.playhead, "playhead", "height", PLAYHEAD_HEIGHT[self.lecture])
        for key, handle in self.handles.items():
            self._put_prop(handle, key, "axes", axes_for(self.specs[key].y_label, self.lecture))

    def apply_geometry(self, geometry: Any) -> None:
        """Size the charts for ``geometry`` (:class:`app.layout.Geometry`; the layout docks the column)."""
        self.geometry = geometry
        self._apply_sizes()

    def cover(self, on: bool) -> None:
        """Hide the run's charts and their options while another view (app/panels/compare.py) shows
        its own in this column (``on``), or show them again; the run's data keep being updated."""
        self.covered = bool(on)
        self.playhead.visible = self.lock.visible = self.time_window.visible = not self.covered
        self._apply_sizes()

    # -- enlarge ----------------------------------------------------------------------------
    def _enlarge_clicked(self, key: str, _event: object) -> None:
        self._toggle_enlarge(key)

    def _toggle_enlarge(self, key: str) -> None:
        self.enlarged = None if self.enlarged == key else key
        self._apply_sizes()

    def _apply_sizes(self) -> None:
        g = self.geometry
        if g is None:
            return
        big = self.enlarged
        for key, handle in self.handles.items():
            spec = self.specs[key]
            visible = (big is None or key == big) and not self.covered
            handle.visible = visible
            if big == key:  # the whole column's height (viser's docks do not widen a column reliably)
                height = int(max(g.first_height * 1.3, g.window[1] - 330 if not g.phone else g.first_height * 1.3))
            else:
                height = g.chart_height(key)
            self._put_prop(handle, key, "height", int(height))
            label = "Show all charts" if big == key else f"Enlarge {spec.short or spec.title}"
            button = self.enlarge_buttons[key]
            button.visible = visible
            if button.label != label:
                button.label = label

    # -- drawing ------------------------------------------------------------------------------
    def _put_prop(self, handle: viser.GuiUplotHandle, key: str, prop: str, value: object) -> bool:
        """Assign ``handle.<prop> = value`` unless it equals what this chart last sent."""
        digest = _digest(value)
        if self._sent.get((key, prop)) == digest:
            return False
        self._sent[(key, prop)] = digest
        setattr(handle, prop, value)
        return True

    def _render(self) -> None:
        view = self._view
        if view is None:
            return
        data = view.plots
        pins = [p for p in self._pins if p.view is not None]
        duration = max([data.duration] + [p.view.plots.duration for p in pins])
        result = view.result
        lam = float(getattr(result.scenario.controller, "lam", 0.0) or 0.0)
        err = data.series.get("error")
        x = x_window(
            duration,
            self.time_window.value,
            lam,
            None if err is None else err[0],
            None if err is None else err[1],
        )
        self._x = x
        self._duration = duration
        for key, arrays in data.all().items():
            handle = self.handles.get(key)
            if handle is None:
                continue
            spec = self.specs[key]
            # a series that is one gap (the commanded torques without actuator limits) is left out,
            # so the legend names only what is drawn
            drawn = [i for i, y in enumerate(arrays[1:]) if np.isfinite(y).any()] or [0]
            specs = [spec.series[i] for i in drawn]
            runs = [(arrays[0],) + tuple(arrays[1 + i] for i in drawn)]
            wanted = PIN_SERIES.get(key, ())
            for pin in pins if wanted else ():
                theirs = pin.view.plots.series.get(key)
                if theirs is None:
                    continue
                runs.append((theirs[0],) + tuple(theirs[1 + i] for i in wanted))
                for i in wanted:
                    s = spec.series[i].styled(pin.slot)
                    specs.append(
                        SeriesSpec(
                            f"{s.label.split(' ')[0]} {pin.label}",
                            s.unit,
                            s.source,
                            s.color,
                            s.dash,
                            s.pattern,
                            s.width,
                            s.style,
                        )
                    )
            merged = merge_on_union(runs)
            y = y_range(merged[1:], spec.min_span, spec.nonneg)
            if self.lock.value:
                y = union_range(self._locked.get(key), y)
                self._locked[key] = y
            self._y_sent[key] = y
            self._put_prop(handle, key, "series", uplot_series(specs))
            self._put_prop(handle, key, "scales", self._scales(x, y))
            self._put_prop(handle, key, "data", merged)
        self._put_prop(
            self.playhead,
            "playhead",
            "scales",
            {"x": uplot.Scale(time=False, auto=False, range=x), "y": uplot.Scale(auto=False, range=(0.0, 1.0))},
        )
