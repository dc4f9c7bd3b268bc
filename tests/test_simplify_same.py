"""The compiled chart simplification keeps the very same samples as the algorithm it replaced.

app/views/simplify.py does each chart's scan, pixel transform, RDP views and tolerance doubling in
one compiled call, and marks the charts' candidates in one flag array. tests/simplify_frozen.py is
the code as it was before; every chart of these runs must keep the same sample indices and values,
bit for bit (NaN gaps included), on the default layout and on a 1366x768 one.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.views import simplify
from app.views.charts import PLOTS, chart_windows
from app.views.geometry import chart_pixels_for
from tests import simplify_frozen as frozen
from wmr_core import Scenario, SimulationResult, simulate
from wmr_core.presets import PRESETS


def _with_gap(result: SimulationResult) -> SimulationResult:
    """The run with NaN gaps (and an infinity) in its recorded torques, pose and rates."""
    n = len(result.t)
    tau = np.array(result.tau, dtype=np.float64)
    state = np.array(result.state, dtype=np.float64)
    tau[n // 3 : n // 3 + 400] = np.nan
    tau[n // 3 + 600, 0] = np.inf  # cleaned to a gap
    state[n // 2 : n // 2 + 50, 3:] = np.nan
    state[n // 4 : n // 4 + 30, :2] = np.nan  # a gap in the error chart (and on its log axis)
    return dataclasses.replace(result, tau=tau, state=state)


def _runs() -> dict[str, SimulationResult]:
    runs = {"default": simulate(Scenario())}
    for preset in PRESETS.presets():
        runs[preset.name] = simulate(preset.scenario)
    # runs that stop early (their status says why) and a run with gaps in its record
    runs["diverges from rest"] = simulate(Scenario(duration=5.0, trajectory={"kind": "line", "v0": 0.0, "accel": 0.5}))
    runs["fails at the first sample"] = simulate(Scenario(duration=1.0, steering_limit=0.01))
    runs["steering limit"] = simulate(Scenario(duration=3.0, steering_limit=0.5, controller={"lam": 6.0}))
    runs["default with gaps"] = _with_gap(runs["default"])
    return runs


RUNS = _runs()
LAYOUTS = {"default window": None, "1366x768": lambda key: chart_pixels_for(1366, 768, key)}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize("name", sorted(RUNS))
def test_every_chart_keeps_the_same_samples_as_before(name: str, layout: str) -> None:
    run = RUNS[name]
    before = frozen.simplified_plot_data(run, LAYOUTS[layout])
    now = simplify.simplified_plot_data(run, LAYOUTS[layout])
    assert now.windows == before.windows and now.duration == before.duration and now.n_points == before.n_points
    assert list(now.series) == list(before.series) == [spec.key for spec in PLOTS]
    for key, arrays in before.series.items():
        assert len(now.series[key]) == len(arrays)
        for i, (a, b) in enumerate(zip(arrays, now.series[key])):
            assert _same(a, b), f"{key} array {i}: {len(a)} samples before, {len(b)} now"
    if name == "default with gaps":
        assert np.isnan(now.series["torques"][1]).any() and np.isnan(now.series["error"][1]).any()


@pytest.mark.parametrize("name", ["default", "default with gaps"])
def test_the_candidates_are_the_same(name: str) -> None:
    run = RUNS[name]
    windows = simplify.other_windows(chart_windows(run))
    for spec in PLOTS:
        for width in (17, 300, 644, 1500):
            for w in ((), windows, ((0.5, 0.6), (2.0, 19.5))):
                np.testing.assert_array_equal(
                    simplify.chart_candidates(run, spec, width, w), frozen.chart_candidates(run, spec, width, w)
                )


@settings(max_examples=150, deadline=None)
@given(
    n=st.integers(3, 600),
    k=st.integers(0, 4),
    seed=st.integers(0, 2**31 - 1),
    gaps=st.integers(0, 3),
    tol=st.sampled_from([0.25, 0.5, 2.0]),
    cap=st.sampled_from([None, 8, 40]),
    n_windows=st.integers(0, 2),
    ties=st.booleans(),
)
def test_chart_indices_as_before(
    n: int, k: int, seed: int, gaps: int, tol: float, cap: int | None, n_windows: int, ties: bool
) -> None:
    """Random walks with gaps, infinities, ties (rounded values), constant rows, windows and point caps
    small enough to double the tolerance: the same indices and the same tolerance as before."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 10, n))
    t[0], t[-1] = 0.0, 10.0
    ys = [np.cumsum(rng.normal(size=n)) for _ in range(k)]
    if ties:
        ys = [np.round(y) for y in ys]
    for y in ys:
        kind = rng.integers(0, 6)
        if kind == 1:
            y[:] = 0.5  # constant
        elif kind == 2:
            y[rng.random(n) < 0.05] = rng.choice([np.inf, -np.inf])
        for _ in range(gaps):
            a = int(rng.integers(0, n))
            y[a : a + int(rng.integers(1, 5))] = np.nan
    windows = [tuple(sorted(rng.uniform(-1, 11, 2))) for _ in range(n_windows)]
    span = float(rng.choice([0.0, 0.1, 50.0]))
    w, h = int(rng.integers(50, 900)), int(rng.integers(40, 500))
    kwargs = {"tol_px": tol, "max_points": cap, "windows": windows, "y_min_span": span}
    before = frozen.chart_indices(t, ys, w, h, **kwargs)
    now = simplify.chart_indices(t, ys, w, h, **kwargs)
    np.testing.assert_array_equal(now.indices, before.indices)
    assert now.tolerance == before.tolerance


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 500), k=st.integers(1, 3), seed=st.integers(0, 2**31 - 1), cap=st.sampled_from([-1, 5, 30]))
def test_rdp_keep_as_before(n: int, k: int, seed: int, cap: int) -> None:
    """The one RDP kernel (charts, paths, rdp_keep) keeps what the previous one kept, gaps included."""
    rng = np.random.default_rng(seed)
    xs = np.cumsum(rng.uniform(0.0, 1.0, n))
    ys = np.cumsum(rng.normal(size=(k, n)), axis=1)
    ys[rng.random((k, n)) < 0.03] = np.nan
    if rng.random() < 0.2:
        xs[int(rng.integers(0, n))] = np.nan
    before = frozen.rdp_keep(xs, ys, 0.5, max_keep=cap)
    now = simplify.rdp_keep(xs, ys, 0.5, max_keep=cap)
    assert (before is None) == (now is None)
    if before is not None and now is not None:
        np.testing.assert_array_equal(now, before)


def test_the_paths_keep_the_same_points() -> None:
    for name in ("default", "paper-example-2"):
        xy = np.asarray(RUNS[name].state)[:, :2]
        before = frozen.simplify_series(
            xy[:, 0], xy[:, 1], simplify.PATH_TOLERANCE_M, max_points=20_000, skip_idle=False
        )
        assert _same(simplify.simplify_path(xy), xy[before.indices])
