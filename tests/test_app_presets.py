"""A preset's own view and comparison, applied by the session in one place (app/tab/session.py):
the charts' time window and log error axis, Plan view, the rigid run pinned beside wheel-slides."""

from __future__ import annotations

from app.panels.plots import PlotsPanel
from app.panels.view_controls import ViewPanel
from app.views.charts import AUTO_WINDOW, PLOTS, WINDOWS
from tests.app_fakes import open_session
from tests.helpers import wait_for
from wmr_core import Scenario
from wmr_core.presets import PRESETS


def _load(session, name: str) -> None:
    session.load_preset(name)
    assert session.wait_idle(30)
    wait_for(lambda: session.current is not None and session.current.scenario == PRESETS.get(name).scenario, 30, name)


def test_each_preset_opens_in_its_own_view(viser_server):
    session, _client = open_session(viser_server, Scenario(duration=1.0))
    try:
        plots, view = session.panel(PlotsPanel), session.panel(ViewPanel)
        _load(session, "noisy-encoders")
        # a preset that names no time window opens on the charts' own choice, "auto"
        assert plots.log_error.value and plots.time_window.value == AUTO_WINDOW and not view.plan.value
        scales = plots.handles["error"].scales
        assert scales["y"]["distr"] == 3 and scales["y"]["range"][0] > 0  # a log axis, whole decades
        assert "distr" not in plots.handles["torques"].scales["y"]  # only the error chart
        assert session.pinned() == []  # nothing pinned by a preset that brings no comparison

        _load(session, "wheel-slides")
        assert plots.time_window.value == WINDOWS[1] and view.plan.value and session.camera.plan
        assert not plots.log_error.value and "distr" not in plots.handles["error"].scales["y"]
        (rigid,) = session.pinned()
        assert rigid.view.result.scenario.plant.kind == "rigid" and "rigid" in rigid.label, rigid.label
        lam = PRESETS.get("wheel-slides").scenario.controller.lam
        assert plots.handles["error"].scales["x"]["range"] == (0.0, 6.0 / lam)  # the transient, framed

        _load(session, "lambda-fast")  # brings no comparison: the rigid pin stays, the view is its own
        assert plots.time_window.value == WINDOWS[1] and not view.plan.value and not session.camera.plan
        assert len(session.pinned()) == 1
        _load(session, "wheel-slides")  # its comparison replaces the pins, never piles up
        assert len(session.pinned()) == 1
        _load(session, "noisy-encoders")  # no window of its own: back to auto, not left on the transient
        assert plots.time_window.value == AUTO_WINDOW and plots.log_error.value and not view.plan.value

        # tips-over brings the demand chart (its lift drawn) above the error chart, sized as the first
        first = plots.handles["error"].order
        _load(session, "tips-over")
        assert plots.handles["demand"].order < first < plots.handles["torques"].order
        assert plots.handles["demand"].order < plots.enlarge_buttons["demand"].order < first
        assert plots.handles["demand"].height == plots.handles["error"].height
        labels = [s["label"] for s in plots.handles["demand"].series]
        assert "⚠ right rear wheel lifted (load < 0) from 0.00 s" in labels and not any(
            "front wheel" in x for x in labels
        )
        _load(session, "noisy-encoders")  # a preset without charts of its own: the column as built
        assert plots.handles["error"].order == first and plots.handles["demand"].order > first
    finally:
        session.close()


def test_the_lifted_wheel_and_the_slide_marks_are_drawn_and_in_the_legend(viser_server):
    """tips-over: the lifted wheel drawn in its colour with a label while it is off the ground, and
    the legend says so; wheel-slides: the legend names the slide dots the 3D view draws."""
    session, _client = open_session(viser_server, Scenario(duration=1.0))
    try:
        assert not session.scene.nodes["/tricycle/rear_right/lifted"].visible  # the default run stays down
        _load(session, "tips-over")
        track = session.current.view.track
        assert track.lifted is not None and track.lifted[:, 1].all() and not track.lifted[:, 0].any()
        session.scrub(0.5)
        nodes = session.scene.nodes
        assert nodes["/tricycle/rear_right/lifted"].visible and nodes["/tricycle/lift_label_1"].visible
        assert not nodes["/tricycle/rear_left/lifted"].visible
        assert "right rear wheel lifted" in nodes["/tricycle/lift_label_1"].text
        assert "right rear wheel lifted (tips)" in session.legend.html.content

        _load(session, "wheel-slides")
        legend = session.legend.html.content
        assert "dots: where the front wheel slides" in legend and "pinned:" in legend
        assert session.scene.slips.visible
    finally:
        session.close()


def test_the_charts_a_preset_brings_to_the_top_are_charts_of_the_lab():
    keys = {spec.key for spec in PLOTS}
    assert all(set(p.top_charts) <= keys for p in PRESETS), [p.top_charts for p in PRESETS]
