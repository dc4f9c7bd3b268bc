"""The charts' view-model: the one table of charts (:data:`PLOTS`) and the series math; pure, no viser.

Each chart is one :class:`PlotSpec` entry: its title, axis labels with units, its series (label,
unit, colour, dash, and the result field that feeds it) and the series that drive its decimation.
The charts (:class:`app.panels.plots.PlotsPanel`), the simplification (app/views/simplify.py), the
exports (:func:`plotted_series_csv`, app/exports/) all read the table, so adding a chart is one
entry in :data:`PLOTS`.

A chart's series are evaluated on ``result.subsample(idx)`` only (:func:`plot_series`): derived
series (the multipliers, the ideal error curve) are never computed at full length for a chart.
The scales are honest (:func:`y_range`: never narrower than a chart's minimum span, so round-off
draws flat) and the time windows a chart offers (:data:`WINDOWS`) are computed once per run, with
its data (:func:`chart_windows`, :attr:`PlotData.windows`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from wmr_core import SimulationResult
from wmr_core._jit import JIT_OPTIONS
from wmr_core.contact import WHEELS

from .colors import CONTACT, DESIRED_HEX, LIMIT_HEX, RUN_HUES_HEX, SLIP, hex_of, series_hex

__all__ = [
    "Source",
    "Demand",
    "Used",
    "Lifted",
    "LIFT_LABEL",
    "Constant",
    "Commanded",
    "Feed",
    "SeriesSpec",
    "PlotSpec",
    "PLOTS",
    "POINT_BUDGET",
    "TIME_LABEL",
    "FORCE_SIGNS",
    "MULTIPLIER_LABELS",
    "tint",
    "RUN_STYLES",
    "nice_step",
    "y_range",
    "union_range",
    "x_window",
    "merge_on_union",
    "WINDOWS",
    "AUTO_WINDOW",
    "TIME_WINDOW_OPTIONS",
    "PRESET_WINDOWS",
    "AUTO_SHARE",
    "Window",
    "chart_windows",
    "auto_window",
    "LOG_DECADES",
    "log_range",
    "log_ticks",
    "shown_window",
    "SYMLOG_CHARTS",
    "symlog_scale",
    "PIN_SERIES",
    "DISPLAY_ORDER",
    "Y_INCRS",
    "sorted_unique",
    "union_indices",
    "decimate_indices",
    "kept_indices",
    "plot_series",
    "PlotData",
    "plot_data_from_result",
    "plotted_series_csv",
]

POINT_BUDGET = 2000  # points per series sent to the browser
TIME_LABEL = "t [s]"
#: A time window of the charts: ``(t0, t1)`` [s].
Window = tuple[float, float]
#: The run on screen's hue (app/views/colors.py): its first series in every chart.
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


#: How the series of one run in one chart are told apart (app/views/colors.py): series ``k`` is drawn in
#: member ``k`` of the run's hue family (:func:`app.views.colors.series_color`) with style ``k`` here:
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


#: The lifted wheels' colours in the demand chart: the rear wheels' as the 3D view draws them lifted
#: (app/scene/view.py); the front's lift red is too near the run's own reds there (tests/test_colors.py),
#: so it is drawn in the contact forces' plum.
LIFT_COLORS = (CONTACT, SLIP[1], SLIP[2])
#: A lifted wheel's series label (its wheel first): the charts add the time it lifts.
LIFT_LABEL = "{wheel} wheel lifted (load < 0)"


@dataclass(frozen=True)
class Lifted:
    """Where a wheel is off the ground (its normal load negative: the tricycle tips, docs/physics.md
    §10): 0 there, a gap elsewhere, so a run whose wheels all stay down draws (and names) nothing and
    a lift is a bar along the demand chart's floor from the time the load crosses zero."""

    wheel: int  # index into wmr_core.contact.WHEELS

    def __call__(self, result: SimulationResult) -> np.ndarray:
        return np.where(result.contact_at_samples.loads[self.wheel] < 0.0, 0.0, np.nan)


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
    of the run's hue family and a dash of :data:`RUN_STYLES` of its own (app/views/colors.py)."""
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
#: What the contact forces and the friction demand follow: the accelerations, the torques and the
#: steering rate (their closed forms are derived at these series' extremes).
FORCE_DRIVERS: tuple[Source, ...] = (
    Source("nu_dot", 0),
    Source("nu_dot", 1),
    Source("tau", 0),
    Source("tau", 1),
    Source("nu", 1),
)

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
        drivers=FORCE_DRIVERS,
        budget=POINT_BUDGET // 2,
        uniform=POINT_BUDGET // 2,
        short="contact forces",
        min_span=1.0,
    ),
    PlotSpec(
        "steering",
        "Steering angle α [rad] and speed u [m/s]",
        "α [rad], u [m/s]",
        # α read in place from the state (its column 3, as q's): ``result.q`` copies the run's pose
        _series((("α steering [rad]", "rad", Source("state", 3)), ("u speed [m/s]", "m/s", Source("nu", 0)))),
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
        # close to the limit's colour, app/views/colors.py.)
        _series(tuple((f"{wheel} |F|/(μN)", "1", Demand(i)) for i, wheel in enumerate(WHEELS)))
        + (SeriesSpec("limit 1 (slides above)", "1", Constant(1.0), LIMIT_HEX, dash=True),)
        + _series((("friction used (most used wheel)", "1", Used((0, 1, 2))),), first=3)
        # a lifted wheel's demand is a gap (no load): where it is off the ground, in a colour of its own
        + tuple(
            SeriesSpec(LIFT_LABEL.format(wheel=wheel), "1", Lifted(i), hex_of(rgb), width=6.0)
            for i, (wheel, rgb) in enumerate(zip(WHEELS, LIFT_COLORS, strict=True))
        ),
        drivers=FORCE_DRIVERS,
        budget=POINT_BUDGET // 2,
        uniform=POINT_BUDGET // 2,
        short="friction demand",
        min_span=0.1,
        nonneg=True,
    ),
)


def sorted_unique(indices: np.ndarray) -> np.ndarray:
    """The distinct values of an integer array, sorted: ``np.unique`` without its hash table, which
    costs more than the sort for the index sets here (a few thousand, mostly sorted already)."""
    a = np.sort(np.asarray(indices), kind="stable")
    if a.size < 2:
        return a
    keep = np.empty(a.size, dtype=bool)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]


def union_indices(parts: Sequence[np.ndarray], n: int) -> np.ndarray:
    """The distinct values of index arrays all within ``[0, n)``, sorted: :func:`sorted_unique` of
    their concatenation, by marking them in ``n`` flags (no sort: cheaper for the sets here)."""
    keep = np.zeros(n, dtype=np.bool_)
    for part in parts:
        keep[part] = True
    return np.flatnonzero(keep)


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
    keep = np.zeros(n, dtype=np.bool_)  # marks, not a sort of the index lists: n is small
    keep[::size] = True
    keep[-1] = True
    for y in ys:
        mark_block_extremes(np.ascontiguousarray(y, dtype=np.float64), 0, m // size, size, keep)
    return np.flatnonzero(keep)


# The library's decorator options (its cache falls back on a read-only install: wmr_core/_jit.py).
@numba.njit(**JIT_OPTIONS)
def mark_block_extremes(y: np.ndarray, i0: int, blocks: int, size: int, keep: np.ndarray) -> None:  # pragma: no cover
    """Mark in ``keep`` the minimum and maximum of each of ``blocks`` blocks of ``size`` samples of
    ``y`` from ``i0`` on, at their indices in ``y`` (any stride: a column of a run's arrays is read
    in place), a non-finite value counted as 0 and the first of equal values winning:
    ``np.argmin``/``np.argmax`` of the blocks in one pass, without their masked copy."""
    for b in range(blocks):
        j0 = i0 + b * size
        v = y[j0] if math.isfinite(y[j0]) else 0.0
        lo = v
        hi = v
        ilo = j0
        ihi = j0
        for i in range(j0 + 1, j0 + size):
            v = y[i] if math.isfinite(y[i]) else 0.0
            if v < lo:
                lo = v
                ilo = i
            if v > hi:
                hi = v
                ihi = i
        keep[ilo] = True
        keep[ihi] = True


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
    """Decimated arrays of every chart of one run (prepared off the GUI, sent together) and its time windows.

    ``series[key]`` (also ``data.<key>``) is ``(t, y_1, ..., y_k)`` of the plot ``key`` of :data:`PLOTS`.
    """

    series: dict[str, tuple[np.ndarray, ...]]
    duration: float
    n_points: int  # largest series length sent
    #: Each time window of :data:`WINDOWS` for this run (:func:`chart_windows`): made with the data.
    windows: dict[str, Window] = field(default_factory=dict)
    #: The plot area ``key -> (width, height)`` px each chart was simplified for
    #: (:func:`app.views.simplify.simplified_plot_data`; empty: not simplified for a screen).
    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)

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
    return PlotData(series, duration, max((len(a[0]) for a in series.values()), default=0), chart_windows(result))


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
#: The ``Time window`` option that picks one of :data:`WINDOWS` by itself (:func:`auto_window`).
AUTO_WINDOW = "auto (transient when short)"
#: What the ``Time window`` dropdown offers, the automatic choice first (its initial value).
TIME_WINDOW_OPTIONS = (AUTO_WINDOW, *WINDOWS)
#: The ``Time window`` option of each :attr:`wmr_core.presets.Preset.time_window` (a preset's own view).
PRESET_WINDOWS = {"auto": AUTO_WINDOW, "whole": WINDOWS[0], "transient": WINDOWS[1]}
#: The automatic window is the transient when it spans less than this share of the run (λ = 8's
#: 0.75 s of a 30 s run would fill 2.5 % of its axis; the default λ = 2's 3 s of 20 s is whole).
AUTO_SHARE = 0.15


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


#: A log axis spans at most this many decades below its top: round-off (1e-14 m) would otherwise
#: push the floor a preset is about into a thin band at the top.
LOG_DECADES = 4


def log_range(ys: tuple[np.ndarray, ...] | list[np.ndarray], decades: int = LOG_DECADES) -> tuple[float, float]:
    """The y axis of a log chart drawing ``ys``: whole decades from below the smallest positive value
    (but at most ``decades`` below the top's decade) to above the largest. NaNs and values <= 0 are
    ignored (a log axis cannot draw them)."""
    values = [np.asarray(y, dtype=np.float64) for y in ys]
    positive = [y[np.isfinite(y) & (y > 0.0)] for y in values]
    positive = [y for y in positive if y.size]
    if not positive:
        return (1e-3, 1.0)
    top = math.ceil(math.log10(max(float(y.max()) for y in positive)) - 1e-9)
    bottom = math.floor(math.log10(min(float(y.min()) for y in positive)) + 1e-9)
    bottom = min(max(bottom, top - decades), top - 1)
    return (float(f"1e{bottom}"), float(f"1e{top}"))


def log_ticks(y: tuple[float, float]) -> tuple[tuple[float, ...], tuple[str, ...]]:
    """The ticks of a log axis over ``y`` (whole decades, :func:`log_range`): one per decade with its
    label (``0.0001``, not the ``0`` uPlot's own three-decimal labels would print)."""
    lo, hi = (round(math.log10(v)) for v in y)
    values = tuple(float(f"1e{k}") for k in range(lo, hi + 1))
    return values, tuple(f"{v:g}" for v in values)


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


def chart_windows(result: SimulationResult) -> dict[str, Window]:
    """Each time window of :data:`WINDOWS` for this run, ``mode -> (t0, t1)`` [s] (:func:`x_window`
    on the full-resolution error): made once per run with its chart data, where the chart
    simplification holds its tolerance in each one and the charts show them."""
    t = np.asarray(result.t, dtype=np.float64)
    duration = float(t[-1]) if len(t) else 0.0
    lam = result.scenario.controller.ideal_lambda() or 0.0
    err = np.asarray(result.error_norm)
    return {mode: x_window(duration, mode, lam, t, err) for mode in WINDOWS}


def auto_window(runs: Sequence[PlotData], duration: float) -> str:
    """The mode of :data:`WINDOWS` the automatic ``Time window`` shows for ``runs`` (the run on
    screen and its pinned runs) on an axis of ``duration`` [s]: the transient when the longest of
    their transients (6/λ each, :func:`chart_windows`) is under :data:`AUTO_SHARE` of it, else the
    whole run (a transient that long is readable on the whole run's axis)."""
    ends = [r.windows[WINDOWS[1]][1] for r in runs if WINDOWS[1] in r.windows]
    if not ends or duration <= 0.0:
        return WINDOWS[0]
    return WINDOWS[1] if max(ends) < AUTO_SHARE * duration else WINDOWS[0]


def shown_window(mode: str, data: PlotData, duration: float, pinned: Sequence[PlotData] = ()) -> Window:
    """The time axis the charts show in ``mode``: the whole of ``duration`` (the run's, or the longest
    of it and its pinned runs'), else the run's own window of that mode (:attr:`PlotData.windows`);
    :data:`AUTO_WINDOW`: the mode :func:`auto_window` picks, its transient the longest of the runs'."""
    if mode == AUTO_WINDOW:
        runs = [data, *pinned]
        if auto_window(runs, duration) == WINDOWS[0]:
            return x_window(duration, WINDOWS[0])
        return (0.0, max(r.windows[WINDOWS[1]][1] for r in runs if WINDOWS[1] in r.windows))
    window = data.windows.get(mode)
    return x_window(duration, WINDOWS[0]) if mode == WINDOWS[0] or window is None else window


# -- a symmetric log (arcsinh) y axis ------------------------------------------------------------
#: The charts that offer a symmetric log y axis: λ = 8 peaks at ~25 N m, λ = 0.5 at ~0.3 N m.
SYMLOG_CHARTS = ("torques",)
#: Decades the symmetric log axis shows above its linear band around 0.
SYMLOG_DECADES = 4


def symlog_scale(ys: Sequence[np.ndarray]) -> tuple[float, float, float]:
    """``(lo, hi, linear)`` of a symmetric log axis (uPlot's arcsinh scale) for the series ``ys``:
    ±the power of ten above the largest |y|, linear within ±``linear`` (that power less
    :data:`SYMLOG_DECADES` decades), so every run's curve spans decades of its own however
    small its peak. NaNs (gaps) are ignored."""
    peaks = [float(np.nanmax(np.abs(y))) for y in ys if np.isfinite(np.asarray(y, dtype=np.float64)).any()]
    peak = max([p for p in peaks if p > 0.0], default=1.0)
    top = 10.0 ** math.ceil(math.log10(peak) - 1e-9)
    return (-top, top, float(f"{top * 10.0**-SYMLOG_DECADES:.12g}"))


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


# -- the charts' order and ticks ----------------------------------------------------------------
#: Series of a pinned run drawn in each chart (indices into the chart's series).
PIN_SERIES: dict[str, tuple[int, ...]] = {"error": (0,), "torques": (0, 1), "steering": (0, 1)}
#: The order of the charts in the column: the two that carry the paper's message first.
DISPLAY_ORDER = ("error", "torques", "steering", "multipliers", "demand")
#: The y axes' tick steps: 1, 2, 5 x 10^k from 1e-3 up. uPlot prints tick values with at most three
#: decimals, so a finer step would label every tick of a 1 mm span "0" (the round-off look).
Y_INCRS = tuple(float(f"{m * 10.0**k:.12g}") for k in range(-3, 7) for m in (1, 2, 5))
