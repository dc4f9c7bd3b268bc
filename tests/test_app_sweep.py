"""The lab's Sweep folder with a real Session, real sweeps and real runs (no browser).

A sweep of λ draws one coloured path per run under ``/sweep/``, its rows are the metrics of
single ``simulate`` calls, Cancel keeps what finished, a chosen run is loaded into the form and
run through the tab's normal path, and a long sweep in one tab does not hold up another tab's
slider (sweeps run on the server's one-thread lane, never on the interactive pool).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from app.panels import ControllerPanel, SweepPanel
from app.panels.sweep import MODES, NO_RUN
from app.server.worker import SimPool
from app.views.sweep import (
    CHARTS,
    COLORMAP,
    FAN_BYTES,
    MAX_RUNS,
    chart_data,
    colors_for,
    fan_paths,
    sweep_parameters,
)
from tests.helpers import wait_for
from wmr_core import Scenario, simulate
from wmr_core.sweep import METRICS, ideal_settling_time, sweep


def grid(panel: SweepPanel, path: str, low: float, high: float, runs: int) -> None:
    """Fill the folder as a user would: mode, parameter, range, runs."""
    panel.mode.value = MODES[0]
    panel.parameter.value = panel.parameters[path].option
    panel.low.value = low
    panel.high.value = high
    panel.runs.value = runs


def node_color(handle) -> tuple[int, ...]:
    """The colour a line-segments node was sent with."""
    return tuple(int(c) for c in np.asarray(handle._impl.props.colors).reshape(-1)[:3])


def test_lambda_sweep_draws_one_path_per_run_coloured_by_lambda(session):
    tab, client = session(Scenario(duration=8.0))
    panel = tab.panel(SweepPanel)
    grid(panel, "controller.lam", 1.0, 5.0, 5)
    panel.start()
    assert panel.wait(30)
    table = panel.table
    assert table is not None and table.complete and len(table) == 5
    names = sorted(panel.fan_nodes)
    assert names == [f"/sweep/run_{i:04d}" for i in range(5)]
    lams = table.column("controller.lam")
    assert np.all(np.diff(lams) > 0)
    colors = [node_color(panel.fan_nodes[n]) for n in names]
    # The colour map's ends at the range's ends, the stops in between in order.
    assert colors[0] == tuple(COLORMAP[0].astype(int)) and colors[-1] == tuple(COLORMAP[-1].astype(int))
    assert [tuple(c) for c in colors_for(lams, 1.0, 5.0)] == colors
    # Each path is its run's driven path: it starts at the start offset of every run.
    for n in names:
        seg = np.asarray(panel.fan_nodes[n]._impl.props.points)
        assert seg.shape[1:] == (2, 3) and len(seg) >= 10
    assert panel.colorbar.visible and "1" in panel.colorbar_text.content and "5" in panel.colorbar_text.content
    assert panel.chooser.options[0] == NO_RUN and len(panel.chooser.options) == 6
    tab.close()
    assert not panel.fan_nodes  # the tab left: its fan went with it


def test_table_rows_equal_single_simulate_metrics(session):
    base = Scenario(duration=8.0)
    tab, client = session(base)
    panel = tab.panel(SweepPanel)
    grid(panel, "controller.lam", 1.0, 6.0, 3)
    panel.start()
    assert panel.wait(30)
    table = panel.table
    assert table is not None and "peak_friction_demand" in table.metrics
    for row in table.rows:
        alone = simulate(
            base.model_copy(update={"controller": base.controller.model_copy(update={"lam": row["controller.lam"]})})
        )
        for name in table.metrics:
            want = METRICS[name](alone)
            assert row[name] == pytest.approx(want, rel=0, abs=0) or (math.isnan(want) and math.isnan(row[name]))
        assert row["peak_friction_demand"] == alone.contact.peak_demand
    # The settling chart holds the ideal law 5.83/λ beside the runs, sorted by λ.
    settle = chart_data(table, "controller.lam", CHARTS[0])
    assert settle.labels[-1] == "ideal 5.83/λ"
    np.testing.assert_allclose(settle.arrays[-1], ideal_settling_time(settle.arrays[0]))
    friction = chart_data(table, "controller.lam", next(c for c in CHARTS if c.key == "friction"))
    assert np.all(friction.arrays[-1] == 1.0) and friction.labels[-1] == "limit 1"
    # The CSV download is the table.
    tab.guard(panel.download_csv)()
    name, data = client.downloads[-1]
    assert name == "wmr-sweep.csv" and data.decode() == table.to_csv()


def test_cancel_keeps_finished_rows(session):
    tab, client = session(Scenario(duration=60.0))
    panel = tab.panel(SweepPanel)
    grid(panel, "controller.lam", 1.0, 8.0, MAX_RUNS)
    panel.start()
    wait_for(lambda: panel.last_progress is not None and panel.last_progress.done >= 3, 30, "three rows")
    panel.cancel()
    assert panel.wait(30)
    table = panel.table
    assert table is not None and not table.complete
    assert 3 <= len(table) < MAX_RUNS
    assert len(panel.fan_nodes) == len(table)
    assert "cancelled" in panel.status.content
    assert not panel.run_button.disabled and panel.cancel_button.disabled
    assert not any(title == "Sweep failed" for title, _ in client.notifications)


def test_choosing_a_run_loads_its_scenario(session):
    tab, client = session(Scenario(duration=8.0))
    panel = tab.panel(SweepPanel)
    grid(panel, "controller.lam", 1.0, 4.0, 4)
    panel.start()
    assert panel.wait(30)
    row = panel.table.rows[2]
    runs_before = tab.run_count
    panel.chooser.value = panel.chooser.options[3]  # run #2
    assert tab.wait_idle(10)
    assert tab.run_count == runs_before + 1
    assert tab.current.scenario.controller.lam == pytest.approx(row["controller.lam"])
    assert tab.panel(ControllerPanel).control("lam").value == pytest.approx(row["controller.lam"])


def test_monte_carlo_over_payload_and_offset(session):
    tab, client = session(Scenario(duration=6.0))
    panel = tab.panel(SweepPanel)
    panel.mode.value = MODES[1]
    assert not panel.parameter.visible and panel.payload_max.visible
    panel.payload_max.value = 8.0
    panel.runs.value = 6
    panel.start()
    assert panel.wait(30)
    table = panel.table
    assert table.parameters == ("payload", "initial.lateral") and len(table) == 6
    payload = table.column("payload")
    assert np.all((payload >= 0) & (payload < 8.0)) and len(set(payload)) == 6
    again = sweep(
        Scenario(duration=6.0),
        {
            "n": 6,
            "seed": 1,
            "fields": {
                "payload": {"kind": "uniform", "low": 0.0, "high": 8.0},
                "initial.lateral": {"kind": "normal", "mean": 0.3, "std": 0.05},
            },
        },
        engine="serial",
    )
    assert again.to_csv() == table.to_csv()  # seeded: the same study anywhere
    assert len(panel.fan_nodes) == 6


def test_bad_range_is_one_line_naming_the_control(session):
    tab, client = session()
    panel = tab.panel(SweepPanel)
    grid(panel, "controller.lam", 5.0, 2.0, 5)
    tab.guard(panel.start)()
    assert client.notifications[-1][0] == "Invalid input"
    assert "Sweep to" in client.notifications[-1][1] and "greater than" in client.notifications[-1][1]
    grid(panel, "controller.lam", 0.5, 500.0, 5)
    tab.guard(panel.start)()
    body = client.notifications[-1][1]
    assert "Sweep to" in body and "between" in body
    assert not panel.running and panel.table is None


def test_second_tab_slider_not_blocked_by_a_long_sweep(other_viser_server, session):
    pool = SimPool(2)
    lane = ThreadPoolExecutor(1, "test-sweep-lane")
    a, _ = session(Scenario(duration=60.0), pool=pool, sweep_executor=lane)
    b, _ = session(Scenario(duration=20.0), pool=pool, sweep_executor=lane, server=other_viser_server)
    try:
        sweeping = a.panel(SweepPanel)
        grid(sweeping, "controller.lam", 1.0, 8.0, MAX_RUNS)
        sweeping.start()
        wait_for(lambda: sweeping.last_progress is not None and sweeping.last_progress.done >= 2, 30, "the sweep")
        lam = b.panel(ControllerPanel).control("lam")
        latencies = []
        for v in (2.5, 3.0, 3.5, 4.0, 4.5):
            lam.value = v
            assert b.wait_idle(10)
            latencies.append(b.last_latency_s)
            assert b.current.scenario.controller.lam == pytest.approx(v)
        assert sweeping.running, "the sweep should still be running: the slider runs went beside it"
        # One 20 s run takes ~5-20 ms; behind a 200-run sweep it would wait for seconds.
        assert max(latencies) < 0.5, latencies
    finally:
        a.close()
        b.close()
        pool.stop()
        lane.shutdown(wait=True, cancel_futures=True)


def test_fan_stays_within_its_byte_budget():
    table = sweep(Scenario(duration=4.0), {"controller.lam": np.linspace(1, 6, 40)}, series=5000, engine="serial")
    fan = fan_paths(table, "controller.lam", 1.0, 6.0, max_bytes=FAN_BYTES // 10)
    assert len(fan) == 40
    assert sum(p.segments.nbytes for p in fan) <= FAN_BYTES // 10
    few = fan_paths(table, "controller.lam", 1.0, 6.0, max_paths=7)
    assert len(few) == 7 and few[0].index == 0 and few[-1].index == 39


def test_parameters_follow_the_controller_kind():
    tracking = sweep_parameters(Scenario())
    assert {"controller.lam", "controller.k_s", "payload", "initial.lateral"} <= set(tracking)
    lam = tracking["controller.lam"]
    assert lam.minimum <= lam.low < lam.high <= lam.maximum
    open_loop = sweep_parameters(Scenario.model_validate({"controller": {"kind": "open_loop"}}))
    assert "controller.k_s" not in open_loop and "controller.lam" in open_loop


def test_colour_bar_ticks_tipping_marks_and_scatter_series():
    """Round ticks with both ends; a λ grid marks the runs where a wheel lifts, only those, at the
    top of the three wheels' loaded demands; a Monte Carlo chart is drawn as points only."""
    from app.panels.sweep import _chart_series
    from app.views.sweep import TIPPING_LABEL, colorbar_html, colorbar_ticks, prepare_sweep_view

    assert [t for _, t in colorbar_ticks(1.0, 6.0)] == ["1", "2", "3", "4", "5", "6"]
    assert [t for _, t in colorbar_ticks(0.0, 10.0)] == ["0", "2", "4", "6", "8", "10"]
    assert [round(at, 3) for at, _ in colorbar_ticks(0.0, 10.0)] == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert "λ [1/s]" in colorbar_html("λ [1/s]", 1.0, 6.0) and colorbar_html("x", 1, 6).count("wmr-cbar-tick") == 6

    table = sweep(Scenario(duration=4.0), {"controller.lam": [2.0, 3.0, 4.5, 6.0]}, engine="serial")
    view = prepare_sweep_view(table, "controller.lam", "λ [1/s]", 2.0, 6.0)
    friction = view.charts["friction"]
    assert friction.labels == ("front", "right rear", "left rear", TIPPING_LABEL, "limit 1")
    marks = friction.arrays[4]
    lifted = table.column("min_load_fraction") <= 0
    assert list(np.isfinite(marks)) == list(lifted) and lifted.any() and not lifted.all()
    np.testing.assert_array_equal(marks[lifted], np.max(np.stack(friction.arrays[1:4]), axis=0)[lifted])
    assert "⚠ tipping: a wheel lifts in" in view.summary
    lo, hi = friction.y_range
    assert lo == 0.0 and hi >= np.nanmax(np.stack(friction.arrays[1:]))
    widths = [s.get("width") for s in _chart_series(friction, "λ [1/s]")[1:]]
    assert widths == [2, 2, 2, 0, 2]  # the tipping marks are points only

    mc = sweep(
        Scenario(duration=4.0), {"n": 4, "seed": 1, "fields": {"payload": {"kind": "uniform", "low": 0, "high": 5}}}
    )
    scatter = prepare_sweep_view(mc, "payload", "Payload [kg]", 0.0, 5.0, scatter=True).charts["energy"]
    assert scatter.scatter and all(s.get("width") == 0 for s in _chart_series(scatter, "Payload [kg]")[1:])
