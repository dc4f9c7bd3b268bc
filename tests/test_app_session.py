"""Unit tests of the app without a browser: latest-wins worker, sessions, panels, view, cleanup.

Sessions run the real ``wmr_core.simulate`` (runs take milliseconds); only the timing tests
slow it down (tests/app_fakes.TimedSimulate, still real results).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from app.panels import ControllerPanel, VehiclePanel
from app.server.worker import LatestWinsWorker
from app.tab.session import Session, run_marker
from app.views.charts import FORCE_SIGNS, PLOTS, POINT_BUDGET, decimate_indices, plot_data_from_result
from app.views.run import playback_track, prepare_run
from tests.app_fakes import FakeClient, TimedSimulate
from tests.helpers import wait_for
from wmr_core import Scenario, simulate


# -- worker -----------------------------------------------------------------------------
def test_worker_latest_wins_drops_stale_jobs():
    gate = threading.Event()
    done = []
    w = LatestWinsWorker(lambda job: (gate.wait(5), done.append(job)))
    try:
        w.submit(0)
        wait_for(lambda: w.stats.started == 1, 5, "job 0 to start")
        for i in range(1, 11):  # ten requests while job 0 runs
            w.submit(i)
        gate.set()
        assert w.wait_idle(5)
        assert done == [0, 10]  # only the newest pending one ran
        assert w.stats.dropped == 9
        assert w.stats.completed == 2
    finally:
        w.stop()
    assert not w.alive


def test_worker_reports_handler_exceptions():
    errors = []
    w = LatestWinsWorker(lambda job: 1 / 0, on_error=lambda job, exc: errors.append((job, type(exc))))
    w.submit("x")
    assert w.wait_idle(5)
    w.stop()
    assert errors == [("x", ZeroDivisionError)]
    assert w.stats.failed == 1


# -- decimation -------------------------------------------------------------------------
def test_decimation_keeps_budget_and_peaks():
    t = np.linspace(0, 20, 20001)
    y = np.sin(t)
    y[12345] = 50.0  # a spike must survive decimation
    idx = decimate_indices(t, [y, np.cos(t)], budget=POINT_BUDGET)
    assert len(idx) <= POINT_BUDGET + 2
    assert 12345 in idx and idx[0] == 0 and idx[-1] == 20000
    assert np.all(np.diff(idx) > 0)


def test_decimation_is_numpys_block_argmin_argmax():
    """The compiled pass marks what np.argmin/np.argmax of the blocks pick: non-finite as 0, ties to the first."""
    rng = np.random.default_rng(3)
    n, size = 5003, 17
    y = np.round(rng.normal(size=n), 1)  # many ties
    y[rng.random(n) < 0.05] = np.nan
    y[rng.random(n) < 0.02] = -np.inf
    t = np.arange(n, dtype=float)
    idx = decimate_indices(t, [y], budget=3 * (n // size))
    width = int(np.ceil(n / (n // size)))  # the block size decimate_indices picks
    m = (n // width) * width
    block = np.where(np.isfinite(y[:m]), y[:m], 0.0).reshape(-1, width)
    base = np.arange(0, m, width)
    parts = (np.arange(0, n, width), [n - 1], base + block.argmin(axis=1), base + block.argmax(axis=1))
    np.testing.assert_array_equal(idx, np.unique(np.concatenate(parts)))


def test_playback_track_reuses_the_ghost_pose_of_the_same_reference():
    base = Scenario(duration=2.0)
    shown = prepare_run(simulate(base))[1]
    faster = simulate(base.model_copy(update={"controller": base.controller.model_copy(update={"lam": 4.0})}))
    reused = playback_track(faster, previous=shown)
    fresh = playback_track(faster)
    assert reused.ref_theta is shown.track.ref_theta  # a λ change: the reference did not move
    np.testing.assert_array_equal(reused.ref_theta, fresh.ref_theta)
    np.testing.assert_array_equal(reused.ref_alpha, fresh.ref_alpha)
    wider = base.model_copy(update={"trajectory": base.trajectory.model_copy(update={"radius": 3.0})})
    other = playback_track(simulate(wider), previous=shown)
    assert other.ref_theta is not shown.track.ref_theta
    np.testing.assert_array_equal(other.ref_theta, playback_track(simulate(wider)).ref_theta)


def test_the_run_worker_reuses_the_last_views_path_and_ghost_for_any_tab():
    """In the run worker a tab has no view of its own on screen: the worker reuses its last view's
    desired path and ghost pose, whichever tab's run that was, where the next run shares them."""
    import pickle

    from app.server import run_process

    base = Scenario(duration=2.0)
    lam4 = base.model_copy(update={"controller": base.controller.model_copy(update={"lam": 4.0})})
    wider = base.model_copy(update={"trajectory": base.trajectory.model_copy(update={"radius": 3.0})})
    run_process._previous = None
    try:
        first = run_process.prepare_in_worker(base, None, None).view
        second = run_process.prepare_in_worker(lam4, None, None).view  # another tab's λ change
        assert second.track.ref_theta is first.track.ref_theta and second.paths.desired is first.paths.desired
        third = run_process.prepare_in_worker(wider, None, None).view  # another path: its own
        assert third.track.ref_theta is not second.track.ref_theta
        for scenario, view in ((lam4, second), (wider, third)):  # what crosses is a fresh view's
            fresh = prepare_run(simulate(scenario), keep=False)[1]
            np.testing.assert_array_equal(view.track.ref_theta, fresh.track.ref_theta)
            np.testing.assert_array_equal(view.paths.desired, fresh.paths.desired)
            assert pickle.loads(pickle.dumps(view)).run.scenario == scenario  # the run stays behind
    finally:
        run_process._previous = None


def test_plot_data_within_budget():
    res = simulate(Scenario())  # 20 s at 1 kHz: 20001 samples
    assert len(res.t) > 10 * POINT_BUDGET
    pd = plot_data_from_result(res)
    for arrays in pd.all().values():
        assert len(arrays[0]) <= POINT_BUDGET + 2
        assert all(len(a) == len(arrays[0]) for a in arrays)


# -- sessions ---------------------------------------------------------------------------
def test_session_first_run_and_marker(session):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    assert tab.current is not None
    assert tab.run_text.value == run_marker(tab.current.n, 2.0) == "#1 λ=2"
    assert len(timed.calls) == 1


def test_slider_burst_coalesces_and_newest_wins(session):
    timed = TimedSimulate(delay=0.05)
    tab, client = session(simulate_fn=timed)
    values = [round(2.0 + 0.1 * i, 1) for i in range(1, 21)]
    lam = tab.panel(ControllerPanel).control("lam")
    for v in values:  # 20 quick moves of λ, as the browser would send while dragging
        lam.value = v
    assert tab.wait_idle(10)
    assert tab.current.scenario.controller.lam == pytest.approx(values[-1])
    assert tab.run_text.value == run_marker(tab.current.n, values[-1])
    assert len(timed.calls) < len(values)  # stale requests were not computed
    assert tab.stale_dropped >= len(values) - len(timed.calls)


def test_a_change_while_the_session_is_being_built_is_run_not_lost(session, monkeypatch):
    """A tab can move a control the moment it appears, before its session has a worker: that
    change is the first run, with no error (it was an "Internal error" and a lost change)."""
    from app.tab import layout

    real = layout.ScreenLayout.for_session

    def build_layout(tab, **kw):  # the controls exist, the worker does not yet
        tab.form.set(("controller", "lam"), 3.3)
        return real(tab, **kw)

    monkeypatch.setattr(layout.ScreenLayout, "for_session", staticmethod(build_layout))
    start = Scenario(duration=2.0)
    timed = TimedSimulate()
    tab, client = session(start, precomputed=(start, simulate(start)), simulate_fn=timed)
    assert tab.current is not None and tab.current.scenario.controller.lam == 3.3
    assert tab.run_text.value == run_marker(tab.current.n, 3.3)
    assert [c.controller.lam for c in timed.calls] == [3.3]  # the precomputed start run was not shown
    assert not any(title == "Internal error" for title, _ in client.notifications)


def test_impossible_scenario_notifies_and_keeps_last_run(session):
    """A circle with R <= l_r is refused by the real simulate (docs/physics.md §5b)."""
    tab, client = session(Scenario.model_validate({"trajectory": {"kind": "line"}}))
    tab.trajectory.kind.value = "circle"
    assert tab.wait_idle(5)
    good = tab.current
    assert good.scenario.trajectory.kind == "circle"
    assert good.scenario.vehicle.l_r > 0.2
    tab.trajectory.param("circle", "radius").value = 0.2
    assert tab.wait_idle(5)
    assert tab.current is good  # the last good run stays
    assert tab.run_text.value == run_marker(good.n, good.scenario.controller.lam)
    assert any("l_r" in body for _, body in client.notifications)
    # the slider snaps back to the last good value, and R's slider starts above l_r
    radius = tab.trajectory.param("circle", "radius")
    assert radius.value == pytest.approx(good.scenario.trajectory.radius)
    assert tab.form.scenario() == good.scenario
    assert radius.min is not None and radius.min > good.scenario.vehicle.l_r


def test_invalid_value_is_reported_not_submitted(session):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    before = len(timed.calls)
    tab.form.set(("controller", "lam"), float("nan"))
    assert tab.wait_idle(5)
    assert len(timed.calls) == before
    assert client.notifications and client.notifications[-1][0] == "Invalid scenario"
    assert tab.invalid_inputs == 1
    assert tab.form.state["controller"]["lam"] == tab.current.scenario.controller.lam  # snapped back


def test_callback_exception_is_not_lost(session):
    tab, client = session()
    wrapped = tab.guard(lambda: 1 / 0)
    wrapped()
    assert client.notifications[-1][0] == "Internal error"
    assert "ZeroDivisionError" in client.notifications[-1][1]


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"{not json", "not a valid scenario"),
        (b"\xff\xfe\x00", "UTF-8"),
        (b'{"duration": -5}', "not a valid scenario"),
        (b" " * 1_000_001, "limit"),
    ],
    ids=["malformed", "not-utf8", "invalid-field", "oversized"],
)
def test_bad_upload_changes_nothing(session, content, expected):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    before, calls = tab.current, len(timed.calls)
    tab.guard(tab.upload)("bad.json", content)
    assert tab.wait_idle(5)
    assert tab.current is before and len(timed.calls) == calls
    assert expected in client.notifications[-1][1]


def test_waypoint_drag_and_add_remove_rerun(session):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    tab.trajectory.kind.value = "spline"
    assert tab.wait_idle(5)
    n_wp = len(tab.trajectory.waypoints)
    assert len(tab.scene.waypoint_handles) == n_wp
    tab.trajectory.move_waypoint(2, 8.0, -2.0)
    assert tab.wait_idle(5)
    assert tuple(tab.current.scenario.trajectory.waypoints[2]) == (8.0, -2.0)
    tab.trajectory.add_waypoint()
    assert tab.wait_idle(5)
    assert len(tab.current.scenario.trajectory.waypoints) == n_wp + 1
    assert len(tab.scene.waypoint_handles) == n_wp + 1
    tab.trajectory.remove_waypoint()
    assert tab.wait_idle(5)
    assert len(tab.current.scenario.trajectory.waypoints) == n_wp
    tab.trajectory.kind.value = "line"
    assert tab.wait_idle(5)
    assert tab.scene.waypoint_handles == []


def test_vehicle_reset_and_payload(session):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    vehicle = tab.panel(VehiclePanel)
    vehicle.sliders["l_f"].value = 0.6
    vehicle.payload.value = 10.0
    assert tab.wait_idle(5)
    assert tab.current.scenario.vehicle.l_f == pytest.approx(0.6)
    assert tab.current.scenario.payload == pytest.approx(10.0)
    vehicle.reset_to_defaults()
    assert tab.wait_idle(5)
    assert tab.current.scenario.vehicle.l_f == pytest.approx(0.4)
    assert tab.current.scenario.payload == 0.0
    assert vehicle.sliders["l_f"].value == pytest.approx(0.4)


def test_playback_streams_and_scrub(session):
    timed = TimedSimulate()
    tab, client = session(playback_fps=200.0, simulate_fn=timed)
    tab.toggle_play()
    wait_for(lambda: tab.play_time > 0.2, 10, "playback past 0.2 s")
    tab.toggle_play()
    assert not tab.playing
    tab.scrub(3.0)
    assert tab.play_time == 3.0
    pos = tab.scene.pose_nodes["/tricycle"].position
    track = tab.current.view.track
    i = int(np.searchsorted(track.t, 3.0))
    assert track.t[i] == pytest.approx(3.0, abs=1.0 / 240)  # the track's samples, ~240 per second
    assert pos[0] == pytest.approx(track.q[i, 0])
    j = int(np.searchsorted(tab.current.result.t, track.t[i]))
    assert track.q[i, 0] == tab.current.result.q[j, 0]  # the track is the run, subsampled


def test_close_stops_threads_and_removes_nodes(session):
    timed = TimedSimulate()
    tab, client = session(simulate_fn=timed)
    assert tab.node_count() > 5
    tab.close()
    wait_for(lambda: not tab.threads_alive, 10, "the session's threads to end")  # joined with a timeout
    assert tab.node_count() == 0
    # A late request after close is ignored, nothing raises.
    tab.form.set(("controller", "lam"), 3.0)
    assert len(timed.calls) == 1


def test_client_leaving_while_its_session_is_built_leaves_nothing(make_lab):
    lab = make_lab(simulate_fn=TimedSimulate())
    client = FakeClient(lab.server)
    lab._on_disconnect(client)  # the disconnect callback ran first ...
    lab._on_connect(client)  # ... then the connect callback finished building
    assert lab.sessions == {} and lab.sessions_closed == 1 and not lab._gone


# -- decimation of derived series, shared pool --------------------------------------------
@pytest.mark.parametrize("kind", ["circle", "spline"])
def test_decimated_multipliers_keep_their_peaks(kind):
    import wmr_core

    scenario = Scenario.model_validate({"trajectory": {"kind": kind}})
    result = wmr_core.simulate(scenario)
    full = result.multipliers * FORCE_SIGNS  # the chart shows the contact forces, ±λ (docs/physics.md §2)
    data = plot_data_from_result(wmr_core.simulate(scenario))  # a fresh result: nothing cached
    dec = np.column_stack(data.multipliers[1:])
    assert len(data.multipliers[0]) <= 2 * POINT_BUDGET
    scale = np.abs(full).max(axis=0)
    assert np.all(np.abs(dec.max(axis=0) - full.max(axis=0)) <= 0.03 * scale)
    assert np.all(np.abs(dec.min(axis=0) - full.min(axis=0)) <= 0.03 * scale)
    # The decimated curve is the full one at those samples (derived on the subsample).
    idx = np.searchsorted(result.t, data.multipliers[0])
    np.testing.assert_allclose(dec, full[idx], rtol=1e-9, atol=1e-9)


def test_pool_serves_sessions_in_turn_newest_wins_bounded():
    from app.server.worker import SimPool

    pool = SimPool(2)
    gate = threading.Event()
    done: dict[int, list] = {i: [] for i in range(6)}

    def handler_for(i):
        def handler(job):
            gate.wait(5)
            done[i].append(job)

        return handler

    queues = [pool.slot(handler_for(i)) for i in range(6)]
    try:
        for k in range(50):  # every session floods its slot while the pool is blocked
            for q in queues:
                q.submit(k)
        assert pool.ready_len <= len(queues)  # bounded: each session at most once
        gate.set()
        for q in queues:
            assert q.wait_idle(5)
        for i, q in enumerate(queues):
            assert done[i][-1] == 49  # the newest request always ran
            assert len(done[i]) <= 2  # stale ones were dropped
            assert q.stats.dropped == 50 - len(done[i])
        queues[0].stop()
        queues[0].submit(99)
        assert done[0][-1] == 49 and not queues[0].alive
        assert pool.threads_alive == 2 and pool.ready_len == 0
    finally:
        gate.set()
        pool.stop()


def test_a_session_built_from_a_non_default_scenario_starts_cleanly(viser_server):
    """Values that differ from the controls' defaults are pushed without re-running from inside
    the constructor (which used to notify "Internal error: ... no attribute 'worker'")."""
    from wmr_core import simulate

    scenario = Scenario(duration=4.0, controller={"lam": 3.5, "k_s": 12.0}, initial={"lateral": -0.2})
    client = FakeClient(viser_server)
    session = Session(client, scenario, simulate_fn=simulate)
    try:
        assert session.wait_idle(30)
        assert session.notifications == []
        assert session.run_count == 1
        assert session.current is not None and session.current.scenario == scenario
    finally:
        session.close()


# -- controls built from the models' fields ------------------------------------------------
def test_controller_controls_are_built_from_the_kinds_fields(session, short_scenario):
    """Each control of the Controller folder is one quantity() field of the selected kind: its
    label is the field's title with unit, its range the field's GUI range, its hint the field's."""
    from wmr_core.controllers import CONTROLLERS
    from wmr_core.fields import field_specs

    tab, client = session(short_scenario)
    panel = tab.panel(ControllerPanel)
    # plain names in the dropdown, one per registered kind (the schema's kind strings stay)
    assert tuple(panel.kinds.kind_of(o) for o in panel.kind.options) == CONTROLLERS.kinds()
    assert panel.kinds.label_of("open_loop") == "open-loop plan (paper §4)"
    specs = field_specs(CONTROLLERS.get("tracking"))
    assert set(specs) <= set(panel.kinds.controls)
    for name, spec in specs.items():
        control = panel.control(name)
        assert control.label == spec.title
        assert control.hint == spec.hint
        assert (control.min, control.max) == (spec.gui_min, spec.gui_max)
    lam = panel.control("lam")
    assert lam.label == "λ [1/s]" and lam.max < specs["lam"].maximum  # the slider spans less than the model takes


def test_switching_controller_kind_rebuilds_its_controls_and_carries_shared_values(session, short_scenario):
    from wmr_core.controllers import CONTROLLERS
    from wmr_core.fields import field_specs

    timed = TimedSimulate()
    tab, client = session(short_scenario, simulate_fn=timed)
    panel = tab.panel(ControllerPanel)
    panel.control("lam").value = 3.0
    panel.control("rate_hz").value = 500.0
    assert tab.wait_idle(10)
    panel.kind.value = panel.kinds.label_of("open_loop")
    assert tab.wait_idle(10)
    controller = tab.current.scenario.controller
    assert controller.kind == "open_loop"
    # The whole dict is the new kind's: its defaults, with the values both kinds have carried over.
    assert controller.lam == 3.0 and controller.rate_hz == 500.0
    expected = CONTROLLERS.get("open_loop")(lam=3.0, rate_hz=500.0, model=controller.model)
    assert controller == expected
    own = set(field_specs(CONTROLLERS.get("open_loop")))
    assert own <= set(panel.kinds.controls) and "k_s" not in panel.kinds.controls
    assert tab.notifications == []
    # Back: tracking's own parameters come back at their defaults.
    panel.kind.value = panel.kinds.label_of("tracking")
    assert tab.wait_idle(10)
    back = tab.current.scenario.controller
    assert back.kind == "tracking" and back.lam == 3.0 and back.k_s == CONTROLLERS.get("tracking")().k_s
    assert "k_s" in panel.kinds.controls


def test_an_uploaded_scenario_of_another_controller_kind_rebuilds_the_folder(session, short_scenario):
    from wmr_core import io as wio

    tab, client = session(short_scenario)
    other = Scenario.model_validate({**short_scenario.model_dump(), "controller": {"kind": "open_loop", "lam": 1.5}})
    tab.upload("ol.json", wio.scenario_to_json(other).encode())
    assert tab.wait_idle(10)
    panel = tab.panel(ControllerPanel)
    assert panel.kinds.selected_kind == "open_loop" and panel.kinds.built_kind == "open_loop"
    assert panel.control("lam").value == 1.5
    assert tab.current.scenario.controller.kind == "open_loop"


def test_trajectory_parameters_are_built_from_each_kinds_fields(session, short_scenario):
    from wmr_core.fields import field_specs
    from wmr_core.trajectories import TRAJECTORIES

    tab, client = session(short_scenario)
    assert tuple(tab.trajectory.kind.options) == TRAJECTORIES.kinds()
    for kind in TRAJECTORIES.kinds():
        specs = field_specs(TRAJECTORIES.get(kind))
        assert set(tab.trajectory.params[kind]) == set(specs)
        for name, spec in specs.items():
            assert tab.trajectory.param(kind, name).label == spec.title


def test_plant_model_binds_to_the_plant_kind(session, short_scenario):
    from wmr_core.plants import PLANTS

    tab, client = session(short_scenario)
    plant = tab.panel(VehiclePanel).plant
    assert tuple(plant.kind_of(o) for o in plant.kind.options) == PLANTS.kinds()
    plant.controls["model"].value = "paper"
    assert tab.wait_idle(10)
    assert tab.current.scenario.plant.model == "paper"
    assert tab.current.scenario.plant_model == "paper"


def test_the_gui_waypoint_limit_is_its_own(session):
    from app.panels.trajectory import GUI_MAX_WAYPOINTS
    from wmr_core.trajectories import MAX_WAYPOINTS

    assert GUI_MAX_WAYPOINTS < MAX_WAYPOINTS  # a GUI limit, below the model's
    tab, client = session(Scenario.model_validate({"trajectory": {"kind": "spline"}}))
    while len(tab.trajectory.waypoints) < GUI_MAX_WAYPOINTS:
        tab.trajectory.add_waypoint()
    tab.guard(tab.trajectory.add_waypoint)()
    assert f"at most {GUI_MAX_WAYPOINTS} waypoints" in client.notifications[-1][1]


# -- presets through the worker -------------------------------------------------------------
def test_a_preset_runs_once_on_the_worker_and_its_comparison_comes_from_that_run(session, short_scenario):
    """Loading a preset simulates it once, on the worker (it once ran on the GUI thread and
    again on the worker); the comparison shown is that run's."""
    from app.panels import TeachingPanel
    from wmr_core.presets import PRESETS

    timed = TimedSimulate()
    tab, client = session(short_scenario, simulate_fn=timed)
    preset = PRESETS.get("paper-example-1")
    before = len(timed.calls)
    gui_thread = threading.get_ident()
    seen: list[int] = []
    timed.run = lambda s: (seen.append(threading.get_ident()), simulate(s))[1]
    tab.load_preset("paper-example-1")
    assert tab.wait_idle(20)
    assert timed.calls[before:] == [preset.scenario]
    assert seen and gui_thread not in seen
    assert tab.current.scenario == preset.scenario
    text = tab.panel(TeachingPanel).comparison.content
    tau = tab.current.result.tau
    sim_f = float(np.median(tau[len(tau) // 10 :, 0]))
    assert preset.title in text and f"{sim_f:.4g}" in text  # the worker's run, not a second one
    assert sim_f == pytest.approx(preset.paper_torques[0], rel=0.05)  # docs/physics.md §5a


# -- the view, the plot table and its exports -----------------------------------------------
def test_the_view_is_prepared_from_the_result_and_the_session_keeps_the_lean_run(session, short_scenario):
    # app/views/run.py is pure (no viser): tests/test_code_rules.py checks what importing it loads
    tab, client = session(short_scenario)
    run = tab.current
    assert "multipliers" not in vars(run.result) and "error_norm" not in vars(run.result)  # caches dropped
    view = run.view
    assert view.track.duration == pytest.approx(float(run.result.t[-1]))
    np.testing.assert_array_equal(view.paths.actual[0, 0, :2], run.result.state[0, :2].astype(np.float32))
    assert view.notice is None and "Within friction: peak demand" in view.numbers
    # The camera framed the paths (the real ClientHandle's camera, the fake's the same attributes):
    # it looks at the middle of their box (app/scene/camera.py; the docked panels are beside the canvas).
    assert client.camera.look_at[0] == pytest.approx(view.paths.center[0], abs=1e-6)
    assert client.camera.look_at[1] == pytest.approx(view.paths.center[1], abs=1e-6)


def test_the_plotted_series_csv_reads_the_plot_table(session, short_scenario):
    import csv
    import io

    from app.views.charts import plot_series

    tab, client = session(short_scenario)
    tab.download("plots")
    name, content = client.downloads[-1]
    assert name.endswith("-plots.csv")
    rows = list(csv.reader(io.StringIO(content.decode())))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    expected = ["t [s]"] + [s.column for spec in PLOTS for s in spec.series]
    assert header == expected
    assert all("[" in c and c.endswith("]") for c in header)  # every column has its unit
    assert len(body) == len(tab.current.result.t)
    col = 1
    for spec in PLOTS:
        arrays = plot_series(tab.current.result, spec, decimate=False)
        for a in arrays[1:]:
            np.testing.assert_allclose(body[:, col], a, rtol=1e-11, atol=1e-12)
            col += 1


def test_adding_a_plot_is_one_entry_in_the_table(session, short_scenario, monkeypatch):
    """A new PlotSpec in PLOTS gets its chart, its decimated data and its export columns."""
    import app.views.charts as plots
    from app.panels import PlotsPanel

    extra = plots.PlotSpec(
        "energy",
        "Kinetic energy [J]",
        "energy [J]",
        (plots.SeriesSpec("T kinetic", "J", plots.Source("kinetic_energy"), "#1f77b4"),),
    )
    monkeypatch.setattr(plots, "PLOTS", (*plots.PLOTS, extra))  # undone after the test
    tab, client = session(short_scenario)
    panel = tab.panel(PlotsPanel)
    assert panel.handles["energy"].title == "Kinetic energy [J]"
    data = tab.current.plots
    assert len(data.energy) == 2
    result = simulate(short_scenario)
    idx = np.searchsorted(result.t, data.energy[0])
    np.testing.assert_allclose(data.energy[1], result.kinetic_energy[idx])
    tab.download("plots")
    assert "T kinetic [J]" in client.downloads[-1][1].decode().splitlines()[0]


def test_adding_a_panel_is_one_entry_in_the_list(session, short_scenario, monkeypatch):
    """A Panel subclass in PANELS is built by every session, shown each run and told the time."""
    import app.panels
    from app.panels import Panel

    class RunCounter(Panel):
        def __init__(self, ctx):
            super().__init__(ctx)
            with ctx.gui.add_folder("Counter"):
                self.text = ctx.gui.add_markdown("")
            self.times: list[float] = []

        def show(self, view):
            self.text.content = f"{len(view.result.t)} samples"

        def set_time(self, t, *, scrubbed=False):
            self.times.append(t)

    monkeypatch.setattr(app.panels, "PANELS", (*app.panels.PANELS, RunCounter))  # undone after the test
    tab, client = session(short_scenario)
    counter = tab.panel(RunCounter)
    assert counter.text.content == f"{len(tab.current.result.t)} samples"
    tab.scrub(0.5)
    assert counter.times[-1] == 0.5


def test_the_session_formats_errors_with_the_one_formatter():
    import app.tab.session
    import wmr_core.errors

    assert app.tab.session.describe_error is wmr_core.errors.describe_error


def test_the_player_runs_to_the_end_and_stops_or_loops():
    """The player's clock alone (no GUI): at speed 4x without loop it stops at the end, telling
    on_playing; with loop it wraps to 0; a non-finite scrub is refused."""
    from app.tab.player import Player

    frames: list[tuple[float, bool]] = []
    states: list[bool] = []
    loop = {"on": False}
    player = Player(
        lambda t, slow: frames.append((t, slow)),
        threading.RLock(),
        speed=lambda: 4.0,
        looping=lambda: loop["on"],
        on_playing=states.append,
        fps=200.0,
        name="wmr-play-test",
    )
    try:
        player.set_duration(0.5)
        assert player.toggle() is True
        wait_for(lambda: not player.playing, 10, "the end of the run")
        assert player.time == 0.5 and states == [True, False]
        assert frames[-1] == (0.5, True)  # the last frame also moves the slow UI
        assert all(b[0] >= a[0] for a, b in zip(frames, frames[1:]))
        loop["on"] = True
        n0 = len(frames)
        player.toggle()  # at the end: starts again from 0
        wait_for(lambda: len(frames) > n0 + 1, 10, "frames of the second pass")
        n0 = len(frames) + 0  # past the restart: a later drop is the loop's wrap
        wait_for(lambda: any(b[0] < a[0] for a, b in zip(frames[n0:], frames[n0 + 1 :])), 10, "a wrap to the start")
        assert player.playing
        with pytest.raises(ValueError, match="finite"):
            player.scrub(float("nan"))
    finally:
        player.close()
    assert not player.alive


def test_a_value_the_model_cannot_take_snaps_its_control_back(session, viser_server, short_scenario):
    """A control's converter that refuses a value (a fractional seed, say): one clear line, and the
    control shows the form's last good value again (app/panels/form.py)."""
    from wmr_core.errors import ScenarioError

    tab, client = session(short_scenario)
    handle = viser_server.gui.add_slider("snap-back test [s]", min=0.0, max=10.0, step=1.0, initial_value=1.0)
    try:

        def to_model(value: float) -> float:
            if value > 5:
                raise ScenarioError("duration", "at most 5 s in this test")
            return float(value)

        tab.form.bind(handle, "duration", to_model=to_model, guard=tab.guard)
        good = tab.form.state["duration"]
        handle.value = 7.0
        assert client.notifications and "at most 5 s" in client.notifications[-1][1]
        assert handle.value == good == tab.form.state["duration"]
    finally:
        tab.form.unbind([handle])
        handle.remove()
        tab.close()


def test_pool_runs_settled_sessions_first_and_defers_a_drag_at_most_max_defer():
    """app/server/worker.py "settled first": the slot with the earliest due time runs next (its newest
    submission, at most max_defer_s after it entered the ready list)."""
    from app.server.worker import SimPool

    now = [0.0]
    pool = SimPool(1, max_defer_s=1.0, clock=lambda: now[0])
    gate = threading.Event()
    order: list[str] = []

    def handler(job):
        if job == "gate":
            gate.wait(5)
        else:
            order.append(job)

    blocker = pool.slot(handler)
    slots = {name: pool.slot(handler) for name in "ABCDE"}
    try:
        blocker.submit("gate")
        wait_for(lambda: blocker.stats.started == 1, 5, "the blocking job to start")
        slots["A"].submit("A")  # released at 0.0
        for k in range(6):  # B is dragged from 0.0 to 0.5
            now[0] = 0.1 * k
            slots["B"].submit("B")
        now[0] = 0.2
        slots["C"].submit("C")  # released at 0.2
        for k in range(21):  # D is dragged from 0.0 to 2.0: due at 1.0, 1 s after it queued
            now[0] = 0.1 * k
            slots["D"].submit("D")
        now[0] = 1.5
        slots["E"].submit("E")  # released at 1.5: after D's 1.0
        now[0] = 2.0
        slots["B"].submit("B")  # B dragged on: due at 1.0 too (queued at 0.0), after A and C
        gate.set()
        wait_for(lambda: len(order) == 5, 5, "the five runs")
        assert order[:2] == ["A", "C"]
        assert set(order[2:4]) == {"B", "D"}  # both due at 1.0, 1 s of deferring spent
        assert order[4] == "E"
    finally:
        gate.set()
        pool.stop()
