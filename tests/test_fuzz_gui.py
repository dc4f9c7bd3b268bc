"""Property-based fuzzing of every GUI handler of a real Session (real wmr_core.simulate), plus a
client leaving mid-run and mid-download from a real LabServer.

Each example drives handles exactly as viser does for a browser message (the value is cast to
the handle's type, then the update callbacks run synchronously, so an exception escaping a
handler fails the example). Afterwards the session must be idle within a bounded time, every
notification must be one of the expected, user-facing kinds (no "Internal error", no crashed
simulation), and the run on screen must match its Run marker.

Every test gets its own server and session (function-scoped ``lab``): a run that failed in one
test must not be counted against the next (it once was, with one session per module).
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import pathlib
import textwrap
import time
from types import SimpleNamespace

import pytest
import viser
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from viser._gui_handles import GuiProgressBarHandle

from app.tab.session import Session, marker_lam, run_marker
from labharness.viser_ws import ViserClient, parse_run_marker
from tests.app_fakes import FakeClient
from tests.helpers import lab_at_baseline, wait_for, wait_for_async
from wmr_core import Scenario, simulate
from wmr_core.controllers import CONTROLLERS
from wmr_core.plants import PLANTS
from wmr_core.presets import PRESETS
from wmr_core.trajectories import TRAJECTORIES

IDLE_TIMEOUT = 30.0  # s: every case ends (a result or a message) well within this
EXPECTED_TITLES = {
    "Invalid input",
    "Invalid scenario",
    "Scenario not possible",
    "Run ended early",
    "Run drove backwards",
    "Wheel would slide",
    "Robot would tip",
    "Scenario loaded",
}

FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
)

EXTREME_FLOATS = st.sampled_from(
    [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, -5e-324, 1e-12, 1e12, -1e12]
)
ANY_FLOAT = st.one_of(EXTREME_FLOATS, st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**6), 10**6))


@pytest.fixture()
def lab(viser_server):
    """This test's own viser server and Session with the real simulate(); handles by label."""
    client = FakeClient(viser_server)
    session = Session(client, Scenario(), simulate_fn=simulate, playback_fps=120.0)
    assert session.wait_idle(60)

    def current() -> dict:
        """The controls by label now (a controller kind's controls are rebuilt when it changes)."""
        # A progress bar is kept with the inputs but has no label and takes no user input.
        handles = viser_server.gui._gui_input_handle_from_uuid.values()
        return {h.label: h for h in handles if not isinstance(h, GuiProgressBarHandle)}

    yield SimpleNamespace(
        server=viser_server, client=client, session=session, handles=current(), current=current, scenario=Scenario()
    )
    session.close()


def _inputs(handles, kind):
    return sorted(label for label, h in handles.items() if type(h).__name__ == kind and not h.disabled)


def _send(handle, value) -> bool:
    """Deliver ``value`` the way viser's GUI-message handler does; False if viser itself would
    reject it (its cast fails before any lab code runs)."""
    try:
        cast = type(handle.value)(value)
    except (TypeError, ValueError, OverflowError):
        return False
    handle.value = cast  # runs the update callbacks synchronously: an escaping exception fails
    return True


def _click(handle) -> None:
    for cb in list(handle._impl.update_cb):
        cb(viser.GuiEvent(client_id=None, client=None, target=handle))


def _check(lab, n_notes_before: int) -> None:
    s = lab.session
    t0 = time.monotonic()
    assert s.wait_idle(IDLE_TIMEOUT), "session did not settle in time"
    assert time.monotonic() - t0 < IDLE_TIMEOUT
    new = s.notifications[n_notes_before:]
    bad = [(t, b) for t, b in new if t not in EXPECTED_TITLES]
    assert not bad, bad
    assert s.worker.stats.failed == 0
    cur = s.current
    assert cur is not None
    assert s.run_text.value == run_marker(cur.n, marker_lam(cur.scenario))
    for arrays in cur.plots.all().values():
        assert all(len(a) == len(arrays[0]) for a in arrays)
    assert all(len(a) <= 4000 for a in cur.plots.all()["multipliers"])


def _restore(lab) -> None:
    s = lab.session
    with s.form.quietly():
        s.form.load(lab.scenario)
    assert s.wait_idle(IDLE_TIMEOUT), "session did not settle after the restore"


def _ops(handles):
    sliders = _inputs(handles, "GuiSliderHandle") + _inputs(handles, "GuiNumberHandle")
    dropdowns = _inputs(handles, "GuiDropdownHandle")
    checkboxes = _inputs(handles, "GuiCheckboxHandle")
    slider_op = st.tuples(st.just("value"), st.sampled_from(sliders), ANY_FLOAT)
    dropdown_op = st.tuples(
        st.just("value"),
        st.sampled_from(dropdowns),
        st.one_of(
            st.sampled_from(
                [*TRAJECTORIES.kinds(), *CONTROLLERS.kinds(), *PLANTS.kinds(), "paper", "exact", "0.25x", "4x"]
                + [p.title for p in PRESETS.presets()]
            ),
            st.text(max_size=30),
        ),
    )
    checkbox_op = st.tuples(st.just("value"), st.sampled_from(checkboxes), st.booleans())
    buttons = [
        "Add waypoint",
        "Remove last waypoint",
        "Reset vehicle to defaults",
        "Play",
        "Download run CSV",
        "Download run JSON",
        "Download plotted series (CSV)",
        "Save scenario JSON",
        "Load preset",
    ]
    button_op = st.tuples(st.just("click"), st.sampled_from(buttons), st.none())
    return st.lists(st.one_of(slider_op, slider_op, dropdown_op, checkbox_op, button_op), min_size=1, max_size=8)


def test_fuzz_controls(lab):
    """Random sequences over every slider, number, dropdown, checkbox and button."""

    @FUZZ
    @given(seq=_ops(lab.handles))
    def run(seq):
        lab.session.notifications.clear()
        n0 = 0
        try:
            for what, label, value in seq:
                h = lab.current().get(label)
                if h is None:  # a control of another controller kind than the current one
                    continue
                if what == "click":
                    _click(h)
                else:
                    _send(h, value)
            _check(lab, n0)
        finally:
            if lab.session.playing:
                lab.session.toggle_play()
            _restore(lab)

    run()


def test_fuzz_waypoints(lab):
    """Gizmo drags to any position (NaN, huge, duplicates of other waypoints), adds, removes."""
    s = lab.session
    waypoint_op = st.one_of(
        st.tuples(st.just("move"), st.integers(-3, 30), st.tuples(ANY_FLOAT, ANY_FLOAT)),
        st.tuples(st.just("dup"), st.integers(0, 30), st.integers(0, 30)),
        st.tuples(st.just("add"), st.integers(1, 30), st.none()),
        st.tuples(st.just("remove"), st.integers(1, 30), st.none()),
    )

    @FUZZ
    @given(seq=st.lists(waypoint_op, min_size=1, max_size=6))
    def run(seq):
        _send(lab.handles["Trajectory"], "spline")
        assert s.wait_idle(IDLE_TIMEOUT)
        s.notifications.clear()
        n0 = 0
        try:
            for op, a, b in seq:
                n = len(s.trajectory.waypoints)
                if op == "move":
                    x, y = (float(v) for v in b)
                    s._waypoint_moved(a, x, y)  # what the gizmo's drag callback calls
                elif op == "dup" and n:
                    x, y = s.trajectory.waypoints[b % n]
                    s._waypoint_moved(a % n, x, y)
                elif op == "add":
                    for _ in range(a):
                        _click(lab.handles["Add waypoint"])
                elif op == "remove":
                    for _ in range(a):
                        _click(lab.handles["Remove last waypoint"])
            _check(lab, n0)
            assert len(s.scene.waypoint_handles) == len(s.trajectory.waypoints)
        finally:
            _restore(lab)

    run()


def _json_values():
    return st.recursive(
        st.one_of(
            st.none(),
            st.booleans(),
            ANY_FLOAT.filter(lambda v: not isinstance(v, float) or math.isfinite(v)),
            st.text(max_size=10),
        ),
        lambda children: st.one_of(
            st.lists(children, max_size=4), st.dictionaries(st.text(max_size=8), children, max_size=4)
        ),
        max_leaves=12,
    )


def _scenario_like():
    """Dicts shaped like a scenario with wrong, extreme or missing parts."""
    waypoints = st.one_of(
        st.just([]),
        st.lists(st.tuples(ANY_FLOAT, ANY_FLOAT).map(list), max_size=6),
        st.integers(1, 50).map(lambda k: [[1.0, 2.0]] * k),  # duplicated
        st.integers(201, 5000).map(lambda k: [[float(i), float(i % 7)] for i in range(k)]),  # enormous
    )
    traj = st.one_of(
        st.fixed_dictionaries({"kind": st.just("spline"), "waypoints": waypoints}),
        st.fixed_dictionaries({"kind": st.just("circle"), "radius": ANY_FLOAT, "omega": ANY_FLOAT}),
        st.fixed_dictionaries({"kind": st.sampled_from(["line", "helix", ""]), "v0": ANY_FLOAT}),
    )
    return st.fixed_dictionaries(
        {"trajectory": traj},
        optional={
            "duration": ANY_FLOAT,
            "controller": st.fixed_dictionaries({"lam": ANY_FLOAT}),
            "payload": ANY_FLOAT,
            "junk": _json_values(),
        },
    )


def _encode(obj) -> bytes:
    return json.dumps(obj, allow_nan=True).encode()


UPLOADS = st.one_of(
    st.binary(max_size=300),
    st.text(max_size=200).map(str.encode),
    _json_values().map(_encode),
    _scenario_like().map(_encode),
    st.sampled_from(["deep", "oversized", "huge-waypoints"]),  # built in the test (short repr)
)

BIG = {
    "deep": lambda: b"[" * 5000 + b"]" * 5000,  # nested too deeply
    "oversized": lambda: b" " * 1_000_001,  # over the 1 MB limit
    "huge-waypoints": lambda: (
        b'{"trajectory": {"kind": "spline", "waypoints": ' + _encode([[i, i] for i in range(60000)]) + b"}}"
    ),
}


def test_fuzz_uploads(lab):
    """Malformed, oversized and adversarial scenario files through the real upload callback."""
    s = lab.session
    upload = lab.handles["Load scenario JSON"]

    @FUZZ
    @given(content=UPLOADS, name=st.text(max_size=20))
    def run(content, name):
        if isinstance(content, str):
            content = BIG[content]()
        s.notifications.clear()
        n0 = 0
        before = s.form.scenario_or_none()
        try:
            upload._impl.value = viser.UploadedFile(name=name, content=content)
            _click(upload)
            _check(lab, n0)
            titles = [t for t, _ in s.notifications[n0:]]
            assert titles, "an upload must end with a message"
            if "Scenario loaded" not in titles:
                assert s.form.scenario_or_none() == before  # nothing changed
                assert any("Nothing changed." in b for _, b in s.notifications[n0:])
        finally:
            _restore(lab)

    run()


def test_fuzz_scrub(lab):
    s = lab.session

    @FUZZ
    @given(t=ANY_FLOAT)
    def run(t):
        s.notifications.clear()
        n0 = 0
        s.guard(s.scrub)(float(t))
        assert math.isfinite(s.play_time) and s.play_time >= 0.0
        _check(lab, n0)

    run()


# -- clients leaving mid-run and mid-download (real LabServer, real websocket clients) ----
def _slow_simulate(scenario):
    time.sleep(0.25)  # a run long enough to leave in the middle of it
    return simulate(scenario)


@pytest.mark.parametrize("how", ["close", "abort"])
def test_client_leaving_mid_run_and_mid_download_leaves_nothing(make_lab, how):
    real_lab = make_lab(simulate_fn=_slow_simulate)
    url = f"ws://127.0.0.1:{real_lab.port}"

    def runs_started() -> int:
        return sum(s.worker.stats.started for s in list(real_lab.sessions.values()))

    async def until(pred, what: str, timeout: float = 30.0) -> None:
        await wait_for_async(pred, timeout, what, interval=0.005)

    async def scenario():
        other = ViserClient(url, name="other")
        await other.connect()
        await other.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=30)
        for step in ("run", "download"):
            c = ViserClient(url, name=f"leaver-{step}")
            await c.connect()
            await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=30)
            if step == "run":
                started = runs_started()
                await c.set_value("λ [1/s]", 3.3)  # a 0.25 s run starts ...
                await until(lambda started=started: runs_started() > started, "the run to start")
            else:
                await c.set_value("Duration [s]", 60.0)
                await c.wait_for_value("Run", lambda v: (parse_run_marker(v) or (0,))[0] >= 2, timeout=30)
                await c.click("Download run JSON")  # a large download starts ...
                await asyncio.sleep(0.01)  # an offset into the download, not a wait for a state
            await (c.abort() if how == "abort" else c.close())  # ... and the client leaves
        # The other client is undisturbed: its next change is answered.
        await other.set_value("λ [1/s]", 4.4)
        await other.wait_for_value(
            "Run", lambda v: (parse_run_marker(v) or (0, 0))[1] == pytest.approx(4.4), timeout=30
        )
        assert real_lab.stats()["sessions"] == 1
        await other.close()

    asyncio.run(scenario())
    # A deadline, not a wait: the 60 s run's download the leaver abandoned may still be encoding on a
    # loaded machine; the lab is back at its baseline once it ends and the trimmer has collected the
    # session that download held (app/server/trimmer.py: it collects again while one lingers).
    last: dict = {}

    def back() -> bool:
        last.clear()
        last.update(real_lab.stats())
        return lab_at_baseline(last)

    assert wait_for(back, 60, "the lab back at its baseline", fail=False), f"not at its baseline after 60 s: {last}"
    assert last["sessions_closed"] == 3 and last["pool_threads_alive"] == last["pool_size"]


# -- test isolation -----------------------------------------------------------------------
LEAK_PROBE = textwrap.dedent(
    """
    import viser
    from tests.test_fuzz_gui import _check, _click, lab  # the real fixture, with its real scope

    def test_1_a_run_fails(lab, monkeypatch):
        def overflow(scenario):
            raise OverflowError("injected")  # as a huge omega once did, before the core checked it

        monkeypatch.setattr(lab.session, "_simulate", overflow)  # undone after this test
        upload = lab.handles["Load scenario JSON"]
        upload._impl.value = viser.UploadedFile(name="x.json", content=b'{"controller": {"lam": 3.0}}')
        _click(upload)
        assert lab.session.wait_idle(30)
        assert lab.session.worker.stats.failed == 1

    def test_2_starts_clean(lab):
        _check(lab, 0)
    """
)


def test_a_failed_run_does_not_leak_into_the_next_test(pytester, monkeypatch):
    """Two tests in a row on the real ``lab`` fixture: the second sees none of the first's
    failed run (with a module-scoped session it saw ``worker.stats.failed == 1``)."""
    root = str(pathlib.Path(__file__).resolve().parents[1])
    monkeypatch.setenv("PYTHONPATH", root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    pytester.makepyfile(test_leak_probe=LEAK_PROBE)
    result = pytester.runpytest_subprocess(
        "-p", "tests.conftest", "-p", "no:cacheprovider", "-q", "-p", "no:random_order"
    )
    result.assert_outcomes(passed=2)
