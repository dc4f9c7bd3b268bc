"""The charts and paths sent to the browser against the full-resolution ones (bytes per run on a shared network).

Each chart is simplified to its plot area's pixels (app/views/simplify.py): every series stays within
0.5 px of its full-resolution curve, peaks and gaps survive; each 3D path stays within 1 mm. The
checks measure the deviation from every original sample to the simplified polyline.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.views.charts import chart_windows
from app.views.simplify import (
    CHART_TOLERANCE_PX,
    PATH_TOLERANCE_M,
    busy_rows,
    chart_candidates,
    chart_indices,
    data_range,
    default_chart_pixels,
    mandatory_indices,
    max_deviation,
    other_windows,
    rdp_keep,
    simplified_plot_data,
    simplify_path,
    to_pixels,
)
from wmr_core import Scenario, simulate

PX = CHART_TOLERANCE_PX + 1e-9


# -- the algorithm --------------------------------------------------------------------------
def test_the_deviation_measure_can_fail() -> None:
    """Keeping only the ends of a sine is far from it: the measure sees what is missing."""
    x = np.linspace(0.0, 100.0, 1001)
    y = 10.0 * np.sin(x / 10.0)
    assert max_deviation(x, y, np.array([0, 1000])) > 5.0
    kept = rdp_keep(x, y, 0.5)
    assert kept is not None
    assert rdp_keep(x, y, 0.5, max_keep=5) is None  # more than 5 samples needed: the pass stops
    assert max_deviation(x, y, kept) <= 0.5 + 1e-12
    assert 5 < len(kept) < 100


def test_peaks_ends_and_gaps_are_kept() -> None:
    t = np.linspace(0.0, 10.0, 5001)
    y = np.exp(-t) * np.sin(8 * t)
    y[2000:2300] = np.nan  # a gap
    w, h = 600, 300
    kept = chart_indices(t, [y], w, h).indices
    assert kept[0] == 0 and kept[-1] == len(t) - 1
    assert np.nanargmax(y) in kept and np.nanargmin(y) in kept
    assert {1999, 2000, 2299, 2300} <= set(kept.tolist())  # both sides of the gap
    ys = y[kept]
    assert np.isnan(ys).any() and np.isfinite(ys).sum() >= 10
    x_px, y_px = to_pixels(t, [y], w, h)
    assert max_deviation(x_px, y_px[0], kept) <= PX
    # fewer points than the old 2000-point budget by far
    assert len(kept) < 200


def test_an_all_nan_series_and_a_constant_one_cost_nothing() -> None:
    t = np.linspace(0.0, 20.0, 20001)
    kept = chart_indices(t, [np.full_like(t, np.nan), np.full_like(t, 1.0)], 600, 300).indices
    assert kept.tolist() == [0, 20000]


def test_the_union_is_within_tolerance_for_every_series() -> None:
    """Series that need their samples in different places: one index set serves all of them."""
    t = np.linspace(0.0, 20.0, 20001)
    ys = [np.exp(-2 * t), np.where(t > 10, np.sin(3 * t), 0.0), 0.01 * t]
    kept = chart_indices(t, ys, 700, 350).indices
    x_px, y_px = to_pixels(t, ys, 700, 350)
    for row in y_px:
        assert max_deviation(x_px, row, kept) <= PX


def test_too_many_points_coarsen_the_tolerance_not_the_budget() -> None:
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 20.0, 20001)
    noise = rng.normal(size=t.size)
    s = chart_indices(t, [noise], 600, 300, max_points=1000)
    assert len(s.indices) <= 1000
    assert s.tolerance > CHART_TOLERANCE_PX
    x_px, y_px = to_pixels(t, [noise], 600, 300)
    assert max_deviation(x_px, y_px[0], s.indices) <= s.tolerance + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(3, 400),
    k=st.integers(1, 3),
    seed=st.integers(0, 2**31 - 1),
    gaps=st.integers(0, 3),
    tol=st.sampled_from([0.25, 0.5, 2.0]),
)
def test_property_every_series_within_tolerance(n: int, k: int, seed: int, gaps: int, tol: float) -> None:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 10, n))
    t[0], t[-1] = 0.0, 10.0
    ys = [np.cumsum(rng.normal(size=n)) for _ in range(k)]
    for y in ys:
        for _ in range(gaps):
            a = int(rng.integers(0, n))
            y[a : a + int(rng.integers(1, 5))] = np.nan
    s = chart_indices(t, ys, 300, 200, tol_px=tol, max_points=10 * n)
    kept = s.indices
    assert np.all(np.diff(kept) > 0) and kept[0] == 0 and kept[-1] == n - 1
    assert set(mandatory_indices(ys).tolist()) <= set(kept.tolist())
    x_px, y_px = to_pixels(t, ys, 300, 200)
    for row, y in zip(y_px, ys):
        assert max_deviation(x_px, row, kept) <= tol + 1e-9
        # every non-finite value kept is a real gap; every finite run keeps its first and last sample
        assert np.array_equal(np.isfinite(y[kept]), np.isfinite(row[kept]))


# -- the lab's runs: charts ------------------------------------------------------------------
SCENARIOS = {
    "default circle": Scenario(),
    "spline, λ=5": Scenario.model_validate({"trajectory": {"kind": "spline"}, "controller": {"lam": 5.0}}),
    "line, open loop": Scenario.model_validate(
        {"trajectory": {"kind": "line"}, "controller": {"kind": "open_loop"}, "duration": 10.0}
    ),
    "friction plant": Scenario.model_validate({"plant": {"kind": "friction"}, "controller": {"lam": 8.0}}),
    # a long run (60 s at 1 kHz), checked at full resolution like the others
    "60 s spline": Scenario.model_validate({"trajectory": {"kind": "spline"}, "duration": 60.0}),
}


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def run(request: pytest.FixtureRequest):
    return simulate(SCENARIOS[request.param])


def _plots_by_key() -> dict:
    from app.views.charts import PLOTS

    return {spec.key: spec for spec in PLOTS}


PLOTS_BY_KEY = _plots_by_key()


def _kept_in(full_t: np.ndarray, sent_t: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(full_t, sent_t)
    assert np.array_equal(full_t[idx], sent_t), "every sent sample is one of the run's samples"
    return idx


def test_every_chart_is_within_half_a_pixel_of_the_full_resolution_one(run) -> None:
    from app.views.charts import PLOTS, plot_series

    data = simplified_plot_data(run)
    windows = other_windows(data.windows)  # made with the data, once for the run
    assert data.windows == chart_windows(run)
    if run.scenario == SCENARIOS["default circle"]:  # the transient window (first 6/λ s) is checked too
        assert windows == ((0.0, 3.0),)
    total = 0
    for spec in PLOTS:
        full = plot_series(run, spec, decimate=False)
        sent = data.series[spec.key]
        assert len(sent) == len(full)
        kept = _kept_in(full[0], sent[0])
        w, h = default_chart_pixels(spec.key)
        t = full[0]
        y_data = data_range(np.vstack(full[1:]))
        views = [(0, len(t) - 1, None)]
        for lo, hi in windows:  # the chart stretched over the transient window
            views.append(
                (
                    max(int(np.searchsorted(t, lo)) - 1, 0),
                    min(int(np.searchsorted(t, hi, "right")), len(t) - 1),
                    (lo, hi),
                )
            )
        for i0, i1, x_range in views:
            x_px, y_px = to_pixels(
                t[i0 : i1 + 1],
                [y[i0 : i1 + 1] for y in full[1:]],
                w,
                h,
                x_range=x_range,
                y_min_span=spec.min_span,
                y_data=y_data,
            )
            local = kept[(kept >= i0) & (kept <= i1)] - i0
            for i, row in enumerate(y_px):
                dev = max_deviation(x_px, row, local)
                assert dev <= PX, f"{spec.key} series {i}, window {x_range}: {dev:.3f} px"
        for i, (y_full, y_sent) in enumerate(zip(full[1:], sent[1:])):
            np.testing.assert_array_equal(y_sent, y_full[kept], err_msg=f"{spec.key} series {i}")
            finite = np.isfinite(y_full)
            # the peaks the numbers quote are on the chart: exactly for a series that drives the
            # chart's candidates (a derived one's within 0.5 px, checked above)
            if finite.any() and spec.series[i].source in (spec.drivers or tuple(s.source for s in spec.series)):
                assert np.nanmax(y_sent) == np.nanmax(y_full) and np.nanmin(y_sent) == np.nanmin(y_full)
        total += len(sent[0]) * len(sent)
    # far fewer numbers than the full run (20 s at 1 kHz: 20001 samples per series)
    assert total < 0.05 * len(run.t) * sum(len(s.series) + 1 for s in PLOTS)


def test_a_smaller_chart_sends_fewer_points(run) -> None:
    big = simplified_plot_data(run, lambda key: (1200, 600))
    small = simplified_plot_data(run, lambda key: (300, 150))
    assert sum(len(a[0]) for a in small.series.values()) < sum(len(a[0]) for a in big.series.values())


# -- the lab's runs: paths -------------------------------------------------------------------
def _match_indices(xy: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The sample index of each vertex of the sent polyline, in order (exact float32 matches)."""
    xy32 = xy.astype(np.float32)
    out, j = [], 0
    for v in vertices:
        while not (xy32[j, 0] == v[0] and xy32[j, 1] == v[1]):
            j += 1
        out.append(j)
    return np.array(out)


def test_paths_are_within_one_millimetre(run) -> None:
    from app.views.run import full_desired_xy, path_data_from_result

    paths = path_data_from_result(run)
    for name, segments, xy in (
        ("desired", paths.desired, full_desired_xy(run)),
        ("actual", paths.actual, np.asarray(run.state)[:, :2]),
    ):
        xy = np.asarray(xy, dtype=np.float64)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        np.testing.assert_array_equal(segments[1:, 0], segments[:-1, 1])  # one connected polyline
        vertices = np.concatenate([segments[:, 0, :2], segments[-1:, 1, :2]])
        kept = _match_indices(xy, vertices)
        assert kept[0] == 0 and kept[-1] == len(xy) - 1
        dev = max_deviation(xy[:, 0], xy[:, 1], kept)
        assert dev <= PATH_TOLERANCE_M + 1e-9, f"{name}: {dev * 1e3:.3f} mm"
        assert len(vertices) < len(xy) / 5


def test_simplify_path_drops_non_finite_samples() -> None:
    th = np.linspace(0, 6, 6001)
    xy = np.column_stack([np.cos(th), np.sin(th)])
    xy[3000:3010] = np.nan
    out = simplify_path(xy)
    assert np.isfinite(out).all() and 20 < len(out) < 600


def test_the_transient_window_needs_its_own_view() -> None:
    """Stretched over the first 6/λ s, the error chart simplified for the whole run alone is more
    than half a pixel off; with the window as a view of its own it is within."""
    run = simulate(SCENARIOS["default circle"])
    spec = PLOTS_BY_KEY["error"]
    full = plot_series_full(run, spec)
    t = full[0]
    w, h = default_chart_pixels(spec.key)
    (window,) = other_windows(chart_windows(run))
    i1 = int(np.searchsorted(t, window[1], "right"))
    x_px, y_px = to_pixels(
        t[: i1 + 1],
        [y[: i1 + 1] for y in full[1:]],
        w,
        h,
        x_range=window,
        y_min_span=spec.min_span,
        y_data=data_range(np.vstack(full[1:])),
    )

    def deviation(windows: tuple) -> float:
        kept = chart_indices(t, full[1:], w, h, y_min_span=spec.min_span, windows=windows).indices
        local = np.union1d(kept[kept <= i1], [i1])
        return max(max_deviation(x_px, row, local) for row in y_px)

    assert deviation(()) > 1.0
    assert deviation((window,)) <= PX


def plot_series_full(run, spec):
    from app.views.charts import plot_series

    return plot_series(run, spec, decimate=False)


# -- in the browser: the simplified chart draws what the full-resolution one draws ------------
OVER_JS = """(title) => { for (const w of Object.values((window.__viserTestpoints || {}).uplots || {})) {
  const u = w.chart, t = u.root.querySelector('.u-title');
  if (t && t.textContent === title) {
    return {n: u.data[0].length, png: u.ctx.canvas.toDataURL('image/png'),
            bbox: [u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height]}; } } return null; }"""


@pytest.mark.browser
def test_in_chromium_the_simplified_error_chart_draws_like_the_full_one(make_lab, browser) -> None:
    """uPlot in Chromium draws the error chart from the ~30 samples sent, then from all 20,001 of
    the run, then from 26 evenly spaced ones: the first two are at most a pixel or two apart
    (rasterisation), the even spacing visibly farther (it cuts the knee of the decay). The chart's
    own canvas is read in the page; its plot areas are saved in tests/artifacts."""
    import base64
    import io
    from pathlib import Path

    from PIL import Image

    from app.panels.plots import PlotsPanel
    from tests.helpers import wait_for

    artifacts = Path(__file__).resolve().parent / "artifacts"
    artifacts.mkdir(exist_ok=True)
    lab = make_lab()
    page = browser.new_page()
    page.set_viewport_size({"width": 1920, "height": 1080})
    page.goto(lab.url)
    session = lab.wait_for_sessions(1, 60)[0]
    wait_for(lambda: session.current is not None, 60, "the first run")
    title = PLOTS_BY_KEY["error"].title
    sent = session.current.plots.series["error"]
    wait_for(lambda: (page.evaluate(OVER_JS, title) or {}).get("n") == len(sent[0]), 60, "the sent error chart")
    run = simulate(session.current.scenario)
    full = plot_series_full(run, PLOTS_BY_KEY["error"])
    handle = session.panel(PlotsPanel).handles["error"]

    def show(arrays: tuple, name: str) -> np.ndarray:
        """Send ``arrays`` to the chart; its plot area as uPlot painted it (its own canvas, read in
        the page: no compositor screenshot, which software WebGL makes slow), on white."""
        handle.data = arrays

        def painted() -> dict | None:
            got = page.evaluate(OVER_JS, title)
            return got if got and got["n"] == len(arrays[0]) else None

        wait_for(painted, 60, f"{name} in the page")
        last: list[str] = []

        def settled() -> dict | None:  # uPlot redraws on an animation frame: two equal reads in a row
            page.wait_for_timeout(250)
            got = painted()
            same = got is not None and last[-1:] == [got["png"]]
            last[:] = [got["png"]] if got else []
            return got if same else None

        got = wait_for(settled, 60, f"{name} painted")
        rgba = Image.open(io.BytesIO(base64.b64decode(got["png"].split(",", 1)[1]))).convert("RGBA")
        left, top, width, height = (int(round(v)) for v in got["bbox"])
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba).convert("RGB").crop((left, top, left + width, top + height))
        img.save(artifacts / f"simplify-error-{name}.png")
        return np.asarray(img).astype(int)

    def solid(arrays: tuple) -> tuple:
        """The simulated |e| only: the dashed ideal curve's dash phase follows the vertices."""
        return (arrays[0], arrays[1]) + tuple(np.full_like(a, np.nan) for a in arrays[2:])

    even = np.linspace(0, len(full[0]) - 1, 26).astype(int)
    ink_sent = _ink(show(solid(sent), "sent"))
    ink_full = _ink(show(solid(full), "full"))
    ink_even = _ink(show(solid(tuple(a[even] for a in full)), "even26"))
    page.close()
    assert ink_full.sum() > 500  # the curve is on the chart
    close, far = _hausdorff_px(ink_sent, ink_full), _hausdorff_px(ink_even, ink_full)
    print(f"{len(sent[0])} samples sent: {close:.2f} px from the full curve's pixels; 26 evenly spaced: {far:.2f} px")
    # uPlot draws dense data stepped to whole pixel columns and sparse data antialiased: a pixel
    # or a diagonal one apart where the geometry is within half a pixel
    assert close <= 2.0
    assert far >= close + 1.0


def _ink(img: np.ndarray) -> np.ndarray:
    """The pixels of the (orange) simulated-error curve."""
    r, g, b = img[:, :, 0], img[:, :, 1], img[:, :, 2]
    return (r > 150) & (g < 170) & (b < 140)


def _hausdorff_px(a: np.ndarray, b: np.ndarray) -> float:
    """The symmetric Hausdorff distance [px] between two sets of pixels."""
    from scipy.ndimage import distance_transform_edt

    return float(max(distance_transform_edt(~b)[a].max(), distance_transform_edt(~a)[b].max()))


def test_a_path_along_x_that_turns_back_keeps_its_turn() -> None:
    """y constant is no flat curve for a path: a line driven forth and back keeps its far end."""
    x = np.r_[np.linspace(0.0, 5.0, 501), np.linspace(5.0, 3.0, 201)[1:]]
    out = simplify_path(np.column_stack([x, np.zeros_like(x)]))
    assert out[:, 0].max() == 5.0 and len(out) == 3


def test_charts_are_simplified_from_candidates_not_every_sample() -> None:
    """The derived series are evaluated at a chart's candidates only (far fewer than the samples),
    and the recorded drivers' extremes are among them."""
    from app.views.charts import PLOTS

    for name in ("default circle", "60 s spline"):
        run = simulate(SCENARIOS[name])
        for spec in PLOTS:
            cand = chart_candidates(run, spec, 644, other_windows(chart_windows(run)))
            assert 1000 < len(cand) < len(run.t) / 2, (name, spec.key, len(cand))
            for driver in spec.drivers:
                y = driver(run)
                assert np.nanargmax(y) in cand and np.nanargmin(y) in cand


def test_the_point_cap_holds_for_a_chart_with_a_window() -> None:
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 20.0, 20001)
    noise = rng.normal(size=t.size)
    s = chart_indices(t, [noise], 600, 300, max_points=1000, windows=[(0.0, 3.0)])
    assert len(s.indices) <= 1000 + 16 + 4  # the cap, the room a window always gets, the peaks
    x_px, y_px = to_pixels(t, [noise], 600, 300)
    assert max_deviation(x_px, y_px[0], s.indices) <= s.tolerance + 1e-9


def test_one_pass_scan_answers_as_the_three_functions():
    """chart_indices' compiled scan gives data_range, mandatory_indices and busy_rows' answers."""
    from app.views.simplify import _scan_rows

    rng = np.random.default_rng(7)
    for _ in range(200):
        k, n = int(rng.integers(0, 5)), int(rng.integers(3, 400))
        y = np.round(rng.normal(size=(k, n)), 1)  # ties
        for s in range(k):
            kind = rng.integers(0, 5)
            if kind == 1:
                y[s] = 0.5  # constant
            elif kind == 2:
                y[s, rng.random(n) < 0.2] = np.nan
            elif kind == 3:
                y[s, rng.random(n) < 0.1] = rng.choice([np.inf, -np.inf])
            elif kind == 4:
                y[s] = np.nan  # never finite
        marks, busy = np.zeros(n, bool), np.zeros(k, bool)
        lo, hi = _scan_rows(y, marks, busy)
        assert ((lo, hi) if lo <= hi else (0.0, 1.0)) == data_range(y)
        np.testing.assert_array_equal(np.flatnonzero(marks), mandatory_indices(list(y)))
        np.testing.assert_array_equal(y[busy], busy_rows(y))
