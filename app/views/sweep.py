"""What a sweep puts on screen, from its table: pure functions, no viser.

A tab's sweep (:mod:`app.panels.sweep`) varies one numeric field of the scenario over a range, or
draws a seeded Monte Carlo over the payload and the start offsets, and gets back a
:class:`~wmr_core.sweep.SweepTable` with each run's decimated path. This module turns that table
into a :class:`SweepView`: the fan of paths (one polyline per run, coloured by the swept value
through :data:`COLORMAP`), a colour bar with round ticks (:func:`colorbar_ticks`,
:func:`colorbar_html`), the metric charts (each metric against the swept value, settling time beside
the ideal law's 5.83/λ of docs/physics.md §6.2 when λ is swept, each wheel's loaded friction demand
beside its limit 1 of docs/physics.md §10 with the runs where a wheel lifts marked "⚠ tipping", the
lowest wheel load beside 0, where a wheel lifts) and the labels of the run chooser. A Monte Carlo
study's samples have no order: its charts are scatters (each sample a point, none joined), and one
more chart shows the lateral start offset each sample drew.

Bounds (per tab): at most :data:`MAX_RUNS` runs, each path at most :data:`FAN_POINTS` points, and
the whole fan at most :data:`FAN_BYTES` bytes of vertices (paths are decimated further to fit).
"""

from __future__ import annotations

import functools
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from wmr_core import Scenario
from wmr_core.fields import field_specs
from wmr_core.sweep import METRICS, SweepTable, ideal_settling_time

from .charts import y_range

__all__ = [
    "MAX_RUNS",
    "FAN_POINTS",
    "FAN_BYTES",
    "FAN_Z",
    "COLORMAP",
    "SweepParameter",
    "sweep_parameters",
    "colors_for",
    "colorbar_image",
    "colorbar_ticks",
    "colorbar_html",
    "FanPath",
    "fan_paths",
    "ChartSpec",
    "CHARTS",
    "ChartData",
    "chart_data",
    "LATERAL",
    "TIPPING_LABEL",
    "tipping_rows",
    "tipping_summary",
    "run_label",
    "SweepView",
    "prepare_sweep_view",
]

#: Most runs one tab's sweep may have.
MAX_RUNS = 200
#: Most points kept of each run's path (``series=`` of the sweep).
FAN_POINTS = 300
#: Most bytes of fan vertices sent to the browser (float32 segment ends: 24 bytes a segment).
FAN_BYTES = 400_000
#: Height of the fan above the ground [m]: under the run's own paths (0.004, 0.012), over the grid.
FAN_Z = 0.002

#: A perceptually ordered colour map: viridis from 0 to about 0.57 (7 stops, linearly interpolated),
#: low values dark purple, high values green. Viridis' lighter half (to its yellow end, 1.3:1 on
#: white) is left out: every stop keeps a contrast of 3:1 or more against the white 3D view
#: (app/views/colors.py), and its lightness still rises monotonically, so the order reads under every
#: colour-vision deficiency.
COLORMAP = np.array(
    [(68, 1, 84), (72, 36, 117), (65, 68, 135), (53, 95, 141), (42, 120, 142), (33, 145, 140), (32, 160, 135)],
    dtype=np.float64,
)


# -- what can be swept ------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepParameter:
    """One field a sweep can vary: its dotted path, label with unit, model bounds and default span."""

    path: str
    title: str
    minimum: float
    maximum: float
    low: float  # the span the form proposes (a GUI range, or a sensible part of the model's)
    high: float

    @property
    def option(self) -> str:
        """The dropdown's text: ``"controller.lam: λ [1/s]"``."""
        return f"{self.path}: {self.title}"


#: The scenario's parts whose fields a sweep can vary (then the scenario's own).
_PARTS = ("controller", "trajectory", "vehicle", "initial")


def sweep_parameters(scenario: Scenario) -> dict[str, SweepParameter]:
    """The numeric fields of ``scenario`` a sweep can vary, by dotted path.

    Every field declared with :func:`~wmr_core.fields.quantity` of the controller, the trajectory,
    the vehicle and the initial error (read for the kinds ``scenario`` has), then the scenario's
    own (duration, payload, ...): their labels, model bounds and GUI spans.
    """
    return dict(_parameters_of(tuple(type(getattr(scenario, head)) for head in _PARTS)))


@functools.cache
def _parameters_of(models: tuple[type[BaseModel], ...]) -> dict[str, SweepParameter]:
    """:func:`sweep_parameters` for the part models ``models`` (controller, trajectory, vehicle,
    initial error): made once per combination of kinds, as every published run asks again."""
    out: dict[str, SweepParameter] = {}
    groups: list[tuple[str, type[BaseModel]]] = [
        (f"{head}.", model) for head, model in zip(_PARTS, models, strict=True)
    ]
    groups.append(("", Scenario))
    for prefix, model in groups:
        for name, spec in field_specs(model).items():
            lo = spec.gui_min if math.isfinite(spec.gui_min) else spec.minimum
            hi = spec.gui_max if math.isfinite(spec.gui_max) else spec.maximum
            if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
                path = prefix + name
                out[path] = SweepParameter(path, spec.title, spec.minimum, spec.maximum, lo, hi)
    return out


# -- colours ----------------------------------------------------------------------------------
def colors_for(values: Sequence[float] | np.ndarray, low: float, high: float) -> np.ndarray:
    """``(N, 3)`` uint8 colours of ``values`` on :data:`COLORMAP` from ``low`` to ``high``
    (clipped; one value or an empty span maps to the middle)."""
    v = np.asarray(values, dtype=np.float64)
    span = high - low
    s = np.clip((v - low) / span, 0.0, 1.0) if span > 0 else np.full(v.shape, 0.5)
    s = np.where(np.isfinite(s), s, 0.5)
    x = s * (len(COLORMAP) - 1)
    i = np.minimum(x.astype(np.intp), len(COLORMAP) - 2)
    f = (x - i)[:, None]
    return np.rint(COLORMAP[i] * (1 - f) + COLORMAP[i + 1] * f).astype(np.uint8)


def colorbar_image(width: int = 256, height: int = 14) -> np.ndarray:
    """A ``(height, width, 3)`` image of :data:`COLORMAP`, low values on the left."""
    row = colors_for(np.linspace(0.0, 1.0, width), 0.0, 1.0)
    return np.repeat(row[None, :, :], height, axis=0)


def _tick_text(value: float, step: float) -> str:
    """A tick's text with as many decimals as its step needs (``0.5``, ``2``, ``7.5``)."""
    decimals = max(0, -int(math.floor(math.log10(step) + 1e-9))) if step > 0 else 0
    text = f"{value:.{decimals}f}"
    return "0" if float(text) == 0 else text


def colorbar_ticks(low: float, high: float, target: int = 5) -> list[tuple[float, str]]:
    """Round ticks ``(position 0..1 along the bar, text)`` from ``low`` to ``high``: about
    ``target`` of them at 1, 2 or 5 times a power of ten, both ends included (a round tick within
    a third of a step of an end gives way to the end's own value)."""
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        return [(0.5, f"{low:.4g}")]
    raw = (high - low) / max(target, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw * 0.999)
    first = math.ceil(low / step - 1e-9) * step
    inner = [first + k * step for k in range(int((high - first) / step + 1e-9) + 1)]
    inner = [v for v in inner if v - low > step / 3 and high - v > step / 3]
    span = high - low
    ends = [(0.0, f"{low:.4g}"), (1.0, f"{high:.4g}")]
    return [ends[0], *(((v - low) / span, _tick_text(v, step)) for v in inner), ends[1]]


def colorbar_html(label: str, low: float, high: float, *, font_px: int = 14) -> str:
    """The fan's colour bar as HTML: its title (what colours the paths), the :data:`COLORMAP`
    gradient and the :func:`colorbar_ticks` below it, each tick a mark and a value."""
    stops = ", ".join(
        f"rgb({int(r)},{int(g)},{int(b)}) {100.0 * i / (len(COLORMAP) - 1):.1f}%"
        for i, (r, g, b) in enumerate(COLORMAP)
    )
    ticks = "".join(
        f'<span class="wmr-cbar-tick" style="position:absolute;left:{100.0 * at:.2f}%;top:0;'
        f'transform:translateX(-50%);text-align:center;white-space:nowrap">'
        f'<span style="display:block;margin:0 auto;width:1px;height:6px;background:#333"></span>{html.escape(text)}</span>'
        for at, text in colorbar_ticks(low, high)
    )
    return (
        f'<div class="wmr-cbar" style="font-size:{font_px}px;padding:2px 14px 4px">'
        f'<div class="wmr-cbar-title" style="margin-bottom:3px">paths coloured by <b>{html.escape(label)}</b></div>'
        f'<div style="height:14px;border-radius:2px;background:linear-gradient(to right, {stops})"></div>'
        f'<div style="position:relative;height:{font_px + 10}px">{ticks}</div></div>'
    )


# -- the fan ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FanPath:
    """One run's path: its row index, the value it is coloured by, segments and colour."""

    index: int
    value: float
    segments: np.ndarray  # (K, 2, 3) float32
    color: tuple[int, int, int]


def _decimated(x: np.ndarray, y: np.ndarray, points: int) -> np.ndarray:
    """(K, 2, 3) float32 segments of at most ``points`` evenly kept finite samples (ends kept)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    idx = np.unique(np.linspace(0, x.size - 1, min(points, x.size)).round().astype(np.intp))
    p = np.column_stack([x[idx], y[idx], np.full(idx.size, FAN_Z)]).astype(np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def fan_paths(
    table: SweepTable,
    color_by: str,
    low: float,
    high: float,
    *,
    max_paths: int = MAX_RUNS,
    max_bytes: int = FAN_BYTES,
    points: int = FAN_POINTS,
) -> list[FanPath]:
    """The fan: one :class:`FanPath` per row with a series, in row order, coloured by ``color_by``.

    At most ``max_paths`` paths (evenly chosen when there are more), each decimated so that all of
    them together stay within ``max_bytes`` of vertex data.
    """
    rows = [(row, s) for row, s in zip(table.rows, table.series) if s is not None]
    if len(rows) > max_paths:
        keep = np.unique(np.linspace(0, len(rows) - 1, max_paths).round().astype(np.intp))
        rows = [rows[int(k)] for k in keep]
    if not rows:
        return []
    per_path = max(2, min(points, max_bytes // (24 * len(rows)) + 1))  # K+1 points: K segments of 24 bytes
    values = np.array([float(row.get(color_by, math.nan)) for row, _ in rows])
    colors = colors_for(values, low, high)
    return [
        FanPath(int(row["index"]), float(v), _decimated(s["x"], s["y"], per_path), (int(c[0]), int(c[1]), int(c[2])))
        for (row, s), v, c in zip(rows, values, colors)
    ]


# -- the charts -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChartSpec:
    """One chart: metrics against the swept value, with an optional reference curve.

    ``reference`` is ``"ideal_settling"`` (5.83/λ, drawn only when λ is swept), ``"limit_1"`` (the
    friction limit), ``"lift_0"`` (a load of 0: the wheel lifts) or ``""``. ``y_label`` names the y
    axis with its unit. ``tipping`` adds the "⚠ tipping" marks: a point at the runs where a wheel lifts.
    ``monte_carlo`` charts are drawn for a Monte Carlo study only (the lateral offset it drew).
    ``legend`` names the metrics in the legend when their own labels would repeat the title.
    """

    key: str
    title: str
    metrics: tuple[str, ...]
    reference: str = ""
    y_label: str = ""
    tipping: bool = False
    monte_carlo: bool = False
    legend: tuple[str, ...] = ()


#: The column a Monte Carlo study draws the lateral start offset into (app/panels/sweep.py).
LATERAL = "initial.lateral"

#: The sweep's charts, in order (a chart whose metrics the table lacks is left empty).
CHARTS: tuple[ChartSpec, ...] = (
    ChartSpec("settling", "2 % settling time [s]", ("settling_time",), "ideal_settling", "settling time [s]"),
    ChartSpec("torque", "peak torque [N m]", ("peak_tau_f", "peak_tau_alpha"), y_label="peak |τ| [N m]"),
    ChartSpec(
        "friction",
        "friction demand per wheel |F|/(μN)",
        ("peak_demand_front", "peak_demand_right_rear", "peak_demand_left_rear"),
        "limit_1",
        "peak |F|/(μN), wheel loaded",
        tipping=True,
        legend=("front", "right rear", "left rear"),
    ),
    ChartSpec("load", "lowest wheel load N/N_rest", ("min_load_fraction",), "lift_0", "N / N at rest", tipping=True),
    ChartSpec("error", "tracking error [m]", ("peak_error", "final_error"), y_label="|e| [m]"),
    ChartSpec("energy", "energy used [J]", ("energy",), y_label="energy [J]"),
    ChartSpec("lateral", "lateral start offset drawn [m]", (LATERAL,), y_label="lateral offset [m]", monte_carlo=True),
)

REFERENCE_LABELS = {"ideal_settling": "ideal 5.83/λ", "limit_1": "limit 1", "lift_0": "lifts below 0"}
#: The legend entry of the runs where a wheel lifts (the tricycle tips): not a friction limit.
TIPPING_LABEL = "⚠ tipping (a wheel lifts)"


@dataclass(frozen=True)
class ChartData:
    """A chart's arrays ``(x, y_1, ..., y_k[, tipping][, reference])`` sorted by x (the tipping
    marks NaN where no wheel lifts), their legend labels, what each of them is (``kinds``: a
    metric, the tipping marks or a reference curve) and whether the metrics are a scatter (points
    that no line joins: app/panels/sweep.py) rather than lines."""

    arrays: tuple[np.ndarray, ...]
    labels: tuple[str, ...]
    scatter: bool = False
    kinds: tuple[str, ...] = ()  # per label: "metric", "tipping" or "reference"

    @property
    def points(self) -> int:
        """How many samples the chart draws."""
        return int(np.count_nonzero(np.isfinite(self.arrays[1]))) if len(self.arrays) > 1 else 0

    @property
    def y_range(self) -> tuple[float, float]:
        """The y axis: every series with a margin, at round ends (:func:`app.views.charts.y_range`),
        from 0 when nothing is negative. Sent explicitly: uPlot's own auto range turns NaN when a
        series starts with a gap (the tipping marks of a sweep whose first run stands)."""
        ys = [np.asarray(y, dtype=np.float64) for y in self.arrays[1:]]
        finite = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.zeros(0)
        scale = float(np.max(np.abs(finite))) if finite.size else 1.0
        nonneg = not finite.size or float(finite.min()) >= 0.0
        return y_range(ys, max(0.1 * scale, 1e-6), nonneg=nonneg)


def _column(table: SweepTable, name: str) -> np.ndarray:
    """A column as floats, NaN where the table has none (a metric it did not compute)."""
    if name in table.metrics or name in table.parameters:
        return table.column(name).astype(np.float64)
    return np.full(len(table.rows), np.nan)


def tipping_rows(table: SweepTable) -> np.ndarray:
    """Per row: whether a wheel lifted in that run (``min_load_fraction <= 0``: the tricycle tips)."""
    with np.errstate(invalid="ignore"):
        return _column(table, "min_load_fraction") <= 0.0


def chart_data(table: SweepTable, x_name: str, spec: ChartSpec, *, scatter: bool = False) -> ChartData:
    """``spec``'s metrics against the column ``x_name``, sorted by x (uPlot needs it).

    Rows where x or any of the chart's metrics has no value (a failed run, a run that never
    settled) are left out, so every curve is drawn from real values only. ``scatter`` (a Monte
    Carlo study) says the samples are drawn as points, none joined.
    """
    have = set(table.metrics) | set(table.parameters)
    metrics = tuple(m for m in spec.metrics if m in have)
    names = dict(zip(spec.metrics, spec.legend, strict=False))
    labels = tuple(names.get(m) or (METRICS[m].label if m in table.metrics else spec.y_label) for m in metrics)
    kinds = ("metric",) * len(metrics)
    if not table.rows or not metrics or (spec.monte_carlo and not scatter):
        return ChartData((np.zeros(0), *(np.zeros(0) for _ in metrics)), labels, scatter, kinds)
    x = table.column(x_name).astype(np.float64)
    ys = [_column(table, m) for m in metrics]
    ok = np.isfinite(x) & np.all([np.isfinite(y) for y in ys], axis=0)
    order = np.argsort(x[ok], kind="stable")
    xs = x[ok][order]
    arrays = [xs, *(y[ok][order] for y in ys)]
    if spec.tipping and "min_load_fraction" in table.metrics:
        tipped = tipping_rows(table)[ok][order]
        top = np.max(np.stack(arrays[1:]), axis=0)
        arrays.append(np.where(tipped, top, np.nan))
        labels += (TIPPING_LABEL,)
        kinds += ("tipping",)
    gx = arrays[0]
    if spec.reference == "ideal_settling" and x_name == "controller.lam":
        arrays.append(np.asarray(ideal_settling_time(np.maximum(gx, 1e-9)), dtype=np.float64))
        labels += (REFERENCE_LABELS["ideal_settling"],)
        kinds += ("reference",)
    elif spec.reference in ("limit_1", "lift_0"):
        arrays.append(np.full_like(gx, 1.0 if spec.reference == "limit_1" else 0.0))
        labels += (REFERENCE_LABELS[spec.reference],)
        kinds += ("reference",)
    return ChartData(tuple(arrays), labels, scatter, kinds)


def run_label(row: dict[str, Any], parameters: Sequence[str]) -> str:
    """The run chooser's text of one row: ``"#3 controller.lam=2.5 completed"``."""
    values = " ".join(
        f"{p.split('.')[-1]}={row[p]:.4g}" if isinstance(row[p], float) else f"{p}={row[p]}" for p in parameters
    )
    return f"#{row['index']} {values} {row['status']}"


@dataclass(frozen=True)
class SweepView:
    """Everything a finished (or cancelled) sweep draws."""

    fan: list[FanPath]
    charts: dict[str, ChartData]
    x_label: str
    colorbar: str
    low: float
    high: float
    run_labels: tuple[str, ...]
    summary: str


def tipping_summary(table: SweepTable, x_name: str, x_label: str) -> str:
    """``"⚠ tipping: a wheel lifts in 7 of 20 runs (λ [1/s] from 3.9 to 10)"``, or ``""`` when none
    lifts; ``x_label`` names the column ``x_name``."""
    tipped = tipping_rows(table)
    if not tipped.any():
        return ""
    x = _column(table, x_name)[tipped]
    x = x[np.isfinite(x)]
    where = f" ({x_label} from {x.min():.3g} to {x.max():.3g})" if x.size else ""
    return f"⚠ tipping: a wheel lifts in {int(tipped.sum())} of {len(table)} runs{where}"


def prepare_sweep_view(
    table: SweepTable, color_by: str, x_label: str, low: float, high: float, *, scatter: bool = False
) -> SweepView:
    """The :class:`SweepView` of ``table``, coloured and charted by the column ``color_by``; a Monte
    Carlo study (``scatter``) charts its samples as points."""
    counts = ", ".join(f"{n} {status}" for status, n in sorted(table.counts().items()))
    state = "" if table.complete else f" (cancelled: {len(table)} of {table.total})"
    summary = f"{len(table)} runs in {table.elapsed:.1f} s{state}: {counts or 'none'}"
    tipping = tipping_summary(table, color_by, x_label)
    if tipping:
        summary += f"; {tipping}"
    return SweepView(
        fan=fan_paths(table, color_by, low, high),
        charts={spec.key: chart_data(table, color_by, spec, scatter=scatter) for spec in CHARTS},
        x_label=x_label,
        colorbar=colorbar_html(x_label, low, high),
        low=low,
        high=high,
        run_labels=tuple(run_label(row, table.parameters) for row in table.rows),
        summary=summary,
    )
