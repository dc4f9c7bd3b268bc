"""What a comparison of controllers puts on screen (docs/physics.md §12): pure functions, no viser.

:func:`wmr_core.compare.compare` runs the tracking law, the paper's open-loop route, pure pursuit and
Stanley on one scenario. :func:`prepare_compare_view` turns its list of
:class:`~wmr_core.compare.Comparison` into a :class:`CompareView`: each controller's path of the mass
centre c in its own hue (:data:`HUES`, decimated to :data:`OVERLAY_POINTS` points), the points each one
regulates at the end of the run (the look-ahead point too for pure pursuit), a markdown legend, the
error and torque charts (one series per controller, in the same hues, each with its y-axis label),
the metrics table as markdown (:func:`table_markdown`: the Numbers table's formatter
:func:`app.views.status.approx_zero`, metric names and statuses in words, a ⚠ and the status line of a run
that stopped or that the ground cannot carry) and as CSV (:func:`wmr_core.compare.table_csv`). The
full results are not kept: the view holds only what is drawn, within :data:`VIEW_BYTES`.

:func:`y_scale` gives a chart's y axis for the controllers shown: linear, or log (an asinh axis, the
signs kept) where one controller's peak dwarfs the others' (the open-loop route's drift), with its
ticks, their labels and an axis width that holds the widest (:func:`axis_size`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wmr_core.compare import COLUMNS, REGULATED, Comparison, table_csv
from wmr_core.controllers import CONTROLLERS

from . import colors
from .charts import nice_step, y_range
from .geometry import CHART_FONT_PX
from .status import STOP_CAUSES, ZERO_BELOW, approx_zero, facts_from_result, status_sentence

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
    "METRIC_NAMES",
    "STATUS_WORDS",
    "WARN",
    "format_cell",
    "metric_name",
    "table_markdown",
    "run_warnings",
    "SCALES",
    "YScale",
    "tick_label",
    "axis_size",
    "wants_log",
    "y_scale",
    "prepare_compare_view",
    "view_bytes",
]

#: Each controller's hue, the palette name its class declares (``hue``, read from the registry):
#: the lab's colour rule (app/views/colors.py) draws the four shipped controllers as runs 1..4 beside
#: the run on screen (run 0), so their hues stay apart under colour-vision deficiencies as the pinned
#: runs' do; every path and series is named in the legend.
HUES = CONTROLLERS.view(lambda cls: colors.named_hue(cls.hue))

#: Each controller's name in the legend and the charts: its class's label, the GUI's controller list's.
LABELS = CONTROLLERS.view(lambda cls: cls.display_label())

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
    y_label: str = ""  # the y axis with its unit (the x axis is always t [s])


#: The comparison's charts, in order: the errors, then the torques.
CHARTS: tuple[ChartSpec, ...] = (
    ChartSpec(
        "xte_reg",
        "cross-track error at the regulated point [mm]",
        lambda c: 1e3 * c.trace.xte_reg,
        "error [mm]",  # the title says which point
    ),
    ChartSpec("xte_c", "cross-track error of c [mm]", lambda c: 1e3 * c.trace.xte_c, "error [mm]"),
    ChartSpec("timing", "timing error s(c) − s_d(t) [m]", lambda c: c.trace.timing, "s(c) − s_d [m]"),
    ChartSpec("tau_f", "drive torque τ_f [N m]", lambda c: c.result.tau[:, 0], "τ_f [N m]"),
    ChartSpec("tau_alpha", "steering torque τ_α [N m]", lambda c: c.result.tau[:, 1], "τ_α [N m]"),
)


@dataclass(frozen=True)
class CompareChart:
    """A chart's arrays ``(t, y_1, ..., y_k)`` (a run's gaps and its end as NaN) and its series' names and hues."""

    key: str
    title: str
    arrays: tuple[np.ndarray, ...]
    labels: tuple[str, ...]
    colors: tuple[str, ...]
    y_label: str = ""
    kinds: tuple[str, ...] = ()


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
    return HUES[kind]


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
        spec.y_label,
        tuple(kinds),
    )


def legend_markdown(paths: tuple[OverlayPath, ...]) -> str:
    """One line per controller: its hue (a colour chip), its name and the point it regulates."""
    lines = ["**Legend** (paths of c; spheres: the regulated points at the end)", ""]
    for p in paths:
        marked = ", ".join(m.label for m in p.markers) or "none"
        lines.append(f"- `{hex_color(p.color)}` **{p.label}**: {marked}")
    return "\n".join(lines)


#: The table's metric names in words (keys of :data:`wmr_core.compare.COLUMNS`); a column not listed
#: (one added or renamed in the core) shows under its own name.
METRIC_NAMES: dict[str, str] = {
    "status": "How it ended",
    "regulated point": "Point it regulates",
    "xte_reg rms": "Error at that point, RMS",
    "xte_reg final": "Error at that point, at the end",
    "xte_c final": "Error of c, at the end",
    "xte_c max": "Error of c, peak",
    "timing final": "Timing s(c) − s_d(t), at the end",
    "timing max": "Timing, peak",
    "peak |tau_f|": "Peak drive torque τ_f",
    "peak |tau_alpha|": "Peak steering torque τ_α",
    "peak friction demand": "Peak friction demand \\|F\\|/(μN)",
}
#: Plain words for a run's status (:data:`wmr_core.results.STATUSES`), as the status line says them.
STATUS_WORDS = {"completed": "ran to the end", "reversed": "drove backwards", **STOP_CAUSES}
#: The warning sign of the status line (app/views/status.py): a run the ground cannot carry, or that stopped.
WARN = "⚠"


def _escape(text: str) -> str:
    """A literal ``|`` (``peak |tau_f|``) escaped for the markdown table."""
    return text.replace("\\|", "|").replace("|", "\\|")


def _length(value_m: float) -> str:
    """A length as the Numbers table prints one (:func:`app.views.status.approx_zero`), in the unit the
    status line would use (:func:`app.views.status.format_length`: m from 1 m, mm from 1 mm, else µm), so
    it never reads ``1.124e+04`` or ``8.3e-05``; round-off is ``≈ 0 m``."""
    a = abs(value_m)
    if not np.isfinite(value_m) or a >= 1.0 or a < ZERO_BELOW["m"]:
        return approx_zero(value_m, "m")
    return approx_zero(1e3 * value_m, "mm") if a >= 1e-3 else approx_zero(1e6 * value_m, "µm")


def format_cell(name: str, unit: str, value: float | str) -> str:
    """One cell of the table in the Numbers table's plain formatting (:func:`app.views.status.approx_zero`,
    lengths in m or mm, never ``1.124e+04``); a friction demand above 1 carries :data:`WARN`."""
    if isinstance(value, str):
        return STATUS_WORDS.get(value, value) if name == "status" else value
    v = float(value)
    if unit == "mm":
        return _length(1e-3 * v)
    if unit == "m":
        return _length(v)
    text = approx_zero(v, unit)
    if name == "peak friction demand" and np.isfinite(v) and v > 1.0:
        text += f" {WARN}"
    return text


def metric_name(name: str, unit: str) -> str:
    """The table's row title of a metric (its words; an unknown metric by its name and unit)."""
    if name in METRIC_NAMES:
        return METRIC_NAMES[name]
    return f"{name} [{unit}]" if unit else name


def table_markdown(rows: list[dict[str, float | str]], warnings: dict[str, str] | None = None) -> str:
    """The metrics table as markdown: one row per metric, one column per controller, formatted as the
    Numbers table is; ``warnings`` (controller kind -> the status line of a run that stopped or that
    the ground cannot carry) marks its status :data:`WARN` and follows the table as a note."""
    warnings = warnings or {}
    head = "| | " + " | ".join(_escape(_label(str(r["controller"]))) for r in rows) + " |"
    rule = "|---|" + "---:|" * len(rows)
    lines = [head, rule]
    for name, unit in COLUMNS[1:]:
        cells = []
        for r in rows:
            cell = format_cell(name, unit, r.get(name, float("nan")))
            if name == "status" and str(r["controller"]) in warnings:  # its worst finding, in words
                cell = f"{WARN} {_worst(warnings[str(r['controller'])])}"
            cells.append(_escape(cell))
        lines.append(f"| {_escape(metric_name(name, unit))} | " + " | ".join(cells) + " |")
    notes = [f"{WARN} **{_label(kind)}**: {text}" for kind, text in warnings.items()]
    return "\n".join(lines) + ("\n\n" + "\n\n".join(notes) if notes else "")


def _worst(sentence: str) -> str:
    """The head of a status line's worst finding: "robot would tip at 0.1 s", "stopped at 0.9 s"."""
    return sentence.split("; ")[0].split(": ")[0]


def run_warnings(comparisons: list[Comparison]) -> dict[str, str]:
    """Each run that stopped, reversed or that the ground cannot carry: its status line in the lab's
    words (:func:`app.views.status.status_sentence`), by controller kind."""
    out = {}
    for c in comparisons:
        facts = facts_from_result(c.result)
        if facts.status != "completed" or not facts.feasible:
            out[c.kind] = status_sentence(facts)
    return out


# -- the charts' scales (pure) ------------------------------------------------------------------
#: The y scales a comparison's charts offer: "auto" is log where one controller's peak is more than
#: :data:`LOG_RATIO` times every other's (the open-loop route's drift), else linear.
SCALES = ("auto", "linear", "log (symmetric)")
LOG_RATIO = 10.0
#: Least distance between two log ticks, as a share of the axis (a label's height on a 150 px axis).
LOG_TICK_GAP = 0.13
#: The y-tick font [px] of the charts (the lecture layout: True).
TICK_PX = CHART_FONT_PX
#: uPlot's y axis: tick length and gap to the labels [px]; a label's width per character [em]
#: (digits and the minus sign; a comma or point is narrower), kept generous so a label is never clipped.
_TICK_LEN, _TICK_GAP, _DIGIT_EM, _PUNCT_EM = 10, 5, 0.62, 0.34


@dataclass(frozen=True)
class YScale:
    """One chart's y axis: its range, its distribution (linear, or asinh with linear part
    ``threshold``), its ticks and their labels, and the axis width that holds the widest label."""

    lo: float
    hi: float
    log: bool
    threshold: float
    ticks: tuple[float, ...]
    labels: tuple[str, ...]

    def size(self, lecture: bool = False) -> int:
        """The axis width [px] (ticks, gap and the widest label at :data:`TICK_PX`)."""
        return axis_size(self.labels, TICK_PX[lecture])


def tick_label(value: float, step: float) -> str:
    """A tick's label: grouped thousands, as many decimals as ``step`` needs, a true minus sign."""
    decimals = max(0, int(np.ceil(-np.log10(step) - 1e-9))) if step > 0 else 0
    text = f"{value:,.{decimals}f}"
    if float(text.replace(",", "")) == 0.0:
        return "0"
    return text.replace("-", "\u2212")


def axis_size(labels: tuple[str, ...], px: int) -> int:
    """The y axis width [px] that holds every label of ``labels`` at ``px`` (its ticks and gap too)."""
    widest = max((sum(_PUNCT_EM if ch in ",." else _DIGIT_EM for ch in lab) for lab in labels), default=1.0)
    return int(np.ceil(_TICK_LEN + _TICK_GAP + widest * px + 4))


def _peaks(chart: CompareChart, shown: tuple[bool, ...]) -> list[float]:
    out = []
    for y, on in zip(chart.arrays[1:], shown, strict=False):
        finite = np.asarray(y)[np.isfinite(y)]
        if on and finite.size:
            out.append(float(np.max(np.abs(finite))))
    return out


def wants_log(chart: CompareChart, shown: tuple[bool, ...]) -> bool:
    """One shown controller's peak is more than :data:`LOG_RATIO` times every other shown one's."""
    peaks = sorted(_peaks(chart, shown), reverse=True)
    return len(peaks) >= 2 and peaks[0] > LOG_RATIO * max(peaks[1], 1e-300)


def y_scale(chart: CompareChart, shown: tuple[bool, ...] | None = None, mode: str = SCALES[0]) -> YScale:
    """The y axis of ``chart`` drawing the controllers ``shown`` (all by default), in ``mode`` (:data:`SCALES`).

    Linear: :func:`app.views.charts.y_range` with about five round ticks. Log: an asinh axis
    (symmetric: the signs stay) linear within ``threshold`` (a power of ten below the smallest shown
    peak) with a tick at 0 and at each power of ten out to the data."""
    if shown is None:
        shown = (True,) * (len(chart.arrays) - 1)
    ys = [y for y, on in zip(chart.arrays[1:], shown, strict=False) if on]
    log = mode == SCALES[2] or (mode == SCALES[0] and wants_log(chart, shown))
    if not log:
        lo, hi = y_range(ys, 1e-3)
        step = nice_step(hi - lo)
        ticks = tuple(float(f"{v:.12g}") for v in np.arange(np.ceil(lo / step - 1e-9), hi / step + 1e-9) * step)
        return YScale(lo, hi, False, 0.0, ticks, tuple(tick_label(v, step) for v in ticks))
    peaks = _peaks(chart, shown) or [1.0]
    finite = np.concatenate([np.asarray(y)[np.isfinite(y)] for y in ys] or [np.zeros(1)])
    top = max(max(peaks), 1e-12)
    small = max(min(p for p in peaks if p > 0) if any(p > 0 for p in peaks) else top, top * 1e-6)
    threshold = 10.0 ** np.floor(np.log10(small) - 1.0)

    def end(v: float) -> float:
        return 0.0 if v <= 0 else max(threshold, 10.0 ** np.ceil(np.log10(v) - 1e-9))

    lo, hi = -end(-float(finite.min())), end(float(finite.max()))
    if hi - lo <= 0:
        hi = lo + threshold
    k0 = int(round(np.log10(threshold)))
    k1 = int(round(np.log10(max(-lo, hi, threshold))))
    candidates = [v for k in range(k1, k0 - 1, -1) for v in (10.0**k, -(10.0**k)) if lo <= v <= hi]

    def at(v: float) -> float:  # where v sits on the axis, 0 (lo) .. 1 (hi)
        a = np.arcsinh(np.array([lo, v, hi]) / threshold)
        return float((a[1] - a[0]) / max(a[2] - a[0], 1e-300))

    kept = [0.0]  # 0, then the powers of ten from the largest, each a label's height from the others
    for v in candidates:
        if all(abs(at(v) - at(w)) >= LOG_TICK_GAP for w in kept):
            kept.append(v)
    marks = sorted(kept)
    labels = tuple(tick_label(v, abs(v) if 0 < abs(v) < 1 else 1.0) for v in marks)
    return YScale(lo, hi, True, threshold, tuple(marks), labels)


def view_bytes(view: CompareView) -> int:
    """Bytes of vertices and chart values the view sends."""
    return sum(p.segments.nbytes for p in view.paths) + sum(a.nbytes for c in view.charts for a in c.arrays)


def prepare_compare_view(comparisons: list[Comparison], elapsed_s: float = float("nan")) -> CompareView:
    """The :class:`CompareView` of a comparison (one :class:`~wmr_core.compare.Comparison` per controller)."""
    if not comparisons:
        raise ValueError("a comparison needs at least one run")
    paths = tuple(overlay_path(c) for c in comparisons)
    rows = [c.metrics for c in comparisons]
    warnings = run_warnings(comparisons)
    statuses = ", ".join(
        f"{_label(c.kind)} {WARN} {_worst(warnings[c.kind])}"
        if c.kind in warnings
        else f"{_label(c.kind)} {STATUS_WORDS.get(c.result.status, c.result.status)}"
        for c in comparisons
    )
    took = f" in {elapsed_s:.1f} s" if np.isfinite(elapsed_s) else ""
    return CompareView(
        paths=paths,
        charts=tuple(chart(spec, comparisons) for spec in CHARTS),
        legend=legend_markdown(paths),
        table=table_markdown(rows, warnings),
        rows=rows,
        csv=table_csv(rows),
        summary=f"{len(comparisons)} controllers{took}: {statuses}",
    )
