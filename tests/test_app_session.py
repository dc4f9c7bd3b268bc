"""Unit tests of the app without a browser: latest-wins worker, sessions, panels, cleanup."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from app.plots import FORCE_SIGNS, POINT_BUDGET, decimate_indices, plot_data_from_result
from app.session import Session, run_marker
from app.worker import LatestWinsWorker
from tests.app_fakes import FakeClient, FakeResult, FakeSimulate
from tests.helpers import wait_for
from wmr_core import Scenario


@pytest.fixture()
def server(viser_server):
    """This test's own viser server (the fake client shares its server-wide GUI and scene)."""
    return viser_server


def make_session(server, **kw):
    fake = kw.pop("fake", None) or FakeSimulate()
    client = FakeClient(server)
    session = Session(client, Scenario(), simulate_fn=fake, **kw)
    assert session.wait_idle(10)
    return session, client, fake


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


def test_plot_data_within_budget():
    from wmr_core import Scenario

    res = FakeResult(Scenario(), n=20001)
    pd = plot_data_from_result(res)
    for arrays in pd.all().values():
        assert len(arrays[0]) <= POINT_BUDGET + 2
        assert all(len(a) == len(arrays[0]) for a in arrays)


# -- sessions ---------------------------------------------------------------------------
def test_session_first_run_and_marker(server):
    session, client, fake = make_session(server)
    try:
        assert session.current is not None
        assert session.run_text.value == run_marker(session.current.n, 2.0) == "#1 λ=2"
        assert len(fake.calls) == 1
    finally:
        session.close()


def test_slider_burst_coalesces_and_newest_wins(server):
    fake = FakeSimulate(delay=0.05)
    session, client, _ = make_session(server, fake=fake)
    try:
        values = [round(2.0 + 0.1 * i, 1) for i in range(1, 21)]
        for v in values:  # 20 quick moves of λ, as the browser would send while dragging
            session.controller.lam.value = v
        assert session.wait_idle(10)
        assert session.current.scenario.controller.lam == pytest.approx(values[-1])
        assert session.run_text.value == run_marker(session.current.n, values[-1])
        assert len(fake.calls) < len(values)  # stale requests were not computed
        assert session.stale_dropped >= len(values) - len(fake.calls)
    finally:
        session.close()


def test_impossible_scenario_notifies_and_keeps_last_run(server):
    from wmr_core.trajectories import ReferenceInvalid

    def fail(s):
        if s.trajectory.kind == "circle" and s.trajectory.radius <= s.vehicle.l_r:
            return ReferenceInvalid(f"circle radius R = {s.trajectory.radius} must exceed l_r = {s.vehicle.l_r}")
        return None

    session, client, fake = make_session(server, fake=FakeSimulate(fail_if=fail))
    try:
        session.trajectory.kind.value = "circle"
        assert session.wait_idle(5)
        good = session.current
        assert good.scenario.trajectory.kind == "circle"
        session.trajectory.radius.value = 0.2
        assert session.wait_idle(5)
        assert session.current is good  # the last good run stays
        assert session.run_text.value == run_marker(good.n, good.scenario.controller.lam)
        assert any("l_r" in body for _, body in client.notifications)
    finally:
        session.close()


def test_invalid_value_is_reported_not_submitted(server):
    session, client, fake = make_session(server)
    try:
        before = len(fake.calls)
        session.form.set(("controller", "lam"), float("nan"))
        assert session.wait_idle(5)
        assert len(fake.calls) == before
        assert client.notifications and client.notifications[-1][0] == "Invalid scenario"
        assert session.invalid_inputs == 1
    finally:
        session.close()


def test_callback_exception_is_not_lost(server):
    session, client, _ = make_session(server)
    try:
        wrapped = session.guard(lambda: 1 / 0)
        wrapped()
        assert client.notifications[-1][0] == "Internal error"
        assert "ZeroDivisionError" in client.notifications[-1][1]
    finally:
        session.close()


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
def test_bad_upload_changes_nothing(server, content, expected):
    session, client, fake = make_session(server)
    try:
        before, calls = session.current, len(fake.calls)
        session.guard(session.upload)("bad.json", content)
        assert session.wait_idle(5)
        assert session.current is before and len(fake.calls) == calls
        assert expected in client.notifications[-1][1]
    finally:
        session.close()


def test_waypoint_drag_and_add_remove_rerun(server):
    session, client, fake = make_session(server)
    try:
        session.trajectory.kind.value = "spline"
        assert session.wait_idle(5)
        n_wp = len(session.trajectory.waypoints)
        assert len(session.scene.waypoint_handles) == n_wp
        session.trajectory.move_waypoint(2, 8.0, -2.0)
        assert session.wait_idle(5)
        assert tuple(session.current.scenario.trajectory.waypoints[2]) == (8.0, -2.0)
        session.trajectory.add_waypoint()
        assert session.wait_idle(5)
        assert len(session.current.scenario.trajectory.waypoints) == n_wp + 1
        assert len(session.scene.waypoint_handles) == n_wp + 1
        session.trajectory.remove_waypoint()
        assert session.wait_idle(5)
        assert len(session.current.scenario.trajectory.waypoints) == n_wp
        session.trajectory.kind.value = "line"
        assert session.wait_idle(5)
        assert session.scene.waypoint_handles == []
    finally:
        session.close()


def test_vehicle_reset_and_payload(server):
    session, client, fake = make_session(server)
    try:
        session.vehicle.sliders["l_f"].value = 0.6
        session.vehicle.payload.value = 10.0
        assert session.wait_idle(5)
        assert session.current.scenario.vehicle.l_f == pytest.approx(0.6)
        assert session.current.scenario.payload == pytest.approx(10.0)
        session.vehicle.reset_to_defaults()
        assert session.wait_idle(5)
        assert session.current.scenario.vehicle.l_f == pytest.approx(0.4)
        assert session.current.scenario.payload == 0.0
        assert session.vehicle.sliders["l_f"].value == pytest.approx(0.4)
    finally:
        session.close()


def test_playback_streams_and_scrub(server):
    session, client, fake = make_session(server, playback_fps=200.0)
    try:
        session.toggle_play()
        wait_for(lambda: session.play_time > 0.2, 10, "playback past 0.2 s")
        session.toggle_play()
        assert not session.playing
        session.scrub(3.0)
        assert session.play_time == 3.0
        pos = session.scene.pose_nodes["/tricycle"].position
        i = int(np.searchsorted(session.current.result.t, 3.0))
        assert pos[0] == pytest.approx(session.current.result.q[i, 0])
    finally:
        session.close()


def test_close_stops_threads_and_removes_nodes(server):
    session, client, fake = make_session(server)
    assert session.node_count() > 5
    session.close()
    wait_for(lambda: not session.threads_alive, 10, "the session's threads to end")  # joined with a timeout
    assert session.node_count() == 0
    # A late request after close is ignored, nothing raises.
    session.form.set(("controller", "lam"), 3.0)
    assert len(fake.calls) == 1


def test_client_leaving_while_its_session_is_built_leaves_nothing(make_lab):
    lab = make_lab(simulate_fn=FakeSimulate())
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
    from app.worker import SimPool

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
