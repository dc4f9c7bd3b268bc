"""What a sweep puts on screen, from its table: pure functions, no viser.

A tab's sweep (:mod:`app.panels.sweep`) varies one numeric field of the scenario over a range, or
draws a seeded Monte Carlo over the payload and the start offsets, and gets back a
:class:`~wmr_core.sweep.SweepTable` with each run's decimated path. This module turns that table
into a :class:`SweepView`: the fan of paths (one polyline per run, coloured by the swept value
through :data:`COLORMAP`), a colour bar, the metric charts (each metric against the swept value,
settling time beside the ideal law's 5.83/λ of docs/physics.md §6.2 when λ is swept, friction
demand beside its limit 1 of docs/physics.md §10) and the labels of the run chooser.

Bounds (per tab): at most :data:`MAX_RUNS` runs, each path at most :data:`FAN_POINTS` points, and
the whole fan at most :data:`FAN_BYTES` bytes of vertices (paths are decimated further to fit).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from wmr_core import Scenario
from wmr_core.fields import field_specs
from wmr_core.sweep import METRICS, SweepTable, ideal_settling_time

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
    "FanPath",
    "fan_paths",
    "ChartSpec",
    "CHARTS",
    "ChartData",
    "chart_data",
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
    friction limit) or ``""``.
    """

    key: str
    title: str
    metrics: tuple[str, ...]
    reference: str = ""


#: The sweep's charts, in order (a chart whose metrics the table lacks is left empty).
CHARTS: tuple[ChartSpec, ...] = (
    ChartSpec("settling", "2 % settling time [s]", ("settling_time",), "ideal_settling"),
    ChartSpec("torque", "peak torque [N m]", ("peak_tau_f", "peak_tau_alpha")),
    ChartSpec("friction", "peak friction demand |F|/(μN)", ("peak_friction_demand",), "limit_1"),
    ChartSpec("error", "tracking error [m]", ("peak_error", "final_error")),
    ChartSpec("energy", "energy used [J]", ("energy",)),
)

REFERENCE_LABELS = {"ideal_settling": "ideal 5.83/λ", "limit_1": "limit 1"}


@dataclass(frozen=True)
class ChartData:
    """A chart's arrays ``(x, y_1, ..., y_k[, reference])`` sorted by x, and their legend labels."""

    arrays: tuple[np.ndarray, ...]
    labels: tuple[str, ...]


def chart_data(table: SweepTable, x_name: str, spec: ChartSpec) -> ChartData:
    """``spec``'s metrics against the column ``x_name``, sorted by x (uPlot needs it).

    Rows where x or any of the chart's metrics has no value (a failed run, a run that never
    settled) are left out, so every curve is drawn from real values only.
    """
    metrics = tuple(m for m in spec.metrics if m in table.metrics)
    labels = tuple(METRICS[m].label for m in metrics)
    if not table.rows or not metrics:
        return ChartData((np.zeros(0), *(np.zeros(0) for _ in metrics)), labels)
    x = table.column(x_name).astype(np.float64)
    ys = [table.column(m).astype(np.float64) for m in metrics]
    ok = np.isfinite(x) & np.all([np.isfinite(y) for y in ys], axis=0)
    order = np.argsort(x[ok], kind="stable")
    xs = x[ok][order]
    arrays = [xs, *(y[ok][order] for y in ys)]
    if spec.reference == "ideal_settling" and x_name == "controller.lam":
        arrays.append(np.asarray(ideal_settling_time(np.maximum(xs, 1e-9)), dtype=np.float64))
        labels += (REFERENCE_LABELS["ideal_settling"],)
    elif spec.reference == "limit_1":
        arrays.append(np.ones_like(xs))
        labels += (REFERENCE_LABELS["limit_1"],)
    return ChartData(tuple(arrays), labels)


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
    low: float
    high: float
    run_labels: tuple[str, ...]
    summary: str


def prepare_sweep_view(table: SweepTable, color_by: str, x_label: str, low: float, high: float) -> SweepView:
    """The :class:`SweepView` of ``table``, coloured and charted by the column ``color_by``."""
    counts = ", ".join(f"{n} {status}" for status, n in sorted(table.counts().items()))
    state = "" if table.complete else f" (cancelled: {len(table)} of {table.total})"
    summary = f"{len(table)} runs in {table.elapsed:.1f} s{state}: {counts or 'none'}"
    return SweepView(
        fan=fan_paths(table, color_by, low, high),
        charts={spec.key: chart_data(table, color_by, spec) for spec in CHARTS},
        x_label=x_label,
        low=low,
        high=high,
        run_labels=tuple(run_label(row, table.parameters) for row in table.rows),
        summary=summary,
    )
