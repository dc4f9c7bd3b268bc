"""A new trajectory kind is one declaration: a class and ``TRAJECTORIES.registered`` (docs/physics.md §9).

The ellipse below exists only in this test. Registered, the scenario validates it, ``simulate``
tracks it, the JSON schema and the CLI's ``--trajectory`` list it and the GUI's field specs
describe it; after the ``with`` block it is an unknown kind again, an error naming the field.
In the library the same class is a module of ``wmr_core/trajectories/`` decorated
``@TRAJECTORIES.register`` and imported by the package's ``__init__``, as the built-in kinds are.
"""

from __future__ import annotations

import importlib
import json
import math
import pkgutil
from typing import Any, Literal

import numpy as np
import pytest
from pydantic import TypeAdapter, ValidationError

from wmr_core import TRAJECTORIES, Scenario, TrajectoryBase, describe_error, simulate
from wmr_core.cli import build_parser, main
from wmr_core.fields import field_specs, quantity
from wmr_core.io import scenario_json_schema
from wmr_core.trajectories import Trajectory


class EllipseTrajectory(TrajectoryBase):
    """``r(t) = (a sin ωt, b (1 − cos ωt))``: from the origin heading +x, turning left."""

    kind: Literal["ellipse"] = "ellipse"
    a: float = quantity(3.0, label="Semi-axis a", unit="m", gt=0.5, le=100.0)
    b: float = quantity(2.0, label="Semi-axis b", unit="m", gt=0.5, le=100.0)
    omega: float = quantity(0.5, label="Rate ω", unit="rad/s", gt=0.0, le=2.0, gui_max=1.0)

    def evaluate(self, t: Any) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        w = self.omega
        s, c = np.sin(w * t), np.cos(w * t)
        xs = (self.a * s, self.a * w * c, -self.a * w**2 * s, -self.a * w**3 * c)
        ys = (self.b * (1.0 - c), self.b * w * s, self.b * w**2 * c, -self.b * w**3 * s)
        return np.stack([np.stack([x, y], axis=-1) for x, y in zip(xs, ys)])


ELLIPSE = {"kind": "ellipse", "a": 3.0, "b": 2.0, "omega": 0.5}


def test_the_ellipse_derivatives_are_consistent():
    ellipse, t, h = EllipseTrajectory(), np.linspace(0.0, 12.0, 7), 1e-4
    d = ellipse.evaluate(t)
    for k in range(3):  # central differences of r^(k) match r^(k+1)
        fd = (ellipse.evaluate(t + h)[k] - ellipse.evaluate(t - h)[k]) / (2 * h)
        np.testing.assert_allclose(fd, d[k + 1], atol=1e-6)


def test_a_registered_kind_is_validated_simulated_and_listed(capsys):
    with TRAJECTORIES.registered(EllipseTrajectory):
        assert "ellipse" in TRAJECTORIES.kinds()
        scenario = Scenario.model_validate({"trajectory": ELLIPSE, "duration": 10.0})
        assert isinstance(scenario.trajectory, EllipseTrajectory)
        assert isinstance(TypeAdapter(Trajectory).validate_python(ELLIPSE), EllipseTrajectory)

        result = simulate(scenario)  # the base class's forward check and integrated reference pose
        assert result.status == "completed", result.reason
        e = result.error_norm
        assert e[0] == pytest.approx(scenario.initial.lateral) and e[-1] < 1e-3 * e[0]  # tracked: the error decays
        assert e[result.t >= 5.0].max() < 0.1 * e[0]

        mapping = scenario_json_schema()["properties"]["trajectory"]["discriminator"]["mapping"]
        assert "ellipse" in mapping

        parser = build_parser()  # reads the registry when built
        assert parser.parse_args(["simulate", "--trajectory", "ellipse"]).trajectory == "ellipse"
        assert main(["simulate", "--trajectory", "ellipse", "--duration", "2", "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["status"] == "completed" and summary["final_error"] < summary["peak_error"]

        specs = field_specs(EllipseTrajectory)  # what the GUI builds its controls from
        assert list(specs) == ["a", "b", "omega"] and specs["omega"].gui_max == 1.0

    assert "ellipse" not in TRAJECTORIES.kinds()
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate({"trajectory": ELLIPSE})
    assert describe_error(info.value).startswith("trajectory: ")
    assert "ellipse" not in scenario_json_schema()["properties"]["trajectory"]["discriminator"]["mapping"]
    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--trajectory", "ellipse"])
    assert "invalid choice: 'ellipse'" in capsys.readouterr().err


def test_a_taken_kind_cannot_be_registered_twice():
    class OtherCircle(TrajectoryBase):
        kind: Literal["circle"] = "circle"

        def evaluate(self, t: Any) -> np.ndarray:  # pragma: no cover - never registered
            raise NotImplementedError

    with pytest.raises(ValueError, match="trajectory kind 'circle' is already registered by CircleTrajectory"):
        TRAJECTORIES.register(OtherCircle)
    assert TRAJECTORIES.get("circle").__name__ == "CircleTrajectory"


def test_an_unknown_kind_is_an_error_naming_the_field_at_the_schema_level():
    jsonschema = pytest.importorskip("jsonschema")
    schema = scenario_json_schema()
    jsonschema.validate({"trajectory": {"kind": "circle", "radius": 3.0}}, schema)
    with pytest.raises(jsonschema.ValidationError) as info:
        jsonschema.validate({"trajectory": {"kind": "zigzag"}}, schema)
    assert list(info.value.absolute_path)[:1] == ["trajectory"]
    with pytest.raises(ValidationError) as pyd:
        Scenario.model_validate({"trajectory": {"kind": "zigzag"}})
    line = describe_error(pyd.value)
    assert line.startswith("trajectory: ") and all(kind in line for kind in TRAJECTORIES.kinds())


def test_the_base_class_forward_check_rejects_a_stop():
    """A kind without its own check_forward is still checked: a reference that stops is an error."""

    class Pendulum(TrajectoryBase):  # x = sin t: stops at t = π/2 and turns back
        kind: Literal["pendulum"] = "pendulum"

        def evaluate(self, t: Any) -> np.ndarray:
            t = np.asarray(t, dtype=np.float64)
            zero = np.zeros_like(t)
            rows = (np.sin(t), np.cos(t), -np.sin(t), -np.cos(t))
            return np.stack([np.stack([x, zero], axis=-1) for x in rows])

    with TRAJECTORIES.registered(Pendulum):
        scenario = Scenario.model_validate({"trajectory": {"kind": "pendulum"}, "duration": 3.0})
        with pytest.raises(ValueError, match=r"trajectory: the pendulum reference speed falls to"):
            Pendulum().check_forward(3.0, scenario.vehicle)
        Pendulum().check_forward(math.pi / 2 - 0.1, scenario.vehicle)  # forward all the way


def test_each_built_in_kind_is_one_module_of_the_package():
    """The obvious place: ``wmr_core/trajectories/<kind>.py``, every one imported (so registered) by
    the package, nothing else there but the base module."""
    import wmr_core.trajectories as package

    modules = {info.name for info in pkgutil.iter_modules(package.__path__)}
    assert modules == {"base", *TRAJECTORIES.kinds()}
    for kind in TRAJECTORIES.kinds():
        cls = TRAJECTORIES.get(kind)
        assert cls.__module__ == f"wmr_core.trajectories.{kind}"
        assert getattr(importlib.import_module(cls.__module__), cls.__name__) is getattr(package, cls.__name__)
