"""Presenter mode with real websocket clients (labharness/viser_ws.py) against a real LabServer.

A lecturer's tab gives the passcode and becomes the presenter; students' tabs switch on
"Follow presenter" and see, read-only, the presenter's scene (drawn once into the broadcast scene
under /presenter: the nodes' data on the wire are checked against the presenter's run), its charts
(at most twice a second) and the ``Presenter run`` field, while their own ``Run`` keeps meaning
their own run. A follower's GUI messages never change the presenter's scenario; a wrong code
changes nothing; a tab that connects later sees the current state.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np
import pytest

from app.panels.numbers import NumbersPanel
from app.panels.plots import PlotsPanel
from app.panels.presenter import COPY_LABEL, FOLLOW_LABEL, PRESENT_LABEL, RUN_LABEL, STOP_LABEL
from app.server.lab import LabServer
from app.tab.presenter import ENV_CODE, ROOT, PresenterHub, presenter_code_from, wrong_code_delay
from labharness.viser_ws import ViserClient, parse_run_marker
from tests.helpers import lab_at_baseline, wait_for, wait_for_async

CODE = "lecture-42"
LAM = "λ [1/s]"
LOG_ERROR = "log error axis"
TIMEOUT = 60.0  # the machine is shared: generous deadlines, never fixed sleeps


class SceneModel:
    """What a browser would hold of the scene: per (owner, name) the latest props and updates."""

    def __init__(self, client: ViserClient) -> None:
        self.nodes: dict[tuple[str, str], dict[str, Any]] = {}
        self.updates: dict[tuple[str, str], int] = {}
        client.add_frame_listener(self._on_frame)

    def _on_frame(self, _info: Any, messages: list[dict]) -> None:
        for m in messages:
            typ = m.get("type", "")
            name = m.get("name")
            if not isinstance(name, str):
                continue
            key = (str(m.get("owner", "")), name)
            if typ == "RemoveSceneNodeMessage":
                self.nodes.pop(key, None)
            elif typ == "SceneNodeUpdateMessage":
                self.nodes.setdefault(key, {}).update(m.get("updates") or {})
            elif typ == "SetPositionMessage":
                self.nodes.setdefault(key, {})["position"] = m["position"]
                self.updates[key] = self.updates.get(key, 0) + 1
            elif typ == "SetOrientationMessage":
                self.nodes.setdefault(key, {})["wxyz"] = m["wxyz"]
            elif typ == "SetSceneNodeVisibilityMessage":
                self.nodes.setdefault(key, {})["visible"] = m["visible"]
            elif "props" in m:  # a node added (or replaced)
                node = dict(m.get("props") or {})
                node["_type"] = typ
                self.nodes[key] = node

    def get(self, name: str, owner: str = "") -> dict[str, Any] | None:
        return self.nodes.get((owner, name))


def run(coro: Coroutine[Any, Any, Any], timeout: float = 240.0) -> Any:
    return asyncio.run(asyncio.wait_for(coro, timeout))


def url(lab: LabServer) -> str:
    return f"ws://127.0.0.1:{lab.port}"


def marker(c: ViserClient, label: str = "Run") -> tuple[int, float] | None:
    try:
        return parse_run_marker(c.value(label))
    except KeyError:
        return None


async def until(pred: Callable[[], Any], what: str, timeout: float = TIMEOUT) -> Any:
    return await wait_for_async(pred, timeout, what)


async def connect(lab: LabServer, name: str) -> tuple[ViserClient, SceneModel]:
    c = ViserClient(url(lab), name=name, resolve_arrays=True)
    scene = SceneModel(c)  # before connecting: the replay is part of what it sees
    await c.connect()
    await until(lambda: marker(c) is not None, f"{name}'s first run")
    return c, scene


def session_of(lab: LabServer, c: ViserClient) -> Any:
    """The server's session of websocket client ``c`` (matched by the per-client GUI it got); the
    server lists a session once it is built, which can be just after its first run reached ``c``."""

    def found() -> Any:
        return next((s for s in list(lab.sessions.values()) if s.run_text._impl.uuid in c.gui), None)

    return wait_for(found, TIMEOUT, f"{c.name}'s session")


def scenario_lam(session: Any) -> float:
    return float(session.form.scenario().controller.lam)


async def become_presenter(lab: LabServer, c: ViserClient, code: str = CODE) -> None:
    await c.set_value("Passcode", code)  # handled before the click: one socket, in order
    await c.click(PRESENT_LABEL)


def same_points(a: Any, b: np.ndarray) -> bool:
    """Arrays arrive flat (their shape is the message's business): compare the values (a gap, NaN, equals a gap)."""
    return a is not None and np.asarray(a).size == b.size and np.allclose(np.ravel(a), np.ravel(b), equal_nan=True)


@pytest.fixture()
def lab(make_lab: Callable[..., LabServer], short_scenario: Any) -> LabServer:
    return make_lab(scenario=short_scenario, presenter_code=CODE)


def test_followers_see_the_presenters_run_and_cannot_change_it(lab: LabServer) -> None:
    async def main() -> None:
        p, _p_scene = await connect(lab, "presenter")
        f, f_scene = await connect(lab, "follower")
        try:
            ps, fs = session_of(lab, p), session_of(lab, f)

            # A wrong code: one clear line, nothing changes.
            await become_presenter(lab, p, "not-the-code")
            await until(lambda: any("wrong passcode" in str(n) for n in p.notifications), "the refusal")
            assert lab.presenter.presenter is None
            assert f.value("Passcode") == "" and p.value("Passcode") == ""  # never left on screen

            await become_presenter(lab, p)
            await until(lambda: lab.presenter.presenter is ps, "the presenter")
            await until(lambda: p.element(STOP_LABEL) is not None, "the Stop presenting button")

            await f.set_value(FOLLOW_LABEL, True)
            await until(lambda: lab.presenter.is_following(fs), "the follower")
            # The follower's own visible frame shadows the hidden broadcast root.
            await until(lambda: (f_scene.get(ROOT, str(fs.id)) or {}).get("visible", True), "the follower's root")
            assert (f_scene.get(ROOT) or {}).get("visible") is False  # the broadcast root: hidden for all

            await p.set_value(LAM, 3.0)
            await until(lambda: (marker(p) or (0, 0))[1] == 3.0, "the presenter's λ=3 run")
            got = await until(
                lambda: (marker(f, RUN_LABEL) or (0, 0))[1] == 3.0 and marker(f, RUN_LABEL), "λ=3 mirrored"
            )
            assert got[0] == ps.current.n  # the presenter's own run number
            assert (marker(f) or (0, 0))[1] != 3.0  # the follower's own Run is still its own run
            # The broadcast nodes carry the presenter's paths.
            actual = ps.current.view.paths.actual
            await until(
                lambda: same_points((f_scene.get(f"{ROOT}/paths/actual") or {}).get("points"), actual),
                "the presenter's actual path in the broadcast scene",
            )

            # The follower's charts are the presenter's: the same data as the presenter's charts.
            def chart(c: ViserClient) -> Any:
                charts = [e for e in c.gui.values() if e.type == "GuiUplotMessage" and e.props.get("title")]
                return charts[0].props.get("data") if charts else None

            def same_chart() -> bool:
                a, b = chart(f), chart(p)
                if a is None or b is None or len(a) != len(b):
                    return False
                return all(same_points(x, np.asarray(y)) for x, y in zip(a, b))

            await until(same_chart, "the presenter's charts on the follower")

            # ... and its status line and numbers.
            def numbers(c: ViserClient, s: Any) -> Any:
                panel = s.panel(NumbersPanel)
                return tuple(c.gui[h._impl.uuid].props.get("_markdown") for h in (panel.status, panel.markdown))

            await until(lambda: numbers(f, fs) == numbers(p, ps), "the presenter's numbers on the follower")

            # A follower's GUI messages change only its own session.
            await f.set_value(LAM, 7.0)
            await until(lambda: (marker(f) or (0, 0))[1] == 7.0, "the follower's own λ=7 run")
            await f.set_value("Passcode", "guess")
            await f.click(PRESENT_LABEL)
            await until(lambda: any("wrong passcode" in str(n) for n in f.notifications), "the follower's refusal")
            assert lab.presenter.presenter is ps
            assert scenario_lam(ps) == 3.0 and (marker(p) or (0, 0))[1] == 3.0
            assert (marker(f, RUN_LABEL) or (0, 0))[1] == 3.0
            assert same_points((f_scene.get(f"{ROOT}/paths/actual") or {}).get("points"), actual)
            assert same_chart()  # the follower's own run did not replace the presenter's charts
            assert numbers(f, fs) == numbers(p, ps)

            # Switching off: the own session, unchanged, and the own charts back.
            await f.set_value(FOLLOW_LABEL, False)
            await until(lambda: not lab.presenter.is_following(fs), "unfollowed")
            await until(lambda: f_scene.get(ROOT, str(fs.id)) is None, "the follower's root removed")
            await until(lambda: f.element(RUN_LABEL).props.get("visible") is False, "Presenter run hidden")
            assert (marker(f) or (0, 0))[1] == 7.0 and scenario_lam(fs) == 7.0
            await until(lambda: not same_chart(), "the follower's own charts")
            await until(lambda: numbers(f, fs) != numbers(p, ps), "the follower's own numbers")
            own = fs.scene.nodes["/paths/actual"]
            assert own.visible
        finally:
            await p.close()
            await f.close()

    run(main())


def test_presenter_playback_is_live_and_the_charts_follow_at_most_twice_a_second(lab: LabServer) -> None:
    async def main() -> None:
        p, _ = await connect(lab, "presenter")
        f, f_scene = await connect(lab, "follower")
        try:
            await become_presenter(lab, p)
            await until(lambda: lab.presenter.presenter is not None, "the presenter")
            await f.set_value(FOLLOW_LABEL, True)
            await until(lambda: marker(f, RUN_LABEL), "the presenter's run on the follower")
            playhead = [f.gui[session_of(lab, f).panel(PlotsPanel).playhead._impl.uuid]]
            key = ("", f"{ROOT}/tricycle")
            play = p.element("Play", type="GuiButtonMessage").uuid  # relabelled "Pause" while playing
            await p.click(play)
            await until(lambda: f_scene.updates.get(key, 0) > 5, "the presenter's frames")
            n0, u0, t0 = f_scene.updates.get(key, 0), playhead[0].n_updates, time.perf_counter()
            await until(lambda: time.perf_counter() - t0 > 3.0, "3 s of playback")
            n1, u1, t1 = f_scene.updates.get(key, 0), playhead[0].n_updates, time.perf_counter()
            await p.click(play)  # pause
            fps = (n1 - n0) / (t1 - t0)
            chart_hz = (u1 - u0) / (t1 - t0)
            assert fps > 10, f"the follower saw the presenter's tricycle move at {fps:.1f} frames/s"
            assert 0 < chart_hz <= 2.0 + 1.0 / (t1 - t0), f"the follower's playhead moved {chart_hz:.2f} times/s"
        finally:
            await p.close()
            await f.close()

    run(main())


def test_a_late_joiner_sees_the_current_state(lab: LabServer) -> None:
    async def main() -> None:
        p, _ = await connect(lab, "presenter")
        try:
            ps = session_of(lab, p)
            await become_presenter(lab, p)
            await until(lambda: lab.presenter.presenter is ps, "the presenter")
            await p.set_value(LAM, 4.0)
            await until(lambda: (marker(p) or (0, 0))[1] == 4.0, "λ=4")
            await p.set_value("Time [s]", 0.6)  # scrub: the pose at t=0.6 goes to the broadcast scene
            await until(lambda: abs(lab.presenter._shown.t - 0.6) < 1e-6, "the scrub")

            late, late_scene = await connect(lab, "late")
            try:
                ls = session_of(lab, late)
                # The replay already holds the presenter's scene (hidden until it follows).
                node = late_scene.get(f"{ROOT}/paths/actual") or {}
                assert same_points(node.get("points"), ps.current.view.paths.actual)
                tr = ps.current.view.track
                want = tr.q[tr.index(0.6)][:2]
                pos = (late_scene.get(f"{ROOT}/tricycle") or {}).get("position")
                assert pos is not None and np.allclose(pos[:2], want, atol=1e-6)
                await late.set_value(FOLLOW_LABEL, True)
                got = await until(lambda: marker(late, RUN_LABEL), "the late joiner's Presenter run")
                assert got == (ps.current.n, 4.0)
                assert lab.presenter.is_following(ls)
                # Copy: the presenter's scenario becomes the late joiner's own run.
                await late.click(COPY_LABEL)
                await until(lambda: (marker(late) or (0, 0))[1] == 4.0, "the copied scenario's own run")
                assert ls.form.scenario() == ps.current.scenario
                assert not lab.presenter.is_following(ls)  # it sees its own copy
            finally:
                await late.close()
        finally:
            await p.close()

    run(main())


def test_a_new_presenter_takes_over(lab: LabServer) -> None:
    async def main() -> None:
        a, _ = await connect(lab, "a")
        b, _ = await connect(lab, "b")
        try:
            sa, sb = session_of(lab, a), session_of(lab, b)
            await become_presenter(lab, a)
            await until(lambda: lab.presenter.presenter is sa, "a presents")
            await until(lambda: a.find(STOP_LABEL), "a's Stop presenting button")
            await become_presenter(lab, b)
            await until(lambda: lab.presenter.presenter is sb, "b took over")
            await until(lambda: any("took over" in body for _t, body in sa.notifications), "a told (server)")
            await until(lambda: any("took over" in str(n) for n in a.notifications), "a told")
            await until(lambda: a.element(PRESENT_LABEL) is not None, "a's button back to Present")
            assert a.element(FOLLOW_LABEL).props.get("visible") is True  # a can follow again
            assert b.element(FOLLOW_LABEL).props.get("visible") is False  # the presenter cannot
            await b.click(STOP_LABEL)
            await until(lambda: lab.presenter.presenter is None, "b stopped presenting")
            await until(lambda: b.find(PRESENT_LABEL), "b's button back to Present")
            await become_presenter(lab, b)
            await until(lambda: lab.presenter.presenter is sb, "b presents again")
            await b.close()
            await until(lambda: lab.presenter.presenter is None, "the presenter left")
        finally:
            await a.close()
            await b.close()

    run(main())


def test_without_a_code_presenter_mode_is_off(make_lab: Callable[..., LabServer], short_scenario: Any) -> None:
    lab = make_lab(scenario=short_scenario)

    async def main() -> None:
        c, _ = await connect(lab, "tab")
        try:
            s = session_of(lab, c)
            texts = [str(e.props.get("_markdown", "")) for e in c.gui.values() if e.type == "GuiMarkdownMessage"]
            assert any("Presenter mode is off" in t for t in texts)
            assert c.element(FOLLOW_LABEL).props.get("disabled") is True
            with pytest.raises(ValueError, match="presenter mode is off"):
                s.present(CODE)
            assert lab.presenter.presenter is None
        finally:
            await c.close()

    run(main())


def test_the_code_comes_from_the_option_or_the_environment() -> None:
    assert presenter_code_from("abc", {ENV_CODE: "env"}) == "abc"
    assert presenter_code_from(None, {ENV_CODE: " env "}) == "env"
    assert presenter_code_from(None, {}) is None
    assert presenter_code_from(None, {ENV_CODE: ""}) is None
    from app.server.cli import build_parser

    assert build_parser().parse_args(["--presenter-code", "x"]).presenter_code == "x"


def test_wrong_codes_slow_a_tab_down(viser_server: Any) -> None:
    """The first wrong code costs nothing (a typo), then each waits twice as long (1, 2, 4 ... s, at
    most 30 s); during the wait a code is not compared at all, the right one neither; other tabs and
    a right code after the wait are not held back."""
    from types import SimpleNamespace

    assert [wrong_code_delay(n) for n in range(1, 9)] == [0, 1, 2, 4, 8, 16, 30, 30]
    # at most 9 guesses per tab in a minute
    assert sum(1 for n in range(1, 100) if sum(wrong_code_delay(k) for k in range(1, n)) < 60) <= 9
    hub = PresenterHub(viser_server, CODE)
    now = [100.0]
    hub.clock = lambda: now[0]
    told: list[str] = []

    def fake_tab(n: int) -> SimpleNamespace:
        return SimpleNamespace(
            id=n,
            current=None,
            panels={},
            pinned=lambda: [],
            current_name=lambda: "",
            notify=lambda title, *_a, **_k: told.append(title),
        )

    tab, other = fake_tab(1), fake_tab(2)
    with pytest.raises(ValueError, match="wrong passcode; nothing changed$"):
        hub.claim(tab, "guess 1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="next try counts in 1 s"):
        hub.claim(tab, "guess 2")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="try again in 1 s"):
        hub.claim(tab, CODE)  # type: ignore[arg-type]  # too soon: not compared
    now[0] += 1.0
    with pytest.raises(ValueError, match="next try counts in 2 s"):
        hub.claim(tab, "guess 3")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="wrong passcode; nothing changed$"):
        hub.claim(other, "a typo")  # type: ignore[arg-type]  # another tab has its own count
    now[0] += 2.0
    hub.claim(tab, CODE)  # type: ignore[arg-type]
    assert hub.presenter is tab and told == ["You are presenting"]
    with pytest.raises(ValueError, match="wrong passcode; nothing changed$"):
        hub.claim(tab, "after a right one")  # type: ignore[arg-type]  # the count starts again
    hub.stop()


def test_a_presenter_and_followers_that_leave_leave_nothing_behind(lab: LabServer) -> None:
    """The hub keeps no closed session alive (its mirror thread once kept the last follower)."""

    async def main() -> None:
        p, _ = await connect(lab, "presenter")
        f, _ = await connect(lab, "follower")
        await become_presenter(lab, p)
        await until(lambda: lab.presenter.presenter is not None, "the presenter")
        await f.set_value(FOLLOW_LABEL, True)
        await until(lambda: marker(f, RUN_LABEL), "the presenter's run on the follower")
        await f.close()
        await p.close()

    run(main())
    wait_for(lambda: lab_at_baseline(lab.stats()), TIMEOUT, "the lab back at its baseline", interval=0.1)
    assert lab.presenter.presenter is None and lab.presenter.follower_count == 0


def test_an_empty_presenter_code_is_refused_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from app.server.cli import main

    assert main(["--port", "0", "--presenter-code", "  "]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--presenter-code" in err[0] and "empty" in err[0]


class CameraModel:
    """The camera pose a browser would have been told last (position, look-at)."""

    def __init__(self, client: ViserClient) -> None:
        self.position: np.ndarray | None = None
        self.look_at: np.ndarray | None = None
        self.moves = 0
        client.add_frame_listener(self._on_frame)

    def _on_frame(self, _info: Any, messages: list[dict]) -> None:
        for m in messages:
            if m.get("type") == "SetCameraPositionMessage":
                self.position = np.asarray(m["position"], float)
                self.moves += 1
            elif m.get("type") == "SetCameraLookAtMessage":
                self.look_at = np.asarray(m["look_at"], float)

    def straight_down(self) -> bool:
        p, look = self.position, self.look_at
        return p is not None and look is not None and np.allclose(p[:2], look[:2], atol=1e-6) and p[2] > look[2]


def test_a_follower_sees_the_presenters_pins_sweep_comparison_camera_window_toasts_and_teaching(
    lab: LabServer,
) -> None:
    """Each item a follower mirrors beyond the run, checked on the wire: the pins (in the
    broadcast scene, its charts and its legend), the Time window, the camera (Plan view, Follow
    robot, Frame path), a toast, the teaching text, the sweep (fan and charts), the comparison
    (paths and legend), the line saying whose run is on screen; unfollowing gives its own back."""
    from app.panels.compare import CompareControllersPanel
    from app.panels.presenter import PresenterPanel
    from app.panels.sweep import MAX_RUNS, SweepPanel
    from app.panels.teaching import TeachingPanel
    from app.views.charts import WINDOWS

    def prop(c: ViserClient, handle: Any, name: str) -> Any:
        el = c.gui.get(handle._impl.uuid)
        return None if el is None else el.props.get(name)

    def series_labels(c: ViserClient) -> list[str]:
        out = []
        for e in c.gui.values():
            if e.type == "GuiUplotMessage" and e.props.get("title"):
                out += [str(s.get("label", "")) for s in e.props.get("series") or ()]
        return out

    async def main() -> None:
        p, _p_scene = await connect(lab, "presenter")
        f, f_scene = await connect(lab, "follower")
        f_cam = CameraModel(f)
        try:
            ps, fs = session_of(lab, p), session_of(lab, f)
            own_window = f.value("Time window")
            await become_presenter(lab, p)
            await until(lambda: lab.presenter.presenter is ps, "the presenter")
            await f.set_value(FOLLOW_LABEL, True)
            await until(lambda: marker(f, RUN_LABEL), "the presenter's run on the follower")

            # Pins: the presenter pins its λ=2 run and runs λ=3 beside it.
            await p.click("Pin run")
            await until(lambda: len(ps.pins.pinned(None)) == 1, "the presenter's pin")
            await p.set_value(LAM, 3.0)
            await until(lambda: (marker(p) or (0, 0))[1] == 3.0, "the presenter's λ=3 run")
            pin = ps.pinned()[0]
            want = np.array(pin.view.paths.actual, np.float32)

            def pin_drawn() -> bool:
                points = (f_scene.get(f"{ROOT}/pins/pin{pin.slot}") or {}).get("points")
                return points is not None and same_points(np.reshape(points, want.shape)[..., :2], want[..., :2])

            await until(pin_drawn, "the pin's path in the broadcast scene")
            await until(lambda: any(pin.label in label for label in series_labels(f)), "the pin in the charts")

            def legend(c: ViserClient, s: Any) -> Any:
                return prop(c, s.legend.html, "content")

            await until(lambda: legend(f, fs) == legend(p, ps) and pin.label in str(legend(f, fs)), "the legend")
            assert not fs.pins.pinned(None)  # the follower's own pins: none, as before

            # Time window.
            await p.set_value("Time window", WINDOWS[1])
            await until(lambda: f.value("Time window") == WINDOWS[1], "the presenter's Time window")
            # The rest of the charts' view: the log error axis and the charts a preset brings to the top.
            own_log = f.value(LOG_ERROR)
            await p.set_value(LOG_ERROR, not own_log)
            await until(lambda: f.value(LOG_ERROR) == (not own_log), "the presenter's log error axis")
            with ps.exclusive():  # as a preset's own view does (tips-over)
                ps.panel(PlotsPanel).bring_to_top(("demand",))
            await until(lambda: fs.panel(PlotsPanel).top == ("demand",), "the presenter's charts on top")

            # Camera: Plan view, then Follow robot (the camera moves with the tricycle), Frame path.
            await p.set_value("Plan view", True)
            await until(f_cam.straight_down, "the follower's camera in plan view")

            def whose() -> str:
                return str(prop(f, fs.panel(PresenterPanel).whose, "_markdown") or "")

            await until(lambda: "Plan view" in whose(), "Plan view named in the whose-run line")
            await p.set_value("Follow robot", True)
            await until(lambda: "Follow robot" in whose(), "Follow robot named")
            moves = f_cam.moves
            play = p.element("Play", type="GuiButtonMessage").uuid
            await p.click(play)
            await until(lambda: f_cam.moves > moves + 3, "the follower's camera following the robot")
            await p.click(play)
            await p.set_value("Follow robot", False)
            await until(lambda: "Follow robot" not in whose(), "Follow robot off")
            # Frame path: the follower frames again (the same pose as a follower that did not move
            # its view has: viser sends no camera message for it).
            director = lab.presenter._followers[fs.id].director
            framings = director.frames
            await p.click("Frame path")
            await until(lambda: director.frames > framings, "Frame path on the follower")
            assert f_cam.straight_down()

            # The whose-run line names the presenter's run and the follower's own.
            await until(lambda: f"run {run_marker_of(ps)}" in whose(), "the presenter's run named")
            assert f.value("Run") in whose() and f"tab {ps.id}" in whose()

            # A toast: the presenter pins the same run twice.
            await p.click("Pin run")
            await p.click("Pin run")
            await until(lambda: any("Presenter: Pin run" in str(n) for n in f.notifications), "the toast")

            # Teaching text: a preset's.
            await p.set_value("Preset", "Paper example 1: line from rest")
            await p.click("Load preset")

            def teach(c: ViserClient, s: Any) -> Any:
                return prop(c, s.panel(TeachingPanel).comparison, "_markdown")

            await until(lambda: "Paper example 1" in str(teach(p, ps)), "the presenter's teaching text")
            await until(lambda: teach(f, fs) == teach(p, ps), "the teaching text on the follower")

            # Sweep: the fan in the broadcast scene, the charts on the follower.
            await p.set_value(f"Sweep runs (≤ {MAX_RUNS})", 2)
            await until(lambda: int(ps.panel(SweepPanel).runs.value) == 2, "2 sweep runs")
            await p.click("Run sweep")
            await until(lambda: ps.panel(SweepPanel).view is not None, "the presenter's sweep", timeout=120)
            await until(lambda: f_scene.get(f"{ROOT}/sweep/run_0000") is not None, "the fan in the broadcast scene")
            sweep_f, sweep_p = fs.panel(SweepPanel), ps.panel(SweepPanel)
            await until(
                lambda: all(
                    prop(f, sweep_f.charts[k], "visible") == prop(p, sweep_p.charts[k], "visible")
                    and same_points(prop(f, sweep_f.charts[k], "data"), np.ravel(prop(p, sweep_p.charts[k], "data")))
                    for k in sweep_p.charts
                ),
                "the sweep's charts on the follower",
            )
            assert "presenter's sweep" in str(prop(f, sweep_f.status, "_markdown"))
            assert sweep_f.view is None  # the follower's own: still none

            # Comparison: the paths in the broadcast scene, the legend on the follower.
            await p.click("Compare controllers")
            cmp_p, cmp_f = ps.panel(CompareControllersPanel), fs.panel(CompareControllersPanel)
            await until(lambda: cmp_p.view is not None, "the presenter's comparison", timeout=120)
            for path in cmp_p.view.paths:
                await until(lambda k=path.kind: f_scene.get(f"{ROOT}/compare/{k}") is not None, f"{path.kind}'s path")
            await until(
                lambda: (
                    prop(f, cmp_f.legend, "_markdown") == prop(p, cmp_p.legend, "_markdown")
                    and prop(f, cmp_f.legend, "visible")
                ),
                "the comparison's legend on the follower",
            )

            # ... and its charts and table in the follower's charts column, in place of the run's
            def compare_charts_alike() -> bool:
                return bool(cmp_f.charts) and all(
                    prop(f, cmp_f.charts[k], "visible")
                    and same_points(prop(f, cmp_f.charts[k], "data"), np.ravel(prop(p, cmp_p.charts[k], "data")))
                    and prop(f, cmp_f.charts[k], "series") == prop(p, cmp_p.charts[k], "series")
                    for k in cmp_p.charts
                )

            await until(compare_charts_alike, "the comparison's charts on the follower")
            table = prop(p, cmp_p.table, "_markdown")
            assert "Stanley" in str(table) or "stanley" in str(table).lower()
            await until(
                lambda: prop(f, cmp_f.table, "_markdown") == table and prop(f, cmp_f.table, "visible"), "its table"
            )
            assert cmp_f.view is None and not prop(f, fs.panel(PlotsPanel).handles["error"], "visible")
            kind = cmp_p.view.paths[-1].kind
            cmp_p.set_shown(kind, False)  # unticked: its path leaves the broadcast scene, its series the charts
            await until(lambda: f_scene.get(f"{ROOT}/compare/{kind}") is None, "the unticked path removed")
            await until(compare_charts_alike, "the unticked controller's series hidden on the follower too")
            cmp_p.show_in_column(False)  # the presenter's run's charts back: the follower's too
            await until(
                lambda: (
                    not prop(f, cmp_f.table, "visible") and prop(f, fs.panel(PlotsPanel).handles["error"], "visible")
                ),
                "the run's charts back on the follower",
            )

            # Unfollow: the follower's own pins (none), window, teaching text and sweep state.
            await f.set_value(FOLLOW_LABEL, False)
            await until(lambda: not lab.presenter.is_following(fs), "unfollowed")
            await until(lambda: f.value("Time window") == own_window, "the own Time window")
            await until(lambda: f.value(LOG_ERROR) == own_log, "the own error axis")
            assert fs.panel(PlotsPanel).top == ()  # its own charts' order back
            await until(lambda: "pinned" not in str(legend(f, fs)), "the own legend")
            await until(lambda: "Paper example" not in str(teach(f, fs)), "the own teaching text")
            await until(lambda: "no sweep" in str(prop(f, sweep_f.status, "_markdown")), "the own sweep status")
            await until(lambda: not prop(f, cmp_f.legend, "visible"), "the own comparison (none)")
            assert all(not prop(f, h, "visible") for h in cmp_f.charts.values())
        finally:
            await p.close()
            await f.close()

    run(main(), timeout=400.0)


def run_marker_of(s: Any) -> str:
    from app.tab.run_marker import marker_lam, run_marker

    return run_marker(s.current.n, marker_lam(s.current.scenario))


def test_tabs_that_left_are_not_updated(viser_server: Any) -> None:
    """A tab whose browser has gone (viser dropped it from its clients) but whose session is not
    closed yet is not updated: viser would warn that the update is queued on a closed connection."""
    from types import SimpleNamespace

    from app.panels.presenter import PresenterPanel

    told: list[str] = []
    panel = SimpleNamespace(set_status=lambda text, **_k: told.append(text))
    gone = SimpleNamespace(id=10_000, closed=False, panel=lambda cls: panel if cls is PresenterPanel else None)
    hub = PresenterHub(viser_server, CODE)
    try:
        assert gone.id not in viser_server.get_clients()
        hub.join(gone)  # type: ignore[arg-type]
        hub._tell_everyone()
        assert told == []
        gone.closed = True
        hub.leave(gone)  # type: ignore[arg-type]
    finally:
        hub.stop()


def test_a_followers_compare_boxes_are_the_presenters_greyed_and_come_back_live(lab: LabServer) -> None:
    """A follower shows the presenter's comparison, whose paths are in the broadcast scene every
    follower shares: its controller boxes show the presenter's ticks, disabled, with a line saying
    whose they are (they looked live and did nothing); unfollowing gives back its own, live."""
    from app.panels.compare import MIRROR_HINT, CompareControllersPanel

    def prop(c: ViserClient, handle: Any, name: str) -> Any:
        el = c.gui.get(handle._impl.uuid)
        return None if el is None else el.props.get(name)

    def ticked(c: ViserClient, box: Any) -> Any:
        el = c.gui.get(box._impl.uuid)
        return None if el is None else el.value

    async def main() -> None:
        p, _ = await connect(lab, "presenter")
        f, _ = await connect(lab, "follower")
        try:
            ps, fs = session_of(lab, p), session_of(lab, f)
            cmp_p, cmp_f = ps.panel(CompareControllersPanel), fs.panel(CompareControllersPanel)
            await f.click("Compare controllers")  # the follower's own comparison first, all ticked
            await until(lambda: cmp_f.view is not None, "the follower's own comparison", timeout=120)
            kinds = [path.kind for path in cmp_f.view.paths]
            await until(lambda: all(prop(f, cmp_f.toggles[k], "disabled") is False for k in kinds), "live boxes")
            await become_presenter(lab, p)
            await until(lambda: lab.presenter.presenter is ps, "the presenter")
            await p.click("Compare controllers")
            await until(lambda: cmp_p.view is not None, "the presenter's comparison", timeout=120)
            hidden = kinds[-1]
            cmp_p.set_shown(hidden, False)  # the presenter unticks one
            await f.set_value(FOLLOW_LABEL, True)

            def greyed_as_the_presenter_ticked() -> bool:
                return all(
                    prop(f, cmp_f.toggles[k], "disabled") is True
                    and ticked(f, cmp_f.toggles[k]) == (k != hidden)
                    and MIRROR_HINT in str(prop(f, cmp_f.toggles[k], "hint"))
                    for k in kinds
                )

            await until(greyed_as_the_presenter_ticked, "the follower's boxes: the presenter's, disabled")
            assert MIRROR_HINT in str(prop(f, cmp_f.header, "_markdown"))
            assert prop(f, cmp_f.toggles[kinds[0]], "visible")  # in the column, where the student looks
            cmp_p.set_shown(hidden, True)  # the presenter ticks it again: the follower's box follows
            await until(lambda: ticked(f, cmp_f.toggles[hidden]) is True, "the presenter's tick")
            cmp_p.set_shown(kinds[0], False)
            await until(lambda: ticked(f, cmp_f.toggles[kinds[0]]) is False, "the presenter's untick")

            await f.set_value(FOLLOW_LABEL, False)
            await until(lambda: not lab.presenter.is_following(fs), "unfollowed")

            def own_and_live() -> bool:
                return all(
                    prop(f, cmp_f.toggles[k], "disabled") is False
                    and ticked(f, cmp_f.toggles[k]) is True
                    and MIRROR_HINT not in str(prop(f, cmp_f.toggles[k], "hint"))
                    for k in kinds
                )

            await until(own_and_live, "the follower's own boxes, live")
            assert MIRROR_HINT not in str(prop(f, cmp_f.header, "_markdown"))
            await f.set_value(cmp_f.toggles[hidden]._impl.uuid, False)  # and they act again
            # the tick is taken first, the header is written after it (under the panel's lock)
            await until(
                lambda: cmp_f.shown.get(hidden) is False and "Hidden:" in str(cmp_f.header.content),
                "the follower's own untick, in its header",
            )
        finally:
            await p.close()
            await f.close()

    run(main(), timeout=400.0)
