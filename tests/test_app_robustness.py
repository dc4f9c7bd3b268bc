"""The lab's robustness lesson, as a user sees it (issue 11 in the app) and the controls built from the fields.

Real short runs through a real :class:`app.session.Session` on a fake client (no browser): the
Vehicle, Initial error and Duration controls come from the fields' declarations; the Numbers text,
the status and the notification tell a run the rolling model forbids (docs/physics.md §10); the
friction demand plot is :func:`wmr_core.contact.contact_samples` at its kept samples.
"""

from __future__ import annotations

from typing import Any

import pytest

from app.panels import InitialErrorPanel, VehiclePanel
from app.session import Session
from tests.app_fakes import FakeClient
from wmr_core import Scenario, VehicleParams
from wmr_core.fields import field_specs
from wmr_core.scenario import InitialError


def make_session(server: Any, scenario: Scenario | None = None) -> tuple[Session, FakeClient]:
    client: Any = FakeClient(server)  # what a Session uses of viser.ClientHandle
    session = Session(client, scenario if scenario is not None else Scenario())
    assert session.wait_idle(20)
    return session, client


# -- controls built from the fields (issue 9) -----------------------------------------------------
def test_vehicle_controls_are_the_vehicle_fields(viser_server, short_scenario):
    session, _ = make_session(viser_server, short_scenario)
    try:
        vehicle = session.panel(VehiclePanel)
        specs = field_specs(VehicleParams)
        assert set(vehicle.sliders) == set(specs)  # every numeric field, the contact ones included
        for name, spec in specs.items():
            control = vehicle.sliders[name]
            assert control.label == spec.title
            assert (control.min, control.max) == (spec.gui_min, spec.gui_max), name
        assert vehicle.sliders["m1"].label == "Frame mass m1 [kg]"  # today's labels
        assert vehicle.payload.label == "Payload [kg]" and vehicle.payload.max == 100.0
        initial = session.panel(InitialErrorPanel)
        for name, spec in field_specs(InitialError).items():
            assert getattr(initial, name).label == spec.title
            assert (getattr(initial, name).min, getattr(initial, name).max) == (spec.gui_min, spec.gui_max)
        duration = session.trajectory.duration
        assert (duration.label, duration.min, duration.max, duration.step) == ("Duration [s]", 1.0, 60.0, 0.5)
    finally:
        session.close()


def test_a_fields_declared_range_shows_in_its_control(viser_server, short_scenario, monkeypatch):
    """Change the declaration, not the panel: the control follows (the panel repeats no range)."""
    for model, name in ((VehicleParams, "l_f"), (InitialError, "heading"), (Scenario, "duration")):
        extra = model.model_fields[name].json_schema_extra
        assert isinstance(extra, dict)
        monkeypatch.setitem(extra, "gui_max", 1.25)
        monkeypatch.setitem(extra, "label", f"changed {name}")
    session, _ = make_session(viser_server, short_scenario)
    try:
        assert session.panel(VehiclePanel).sliders["l_f"].max == 1.25
        assert session.panel(VehiclePanel).sliders["l_f"].label == "changed l_f [m]"
        assert session.panel(InitialErrorPanel).heading.max == 1.25
        assert session.trajectory.duration.label == "changed duration [s]"
    finally:
        session.close()


def test_vehicle_and_contact_controls_change_the_scenario(viser_server, short_scenario):
    session, _ = make_session(viser_server, short_scenario)
    try:
        vehicle = session.panel(VehiclePanel)
        vehicle.sliders["h"].value = 0.5
        vehicle.sliders["mu"].value = 0.9
        assert session.wait_idle(10)
        v = session.current.scenario.vehicle
        assert (v.h, v.mu, v.mu_front) == (0.5, 0.9, None)
        front = vehicle.same_as_mu["mu_front"]
        assert front.slider.disabled and front.slider.value == pytest.approx(0.9)  # shows μ while "same as μ"
        front.same.value = False
        front.slider.value = 0.3
        assert session.wait_idle(10)
        assert session.current.scenario.vehicle.wheel_mu == (0.3, 0.9, 0.9)
        front.same.value = True
        assert session.wait_idle(10)
        assert session.current.scenario.vehicle.mu_front is None
        session.form.load(short_scenario.model_copy(update={"vehicle": VehicleParams(mu_rear=0.4)}))
        assert session.wait_idle(10)
        rear = vehicle.same_as_mu["mu_rear"]
        assert not rear.same.value and not rear.slider.disabled and rear.slider.value == pytest.approx(0.4)
        assert vehicle.same_as_mu["mu_front"].same.value
    finally:
        session.close()
