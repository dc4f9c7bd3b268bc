"""app/views/columns.py: the same masks and bounds as numpy's row-wise forms, a column at a time;
and a run's |e| made a column at a time equals the norm of its error rows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from app.views.columns import column_bounds, finite_rows
from wmr_core import Scenario, simulate

points = st.integers(1, 40).flatmap(
    lambda n: st.sampled_from([1, 2, 3]).flatmap(
        lambda k: st.sampled_from([np.float64, np.float32]).flatmap(
            lambda dt: arrays(dt, (n, k), elements=st.floats(allow_nan=True, allow_infinity=True, width=32))
        )
    )
)


@settings(max_examples=200, deadline=None)
@given(points)
def test_finite_rows_is_all_isfinite_across_a_row(a: np.ndarray) -> None:
    assert np.array_equal(finite_rows(a), np.all(np.isfinite(a), axis=1))
    assert np.array_equal(finite_rows(a[:, :0]), np.ones(len(a), dtype=bool))


@settings(max_examples=200, deadline=None)
@given(points)
def test_column_bounds_are_min_and_max_down_the_columns(a: np.ndarray) -> None:
    a = a[finite_rows(a)]
    if not len(a):
        return
    lo, hi = column_bounds(a)
    assert lo.dtype == a.dtype and hi.dtype == a.dtype
    assert np.array_equal(lo, a.min(axis=0)) and np.array_equal(hi, a.max(axis=0))
    assert np.array_equal(column_bounds(a[:, ::-1])[0], lo[::-1])  # a strided view too


@pytest.mark.parametrize("lam", [0.5, 2.0, 6.0])
def test_error_norm_is_the_norm_of_the_error_rows(lam: float) -> None:
    base = Scenario()
    run = simulate(base.model_copy(update={"controller": base.controller.model_copy(update={"lam": lam})}))
    e = run.state[:, :2] - run.reference[0]
    assert np.array_equal(run.error_norm, np.hypot(e[:, 0], e[:, 1]))
    assert np.array_equal(run.error, e)
