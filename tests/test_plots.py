"""Pure tests of the charts' honest scales, time window, pin merge, colour rule and the layout's sizes."""

from __future__ import annotations

import numpy as np
import pytest

from app.views.charts import (
    PLOTS,
    WINDOWS,
    merge_on_union,
    nice_step,
    tint,
    union_range,
    x_window,
    y_range,
)
from app.views.colors import DESIRED_HEX, RUN_HUES_HEX, series_hex
from app.views.geometry import chart_pixels_for, geometry_for, window_from_canvas

SPECS = {spec.key: spec for spec in PLOTS}


# -- y span -------------------------------------------------------------------------------
def test_round_off_error_draws_flat_at_zero():
    """The paper's example 2 has |e| ~ 1e-13 m: the axis spans at least 1 mm, from 0."""
    e = np.abs(np.sin(np.linspace(0, 20, 500))) * 1e-13
    lo, hi = y_range([e], SPECS["error"].min_span, SPECS["error"].nonneg)
    assert lo == 0.0
    assert hi >= 1e-3
    assert e.max() / (hi - lo) < 1e-9  # flat: far below a pixel


def test_constant_torque_draws_flat_at_its_value():
    """Example 1: τ_f = 2.95 N m constant (± 3e-12), τ_α ≈ 0: a range of ≥ 0.1 N m holding both."""
    t = np.linspace(0, 20, 400)
    tau_f = 2.95 + 3e-12 * np.sin(t)
    tau_a = 3e-12 * np.cos(t)
    lo, hi = y_range([tau_f, tau_a], SPECS["torques"].min_span)
    assert hi - lo >= 0.1
    assert lo <= -3e-12 and hi >= 2.95
    # alone, τ_f is centred in a 0.1 N m window
    lo1, hi1 = y_range([tau_f], 0.1)
    assert hi1 - lo1 == pytest.approx(0.1, rel=0.2)
    assert lo1 < 2.95 < hi1


def test_real_data_keeps_its_own_range_with_a_margin():
    y = np.array([-1.04, 0.0, 1.78])
    lo, hi = y_range([y], 0.1)
    assert lo <= -1.04 and hi >= 1.78
    assert hi - lo < 2 * (1.78 + 1.04)


def test_gaps_and_empty_series_are_ignored():
    lo, hi = y_range([np.full(5, np.nan), np.array([0.2, np.nan, 0.4])], 0.01, nonneg=True)
    assert lo == 0.0 and 0.4 <= hi < 0.6
    lo, hi = y_range([np.full(3, np.nan)], 1.0)  # nothing drawn: the minimum span around 0
    assert lo <= -0.5 and hi >= 0.5 and hi - lo <= 1.3
    assert (lo, hi) == (-0.6, 0.6)  # tick-step ends, without float noise


@pytest.mark.parametrize("span", [1e-13, 3e-4, 0.1, 7.0, 250.0])
def test_nice_step_is_one_two_or_five_times_a_power_of_ten(span):
    step = nice_step(span)
    mantissa = step / 10 ** np.floor(np.log10(step))
    assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-9
    assert 2 <= span / step <= 10


def test_every_chart_has_a_minimum_span():
    assert SPECS["error"].min_span == pytest.approx(1e-3)
    assert SPECS["torques"].min_span >= 0.1
    assert SPECS["multipliers"].min_span >= 1.0
    assert all(spec.min_span > 0 for spec in PLOTS)


def test_locked_range_only_grows():
    r = union_range(None, (-2.0, 2.0))
    assert union_range(r, (-0.5, 0.5)) == (-2.0, 2.0)  # λ = 0.5: smaller torques, same axis
    assert union_range(r, (-8.0, 1.0)) == (-8.0, 2.0)  # a curve that leaves it is never hidden


# -- x window ----------------------------------------------------------------------------
def test_transient_window_is_six_over_lambda():
    assert x_window(20.0, WINDOWS[0], 2.0) == (0.0, 20.0)
    assert x_window(20.0, WINDOWS[1], 2.0) == (0.0, 3.0)
    assert x_window(20.0, WINDOWS[1], 0.5) == (0.0, 12.0)
    assert x_window(20.0, WINDOWS[1], 0.1) == (0.0, 20.0)  # never past the run's end


def test_transient_window_without_lambda_follows_the_error():
    t = np.linspace(0, 20, 2001)
    err = 0.3 * np.exp(-t)  # below 2 % of its peak after ln(50) = 3.9 s
    lo, hi = x_window(20.0, WINDOWS[1], 0.0, t, err)
    assert lo == 0.0 and 3.9 * 1.1 < hi < 3.95 * 1.3
    assert x_window(20.0, WINDOWS[1], 0.0, t, np.zeros_like(t)) == (0.0, 20.0)


# -- pins ------------------------------------------------------------------------------------
def test_merge_on_union_is_exact_for_the_polylines_and_gaps_outside_a_run():
    a = (np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 0.0]))
    b = (np.array([0.0, 0.5, 3.0]), np.array([1.0, 1.0, 4.0]))
    x, ya, yb = merge_on_union([a, b])
    np.testing.assert_array_equal(x, [0.0, 0.5, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(ya[:4], [0.0, 1.0, 2.0, 0.0])
    assert np.isnan(ya[4])  # run a ended at 2 s
    np.testing.assert_allclose(yb, [1.0, 1.0, 1.0 + 3 * 0.5 / 2.5, 1.0 + 3 * 1.5 / 2.5, 4.0])
    assert merge_on_union([a]) is a


# -- the colour rule ---------------------------------------------------------------------------
def test_the_run_is_in_its_hue_and_the_ideal_curve_in_the_desired_colour_dashed():
    err = SPECS["error"].series
    assert err[0].color == RUN_HUES_HEX[0] and not err[0].dash
    assert err[1].color == DESIRED_HEX and err[1].dash
    tau = SPECS["torques"].series
    assert tau[0].color == RUN_HUES_HEX[0]
    # one run's quantities (app/views/colors.py): members of its hue family, each with a dash of its own
    for spec in PLOTS:
        run = [s for s in spec.series if s.style is not None]
        assert [s.color for s in run] == [series_hex(0, k) for k in range(len(run))], spec.key
        assert len({s.color for s in run}) == len(run), spec.key
        assert len({tuple(s.pattern) if s.dash else () for s in run}) == len(run), spec.key
        assert all(s.color != DESIRED_HEX for s in spec.series if "ideal" not in s.label)


def test_a_pinned_series_takes_the_pins_family_with_the_same_dash():
    s = SPECS["torques"].series[1].styled(1)
    assert s.dash == SPECS["torques"].series[1].dash and s.pattern == SPECS["torques"].series[1].pattern
    assert s.color == series_hex(1, 1) != SPECS["torques"].series[1].color
    assert SPECS["torques"].series[0].styled(1).color == RUN_HUES_HEX[1]  # series 0: the run's hue itself
    assert tint("#000000", 0.5) == "#808080"


# -- the layout's sizes ------------------------------------------------------------------------
@pytest.mark.parametrize(("size", "min_w"), [((1920, 1080), 600), ((1366, 768), 400)])
@pytest.mark.parametrize("lecture", [False, True])
def test_first_two_charts_fit_the_window(size, min_w, lecture):
    g = geometry_for(*size, lecture)
    assert not g.phone
    assert g.chart_width >= min_w
    assert g.view_width >= size[0] / 3
    assert g.plot_area("error")[0] >= min_w - 120
    assert chart_pixels_for(*size, "torques", lecture) == g.plot_area("torques")


def test_a_phone_docks_nothing():
    g = geometry_for(390, 844)
    assert g.phone and g.plots_width is None and g.controls_width is None


def test_a_phone_chart_leaves_room_for_lambda_in_the_sheet():
    """The page sticks the charts above the controls on a phone (app/server/page_assets/lab.js): short charts."""
    g = geometry_for(390, 844)
    assert g.chart_height("error") <= 180 and g.plot_area("error")[1] >= 100


@pytest.mark.parametrize("size", [(844, 390), (932, 430), (740, 360)])
def test_a_phone_on_its_side_gives_the_3d_view_and_one_chart_the_screen(size):
    g = geometry_for(*size)
    assert g.landscape and not g.phone and g.controls_width is None  # the controls folded
    assert g.view_width >= 0.5 * size[0]  # was 215 px of 844 with three columns
    assert g.plots_width is not None and g.plots_width >= 300
    assert g.plot_area("error")[1] >= 0.2 * size[1]  # below the playhead strip and the title
    assert not geometry_for(1366, 768).landscape and not geometry_for(390, 844).landscape


def test_window_from_canvas_adds_the_docked_columns():
    assert window_from_canvas(1920, 1080) == (1920, 1080)
    assert window_from_canvas(768, 1080, (768, 384)) == (1920, 1080)
    assert window_from_canvas(2880, 1800) == (1440, 900)  # a HiDPI laptop


# -- the panel: pins and "send only what changed" (a real viser server, no browser) -------------
@pytest.fixture()
def plots_session(viser_server):
    from app.tab.session import Session
    from tests.app_fakes import FakeClient
    from wmr_core import Scenario

    session = Session(FakeClient(viser_server), Scenario(duration=4.0))
    assert session.wait_idle(20)
    yield session
    session.close()


def test_pinned_runs_are_drawn_in_their_colour_with_their_label(plots_session):
    from app.panels.plots import PlotsPanel
    from app.scene.overlay import PinnedRun
    from app.views.run import prepare_view
    from wmr_core import Scenario, simulate

    panel = plots_session.panel(PlotsPanel)
    other = prepare_view(simulate(Scenario(duration=5.0, controller={"kind": "tracking", "lam": 0.5})))
    pin = PinnedRun("λ = 0.5", 1, RUN_HUES_HEX[1], other)
    panel.show_pins((pin,))
    for key, n_pin in (("error", 1), ("torques", 2)):
        handle = panel.handles[key]
        labels = [s["label"] for s in handle.series]
        strokes = [s.get("stroke") for s in handle.series]
        mine = [i for i, label in enumerate(labels) if label.endswith("λ = 0.5")]
        assert len(mine) == n_pin, labels
        assert strokes[mine[0]] == RUN_HUES_HEX[1]  # the pin's first quantity in its hue itself
        data = handle.data
        assert len(data) == len(handle.series)
        # x: the union of both runs' samples, up to the longer run's end
        assert data[0][-1] == pytest.approx(5.0)
        assert np.isnan(data[1][-1])  # the 4 s run on screen ends before the pin's 5 s
    err = panel.handles["error"].data
    i = [s["label"] for s in panel.handles["error"].series].index("|e| λ = 0.5")
    np.testing.assert_allclose(np.nanmax(err[i]), np.nanmax(other.plots.error[1]))
    panel.show_pins(())
    assert not any(s["label"].endswith("λ = 0.5") for s in panel.handles["error"].series)


def test_a_chart_that_did_not_change_is_not_resent(plots_session):
    from app.panels.plots import PlotsPanel

    panel = plots_session.panel(PlotsPanel)
    sent: list[tuple[str, str]] = []
    original = panel._put_prop

    def counting(handle, key, prop, value):
        changed = original(handle, key, prop, value)
        if changed:
            sent.append((key, prop))
        return changed

    panel._put_prop = counting  # type: ignore[method-assign]
    panel.show(plots_session.current.view)  # the same run again
    assert sent == []
    panel.time_window.value = WINDOWS[1]  # only the x range changes: scales, never data
    panel._render()  # what the dropdown's callback does (a server-side assignment fires none)
    assert sent and all(prop == "scales" for _, prop in sent)


def test_the_layout_follows_the_canvas_but_not_a_pixel_ratio_change(plots_session):
    layout = plots_session.layout
    layout.window = (1920, 1080)
    layout.apply()
    g = layout.geometry
    assert layout.chart_pixels("error") == chart_pixels_for(1920, 1080, "error")
    n = layout.relayouts
    # the canvas between our docked columns: the same window, no re-layout
    assert not layout.canvas_changed((1920 - g.plots_width - g.controls_width, 1080))
    # the client's adaptive pixel ratio dropped to 0.75: the same window again
    assert not layout.canvas_changed((round(0.75 * (1920 - 768 - 384)), 810))
    assert layout.relayouts == n
    # the window became a 1366x768 laptop: two camera messages converge on it
    assert layout.canvas_changed((1366 - 768 - 384, 768))
    g2 = layout.geometry
    layout.canvas_changed((1366 - g2.plots_width - g2.controls_width, 768))
    assert abs(layout.window[0] - 1366) <= 0.08 * 1366 and layout.window[1] == 768
    assert layout.geometry.chart_width >= 400


def test_a_phone_turned_on_its_side_and_back_is_a_phone_again(plots_session):
    """On its side the plots column is docked beside the canvas; upright again viser docks nothing,
    so the canvas is the whole 390 px window, not a 769 px one with the column beside it."""
    layout = plots_session.layout
    layout.window = (390, 844)  # a phone's tab: its first camera message came before the layout
    layout.apply()
    assert layout.geometry.phone
    layout.canvas_changed((844, 390))  # on its side: the estimate first, then the canvas beside the column
    g = layout.geometry
    assert g.landscape and g.plots_width is not None
    layout.canvas_changed((844 - g.plots_width, 390))
    assert layout.geometry.landscape
    layout.canvas_changed((390, 844))  # upright again
    assert layout.geometry.phone and layout.window == (390, 844)
    assert layout.chart_pixels("error") == chart_pixels_for(390, 844, "error")


def test_the_run_on_screen_is_named_beside_its_pins_with_a_table_and_a_symlog_axis(plots_session):
    from app.panels.plots import PlotsPanel
    from app.scene.overlay import PinnedRun
    from app.views.run import prepare_view
    from app.views.run_table import run_table_markdown
    from wmr_core import Scenario, simulate

    panel = plots_session.panel(PlotsPanel)
    other = prepare_view(simulate(Scenario(duration=4.0, controller={"kind": "tracking", "lam": 8.0})))
    panel.show_pins((PinnedRun("λ = 8", 1, RUN_HUES_HEX[1], other),), "λ = 2")
    labels = [s["label"] for s in panel.handles["torques"].series]
    assert labels[1:] == ["τ_f λ = 2", "τ_α λ = 2", "τ_f λ = 8", "τ_α λ = 8"]
    assert [s["label"] for s in panel.handles["error"].series][1:] == ["|e| λ = 2", "ideal e(t) (19)", "|e| λ = 8"]
    # the table: the run on screen first, each row recomputed from its run
    mine = plots_session.current.view.row
    assert panel.table.visible
    assert panel.table.content.endswith(run_table_markdown([("λ = 2 (on screen)", mine), ("λ = 8", other.row)]))
    # the symlog torque axis: arcsinh, ±100 N m around λ = 8's ~25 N m peak, linear below 0.01 N m
    assert panel.handles["torques"].scales["y"].get("distr") is None
    panel.symlog.value = True
    panel._render()  # what the checkbox's callback does
    y = panel.handles["torques"].scales["y"]
    assert (y["distr"], y["range"], y["asinh"]) == (4, (-100.0, 100.0), 0.01)
    assert panel.handles["error"].scales["y"].get("distr") is None  # the torques only
    panel.show_pins((), "")
    assert not panel.table.visible
    assert [s["label"] for s in panel.handles["torques"].series][1:3] == ["τ_f drive", "τ_α steering"]


def test_the_options_stand_above_the_charts_but_under_the_error_chart_on_a_phone_on_its_side(plots_session):
    from app.panels.plots import PlotsPanel

    panel, layout = plots_session.panel(PlotsPanel), plots_session.layout
    options = (panel.time_window, panel.symlog)
    layout.window = (844, 390)
    layout.apply()
    assert layout.geometry.landscape
    assert all(panel.enlarge_buttons["error"].order < h.order < panel.handles["torques"].order for h in options)
    layout.window = (1920, 1080)
    layout.apply()
    assert all(h.order < panel.playhead.order < panel.handles["error"].order for h in options)
    assert panel.time_window.label == "Time window" and panel.time_window.value == "auto (transient when short)"


def test_the_log_error_axis_and_the_symlog_torque_axis_work_together(plots_session):
    """Both options on: the error chart on log10 (its decade ticks), the torques on arcsinh."""
    from app.panels.plots import PlotsPanel

    panel = plots_session.panel(PlotsPanel)
    panel.symlog.value = True
    panel.log_error.value = True
    panel._render()  # what the checkboxes' callbacks do
    error, torques = panel.handles["error"], panel.handles["torques"]
    assert (error.scales["y"]["distr"], error.scales["y"]["log"]) == (3, 10) and "asinh" not in error.scales["y"]
    assert error.axes[1]["splits"] and error.scales["y"]["range"][0] > 0
    assert torques.scales["y"]["distr"] == 4 and torques.scales["y"]["asinh"] > 0
    panel.log_error.value = False
    panel._render()
    assert "distr" not in panel.handles["error"].scales["y"] and panel.handles["torques"].scales["y"]["distr"] == 4


@pytest.mark.parametrize("size", [(1920, 1080), (1366, 768), (390, 844)])
def test_each_chart_is_simplified_for_the_height_it_is_drawn_at(plots_session, size):
    """The tips-over preset brings its load chart to the top, drawn as tall as the first charts; an
    enlarged chart is drawn taller still. The pixels its samples are simplified for
    (``layout.chart_pixels``, what the session hands the simplification) are the drawn box's less its
    axes: they were the chart's own shorter size, so its curves could stray past half a pixel."""
    from app.panels.plots import PlotsPanel
    from wmr_core.presets import PRESETS

    layout, panel = plots_session.layout, plots_session.panel(PlotsPanel)
    layout.window = size
    layout.apply()
    g = layout.geometry
    chrome = g.first_height - g.plot_area("error")[1]  # the x axis and the top padding, every chart alike

    def drawn(key: str) -> tuple[int, int]:
        return (g.plot_area(key)[0], int(panel.handles[key].height) - chrome)

    preset = PRESETS.get("tips-over")
    assert preset.top_charts == ("demand",)
    panel.set_view(panel.time_window_value, False, top=preset.top_charts)
    assert int(panel.handles["demand"].height) == g.first_height
    for spec in panel.specs.values():
        assert layout.chart_pixels(spec.key) == drawn(spec.key), spec.key
    if not g.phone:
        assert layout.chart_pixels("demand")[1] > g.plot_area("demand")[1]  # taller than its own size
    panel._toggle_enlarge("steering")  # what its Enlarge button does
    assert layout.chart_pixels("steering") == drawn("steering") and drawn("steering")[1] > g.plot_area("error")[1]
    panel._toggle_enlarge("steering")
    panel.set_view(panel.time_window_value, False)
    for spec in panel.specs.values():
        assert layout.chart_pixels(spec.key) == drawn(spec.key) == g.plot_area(spec.key), spec.key


def test_an_enlarged_chart_is_simplified_again_for_its_new_size_and_back(plots_session):
    """The run on screen was simplified for the charts' sizes when it was made: an enlarged chart
    gets its samples again for the taller plot area, not at the next run, and its own ones back."""
    from app.panels.plots import PlotsPanel
    from app.views.simplify import simplified_plot_data
    from tests.helpers import wait_for

    layout, panel = plots_session.layout, plots_session.panel(PlotsPanel)

    def shown() -> int:
        return len(panel.handles["steering"].data[0])  # its samples in the page (no pins: the run's)

    def made_for_now() -> int:
        return len(simplified_plot_data(plots_session.current.result, layout.chart_pixels).steering[0])

    small = shown()
    assert small == made_for_now()
    panel._toggle_enlarge("steering")  # what its Enlarge button does
    big = made_for_now()
    assert big > small  # a taller plot area holds its half pixel with more samples
    wait_for(lambda: shown() == big, 20, "the enlarged chart's own samples")
    assert len(plots_session.current.view.plots.steering[0]) == big  # what a pin of it would take
    panel._toggle_enlarge("steering")
    wait_for(lambda: shown() == small, 20, "the chart's samples at its own size")


def test_a_run_made_before_a_chart_was_enlarged_is_simplified_again_once_it_shows(plots_session, monkeypatch):
    """A run being prepared when a chart is enlarged was simplified for the chart's old plot area:
    once on screen it gets its samples again for the new one (a refit of the run on screen before it
    would have left it so)."""
    import threading

    import app.tab.session as session_mod
    from app.panels.plots import PlotsPanel
    from app.tab.session import Job
    from app.views.simplify import simplified_plot_data
    from tests.helpers import wait_for

    layout, panel = plots_session.layout, plots_session.panel(PlotsPanel)
    prepared, release = threading.Event(), threading.Event()
    original = session_mod.prepare_run

    def held(*args, **kwargs):
        out = original(*args, **kwargs)  # simplified for the plot areas of now
        prepared.set()
        assert release.wait(20)
        return out

    monkeypatch.setattr(session_mod, "prepare_run", held)
    before = plots_session.current
    controller = before.scenario.controller.model_copy(update={"lam": 3.0})
    plots_session.worker.submit(Job(before.scenario.model_copy(update={"controller": controller})))
    assert prepared.wait(20)
    own = layout.chart_pixels("steering")
    panel._toggle_enlarge("steering")  # what its Enlarge button does
    assert layout.chart_pixels("steering") != own
    release.set()
    wait_for(lambda: plots_session.current is not before, 20, "the held run on screen")
    run = plots_session.current
    assert run.scenario.controller.lam == 3.0
    want = len(simplified_plot_data(run.result, layout.chart_pixels).steering[0])

    def refitted() -> bool:
        now = plots_session.current
        return now.view.plots.sizes["steering"] == layout.chart_pixels("steering") and (
            len(panel.handles["steering"].data[0]) == len(now.view.plots.steering[0]) == want
        )

    wait_for(refitted, 20, "the held run's charts simplified for the enlarged chart")


def test_a_pinned_run_is_simplified_again_with_the_run_on_screen(plots_session):
    """A pin's curves were simplified for the charts' sizes when it was made: an enlarged chart
    draws the pin with the samples of its new plot area too, as it does the run on screen."""
    from app.panels.plots import PlotsPanel
    from app.views.simplify import simplified_plot_data
    from tests.helpers import wait_for

    layout, panel = plots_session.layout, plots_session.panel(PlotsPanel)
    plots_session.pin_run()  # the run on screen, pinned: the chart draws the two on one time axis
    [before] = plots_session.pinned()
    panel._toggle_enlarge("steering")  # what its Enlarge button does
    want = len(simplified_plot_data(before.view.result, layout.chart_pixels).steering[0])
    assert want != len(before.view.plots.steering[0])

    def refitted() -> bool:
        [pin] = plots_session.pinned()
        return pin.view.plots.sizes["steering"] == layout.chart_pixels("steering") and (
            len(pin.view.plots.steering[0]) == want == len(panel.handles["steering"].data[0])
        )

    wait_for(refitted, 20, "the pinned run's samples for the enlarged chart, drawn")
