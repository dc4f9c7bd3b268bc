"""The lab's Compare controllers folder with a real Session and real runs (no browser; docs/physics.md §12).

Pressing Compare draws one path per controller under ``/compare/<kind>`` in four distinct hues, with the
regulated points at the end and a legend naming each; the table's rows are those of
``wmr_core.compare.compare`` on the same scenario, the CSV download is its ``table_csv``, Clear removes
the overlay; the four runs are one job off the GUI thread; a first comparison after ``warm_up()``
compiles nothing.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from app.panels import CompareControllersPanel, PlotsPanel
from app.panels import compare as compare_panel
from app.panels.compare import CSV_NAME
from app.server.worker import SimPool
from app.views import colors as lab_colors
from app.views.compare import (
    CHARTS,
    HUES,
    LABELS,
    OVERLAY_POINTS,
    SCALES,
    VIEW_BYTES,
    WARN,
    axis_size,
    chart,
    hex_color,
    table_markdown,
    tick_label,
    view_bytes,
    y_scale,
)
from tests.helpers import wait_for
from wmr_core import Scenario
from wmr_core.compare import COLUMNS, COMPARED, compare, table_csv

REPO = Path(__file__).resolve().parents[1]
SCENARIO = Scenario(duration=8.0)


def press(button) -> None:
    """What a click does: the button's callbacks, on the calling thread."""
    for cb in button._impl.update_cb:
        cb(None)


def node_color(handle) -> tuple[int, ...]:
    return tuple(int(c) for c in np.asarray(handle._impl.props.colors).reshape(-1)[:3])


def same_row(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def test_compare_draws_four_hued_paths_legend_table_and_csv(session, viser_server):
    tab, client = session(SCENARIO)
    panel = tab.panel(CompareControllersPanel)
    press(panel.compare_button)
    assert panel.wait(60) and panel.view is not None
    paths = [f"/compare/{kind}" for kind in COMPARED]
    assert all(p in panel.nodes for p in paths)
    assert all(p in viser_server.scene._handle_from_node_name for p in paths)
    colors = [node_color(panel.nodes[p]) for p in paths]
    assert len(set(colors)) == 4 and colors == [HUES[k] for k in COMPARED]
    for kind in COMPARED:
        seg = np.asarray(panel.nodes[f"/compare/{kind}"]._impl.props.points)
        assert seg.shape[1:] == (2, 3) and 10 <= len(seg) < OVERLAY_POINTS
        assert LABELS[kind] in panel.legend.content and hex_color(HUES[kind]) in panel.legend.content
        assert f"/compare/{kind}/regulated" in panel.nodes
    assert "/compare/pure_pursuit/lookahead" in panel.nodes
    assert panel.legend.visible and panel.table.visible

    # the rows are wmr_core.compare's on the same scenario; the CSV is its table_csv
    alone = [c.metrics for c in compare(SCENARIO)]
    assert len(panel.view.rows) == 4 and all(same_row(a, b) for a, b in zip(panel.view.rows, alone))
    for row in alone:
        assert f"{row['peak |tau_f|']:.4g}" in panel.table.content
    # a markdown table: every line has one cell per controller plus the metric's name (a literal
    # '|' in a column name such as 'peak |tau_f|' is escaped, not a cell boundary)
    lines = panel.table.content.split("\n\n")[0].splitlines()
    assert len(lines) == 1 + len(COLUMNS)  # the header, the rule, a line per metric but 'controller'
    assert all(len(re.findall(r"(?<!\\)\|", line)) == len(COMPARED) + 2 for line in lines)
    press(panel.csv_button)
    name, data = client.downloads[-1]
    assert name == CSV_NAME and data.decode() == table_csv(alone)

    # the charts: one series per controller, in the paths' hues, within the byte bound
    for spec in CHARTS:
        handle = panel.charts[spec.key]
        assert handle.visible and len(handle.data) == 1 + len(COMPARED)
        assert handle.scales["x"]["time"] is False  # seconds, not a date axis
        assert [s["stroke"] for s in handle.series[1:]] == [hex_color(HUES[k]) for k in COMPARED]
        # the lab's colour rule: the four controllers are runs 1..4, series 0 of each
        assert [s["stroke"] for s in handle.series[1:]] == [lab_colors.series_hex(r, 0) for r in range(1, 5)]
    assert view_bytes(panel.view) <= VIEW_BYTES
    # the drive-torque chart keeps each run's peak (the table's figure)
    tau = panel.charts["tau_f"].data
    for y, row in zip(tau[1:], alone):
        assert np.nanmax(np.abs(y)) == pytest.approx(row["peak |tau_f|"], rel=1e-12)

    press(panel.clear_button)
    assert not panel.nodes
    assert not any(n.startswith("/compare") for n in viser_server.scene._handle_from_node_name)
    assert not panel.legend.visible and all(not h.visible for h in panel.charts.values())
    assert not tab.panel(PlotsPanel).covered  # the run's charts are back
    assert panel.csv_button.disabled and panel.clear_button.disabled


def test_comparison_is_one_job_off_the_gui_thread_on_the_pool(session, monkeypatch):
    gate = threading.Event()
    calls: list[str] = []

    def gated(scenario):
        calls.append(threading.current_thread().name)
        assert gate.wait(30)
        return compare(scenario)

    monkeypatch.setattr(compare_panel.wcompare, "compare", gated)
    pool = SimPool(2, name="wmr-test-pool")
    tab, client = session(SCENARIO, pool=pool)
    panel = tab.panel(CompareControllersPanel)
    try:
        press(panel.compare_button)  # returns while the comparison waits: it is not on this thread
        wait_for(lambda: calls, 10, "the comparison to start")
        assert panel.view is None and calls[0].startswith("wmr-test-pool")
        assert calls[0] != threading.current_thread().name
        # the tab's own runs go on meanwhile, on the pool's other thread
        tab.form.changed()
        assert tab.wait_idle(20)
        gate.set()
        assert panel.wait(60) and panel.view is not None
        assert len(calls) == 1 and panel.last_thread == calls[0]
    finally:
        gate.set()
        tab.close()
        pool.stop()
    assert not panel.nodes  # the tab left: its overlay went with it


def test_a_failed_comparison_is_reported_and_keeps_the_last(session, monkeypatch):
    tab, client = session(SCENARIO)
    panel = tab.panel(CompareControllersPanel)
    press(panel.compare_button)
    assert panel.wait(60) and panel.view is not None
    shown = panel.view

    def impossible(scenario):
        raise ValueError("the reference speed falls to 0 m/s")

    monkeypatch.setattr(compare_panel.wcompare, "compare", impossible)
    press(panel.compare_button)
    assert panel.wait(60)
    assert panel.view is shown and len(panel.nodes) >= 4
    assert any(t == "Comparison failed" and "falls to 0" in b for t, b in client.notifications)
    panel.clear()
    press(panel.csv_button)  # nothing on screen: one clear line, no download
    assert any("Download comparison (CSV)" in b for _, b in client.notifications)


_FRESH = r"""
import importlib, json, pkgutil
from numba.core.dispatcher import Dispatcher
import wmr_core
from wmr_core import Scenario, warm_up
found = {}
for info in pkgutil.walk_packages(wmr_core.__path__, "wmr_core."):
    if info.name != "wmr_core.__main__":
        for value in vars(importlib.import_module(info.name)).values():
            if isinstance(value, Dispatcher):
                found[f"{value.py_func.__module__}.{value.py_func.__qualname__}"] = value
sigs = lambda: {n: set(map(str, d.signatures)) for n, d in found.items()}
warm_up()
before = sigs()
from wmr_core.compare import compare
compare(Scenario(duration=0.5))
after = sigs()
print(json.dumps({n: sorted(after[n] - before[n]) for n in found if after[n] - before[n]}))
"""


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="nothing is compiled under NUMBA_DISABLE_JIT=1")
def test_a_first_comparison_after_warm_up_compiles_nothing():
    done = subprocess.run([sys.executable, "-c", _FRESH], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {}


def test_the_comparison_takes_the_chart_column_each_controller_toggles(session):
    """In the charts column (the Plots panel's tab, the run's charts covered) until "Show the run's
    charts"; a checkbox per controller hides its series and path and refits the y axes; legends name
    the series (not "--" values), axes carry labels, the y ticks are the scale's, on an axis that holds them."""
    tab, client = session(SCENARIO)
    panel = tab.panel(CompareControllersPanel)
    plots = tab.panel(PlotsPanel)
    press(panel.compare_button)
    assert panel.wait(60) and panel.view is not None
    column = plots.tab._id
    assert all(h._impl.parent_container_id == column for h in panel.charts.values())
    assert panel.table is not None and panel.table._impl.parent_container_id == column
    assert plots.covered and not any(h.visible for h in plots.handles.values())
    assert all(h.visible for h in panel.charts.values()) and panel.table.visible
    for key, handle in panel.charts.items():
        x_axis, y_axis = handle.axes
        assert x_axis["label"] == "t [s]" and y_axis["label"]
        assert handle.legend["live"] is False
        scale = panel.scales[key]
        assert tuple(y_axis["splits"]) == scale.ticks and tuple(y_axis["values"]) == scale.labels
        assert y_axis["size"] >= axis_size(scale.labels, 13) and all("e+" not in v for v in scale.labels)
    # the open-loop route's 15 m drift: a log axis by default, down to the others' millimetres
    err = panel.charts["xte_c"]
    assert err.scales["y"]["distr"] == 4 and panel.scales["xte_c"].log
    assert "1,000" in panel.scales["xte_c"].labels and "100" in panel.scales["xte_c"].labels

    set_value_of(panel.toggles["open_loop"], False)
    assert panel.nodes["/compare/open_loop"].visible is False
    shown = [s.get("show", True) for s in err.series[1:]]
    assert shown == [k != "open_loop" for k in COMPARED]
    assert not panel.scales["xte_c"].log and panel.scales["xte_c"].hi < 1000  # refit to the three
    set_value_of(panel.scale_dropdown, SCALES[1])
    # the lecture layout: 18 px ticks on an axis that holds them, 19 px legends
    tab.layout.switch_lecture(True)
    for key, handle in panel.charts.items():
        assert handle.axes[1]["size"] >= axis_size(panel.scales[key].labels, 18)
    assert panel.css is not None and "19px" in panel.css.content
    tab.layout.switch_lecture(False)
    press(panel.back_button)  # the run's charts back; the comparison a click away
    assert not plots.covered and all(h.visible for h in plots.handles.values())
    assert not any(h.visible for h in panel.charts.values()) and panel.show_button.visible
    press(panel.show_button)
    assert plots.covered and all(h.visible for h in panel.charts.values())


def set_value_of(handle, value) -> None:
    """What the browser does: the value, then its callbacks."""
    handle._impl.value = value
    for cb in handle._impl.update_cb:
        cb(None)


def test_table_in_the_numbers_formatting_with_a_warning():
    """No "1.124e+04", no "xte_reg rms [mm]", no raw "completed"; a run the ground cannot carry
    (Stanley lifts a rear wheel at the default circle, demand 25.7) is marked ⚠ with its status line."""
    comparisons = compare(Scenario())
    from app.views.compare import run_warnings

    warnings = run_warnings(comparisons)
    table = table_markdown([c.metrics for c in comparisons], warnings)
    assert "e+0" not in table and "e-0" not in table
    assert "xte_reg" not in table and "completed" not in table and "tau_f" not in table
    assert "11.24 m" in table  # the open-loop route's RMS error, 1.124e+04 mm before
    assert set(warnings) == {"stanley"} and "tip" in warnings["stanley"]
    status_row = next(line for line in table.splitlines() if line.startswith("| How it ended"))
    assert status_row.count(WARN) == 1 and "robot would tip" in status_row
    demand_row = next(line for line in table.splitlines() if "friction demand" in line)
    assert demand_row.endswith(f"{WARN} |") and "25.68" in demand_row
    assert f"{WARN} **{LABELS['stanley']}**: robot would tip" in table


def test_tick_labels_and_scales_are_plain():
    assert tick_label(15000.0, 5000.0) == "15,000" and tick_label(-0.2, 0.2) == "\u22120.2"
    assert tick_label(-0.0, 1.0) == "0" and tick_label(0.01, 0.01) == "0.01"
    # a label fits its axis: 7 characters at 13 px need more than the 46 px the main charts give
    assert axis_size(("\u221215,000",), 13) > 46 + 10
    comparisons = compare(Scenario(duration=8.0))
    xte = chart(CHARTS[1], comparisons)
    lin = y_scale(xte, None, SCALES[1])
    assert not lin.log and lin.lo <= np.nanmin(np.concatenate(xte.arrays[1:])) and len(lin.ticks) >= 3
    log = y_scale(xte, None, SCALES[2])
    assert log.log and log.threshold > 0 and 0.0 in log.ticks
