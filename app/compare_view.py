"""What a comparison of controllers puts on screen (docs/physics.md §12): pure functions, no viser.

:func:`wmr_core.compare.compare` runs the tracking law, the paper's open-loop route, pure pursuit and
Stanley on one scenario. :func:`prepare_compare_view` turns its list of
:class:`~wmr_core.compare.Comparison` into a :class:`CompareView`: each controller's path of the mass
centre c in its own hue (:data:`HUES`, decimated to :data:`OVERLAY_POINTS` points), the points each one
regulates at the end of the run (the look-ahead point too for pure pursuit), a markdown legend, the
error and torque charts (one series per controller, in the same hues), the metrics table as markdown
and as CSV (:func:`wmr_core.compare.table_csv`). The full results are not kept: the view holds only
what is drawn, within :data:`VIEW_BYTES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wmr_core.compare import COLUMNS, REGULATED, Comparison, table_csv

from . import colors

__all__ = [
    "HUES",
    "LABELS",
    "OVERLAY_POINTS",
    "CHART_POINTS",
    "OVERLAY_Z",
    "VIEW_BYTES",
    "OverlayMarker",
    "OverlayPath",
    "ChartSpec",
    "CHARTS",
    "CompareChart",
    "CompareView",
    "hex_color",
    "overlay_path",
    "chart",
    "legend_markdown",
    "table_markdown",
    "prepare_compare_view",
    "view_bytes",
]

#: Each controller's hue: the lab's colour rule (app/colors.py) draws the four controllers as runs
#: 1..4, in this order, beside the run on screen (run 0): their hues stay apart under colour-vision
#: deficiencies as the pinned runs' do, and every path and series is named in the legend.
HUES: dict[str, tuple[int, int, int]] = {
    kind: colors.run_hue(slot)
    for slot, kind in enumerate(("tracking", "open_loop", "pure_pursuit", "stanley"), start=1)
}
#: A hue for a controller kind not listed in :data:`HUES` (a kind registered later): a member of the
#: last run's family (dark brown), named in the legend like the others.
OTHER_HUE = colors.series_color(len(HUES), 1)

#: Each controller's name in the legend and the charts.
LABELS: dict[str, str] = {
    "tracking": "tracking law (the paper's)",
    "open_loop": "open-loop route (the paper's)",
    "pure_pursuit": "pure pursuit",
    "stanley": "Stanley",
}

#: Most points of each overlaid path.
OVERLAY_POINTS = 500
#: Points of each chart's time axis (uniform, plus each series' peak).
CHART_POINTS = 400
#: Height of the overlay above the ground [m]: above the run's own paths (0.004, 0.012).
OVERLAY_Z = 0.02
#: Radius of the regulated-point spheres [m] (the run's own markers are 0.06).
MARKER_RADIUS = 0.045
#: Most bytes of vertices and chart values a comparison sends (float32 segments, float64 samples).
VIEW_BYTES = 200_000


@dataclass(frozen=True)
class OverlayMarker:
    """A point a controller regulates, at the end of the run."""

    name: str  # the scene node's last name: "regulated" or "lookahead"
    label: str
    position: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class OverlayPath:
    """One controller's path of c as line segments, its hue and its end-of-run markers."""

    kind: str
    label: str
    color: tuple[int, int, int]
    segments: np.ndarray  # (K, 2, 3) float32
    markers: tuple[OverlayMarker, ...]

    @property
    def node(self) -> str:
        """The scene node of the path; its markers are its children."""
        return f"/compare/{self.kind}"


@dataclass(frozen=True)
class ChartSpec:
    """One chart: its title and the per-sample series of a comparison it draws."""

    key: str
    title: str
    series: Callable[[Comparison], np.ndarray]


#: The comparison's charts, in order: the errors, then the torques.
CHARTS: tuple[ChartSpec, ...] = (
    ChartSpec("xte_reg", "cross-track error at the regulated point [mm]", lambda c: 1e3 * c.trace.xte_reg),
    ChartSpec("xte_c", "cross-track error of c [mm]", lambda c: 1e3 * c.trace.xte_c),
    ChartSpec("timing", "timing error s(c) − s_d(t) [m]", lambda c: c.trace.timing),
    ChartSpec("tau_f", "drive torque τ_f [N m]", lambda c: c.result.tau[:, 0]),
    ChartSpec("tau_alpha", "steering torque τ_α [N m]", lambda c: c.result.tau[:, 1]),
)


@dataclass(frozen=True)
class CompareChart:
    """A chart's arrays ``(t, y_1, ..., y_k)`` (a run's gaps and its end as NaN) and its series' names and hues."""

    key: str
    title: str
    arrays: tuple[np.ndarray, ...]
    labels: tuple[str, ...]
    colors: tuple[str, ...]


@dataclass(frozen=True)
class CompareView:
    """Everything a finished comparison draws."""

    paths: tuple[OverlayPath, ...]
    charts: tuple[CompareChart, ...]
    legend: str
    table: str
    rows: list[dict[str, float | str]]
    csv: str
    summary: str


def hex_color(rgb: tuple[int, int, int]) -> str:
    """``(44, 160, 44)`` -> ``"#2ca02c"``."""
    return colors.hex_of(rgb)


def _hue(kind: str) -> tuple[int, int, int]:
    return HUES.get(kind, OTHER_HUE)


def _label(kind: str) -> str:
    return LABELS.get(kind, kind)


def _segments(xy: np.ndarray, points: int) -> np.ndarray:
    """(K, 2, 3) float32 segments of at most ``points`` evenly kept finite samples (both ends kept)."""
    xy = np.asarray(xy, dtype=np.float64)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    idx = np.unique(np.linspace(0, len(xy) - 1, min(points, len(xy))).round().astype(np.intp))
    p = np.column_stack([xy[idx], np.full(idx.size, OVERLAY_Z)]).astype(np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def _last_finite(xy: np.ndarray) -> tuple[float, float, float] | None:
    ok = np.nonzero(np.all(np.isfinite(xy), axis=1))[0]
    if not ok.size:
        return None
    x, y = xy[ok[-1]]
    return float(x), float(y), OVERLAY_Z


def overlay_path(comparison: Comparison, points: int = OVERLAY_POINTS) -> OverlayPath:
    """The path of c of one run and the points it regulates at its end (pure pursuit: also its look-ahead point)."""
    kind = comparison.kind
    markers = []
    at_end = _last_finite(comparison.trace.regulated)
    if at_end is not None:
        markers.append(OverlayMarker("regulated", REGULATED.get(kind, "regulated point"), at_end, MARKER_RADIUS))
    ahead = _last_finite(comparison.trace.lookahead)
    if ahead is not None:
        markers.append(OverlayMarker("lookahead", "look-ahead point", ahead, 0.75 * MARKER_RADIUS))
    return OverlayPath(
        kind, _label(kind), _hue(kind), _segments(comparison.result.state[:, :2], points), tuple(markers)
    )


def _chart_indices(t: np.ndarray, series: list[np.ndarray], points: int) -> np.ndarray:
    """Uniform indices into ``t`` plus each series' peak (so a peak of the table is on the chart)."""
    idx = [np.linspace(0, t.size - 1, min(points, t.size)).round().astype(np.intp)]
    for y in series:
        finite = np.isfinite(y)
        if finite.any():
            idx.append(np.array([int(np.argmax(np.where(finite, np.abs(y), -1.0)))]))
    return np.unique(np.concatenate(idx))


def chart(spec: ChartSpec, comparisons: list[Comparison], points: int = CHART_POINTS) -> CompareChart:
    """``spec``'s series of every run on one time axis (the longest run's samples; NaN past a run's end)."""
    longest = max(comparisons, key=lambda c: c.result.t.size)
    t_all = np.asarray(longest.result.t, dtype=np.float64)
    values = []
    for c in comparisons:
        y = np.asarray(spec.series(c), dtype=np.float64)
        t = np.asarray(c.result.t, dtype=np.float64)
        if t.size == t_all.size and np.array_equal(t, t_all):
            values.append(y)
        else:  # a run that ended early: its samples on the longest run's axis, nothing after its end
            values.append(np.interp(t_all, t, y, left=np.nan, right=np.nan) if t.size else np.full(t_all.size, np.nan))
    idx = _chart_indices(t_all, values, points)
    arrays = [t_all[idx]]
    for y in values:
        kept = y[idx].copy()
        kept[~np.isfinite(kept)] = np.nan
        arrays.append(kept)
    kinds = [c.kind for c in comparisons]
    return CompareChart(
        spec.key,
        spec.title,
        tuple(arrays),
        tuple(_label(k) for k in kinds),
        tuple(hex_color(_hue(k)) for k in kinds),
    )


def legend_markdown(paths: tuple[OverlayPath, ...]) -> str:
    """One line per controller: its hue (a colour chip), its name and the point it regulates."""
    lines = ["**Legend** (paths of c; spheres: the regulated points at the end)", ""]
    for p in paths:
        marked = ", ".join(m.label for m in p.markers) or "none"
        lines.append(f"- `{hex_color(p.color)}` **{p.label}**: {marked}")
    return "\n".join(lines)


def _cell(value: float | str) -> str:
    """A table cell: numbers to 4 digits, a literal ``|`` (``peak |tau_f|``) escaped for the markdown table."""
    text = value if isinstance(value, str) else f"{value:.4g}"
    return text.replace("|", "\\|")


def table_markdown(rows: list[dict[str, float | str]]) -> str:
    """The metrics table as markdown: one row per metric, one column per controller (as ``wmr-lab compare``)."""
    head = "| metric | " + " | ".join(_cell(_label(str(r["controller"]))) for r in rows) + " |"
    rule = "|---|" + "---:|" * len(rows)
    lines = [head, rule]
    for name, unit in COLUMNS[1:]:
        title = _cell(f"{name} [{unit}]" if unit else name)
        lines.append(f"| {title} | " + " | ".join(_cell(r[name]) for r in rows) + " |")
    return "\n".join(lines)


def view_bytes(view: CompareView) -> int:
    """Bytes of vertices and chart values the view sends."""
    return sum(p.segments.nbytes for p in view.paths) + sum(a.nbytes for c in view.charts for a in c.arrays)


def prepare_compare_view(comparisons: list[Comparison], elapsed_s: float = float("nan")) -> CompareView:
    """The :class:`CompareView` of a comparison (one :class:`~wmr_core.compare.Comparison` per controller)."""
    if not comparisons:
        raise ValueError("a comparison needs at least one run")
    paths = tuple(overlay_path(c) for c in comparisons)
    rows = [c.metrics for c in comparisons]
    statuses = ", ".join(f"{_label(c.kind)} {c.result.status}" for c in comparisons)
    took = f" in {elapsed_s:.1f} s" if np.isfinite(elapsed_s) else ""
    return CompareView(
        paths=paths,
        charts=tuple(chart(spec, comparisons) for spec in CHARTS),
        legend=legend_markdown(paths),
        table=table_markdown(rows),
        rows=rows,
        csv=table_csv(rows),
        summary=f"{len(comparisons)} controllers{took}: {statuses}",
    )
