"""app/server/run_process.py: the run worker prepares exactly what the server would, refuses what the
server refuses, declines what it cannot know, survives its own death, and leaves no process.

One real worker process (spawned, kernels loaded) serves the module; the server test starts its
own through ``LabServer(run_process=True)`` and drives it with a real websocket client.
"""

from __future__ import annotations

import asyncio
import dataclasses
import os
import signal
from typing import Any, Literal

import numpy as np
import psutil
import pytest

from app import exports
from app.server.run_process import RunProcess, portable
from app.server.thread_cpu import ROLES
from app.tab.share import fingerprint
from app.views.charts import PLOTS
from app.views.geometry import DEFAULT_WINDOW, chart_pixels_for
from app.views.run import LazyRun, prepare_run
from labharness.viser_ws import ViserClient, parse_run_marker
from tests.helpers import wait_for
from wmr_core import TRAJECTORIES, Scenario, SimulationResult, TrajectoryBase, simulate

PIXELS = {spec.key: chart_pixels_for(DEFAULT_WINDOW[0], DEFAULT_WINDOW[1], spec.key) for spec in PLOTS}


@pytest.fixture(scope="module")
def worker():
    rp = RunProcess()
    try:
        assert rp.wait_ready(180), "the run worker did not load its kernels"
        yield rp
    finally:
        rp.stop()


def _same_arrays(a: Any, b: Any) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_the_worker_prepares_what_the_server_would(worker):
    scenario = Scenario(duration=6.0)
    done = worker.prepare(scenario, None, PIXELS)
    assert done is not None and worker.stats.prepared >= 1
    report, view = done
    want_report, want = prepare_run(simulate(scenario), None, PIXELS.__getitem__)
    assert report.numbers == want_report.numbers and view.numbers == want.numbers
    assert set(view.plots.series) == set(want.plots.series)
    for key, arrays in want.plots.series.items():
        _same_arrays(view.plots.series[key], arrays)
    np.testing.assert_array_equal(view.paths.actual, want.paths.actual)
    np.testing.assert_array_equal(view.paths.desired, want.paths.desired)
    np.testing.assert_array_equal(view.track.q, want.track.q)
    # What the publish reads instead of the run: the arrows' samples (with their contact forces,
    # derived in the worker), which wheels slide, the scenario, the share fingerprint.
    np.testing.assert_array_equal(view.arrows.idx, want.arrows.idx)
    np.testing.assert_array_equal(view.arrows.tau, want.arrows.tau)
    assert want.arrows.forces is None and view.arrows.forces is not None
    np.testing.assert_array_equal(view.arrows.forces, want.result.subsample(want.arrows.idx).multipliers)
    assert view.slid == want.slid and view.scenario == scenario
    assert view.fingerprint == fingerprint(want.result, want.error_ends)
    # The run did not cross: it is simulated again here when asked, once, the same arrays.
    assert view.kept is None and want.kept is want.result
    _same_runs(view.result, want.result)
    assert view.kept is view.result
    hops = worker.stats.per_run_ms()
    assert set(hops) == {"out", "work", "back"} and all(v >= 0.0 for v in hops.values())
    assert hops["work"] > 0.0


def _same_runs(a: SimulationResult, b: SimulationResult) -> None:
    """Every recorded array of ``a`` bit-identical to ``b``'s, and the same scenario and status."""
    assert a.scenario == b.scenario and a.status == b.status and a.reason == b.reason
    arrays = [f.name for f in dataclasses.fields(SimulationResult) if isinstance(getattr(b, f.name), np.ndarray)]
    assert {"t", "state", "tau"} <= set(arrays)
    for name in arrays:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_lazy_run_crosses_as_its_scenario_and_simulates_once_for_all_threads(monkeypatch):
    import pickle
    import threading

    import wmr_core

    scenario = Scenario(duration=2.0)
    lazy = pickle.loads(pickle.dumps(LazyRun(scenario, 0.25), protocol=5))
    assert isinstance(lazy, LazyRun) and lazy.scenario == scenario and lazy.peek() is None
    assert lazy.wall_time == 0.25
    calls: list[Scenario] = []
    real = wmr_core.simulate

    def counted(s: Scenario) -> SimulationResult:
        calls.append(s)
        return real(s)

    monkeypatch.setattr(wmr_core, "simulate", counted)
    got: list[SimulationResult] = []
    threads = [threading.Thread(target=lambda: got.append(lazy.get())) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(60)
    assert len(calls) == 1 and len(got) == 4 and all(r is got[0] for r in got) and lazy.peek() is got[0]
    _same_runs(got[0], real(scenario))
    assert got[0].wall_time == 0.25


def test_the_worker_is_used_only_under_load(worker):
    """A lone run (load 1: its own) is left to the server; with another running or waiting, the
    worker takes it."""
    load = [1]
    worker.load = lambda: load[0]
    try:
        in_server, prepared = worker.stats.in_server, worker.stats.prepared
        assert worker.prepare(Scenario(duration=2.0), None, PIXELS) is None
        assert worker.stats.in_server == in_server + 1 and worker.stats.prepared == prepared
        load[0] = 3
        assert worker.prepare(Scenario(duration=2.0), None, PIXELS) is not None
        assert worker.stats.in_server == in_server + 1 and worker.stats.prepared == prepared + 1
    finally:
        worker.load = None


def test_a_refused_scenario_comes_back_as_a_value_error_with_the_reason(worker):
    circle_too_tight = Scenario.model_validate({"trajectory": {"kind": "circle", "radius": 0.2}})
    with pytest.raises(ValueError, match="l_r"):
        worker.prepare(circle_too_tight, None, PIXELS)


class _SpiralTrajectory(TrajectoryBase):
    """A kind registered here only: the worker's interpreter never heard of it."""

    kind: Literal["spiral-test"] = "spiral-test"

    def evaluate(self, t: Any) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        r = 2.0 + 0.1 * t
        xs = (r * np.sin(0.3 * t), np.gradient(r * np.sin(0.3 * t)), np.zeros_like(t), np.zeros_like(t))
        ys = (r * (1 - np.cos(0.3 * t)), np.zeros_like(t), np.zeros_like(t), np.zeros_like(t))
        return np.stack([np.stack([x, y], axis=-1) for x, y in zip(xs, ys, strict=True)])


def test_a_kind_registered_at_run_time_is_left_to_the_server(worker):
    with TRAJECTORIES.registered(_SpiralTrajectory):
        scenario = Scenario.model_validate({"trajectory": {"kind": "spiral-test"}, "duration": 2.0})
        assert not portable(scenario) and portable(Scenario())
        declined = worker.stats.declined
        assert worker.prepare(scenario, None, PIXELS) is None
        assert worker.stats.declined == declined + 1


def test_a_worker_that_dies_is_replaced_and_no_run_is_lost():
    rp = RunProcess()
    try:
        assert rp.wait_ready(180)
        first = rp.pid
        assert first is not None
        os.kill(first, signal.SIGKILL)
        wait_for(lambda: not psutil.pid_exists(first) or psutil.Process(first).status() == psutil.STATUS_ZOMBIE, 10)
        # The run that meets the dead worker is left to the server (None), and a new worker starts.
        assert rp.prepare(Scenario(duration=2.0), None, PIXELS) is None
        assert rp.stats.restarts == 1
        assert rp.wait_ready(180) and rp.pid not in (None, first)
        assert rp.prepare(Scenario(duration=2.0), None, PIXELS) is not None
    finally:
        rp.stop()
    assert rp.pid is None


def test_a_lab_with_a_run_worker_serves_its_runs_from_it_and_stops_it(make_lab, monkeypatch):
    """A lone tab's runs are prepared in the server (the worker pays only under load); under load
    (the lab's ``load`` seen as two runs) they come from the worker, and publishing them simulates
    nothing in the server: their run is simulated again only when an export, a pin or a share link
    asks, once, and gives the same files as the run made in the server."""
    import wmr_core

    lab = make_lab(run_process=True)
    rp = lab.run_process
    assert rp is not None and rp.wait_ready(180)
    pid = rp.pid
    assert lab._run_load() == 0  # nothing running, nothing waiting

    simulated: list[Scenario] = []
    sessions: list[Any] = []

    def count_simulations_in_the_server() -> None:
        """From here on, every simulate in this (the server's) process is counted: the session's
        own and the one the views' LazyRun looks up."""
        [session] = lab.sessions.values()
        sessions.append(session)
        for owner, name in ((session, "_simulate"), (wmr_core, "simulate")):
            real = getattr(owner, name)

            def counted(s: Scenario, real: Any = real) -> SimulationResult:
                simulated.append(s)
                return real(s)

            monkeypatch.setattr(owner, name, counted)

    def check_the_worker_run_on_screen() -> None:
        """While the tab is open: the run on screen came from the worker without simulating here,
        and its exports, pins and share fingerprint are those of the run made in the server."""
        [session] = sessions
        run = session.current
        assert run is not None and abs(run.scenario.controller.lam - 3.9) < 1e-9
        assert simulated == [] and run.view.kept is None  # published, and nothing simulated here
        # The same run made in the server (this module's simulate is not counted), with the
        # worker's wall time, which the run simulated again reports as its own.
        want = dataclasses.replace(simulate(run.scenario), wall_time=run.view.run.wall_time)
        assert want.wall_time > 0.0
        session.pin_run()
        pins = exports.export_pins(session.pinned())
        for what in ("csv", "json", "plots"):
            got = exports.export_run(what, run.result, run.n, tab=session.id, pins=pins)
            assert got.data == exports.export_run(what, want, run.n, tab=session.id).data, what
        _same_runs(pins[0].result, want)
        assert fingerprint(run.result) == run.view.fingerprint == fingerprint(want)
        assert simulated == [run.scenario]  # once, for all of them

    async def main() -> None:
        async with ViserClient(f"ws://127.0.0.1:{lab.port}") as c:
            slider = await c.wait_for_gui("λ [1/s]", timeout=30)
            await c.wait_for_gui("Run", timeout=30)
            for lam in (2.7, 3.3, 3.6, 3.9):
                if lam == 3.6:
                    rp.load = lambda: 2  # as if another tab's run were running
                    count_simulations_in_the_server()
                await c.set_value(slider.uuid, lam)
                await c.wait_until(
                    lambda lam=lam: (m := parse_run_marker(c.value("Run"))) is not None and abs(m[1] - lam) < 1e-9,
                    timeout=30,
                    what=f"the run of λ={lam}",
                )
            check_the_worker_run_on_screen()

    asyncio.run(main())
    assert rp.stats.in_server >= 2 and lab.stats()["runs_idle_in_server"] >= 2
    assert rp.stats.prepared >= 2 and lab.stats()["runs_in_worker"] >= 2
    # the server's CPU by thread role (app/server/thread_cpu.py): the loop took the changes in, the
    # pool prepared and published the runs, the process pool's threads carried the worker's
    roles = lab.stats()["thread_cpu_s"]
    assert set(roles) == set(ROLES)
    assert roles["event_loop"] > 0 and roles["pool"] > 0 and roles["worker_io"] > 0, roles
    lab.stop()
    assert pid is not None
    wait_for(lambda: not psutil.pid_exists(pid), 10, "the worker to end with the server")


def test_a_killed_server_leaves_no_worker(tmp_path):
    """``wmr-lab`` killed outright (no cleanup): its run worker ends with it."""
    import json
    import subprocess
    import sys

    stats = tmp_path / "stats.json"
    lab = subprocess.Popen(
        [sys.executable, "-m", "app.server.cli", "--port", "0", "--run-process", "--stats-file", str(stats)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:

        def worker_pid() -> int | None:
            try:
                return json.loads(stats.read_text()).get("run_worker_pid")
            except (OSError, ValueError):
                return None

        pid = wait_for(worker_pid, 120, "the lab's run worker")
        assert psutil.Process(pid).ppid() == lab.pid
    finally:
        lab.kill()
        lab.wait(30)
    wait_for(
        lambda: not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE,
        10,
        "the worker to end",
    )


def test_two_workers_take_two_runs_at_once_and_a_stop_frees_a_waiting_run():
    """With two processes, two threads' runs are prepared side by side, one in each; the CPU the
    server's threads spend carrying them is counted. A stop while runs are being prepared, or wait
    in a worker's socket behind another, returns each to the server (None) at once."""
    import threading
    import time

    rp = RunProcess(workers=2)
    try:
        assert rp.wait_ready(180)
        pids = {p.pid for p in rp._current.processes}  # type: ignore[union-attr]
        assert len(pids) == 2
        scenarios = [Scenario(duration=4.0 + i) for i in range(2)]
        got: dict[int, Any] = {}
        threads = [
            threading.Thread(target=lambda i=i: got.update({i: rp.prepare(scenarios[i], None, PIXELS)}))
            for i in range(2)
        ]
        for th in threads:
            th.start()
        for th in threads:
            th.join(120)
        assert sorted(got) == [0, 1] and all(v is not None for v in got.values())
        for i in range(2):
            assert got[i][1].scenario == scenarios[i]
            np.testing.assert_array_equal(got[i][1].track.q, prepare_run(simulate(scenarios[i]))[1].track.q)
        assert rp.stats.prepared == 2 and rp.stats.io_cpu_s > 0.0
        # Three long runs for two workers: one waits behind another. The stop frees all three.
        long = [Scenario(duration=598.0 + i) for i in range(3)]
        late: dict[int, Any] = {}
        threads = [
            threading.Thread(target=lambda i=i: late.update({i: rp.prepare(long[i], None, PIXELS)})) for i in range(3)
        ]
        for th in threads:
            th.start()
        wait_for(lambda: rp._current.held == 3, 30, "the three runs in the workers")  # type: ignore[union-attr]
        stopped = time.monotonic()
        rp.stop()
        for th in threads:
            th.join(30)
        assert not any(th.is_alive() for th in threads)
        assert time.monotonic() - stopped < 10.0
        assert late == {0: None, 1: None, 2: None} and rp.stats.restarts == 0
        for pid in pids:
            wait_for(
                lambda pid=pid: not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE, 10
            )
    finally:
        rp.stop()


def test_an_exception_that_cannot_cross_crosses_as_its_words():
    from app.server.run_process import _crossing

    class Local(Exception):  # defined in a function: pickle cannot find it by name
        pass

    plain = ValueError("l_r too long")
    assert _crossing(plain) is plain
    crossed = _crossing(Local("no pickle"))
    assert type(crossed) is RuntimeError and str(crossed) == "Local: no pickle"


def test_an_answer_that_cannot_be_read_ends_the_workers_and_the_next_start_serves(monkeypatch):
    """A failure to read an answer (here its unpickling) leaves the socket out of step: the run goes
    to the server, the workers are replaced, and the new ones serve the next run."""
    import multiprocessing.connection as mpc

    rp = RunProcess()
    try:
        assert rp.wait_ready(180)
        first = rp.pid
        real = mpc._ForkingPickler.loads  # type: ignore[attr-defined]
        failed: list[int] = []

        def loads_once(data: Any, *a: Any, **k: Any) -> Any:
            if not failed:
                failed.append(1)
                raise ValueError("not an answer")
            return real(data, *a, **k)

        monkeypatch.setattr(mpc._ForkingPickler, "loads", loads_once)  # type: ignore[attr-defined]
        assert rp.prepare(Scenario(duration=2.0), None, PIXELS) is None
        assert failed == [1] and rp.stats.restarts == 1 and rp.stats.declined == 1
        assert rp.wait_ready(180) and rp.pid not in (None, first)
        done = rp.prepare(Scenario(duration=2.0), None, PIXELS)
        assert done is not None and done[1].scenario == Scenario(duration=2.0)
        wait_for(lambda: not psutil.pid_exists(first) or psutil.Process(first).status() == psutil.STATUS_ZOMBIE, 10)
    finally:
        rp.stop()
