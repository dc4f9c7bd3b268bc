"""The lab's robustness lesson, as a user sees it (issue 11 in the app) and the controls built from the fields.

Real short runs through a real :class:`app.tab.session.Session` on a fake client (no browser): the
Vehicle, Initial error and Duration controls come from the fields' declarations; the Numbers text,
the status and the notification tell a run the rolling model forbids (docs/physics.md §10); the
friction demand plot is :func:`wmr_core.contact.contact_samples` at its kept samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from app.panels import InitialErrorPanel, NumbersPanel, RobustnessPanel, VehiclePanel
from app.panels.form import set_value
from app.tab.session import Session
from app.views.charts import PLOTS, POINT_BUDGET, kept_indices, plot_data_from_result, plot_series
from app.views.numbers import numbers_markdown, numbers_report
from app.views.run import MAX_SLIP_MARKERS, SLIP_RGB, slip_markers, wheel_contact_points
from wmr_core import Scenario, VehicleParams, simulate
from wmr_core.contact import contact_samples
from wmr_core.controllers import TrackingController
from wmr_core.fields import field_specs
from wmr_core.plants import FrictionPlant, Robustness
from wmr_core.presets import PRESETS
from wmr_core.scenario import InitialError


def _span(handle: Any) -> tuple[float, float]:
    """A slider's or number box's (min, max)."""
    return handle.min, handle.max


def _step(handle: Any) -> float:
    return float(handle.step)


def _scenario(session: Session) -> Scenario:
    """The scenario of the run on screen."""
    assert session.current is not None
    return session.current.scenario


# -- controls built from the fields (issue 9) -----------------------------------------------------
def test_vehicle_controls_are_the_vehicle_fields(session, short_scenario):
    tab, _ = session(short_scenario)
    vehicle = tab.panel(VehiclePanel)
    specs = field_specs(VehicleParams)
    assert set(vehicle.sliders) == set(specs)  # every numeric field, the contact ones included
    for name, spec in specs.items():
        control = vehicle.sliders[name]
        assert control.label == spec.title
        assert _span(control) == (spec.gui_min, spec.gui_max), name
    assert vehicle.sliders["m1"].label == "Frame mass m1 [kg]"  # today's labels
    assert vehicle.payload.label == "Payload [kg]" and _span(vehicle.payload) == (0.0, 100.0)
    initial = tab.panel(InitialErrorPanel)
    for name, spec in field_specs(InitialError).items():
        assert getattr(initial, name).label == spec.title
        assert _span(getattr(initial, name)) == (spec.gui_min, spec.gui_max)
    duration = tab.trajectory.duration
    assert (duration.label, *_span(duration), _step(duration)) == ("Duration [s]", 1.0, 60.0, 0.5)


def test_a_fields_declared_range_shows_in_its_control(session, short_scenario, monkeypatch):
    """Change the declaration, not the panel: the control follows (the panel repeats no range)."""
    for model, name in ((VehicleParams, "l_f"), (InitialError, "heading"), (Scenario, "duration")):
        extra = model.model_fields[name].json_schema_extra
        assert isinstance(extra, dict)
        monkeypatch.setitem(extra, "gui_max", 1.25)
        monkeypatch.setitem(extra, "label", f"changed {name}")
    tab, _ = session(short_scenario)
    assert _span(tab.panel(VehiclePanel).sliders["l_f"])[1] == 1.25
    assert tab.panel(VehiclePanel).sliders["l_f"].label == "changed l_f [m]"
    assert _span(tab.panel(InitialErrorPanel).heading)[1] == 1.25
    assert tab.trajectory.duration.label == "changed duration [s]"


def test_vehicle_and_contact_controls_change_the_scenario(session, short_scenario):
    tab, _ = session(short_scenario)
    vehicle = tab.panel(VehiclePanel)
    set_value(vehicle.sliders["h"], 0.5)
    set_value(vehicle.sliders["mu"], 0.9)
    assert tab.wait_idle(10)
    v = _scenario(tab).vehicle
    assert (v.h, v.mu, v.mu_front) == (0.5, 0.9, None)
    front = vehicle.same_as_mu["mu_front"]
    assert front.control.disabled and front.control.value == pytest.approx(0.9)  # shows μ while "same as μ"
    set_value(front.unset, False)
    set_value(front.control, 0.3)
    assert tab.wait_idle(10)
    assert _scenario(tab).vehicle.wheel_mu == (0.3, 0.9, 0.9)
    set_value(front.unset, True)
    assert tab.wait_idle(10)
    assert _scenario(tab).vehicle.mu_front is None
    tab.form.load(short_scenario.model_copy(update={"vehicle": VehicleParams(mu_rear=0.4)}))
    assert tab.wait_idle(10)
    rear = vehicle.same_as_mu["mu_rear"]
    assert not rear.unset.value and not rear.control.disabled and rear.control.value == pytest.approx(0.4)
    assert vehicle.same_as_mu["mu_front"].unset.value


# -- friction demand and tipping on screen (issue 11 part 1) ----------------------------------------
def _circle(lam: float, duration: float = 3.0) -> Scenario:
    """The default circle (R = 2 m, from +0.3 m) at ``lam``: the exceedance happens in the first 0.2 s."""
    return Scenario(controller=TrackingController(lam=lam), duration=duration)


def test_lambda_10_on_the_default_circle_is_shown_as_sliding_never_as_success(session):
    tab, client = session(_circle(10.0))
    assert tab.current is not None
    view = tab.current.view
    contact = view.result.contact
    assert not contact.feasible and contact.wheels[0].slides  # the physics: the front wheel needs μ > 0.7
    front = contact.wheels[0]
    numbers = tab.panel(NumbersPanel).markdown.content
    assert f"front | {front.peak_demand:.2f} (above 1 for" in numbers
    assert "front wheel exceeds friction for" in numbers and "Run completed" not in numbers
    assert view.notice is not None and view.notice.color == "yellow"
    assert view.notice.title in ("Wheel would slide", "Robot would tip")
    assert view.notice.title == ("Robot would tip" if contact.tips_at is not None else "Wheel would slide")
    assert "front wheel exceeds friction for" in view.notice.body
    assert (view.notice.title, view.notice.body) in client.notifications


def test_lambda_2_on_the_default_circle_is_feasible(session):
    tab, client = session(_circle(2.0))
    assert tab.current is not None
    view = tab.current.view
    assert view.result.contact.feasible
    numbers = tab.panel(NumbersPanel).markdown.content
    assert "Within friction: peak demand" in numbers and "no wheel lifts" in numbers
    assert "exceeds friction" not in numbers and view.notice is None and client.notifications == []


def test_a_tip_is_said_once_by_the_status_line_and_the_numbers_give_its_figures():
    """How the run went is one sentence (app/views/status.py); the Numbers table gives the figures and the
    ground's findings, never a verdict of its own."""
    result = simulate(PRESETS.get("tips-over").scenario.model_copy(update={"duration": 2.0}))
    contact = result.contact
    assert contact.tips_at is not None  # precondition: it tips
    report = numbers_report(result)
    assert report.headline.startswith(f"robot would tip at {contact.tips_at:.1f} s")
    numbers = report.numbers
    assert f"| Tips at | t = {contact.tips_at:.2f} s ({contact.tipping_wheel} lifts) |" in numbers
    first = contact.summary_lines()[0]
    assert first[:1].upper() + first[1:] in numbers  # the finding, in the report's words
    for verdict in ("would tip", "would slide", "Run completed", "Ran to the end"):
        assert verdict not in numbers, verdict


def test_the_demand_plot_is_contact_samples_at_its_kept_samples():
    result = simulate(_circle(10.0, duration=2.0))
    spec = next(p for p in PLOTS if p.key == "demand")
    assert spec.title == "Friction demand |F|/(μN)"
    idx = kept_indices(result, spec)
    t, *series = plot_series(result, spec)
    expected = contact_samples(result, idx)
    assert np.array_equal(t, expected.t)
    for wheel in range(3):
        shown, demand = series[wheel], expected.demand[wheel]
        finite = np.isfinite(demand)
        assert np.array_equal(shown[finite], demand[finite])
        assert np.isnan(shown[~finite]).all()  # a lifted wheel's infinite demand is a gap
    assert np.all(series[3] == 1.0) and spec.series[3].dash  # the limit, dashed
    assert np.isnan(series[4]).all()  # a rolling run used no friction of its own
    data = plot_data_from_result(result)
    assert len(data.demand[0]) <= POINT_BUDGET + 2


def test_the_demand_plot_of_a_friction_run_draws_the_friction_used():
    """docs/physics.md §11: beside the demand (what rolling would need) the friction the plant used."""
    result = simulate(_circle(10.0, duration=1.0).model_copy(update={"plant": FrictionPlant()}))
    spec = next(p for p in PLOTS if p.key == "demand")
    assert spec.series[4].label == "friction used (most used wheel)"
    assert len(spec.series) == 8 and all("lifted" in s.label for s in spec.series[5:])  # then each wheel's lift bar
    idx = kept_indices(result, spec)
    _, *series = plot_series(result, spec)
    used = result.friction_used[idx]
    assert np.array_equal(series[4], used.max(axis=1)) and np.nanmax(series[4]) <= 1.0 + 1e-12
    assert (series[4] > used[:, 0]).any()  # where a rear wheel used more than the front (docs/physics.md §11)
    assert np.nanmax(series[0]) > 1.0  # the demand of its motion exceeds the grip where it slid


# -- the Robustness folder (issue 11 parts 2, 3) ------------------------------------------------------
def test_robustness_controls_change_the_scenario(session, short_scenario):
    tab, _ = session(short_scenario)
    panel = tab.panel(RobustnessPanel)
    specs = field_specs(Robustness)
    assert set(panel.controls) == set(specs)  # every declared field has its control, labelled by it
    assert all(panel.controls[name].label == spec.title for name, spec in specs.items())
    limit = panel.limits["tau_f_max"]
    assert limit.unset.value and limit.control.disabled  # unlimited by default
    set_value(limit.unset, False)
    set_value(limit.control, 2.5)
    set_value(panel.noise["noise_position"], 0.01)
    set_value(panel.seed, 7)
    assert tab.wait_idle(10)
    r = _scenario(tab).robustness
    assert (r.tau_f_max, r.noise_position, r.seed) == (2.5, 0.01, 7)
    assert tab.current is not None and np.abs(tab.current.result.tau[:, 0]).max() <= 2.5
    set_value(panel.sliding, True)
    assert tab.wait_idle(10)
    assert _scenario(tab).plant.kind == "friction"
    assert tab.panel(VehiclePanel).plant.selected_kind == "friction"  # the Vehicle folder follows
    tab.form.load(short_scenario)
    assert tab.wait_idle(10)
    assert not panel.sliding.value and panel.limits["tau_f_max"].unset.value
    assert _scenario(tab).robustness == Robustness()


def test_a_torque_limit_shows_commanded_dashed_beside_applied(viser_server, short_scenario):
    limited = short_scenario.model_copy(update={"robustness": Robustness(tau_f_max=0.5)})
    result = simulate(limited)
    spec = next(p for p in PLOTS if p.key == "torques")
    t, applied_f, applied_a, commanded_f, commanded_a = plot_series(result, spec)
    idx = kept_indices(result, spec)
    assert np.array_equal(commanded_f, result.commanded_tau[idx, 0]) and spec.series[2].dash
    assert np.abs(applied_f).max() <= 0.5 < np.abs(commanded_f).max()  # the limit acts: they differ
    _, *unlimited = plot_series(simulate(short_scenario), spec)
    assert np.isnan(unlimited[2]).all() and np.isnan(unlimited[3]).all()  # no limit: nothing extra drawn


def test_slide_markers_follow_the_sliding_wheels_and_stay_bounded(session):
    sliding = Scenario(controller=TrackingController(lam=10.0), plant={"kind": "friction"}, duration=3.0)
    result = simulate(sliding)
    assert result.sliding.any()  # precondition: the friction plant slides at λ = 10 (docs/physics.md §11)
    markers = slip_markers(result, budget=90)
    assert 0 < len(markers.points) <= 90
    wheels = wheel_contact_points(result.scenario.vehicle, np.asarray(result.q))  # (3, N, 2)
    for point, colour in zip(markers.points, markers.colors):
        wheel = SLIP_RGB.index(tuple(int(c) for c in colour))
        near = np.hypot(*(wheels[wheel][result.sliding[:, wheel]] - point[:2]).T).min()
        assert near < 1e-5  # each marker sits on its wheel's track where that wheel slides
    assert slip_markers(simulate(_circle(10.0))).empty  # the rigid plant never slides
    tab, _ = session(sliding)
    assert tab.scene.slips.visible and 0 < len(tab.scene.slips.points) <= MAX_SLIP_MARKERS
    tab.form.load(_circle(2.0))
    assert tab.wait_idle(10)
    assert not tab.scene.slips.visible


# -- exports (issue 11 part 1) ----------------------------------------------------------------------
def test_exports_carry_the_contact_figures():
    import json

    from wmr_core import io as wio

    result = simulate(_circle(10.0, duration=1.0))
    demand = contact_samples(result).demand
    lines = [line for line in wio.result_to_csv(result).splitlines() if not line.startswith("#")]
    header, rows = lines[0].split(","), np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    for wheel, column in enumerate(("demand_front", "demand_rear_right", "demand_rear_left")):
        np.testing.assert_allclose(rows[:, header.index(column)], demand[wheel], rtol=1e-11)
    assert rows[:, header.index("demand_front")].max() > 1.0  # the front wheel exceeds friction, in the file too
    doc = json.loads(wio.result_to_json(result))
    assert doc["summary"]["contact"]["lines"] == result.contact.summary_lines()
    assert not doc["summary"]["contact"]["feasible"]
    front = doc["series"]["demand_front"]
    assert front == [v if np.isfinite(v) else None for v in demand[0].tolist()]


def test_numbers_say_how_long_a_torque_saturated_and_a_wheel_slid():
    limited = simulate(Scenario(robustness=Robustness(tau_f_max=0.5), duration=3.0))
    seconds = limited.summary().robustness.saturated_time["tau_f"]
    assert seconds > 0  # precondition: the limit acts
    shown = numbers_markdown(limited.summary())
    assert "| Saturated τ_f |" in shown and "In the plant: tau_f saturated for" in shown
    sliding = simulate(Scenario(controller=TrackingController(lam=10.0), plant={"kind": "friction"}, duration=2.0))
    front = sliding.summary().robustness.sliding["front"]
    assert front.slides
    shown = numbers_markdown(sliding.summary())
    assert f"| Slides, front wheel | {front.time_sliding * 1e3:.0f} ms from t = {front.first:.2f} s |" in shown
    assert "Peak lateral slip speed" in shown and "front wheel slides for" in shown
    plain = simulate(_circle(2.0))
    assert "Saturated" not in numbers_markdown(plain.summary()) and "Slides," not in numbers_markdown(plain.summary())
