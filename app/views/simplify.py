"""Send what the pixels show: polyline simplification of the charts and paths of one run.

viser 1.1.1 sends a uPlot chart's arrays as float64, uncompressed, so the bytes of a chart are
its number of points times its number of series. A chart of W x H pixels cannot show more than its
pixels do, so each chart keeps only the samples its curves need to stay within half a pixel of the
full-resolution curves, and each 3D path only the samples it needs to stay within 1 mm.

The method is Ramer-Douglas-Peucker (RDP) on *several polylines that share one x array* (the
series of one chart share uPlot's x array): an interval ``[a, b]`` of kept samples is split at the
sample farthest from its chord, over every series, until no sample of any series lies farther than
the tolerance from the chord of its interval (:func:`rdp_keep`, compiled with numba). The result
is one index set whose polylines are each within the tolerance of their full-resolution curve,
measured as the distance from every original point to the segment between the kept samples
around it (:func:`max_deviation`; adding another series' vertices never breaks this bound, because
the split criterion is checked for every series on every final interval).

Kept always: the first and last sample, each series' minimum and maximum (the peaks the numbers
quote), and both sides of every gap: the last finite sample before a non-finite run, its first
non-finite sample and the first finite sample after it, so a gap (NaN) survives as a gap.

The distances are in pixels, on the chart's own scales: x from its time range to its plot width,
y from its y range to its plot height. The y range used is the data's own range (or the chart's
minimum span, when that is wider): the tightest the chart can show, so a wider drawn range only
makes the error smaller. Should a curve need more than ``max_points`` samples (sensor noise), the
tolerance is doubled until it fits, and the tolerance achieved is returned with the indices.

A chart the plots panel can stretch over a shorter x-window (the transient, first 6/λ s) holds the
tolerance there too: each window is a view of its own, re-checked until no view adds a sample
(:func:`chart_indices`). A chart is simplified from candidates found on its recorded series
(:func:`chart_candidates`: their per-column extremes and a grid a few per pixel column), so its
derived series are evaluated there only; a path of more than :data:`PATH_FULL_RESOLUTION_MAX`
samples is simplified from evenly spaced ones: bounded time and memory (docs/performance-history.md
"Bytes per run").

A chart is one compiled call (:func:`chart_indices`: its scan, pixels, views and tolerance doubling)
and the charts' candidates are marked in one flag array, with the same float operations in the same
order as the separate steps they replaced: tests/test_simplify_same.py holds them to the very same
samples as a frozen copy of those steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

from wmr_core import SimulationResult
from wmr_core._jit import JIT_OPTIONS

from . import charts
from .charts import (
    WINDOWS,
    PlotData,
    PlotSpec,
    Window,
    chart_windows,
    mark_block_extremes,
    sorted_unique,
    union_indices,
)
from .columns import finite_rows
from .geometry import DEFAULT_WINDOW, chart_pixels_for

__all__ = [
    "CHART_TOLERANCE_PX",
    "PATH_TOLERANCE_M",
    "Simplified",
    "rdp_keep",
    "mandatory_indices",
    "busy_rows",
    "data_range",
    "simplify_series",
    "chart_indices",
    "to_pixels",
    "simplify_path",
    "max_deviation",
    "ChartPixels",
    "default_chart_pixels",
    "other_windows",
    "PATH_FULL_RESOLUTION_MAX",
    "chart_candidates",
    "simplified_plot_data",
]

#: A chart's curves stay within half a pixel of the full-resolution ones: what the eye can tell apart.
CHART_TOLERANCE_PX = 0.5
#: The share of a chart's tolerance the simplification keeps in reserve (:func:`chart_indices`).
TOLERANCE_MARGIN = 0.01
#: A path in the 3D view stays within 1 mm of the full-resolution one.
PATH_TOLERANCE_M = 1e-3
#: Min/max buckets per pixel column of a chart's candidates (:func:`chart_candidates`).
CANDIDATE_BUCKETS_PER_PX = 1
#: Uniform samples per pixel column among a chart's candidates.
CANDIDATE_GRID_PER_PX = 3
#: A longer path is first thinned to this many evenly spaced samples (a 10^6-sample run: every
#: 10th sample, 6 ms of motion apart at 1.67 kHz).
PATH_FULL_RESOLUTION_MAX = 100_000


# The library's decorator options (its cache falls back on a read-only install: wmr_core/_jit.py).
@numba.njit(**JIT_OPTIONS, fastmath={"contract", "arcp", "reassoc", "nsz"})
def _rdp_kernel(
    xs: np.ndarray,
    ys: np.ndarray,
    off: int,
    keep: np.ndarray,
    tol: float,
    max_keep: int,
    clean: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """Mark in ``keep`` (in place) the samples RDP needs so that every series ``s`` (the polyline
    ``xs, ys[s, off : off + m]`` of the m samples of ``xs``: the series share one x array; ``off``
    lets a chart's window read the whole run's rows) is within ``tol`` of the chord of each interval
    between kept samples.

    ``keep`` (m flags) holds the mandatory samples on entry (at least the first and last). A series
    whose value at either end of an interval is not finite is skipped on that interval: the
    mandatory gap samples make its interior all non-finite too. ``clean``: the rows without a
    non-finite value (:func:`_clean_rows`), which skip the per-sample test. Returns False (``keep``
    then incomplete) as soon as more than ``max_keep`` samples would be kept (``max_keep`` < 0: no
    limit). (``fastmath`` without its no-NaN/no-inf flags: the finiteness tests stay exact.)
    """
    k = ys.shape[0]
    n = xs.size
    tol2 = tol * tol
    stack = np.empty(2 * n + 2, np.int64)
    top = 0
    prev = -1
    count = 0
    for i in range(n):
        if keep[i]:
            count += 1
            if prev >= 0 and i - prev > 1:
                stack[top] = prev
                stack[top + 1] = i
                top += 2
            prev = i
    while top > 0:
        top -= 2
        a = stack[top]
        b = stack[top + 1]
        best = -1
        best_d2 = tol2
        for s in range(k):
            xa = xs[a]
            ya = ys[s, off + a]
            xb = xs[b]
            yb = ys[s, off + b]
            if not (math.isfinite(xa) and math.isfinite(ya) and math.isfinite(xb) and math.isfinite(yb)):
                continue
            dx = xb - xa
            dy = yb - ya
            length2 = dx * dx + dy * dy
            inv = 1.0 / length2 if length2 > 0.0 else 0.0
            cl = clean[s]
            for i in range(a + 1, b):
                px = xs[i] - xa
                py = ys[s, off + i] - ya
                if not cl and not (math.isfinite(px) and math.isfinite(py)):
                    continue
                u = min(max((px * dx + py * dy) * inv, 0.0), 1.0)  # the nearest point of the chord
                ex = px - u * dx
                ey = py - u * dy
                d2 = ex * ex + ey * ey
                if d2 > best_d2:
                    best_d2 = d2
                    best = i
        if best >= 0:
            keep[best] = True
            count += 1
            if 0 <= max_keep < count:
                return False
            if best - a > 1:
                stack[top] = a
                stack[top + 1] = best
                top += 2
            if b - best > 1:
                stack[top] = best
                stack[top + 1] = b
                top += 2
    return True


@numba.njit(**JIT_OPTIONS)
def _clean_rows(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Which rows of ``ys`` (and ``xs`` with them) hold only finite values (:func:`_rdp_kernel`'s
    ``clean`` for :func:`rdp_keep`; a chart's are found by :func:`_pixels`)."""
    x_clean = True
    for i in range(xs.size):
        if not math.isfinite(xs[i]):
            x_clean = False
            break
    clean = np.empty(ys.shape[0], np.bool_)
    for s in range(ys.shape[0]):
        c = x_clean
        for i in range(ys.shape[1]):
            if not c or not math.isfinite(ys[s, i]):
                c = False
                break
        clean[s] = c
    return clean


def rdp_keep(
    xs: np.ndarray,
    ys: np.ndarray,
    tol: float,
    mandatory: np.ndarray | None = None,
    max_keep: int = -1,
    *,
    skip_idle: bool = True,
) -> np.ndarray | None:
    """Sorted indices RDP keeps for the polylines ``(xs, ys[s])`` (``xs`` (n,), shared; ``ys`` (k, n)
    or (n,)) at tolerance ``tol`` (their units), the ``mandatory`` indices (and both ends) included;
    None if that is more than ``max_keep`` (≥ 0) samples. ``skip_idle``: leave out the series that
    cannot deviate from any chord (constant, or never finite) first."""
    xs = np.ascontiguousarray(xs, dtype=np.float64).reshape(-1)
    ys = np.ascontiguousarray(np.atleast_2d(ys), dtype=np.float64)
    n = ys.shape[1]
    if xs.shape != (n,):
        raise ValueError(f"xs has {xs.size} samples, ys {n}")
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = keep[-1] = True
    if mandatory is not None and len(mandatory):
        keep[np.asarray(mandatory, dtype=np.intp)] = True
    if skip_idle:
        ys = busy_rows(ys)
    if ys.shape[0] and not _rdp_kernel(xs, ys, 0, keep, float(tol), int(max_keep), _clean_rows(xs, ys)):
        return None
    return np.flatnonzero(keep)


def busy_rows(ys: np.ndarray) -> np.ndarray:
    """The rows of ``ys`` (k, n) that can deviate from a chord: not constant and not all non-finite
    (a row with a gap always can: its gap must be kept)."""
    finite = np.isfinite(ys)
    lo = np.where(finite, ys, np.inf).min(axis=1)
    hi = np.where(finite, ys, -np.inf).max(axis=1)
    busy = (hi > lo) | (finite.any(axis=1) & ~finite.all(axis=1))
    return ys if busy.all() else np.ascontiguousarray(ys[busy])


def mandatory_indices(ys: Sequence[np.ndarray]) -> np.ndarray:
    """The samples a chart always keeps: each series' argmin and argmax (its peaks), and both sides
    of each of its gaps (the last finite sample, the first non-finite one, the first finite after)."""
    out: list[np.ndarray] = []
    for y in ys:
        y = np.asarray(y, dtype=np.float64)
        finite = np.isfinite(y)
        if not finite.any():
            continue
        if finite.all():
            out.append(np.array([np.argmin(y), np.argmax(y)]))
            continue
        masked = np.where(finite, y, np.nan)
        out.append(np.array([np.nanargmin(masked), np.nanargmax(masked)]))
        change = np.flatnonzero(finite[1:] != finite[:-1])  # finite[c] != finite[c + 1]
        out.append(change)
        out.append(change + 1)
    return sorted_unique(np.concatenate(out)) if out else np.zeros(0, dtype=np.intp)


@numba.njit(**JIT_OPTIONS)
def _scan_rows(y: np.ndarray, marks: np.ndarray, busy: np.ndarray) -> tuple[float, float]:  # pragma: no cover
    """One pass over the series ``y`` (k, n): marks each row's :func:`mandatory_indices` in ``marks``
    and its :func:`busy_rows` test in ``busy``, and returns :func:`data_range`'s finite (min, max)
    (min > max: no finite value). The first of equal extremes wins, as ``argmin``/``nanargmin`` pick."""
    k, n = y.shape
    lo_all = np.inf
    hi_all = -np.inf
    for s in range(k):
        row = y[s]
        lo = np.inf
        hi = -np.inf
        ilo = -1
        ihi = -1
        finite_count = 0
        prev = n == 0 or math.isfinite(row[0])
        for i in range(n):
            v = row[i]
            f = math.isfinite(v)
            if f:
                finite_count += 1
                if v < lo:  # lo starts at inf: the first finite value sets it (and ilo)
                    lo = v
                    ilo = i
                if v > hi:
                    hi = v
                    ihi = i
            if f != prev:
                marks[i - 1] = True  # both sides of a gap's edge
                marks[i] = True
            prev = f
        if finite_count == 0:
            continue
        marks[ilo] = True
        marks[ihi] = True
        busy[s] = hi > lo or finite_count < n
        lo_all = min(lo_all, lo)
        hi_all = max(hi_all, hi)
    return lo_all, hi_all


@dataclass(frozen=True)
class Simplified:
    """The kept sample indices and the tolerance they meet (in the units the simplification used)."""

    indices: np.ndarray
    tolerance: float


def simplify_series(
    xs: np.ndarray,
    ys: np.ndarray,
    tol: float,
    *,
    mandatory: np.ndarray | None = None,
    max_points: int | None = None,
    skip_idle: bool = True,
) -> Simplified:
    """RDP of the polylines ``(xs, ys[s])`` at ``tol``; while more than ``max_points`` samples are
    kept, the tolerance is doubled (a noisy curve degrades gracefully instead of sending everything)."""
    if skip_idle:
        ys = busy_rows(np.ascontiguousarray(np.atleast_2d(ys), dtype=np.float64))
    while True:
        cap = -1 if max_points is None or tol > 1e12 else max_points
        idx = rdp_keep(xs, ys, tol, mandatory, cap, skip_idle=False)
        if idx is not None:
            return Simplified(idx, tol)
        tol *= 2.0  # the pass stopped as soon as it passed max_points


def to_pixels(
    t: np.ndarray,
    ys: Sequence[np.ndarray] | np.ndarray,
    width_px: float,
    height_px: float,
    *,
    x_range: tuple[float, float] | None = None,
    y_min_span: float = 0.0,
    y_data: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A chart's samples in pixel coordinates: x over ``x_range`` (default: the samples' span) to
    ``width_px``, y over the finite data range of all series (``y_data``: that range, given;
    widened to ``y_min_span`` about its middle) to ``height_px``. Returns ``(x_px (n,), y_px (k, n))``,
    non-finite values kept."""
    t = np.asarray(t, dtype=np.float64)
    if isinstance(ys, np.ndarray) and ys.ndim == 2:  # stacked already (chart_indices): no copy
        y = np.asarray(ys, dtype=np.float64)
    else:
        y = np.vstack([np.asarray(s, dtype=np.float64) for s in ys]) if len(ys) else np.zeros((0, len(t)))
    x0, x1 = (float(t[0]), float(t[-1])) if x_range is None else (float(x_range[0]), float(x_range[1]))
    x_span = x1 - x0 if x1 > x0 else 1.0
    lo, hi = data_range(y) if y_data is None else y_data
    span = max(hi - lo, float(y_min_span))
    if not span > 0.0 or not math.isfinite(span):
        span = max(abs(lo), 1.0)
    x_px = (t - x0) * (float(width_px) / x_span)
    mid = 0.5 * (lo + hi)
    y_px = (y - (mid - 0.5 * span)) * (float(height_px) / span)
    return x_px, y_px


def data_range(y: np.ndarray) -> tuple[float, float]:
    """The finite values' (min, max) of ``y`` ((0, 1) when there is none)."""
    finite = np.asarray(y)[np.isfinite(y)]
    return (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)


def chart_indices(
    t: np.ndarray,
    ys: Sequence[np.ndarray] | np.ndarray,
    width_px: float,
    height_px: float,
    *,
    tol_px: float = CHART_TOLERANCE_PX,
    x_range: tuple[float, float] | None = None,
    y_min_span: float = 0.0,
    max_points: int | None = None,
    windows: Sequence[tuple[float, float]] = (),
) -> Simplified:
    """The samples one chart of ``width_px`` x ``height_px`` keeps so that each series stays within
    ``tol_px`` pixels of its full-resolution curve (the union any series needs; peaks and gaps kept).

    ``max_points`` defaults to four per pixel column (about the old decimation's budget). ``ys``:
    the series, or them stacked already (k, n).

    ``windows``: other time ranges the chart can show across its full width (the plots panel's
    "transient (first 6/λ s)" window, :func:`app.views.charts.x_window`), on the same y range. The
    samples then hold within ``tol_px`` in every one of them: each view's RDP runs with the samples
    the others keep as mandatory, until a round adds none (adding vertices to an RDP result can
    move a chord away from the samples under it, so the views are checked again, not just merged).

    One compiled call (:func:`_chart_kernel`) does the scan, the pixel transform, every view's RDP
    and the tolerance doubling: the same float operations in the same order as :func:`to_pixels`,
    :func:`simplify_series` and :func:`_scan_rows`, so the same samples, without a chart's dozens of
    Python calls and temporaries.
    """
    n = len(t)
    if n <= 2:
        return Simplified(np.arange(n), 0.0)
    t = np.ascontiguousarray(t, dtype=np.float64)
    if isinstance(ys, np.ndarray) and ys.ndim == 2:
        y = np.ascontiguousarray(ys, dtype=np.float64)
    else:
        y = np.vstack([np.asarray(s, dtype=np.float64) for s in ys]) if len(ys) else np.zeros((0, n))
    if max_points is None:
        max_points = max(int(4 * width_px), 16)
    x0, x1 = (float(t[0]), float(t[-1])) if x_range is None else (float(x_range[0]), float(x_range[1]))
    views: list[tuple[float, float, int, int]] = []
    for lo, hi in windows:
        i0 = max(int(np.searchsorted(t, lo, "left")) - 1, 0)  # one sample either side: the edge segments
        i1 = min(int(np.searchsorted(t, hi, "right")), n - 1)
        if i1 - i0 >= 2 and hi > lo:
            views.append((float(lo), float(hi), i0, i1))
    win = np.array([v[:2] for v in views], dtype=np.float64).reshape(-1, 2)
    spans = np.array([v[2:] for v in views], dtype=np.int64).reshape(-1, 2)
    # aimed 1 % inside tol_px: a chord re-checked for another view may land a rounding's width past
    # the aim, never past the promise
    aim = tol_px * (1.0 - TOLERANCE_MARGIN)
    kept, tol = _chart_kernel(
        t, y, float(width_px), float(height_px), x0, x1, float(y_min_span), win, spans, float(aim), int(max_points)
    )
    return Simplified(kept, float(tol))


@numba.njit(**JIT_OPTIONS)
def _pixels(
    t: np.ndarray,
    y: np.ndarray,
    busy: np.ndarray,
    x0: float,
    x1: float,
    width: float,
    height: float,
    lo: float,
    hi: float,
    y_min_span: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`to_pixels` of ``t`` and of the ``busy`` rows of ``y`` on the x range ``(x0, x1)`` and
    the data range ``(lo, hi)``: the same operations in the same order; and which pixel rows are
    all finite (:func:`_clean_rows`)."""
    x_px = np.empty(t.size, np.float64)
    _x_pixels(t, np.int64(0), t.size - 1, x0, x1, width, x_px)  # int64 (not the literal 0: one compilation)
    span = max(hi - lo, y_min_span)
    if not span > 0.0 or not math.isfinite(span):
        span = max(abs(lo), 1.0)
    mid = 0.5 * (lo + hi)
    base = mid - 0.5 * span
    sy = height / span
    kb = 0
    for s in range(busy.size):
        if busy[s]:
            kb += 1
    n = t.size
    x_clean = True
    for i in range(n):
        x_clean = x_clean and math.isfinite(x_px[i])
    y_px = np.empty((kb, n), np.float64)
    clean = np.empty(kb, np.bool_)  # _clean_rows(x_px, y_px), found as the pixels are written
    r = 0
    for s in range(busy.size):
        if busy[s]:
            c = x_clean
            for i in range(n):
                v = (y[s, i] - base) * sy
                y_px[r, i] = v
                c = c and math.isfinite(v)
            clean[r] = c
            r += 1
    return x_px, y_px, clean


@numba.njit(**JIT_OPTIONS)
def _x_pixels(
    t: np.ndarray, i0: int, i1: int, x0: float, x1: float, width: float, x_px: np.ndarray
) -> None:  # pragma: no cover - compiled
    """:func:`to_pixels`' x of the samples ``i0..i1`` of ``t`` on the x range ``(x0, x1)``, into
    ``x_px``. A window's y pixels are the whole run's (the same y range): only its x is its own."""
    x_span = x1 - x0 if x1 > x0 else 1.0
    sx = width / x_span
    for i in range(i1 - i0 + 1):
        x_px[i] = (t[i0 + i] - x0) * sx


@numba.njit(**JIT_OPTIONS)
def _simplify_marks(
    xs: np.ndarray,
    ys: np.ndarray,
    off: int,
    mandatory: np.ndarray,
    tol: float,
    max_points: int,
    clean: np.ndarray,
) -> tuple[np.ndarray, float]:  # pragma: no cover - compiled
    """:func:`simplify_series` (``skip_idle=False``) of the view ``xs``, ``ys[:, off:]`` as marks:
    ``mandatory`` holds the samples kept always (the ends are added); returns the kept samples'
    marks and the tolerance they meet."""
    n = xs.size
    keep = np.empty(n, np.bool_)
    while True:
        cap = -1 if tol > 1e12 else max_points
        for i in range(n):  # a loop, not keep[:] = mandatory: numba compiles it far faster
            keep[i] = mandatory[i]
        keep[0] = True
        keep[n - 1] = True
        if ys.shape[0] == 0 or _rdp_kernel(xs, ys, off, keep, tol, cap, clean):
            return keep, tol
        tol *= 2.0  # the pass stopped as soon as it passed max_points


@numba.njit(**JIT_OPTIONS)
def _chart_kernel(
    t: np.ndarray,
    y: np.ndarray,
    width: float,
    height: float,
    x0: float,
    x1: float,
    y_min_span: float,
    windows: np.ndarray,
    spans: np.ndarray,
    aim: float,
    max_points: int,
) -> tuple[np.ndarray, float]:  # pragma: no cover - compiled
    """:func:`chart_indices` of the stacked series ``y`` (k, n): the kept sample indices and the
    tolerance they meet (see there). ``windows`` (m, 2): the other views' x ranges [s], ``spans``
    (m, 2): their first and last samples."""
    n = t.size
    marks = np.zeros(n, np.bool_)
    busy = np.zeros(y.shape[0], np.bool_)
    lo, hi = _scan_rows(y, marks, busy)
    if not lo <= hi:
        lo, hi = 0.0, 1.0
    x_px, y_px, clean = _pixels(t, y, busy, x0, x1, width, height, lo, hi, y_min_span)
    kept, tol = _simplify_marks(x_px, y_px, np.int64(0), marks, aim, max_points, clean)  # as above
    count = 0
    for i in range(n):
        if kept[i]:
            count += 1
    nv = windows.shape[0] + 1  # view 0: the whole run; view v: window v - 1
    offsets = np.zeros(nv + 1, np.int64)  # the windows' x pixels, one after the other in one array
    for w in range(nv - 1):
        offsets[w + 2] = offsets[w + 1] + spans[w, 1] - spans[w, 0] + 1
    wx = np.empty(offsets[nv], np.float64)
    for w in range(nv - 1):
        _x_pixels(t, spans[w, 0], spans[w, 1], windows[w, 0], windows[w, 1], width, wx[offsets[w + 1] : offsets[w + 2]])
    if nv > 1:
        done = np.zeros(nv, np.bool_)  # the views the kept samples satisfy (the whole run's, so far)
        done[0] = True
        n_done = 1
        for _ in range(8 * nv):  # the set only grows: one or two rounds in practice
            if n_done == nv:
                break
            for v in range(nv):
                if done[v]:
                    continue
                if v == 0:
                    vx = x_px
                    i0 = 0
                else:
                    vx = wx[offsets[v] : offsets[v + 1]]
                    i0 = spans[v - 1, 0]
                m = vx.size
                local = kept[i0 : i0 + m]
                n_local = 0
                for i in range(m):
                    if local[i]:
                        n_local += 1
                room = max(max_points - count, 16)  # the chart's cap holds for all its views together
                got, tol_v = _simplify_marks(vx, y_px, i0, local, tol, room + n_local, clean)
                tol = max(tol, tol_v)
                added = 0
                for i in range(m):
                    if got[i] and not kept[i0 + i]:
                        kept[i0 + i] = True
                        added += 1
                count += added
                if added > 0:
                    for u in range(nv):
                        done[u] = u == v
                    n_done = 1
                else:
                    done[v] = True
                    n_done += 1
    out = np.empty(count, np.intp)
    j = 0
    for i in range(n):
        if kept[i]:
            out[j] = i
            j += 1
    return out, tol


def simplify_path(xy: np.ndarray, tol: float = PATH_TOLERANCE_M, max_points: int | None = 20_000) -> np.ndarray:
    """The points of the planar path ``xy`` (N, 2) [m] kept within ``tol`` of it (non-finite
    samples dropped first, as the 3D view draws only the finite ones)."""
    xy = np.asarray(xy, dtype=np.float64)
    finite = finite_rows(xy)
    if not finite.all():
        xy = xy[finite]
    if len(xy) <= 2:
        return xy
    if len(xy) > PATH_FULL_RESOLUTION_MAX:
        xy = xy[np.unique(np.linspace(0, len(xy) - 1, PATH_FULL_RESOLUTION_MAX).astype(np.intp))]
    # skip_idle=False: y constant along a path is no flat curve (a line driven forth and back in x)
    kept = simplify_series(xy[:, 0], xy[:, 1], tol, max_points=max_points, skip_idle=False)
    return xy[kept.indices]


def max_deviation(xs: np.ndarray, ys: np.ndarray, kept: np.ndarray) -> float:
    """The largest distance from any finite original point ``(xs[i], ys[i])`` to the segment
    between the kept samples around ``i`` (the simplified polyline), in the units of the inputs.

    Segments with a non-finite end are gaps in the simplified curve: their interior must be
    non-finite too, else the point counts as infinitely far (a gap the simplification invented)."""
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    kept = np.asarray(kept, dtype=np.intp)
    n = len(xs)
    if n == 0:
        return 0.0
    seg = np.clip(np.searchsorted(kept, np.arange(n), side="right") - 1, 0, max(len(kept) - 2, 0))
    a, b = kept[seg], kept[np.minimum(seg + 1, len(kept) - 1)]
    xa, ya, xb, yb = xs[a], ys[a], xs[b], ys[b]
    finite = np.isfinite(xs) & np.isfinite(ys)
    ends = np.isfinite(xa) & np.isfinite(ya) & np.isfinite(xb) & np.isfinite(yb)
    dx, dy = xb - xa, yb - ya
    length2 = dx * dx + dy * dy
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(length2 > 0, ((xs - xa) * dx + (ys - ya) * dy) / np.where(length2 > 0, length2, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    d = np.hypot(xs - (xa + u * dx), ys - (ya + u * dy))
    d = np.where(ends, d, np.inf)
    d = np.where(finite, d, 0.0)
    d[kept] = 0.0  # a kept sample is on the simplified curve (also beside a gap)
    return float(d.max()) if d.size else 0.0


# -- the lab's charts and paths -----------------------------------------------------------------
#: ``key -> (width, height)`` in pixels of the area chart ``key``'s curves are drawn in.
ChartPixels = Callable[[str], tuple[int, int]]


def default_chart_pixels(key: str) -> tuple[int, int]:
    """The plot area of chart ``key`` on a 1920x1080 window (the layout's default before a client
    reports its size, :func:`app.views.geometry.chart_pixels_for`)."""
    return chart_pixels_for(DEFAULT_WINDOW[0], DEFAULT_WINDOW[1], key)


def other_windows(windows: dict[str, Window]) -> tuple[Window, ...]:
    """The time windows of a run (:attr:`app.views.charts.PlotData.windows`) other than the whole run
    that the plots panel can stretch over a chart's width: those the simplification must hold in too."""
    whole = windows.get(WINDOWS[0])
    return tuple(w for mode, w in windows.items() if mode != WINDOWS[0] and w != whole)


def chart_candidates(
    result: SimulationResult, spec: PlotSpec, width_px: float, windows: Sequence[tuple[float, float]] = ()
) -> np.ndarray:
    """The samples a chart is simplified from, found on its recorded series only: its drivers'
    first, minimum and maximum sample in each of :data:`CANDIDATE_BUCKETS_PER_PX` buckets per pixel
    column (the plot table's min/max decimation, :func:`app.views.charts.decimate_indices`), and a
    uniform grid of :data:`CANDIDATE_GRID_PER_PX` per column; the same again inside each x-window,
    which the panel stretches over the whole width.

    The derived series (the contact forces, the friction demand, the ideal error curve) are then
    evaluated at these samples only: at every sample of a default run they cost about three times
    its simulation (docs/performance-history.md "Bytes per run"). Between two candidates a derived series
    moves by less than a pixel column's worth of its drivers, so the chart still holds within
    :data:`CHART_TOLERANCE_PX` of the full-resolution curve (tests/test_simplify.py checks that
    against every sample)."""
    keep = np.zeros(len(result.t), dtype=np.bool_)
    _mark_candidates(result, spec, width_px, windows, keep)
    return np.flatnonzero(keep)


def _mark_candidates(
    result: SimulationResult, spec: PlotSpec, width_px: float, windows: Sequence[tuple[float, float]], keep: np.ndarray
) -> None:
    """Mark :func:`chart_candidates` in ``keep`` (one flag per sample of ``result``), so the charts'
    candidates are united without an index array each."""
    t = np.asarray(result.t, dtype=np.float64)
    n = len(t)
    columns = max(int(width_px), 1)
    if n <= (CANDIDATE_GRID_PER_PX + 1) * columns:
        keep[:] = True
        return
    drivers = spec.drivers or tuple(series.source for series in spec.series)
    ys = [np.asarray(d(result), dtype=np.float64) for d in drivers]  # columns as they are: no copy
    per_bucket = 1 + 2 * max(len(ys), 1)
    budget = CANDIDATE_BUCKETS_PER_PX * columns * per_bucket
    views = [(0, n - 1)]
    for lo, hi in windows:
        i0 = max(int(np.searchsorted(t, lo, "left")) - 1, 0)
        i1 = min(int(np.searchsorted(t, hi, "right")), n - 1)
        if i1 > i0:
            views.append((i0, i1))
    for i0, i1 in views:  # decimate_indices(t[i0 : i1 + 1], ...) and a grid, marked in place
        nv = i1 - i0 + 1
        if nv <= budget:
            keep[i0 : i1 + 1] = True
        else:
            size = int(np.ceil(nv / max(budget // per_bucket, 2)))
            keep[i0 : i1 + 1 : size] = True
            keep[i1] = True
            for y in ys:
                mark_block_extremes(y, i0, nv // size, size, keep)
        _mark_grid(i0, i1, min(CANDIDATE_GRID_PER_PX * columns, nv), keep)


@numba.njit(**JIT_OPTIONS)
def _mark_grid(i0: int, i1: int, num: int, keep: np.ndarray) -> None:  # pragma: no cover - compiled
    """Mark ``np.linspace(i0, i1, num).astype(np.intp)`` (``i1 > i0``) in ``keep``: numpy's float
    operations (``j * step + start``, the last one ``i1`` exactly), truncated as ``astype`` does."""
    if num < 2:
        keep[i0] = True
        return
    step = float(i1 - i0) / (num - 1)
    start = float(i0)
    for j in range(num - 1):
        keep[int(j * step + start)] = True
    keep[i1] = True


def _log_indices(
    t: np.ndarray, y: np.ndarray, width: float, height: float, windows: Sequence[tuple[float, float]]
) -> np.ndarray:
    """The samples the error chart's series ``y`` (k, n) need on its log axis
    (:func:`app.views.charts.log_range`: at most :data:`~app.views.charts.LOG_DECADES` decades
    below the top, lower values and gaps drawn at its foot), within the tolerance in
    decades-per-pixel: an error floor of millimetres under a start of 0.3 m is a few pixels on the
    linear axis, and half its height on the log one."""
    finite = np.isfinite(y)
    top = float(np.max(y, where=finite, initial=-np.inf))  # -inf: no finite value
    if not top > 0.0:
        return np.zeros(0, np.intp)
    foot = top * 10.0 ** -(charts.LOG_DECADES + 1)
    logs = np.full_like(y, foot)  # log10(max(y, foot)), the foot for a gap: in one array
    np.maximum(y, foot, out=logs, where=finite)
    np.log10(logs, out=logs)
    return chart_indices(t, logs, width, height, windows=windows).indices


def _cleaned(a: np.ndarray) -> np.ndarray:
    """``a`` (a fresh array) with its non-finite values replaced by NaN in place, as
    :func:`app.views.charts.plot_series` cleans a series (a gap)."""
    a[~np.isfinite(a)] = np.nan
    return a


def simplified_plot_data(
    result: SimulationResult, chart_pixels: ChartPixels | None = None, plots: tuple[PlotSpec, ...] | None = None
) -> PlotData:
    """Every chart of the table (default :data:`app.views.charts.PLOTS`) simplified to its pixels:
    the full-resolution series of each chart, each within :data:`CHART_TOLERANCE_PX` of its curve on
    a plot area of ``chart_pixels(key)`` (default :func:`default_chart_pixels`), over the whole run
    and over each other time window the panel offers (:func:`app.views.charts.chart_windows`, made here
    once for the run and carried with its data).

    Each chart is simplified from its :func:`chart_candidates`, not from every sample."""
    pixels = chart_pixels or default_chart_pixels
    specs = charts.PLOTS if plots is None else plots  # the table as it is now (tests extend it)
    t = np.asarray(result.t)
    run_windows = chart_windows(result)
    windows = other_windows(run_windows)
    # One candidate set for every chart, so the run is subsampled once and each derived series
    # (the multipliers feed two charts) is evaluated once, on the union.
    marks = np.zeros(len(t), dtype=np.bool_)
    found: set[tuple[object, ...]] = set()
    for spec in specs:
        key = (spec.drivers or spec.key, pixels(spec.key)[0])
        if key not in found:
            found.add(key)
            _mark_candidates(result, spec, pixels(spec.key)[0], windows, marks)
    sub = result.subsample(np.flatnonzero(marks))
    sub_t = np.asarray(sub.t, dtype=np.float64)
    series: dict[str, tuple[np.ndarray, ...]] = {}
    # one stack for every chart's series in turn (each chart's kept samples are copied out of it)
    stack = np.empty((max((len(spec.series) for spec in specs), default=0), len(sub_t)))
    sizes: dict[str, tuple[int, int]] = {}
    for spec in specs:
        width, height = pixels(spec.key)
        sizes[spec.key] = (int(width), int(height))
        # plot_series' arrays, not yet cleaned: inf and NaN are alike non-finite to the simplification,
        # so only the kept samples are cleaned (the same values, without a copy of every series)
        y = stack[: len(spec.series)]
        for row, s in zip(y, spec.series):
            row[:] = s.source(sub)
        indices = chart_indices(sub_t, y, width, height, y_min_span=spec.min_span, windows=windows).indices
        if spec.key == "error":  # the error chart can be drawn on a log axis: hold its shape there too
            indices = union_indices((indices, _log_indices(sub_t, y, width, height, windows)), len(sub_t))
        kept = _cleaned(np.take(y, indices, axis=1))  # the kept samples of every series in one gather
        series[spec.key] = (np.take(sub_t, indices), *kept)
    duration = float(t[-1]) if len(t) else 0.0
    return PlotData(series, duration, max((len(a[0]) for a in series.values()), default=0), run_windows, sizes)
