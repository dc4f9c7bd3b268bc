"""The λ lesson's view-models: every run named by what differs, the runs' table recomputed from the
runs, the automatic time window and the symmetric log torque axis (pure, no browser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.views.charts import AUTO_WINDOW, WINDOWS, PlotData, auto_window, shown_window, symlog_scale
from app.views.run_names import current_label, run_names
from app.views.run_table import run_row, run_table_markdown
from wmr_core import Scenario, simulate


def _lam(lam: float, **update: object) -> Scenario:
    base = Scenario(**update)  # type: ignore[arg-type]
    return Scenario.model_validate({**base.model_dump(), "controller": {**base.controller.model_dump(), "lam": lam}})


# -- names --------------------------------------------------------------------------------------
def test_the_run_on_screen_is_named_by_the_fields_its_pins_differ_in() -> None:
    names = run_names(_lam(2.0), [(1, _lam(0.5)), (2, _lam(8.0))])
    assert names.current == "λ = 2"
    assert names.pins == ("λ = 0.5", "λ = 8")


def test_names_of_mixed_differences_and_kinds() -> None:
    base = _lam(2.0)
    names = run_names(base, [(1, base.model_copy(update={"payload": 3.0})), (2, _lam(8.0))])
    assert names.pins == ("Payload = 3 kg", "λ = 8")
    assert names.current == "λ = 2, Payload = 0 kg"  # its own values, model_dump() order
    stanley = Scenario.model_validate({**base.model_dump(), "controller": {"kind": "stanley"}})
    assert run_names(base, [(3, stanley)]) == type(names)("tracking", ("stanley",))


def test_no_pins_no_name_and_an_identical_pin() -> None:
    base = Scenario()
    assert current_label(base, []) == ""
    names = run_names(base, [(4, base)])
    assert names.current == "on screen" and names.pins == ("same as on screen (#4)",)


# -- the runs' table ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    return {lam: simulate(_lam(lam, duration=5.0)) for lam in (0.5, 2.0, 8.0)}


def test_table_figures_are_recomputed_from_the_runs(runs) -> None:
    for lam, result in runs.items():
        row = run_row(result)
        e = np.hypot(*(result.state[:, :2] - result.r_d).T)
        outside = np.flatnonzero(e >= 0.02 * math.hypot(*result.e0))
        settled = result.t[outside[-1] + 1] if outside[-1] + 1 < len(result.t) else math.nan
        assert row.lam == lam
        assert row.settling == pytest.approx(settled, nan_ok=True)
        assert row.ideal_settling == pytest.approx(5.834 / lam, rel=1e-3)  # the ideal law's 2 % time
        assert row.peak_tau_f == pytest.approx(np.abs(result.tau[:, 0]).max())
        assert row.peak_tau_alpha == pytest.approx(np.abs(result.tau[:, 1]).max())
        assert row.feasible == (result.contact.feasible and not result.ended_early)
    # the lesson's figures: λ = 8 settles within 10 % of 5.83/λ, paid for with ~25 N m and a tip
    fast, slow = run_row(runs[8.0]), run_row(runs[0.5])
    assert fast.settling == pytest.approx(5.83 / 8.0, rel=0.1)
    assert fast.peak_tau_f > 50 * slow.peak_tau_f
    assert fast.warning == "tips" and slow.feasible and math.isnan(slow.settling)  # 5 s < 11.7 s


def test_table_markdown_marks_the_infeasible_run(runs) -> None:
    rows = [(f"λ = {lam:g}", run_row(r)) for lam, r in runs.items()]
    table = run_table_markdown(rows)
    lines = table.splitlines()
    assert len(lines) == 2 + len(rows)
    fast = next(line for line in lines if line.startswith("| λ = 8 |"))
    assert "⚠ tips" in fast and f"{run_row(runs[8.0]).peak_tau_f:.3g} N m" in fast
    assert "not settled" in next(line for line in lines if line.startswith("| λ = 0.5 |"))
    assert sum("⚠" in line for line in lines) == 1
    assert run_table_markdown(rows[:1]) == ""  # one run: nothing to compare


# -- the automatic time window -----------------------------------------------------------------
def _data(duration: float, lam: float) -> PlotData:
    return PlotData({}, duration, 0, {WINDOWS[0]: (0.0, duration), WINDOWS[1]: (0.0, min(duration, 6.0 / lam))})


@pytest.mark.parametrize(
    ("duration", "lam", "mode"),
    [(30.0, 8.0, WINDOWS[1]), (20.0, 4.0, WINDOWS[1]), (20.0, 2.0, WINDOWS[0]), (30.0, 0.5, WINDOWS[0])],
)
def test_the_transient_is_picked_when_6_over_lambda_is_under_15_percent(duration, lam, mode) -> None:
    assert auto_window([_data(duration, lam)], duration) == mode
    x = shown_window(AUTO_WINDOW, _data(duration, lam), duration)
    assert x == ((0.0, 6.0 / lam) if mode == WINDOWS[1] else (0.0, duration))


def test_the_automatic_window_holds_every_pinned_runs_transient() -> None:
    # λ = 8 on screen with λ = 4 pinned (30 s): the longer transient, 1.5 s, frames both
    assert shown_window(AUTO_WINDOW, _data(30.0, 8.0), 30.0, [_data(30.0, 4.0)]) == (0.0, 1.5)
    # with λ = 0.5 pinned (12 s, 40 % of the run) the whole run is shown
    assert shown_window(AUTO_WINDOW, _data(30.0, 8.0), 30.0, [_data(30.0, 0.5)]) == (0.0, 30.0)


# -- the symmetric log torque axis -------------------------------------------------------------
def test_symlog_axis_spans_the_largest_peak_and_four_decades_below() -> None:
    big, small = np.array([0.0, 25.1, -3.0, np.nan]), np.array([0.28, -0.01])
    assert symlog_scale([big, small]) == (-100.0, 100.0, 0.01)
    assert symlog_scale([np.array([np.nan])]) == (-1.0, 1.0, 0.0001)
    assert symlog_scale([np.array([1.0])]) == (-1.0, 1.0, 0.0001)
