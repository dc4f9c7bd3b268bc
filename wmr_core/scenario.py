"""What a user sets up: the scenario of one closed-loop run (docs/physics.md §6.3, §9).

Everything a user types or a file holds passes through these pydantic models, so a bad value
is rejected at the edge with a message naming the field. ``Scenario()`` is the lab's default run:
20 s on the paper's circle (R = 2 m) from a lateral offset of +0.3 m, λ = 2, k_s = 30,
ε = 1e-3, 1 kHz control, ``reference`` initial steering rate, rigid plant reporting the exact model.

The controller and the plant are each one of the registered kinds (:mod:`wmr_core.controllers`,
:mod:`wmr_core.plants`), tagged by ``kind``. Older shapes load unchanged: :class:`Scenario` first
passes any mapping through :func:`wmr_core.migrate.migrate` (a controller without ``kind`` is
``"tracking"``, ``"plant_model": m`` is ``"plant": {"kind": "rigid", "model": m}``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .controllers import CONTROLLERS, ControllerConfig, ModelName, TrackingController
from .errors import ScenarioError
from .fields import quantity
from .migrate import VERSION_KEY, json_schema_property, migrate
from .params import VehicleParams
from .plants import PLANTS, PlantConfig, RigidPlant, Robustness
from .trajectories import TRAJECTORIES, CircleTrajectory, Trajectory

__all__ = ["ControllerConfig", "PlantConfig", "InitialError", "Scenario", "MAX_SAMPLES", "MAX_PLANT_STEPS"]

#: Budget of recorded samples (duration × control rate) of one run: bounds memory and time.
MAX_SAMPLES = 1_000_000
#: Budget of RK4 steps of one run (the plant step is at most 1 ms, docs/physics.md §6.3).
MAX_PLANT_STEPS = 2_000_000
#: Longest RK4 step of the plant [s].
MAX_PLANT_STEP = 1e-3
#: Largest initial steering rate |α̇(t0)| a user may give [rad/s].
MAX_STEERING_RATE = 100.0


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _list_schema_version(schema: dict[str, Any]) -> None:
    """The scenario's JSON schema lists the version key that :func:`~wmr_core.migrate.migrate` accepts."""
    schema["properties"][VERSION_KEY] = json_schema_property()


class InitialError(_Frozen):
    """The start state's offset from the reference, in the path frame at t0 (docs/physics.md §9).

    ``steering_rate``: ``"reference"`` (the reference's α̇_d(t0)), ``"consistent"`` (α̇*(t0) of
    §6.2 line 4, which reproduces the ideal error curve exactly) or a number [rad/s].
    """

    lateral: float = quantity(
        0.3,
        label="Lateral",
        unit="m",
        hint="offset along the path's left normal at t0",
        ge=-10.0,
        le=10.0,
        gui_min=-1.0,
        gui_max=1.0,
        step=0.01,
    )
    longitudinal: float = quantity(
        0.0,
        label="Longitudinal",
        unit="m",
        hint="offset along the path tangent at t0",
        ge=-10.0,
        le=10.0,
        gui_min=-1.0,
        gui_max=1.0,
        step=0.01,
    )
    heading: float = quantity(
        0.0,
        label="Heading",
        unit="rad",
        hint="heading error at t0 (gives ė0 ≠ 0)",
        ge=-1.5,
        le=1.5,
        gui_min=-0.8,
        gui_max=0.8,
        step=0.01,
    )
    steering_rate: Literal["reference", "consistent"] | float = Field(
        "reference",
        description=f"'reference', 'consistent' or a number [rad/s] within ±{MAX_STEERING_RATE:g}",
    )

    @field_validator("steering_rate")
    @classmethod
    def _finite_rate(cls, rate: str | float) -> str | float:
        if not isinstance(rate, str) and not (math.isfinite(rate) and abs(rate) <= MAX_STEERING_RATE):
            raise ScenarioError(
                "steering_rate",
                f"must be 'reference', 'consistent' or a number within ±{MAX_STEERING_RATE:g} rad/s, got {rate}",
            )
        return rate


@TRAJECTORIES.depends
@CONTROLLERS.depends
@PLANTS.depends
class Scenario(_Frozen):
    """One closed-loop run: vehicle, reference, controller, start, plant, payload and limits."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=_list_schema_version)

    vehicle: VehicleParams = VehicleParams()
    trajectory: Trajectory = CircleTrajectory()
    controller: ControllerConfig = TrackingController()
    initial: InitialError = InitialError()
    duration: float = quantity(
        20.0, label="Duration", unit="s", hint="run length", gt=0.0, le=600.0, gui_min=1.0, gui_max=60.0, step=0.5
    )
    plant: PlantConfig = RigidPlant()
    #: Actuator limits and sensor noise the controller does not know (docs/physics.md §11).
    robustness: Robustness = Robustness()
    payload: float = quantity(
        0.0,
        label="Payload",
        unit="kg",
        hint="mass added to the plant at c; the controller does not know it",
        ge=0.0,
        le=1000.0,
        gui_min=0.0,
        gui_max=100.0,
        step=0.5,
    )
    steering_limit: float = quantity(
        1.55, label="Steering limit |α|", unit="rad", hint="|α| limit", gt=0.0, lt=math.pi / 2
    )

    @model_validator(mode="before")
    @classmethod
    def _migrate(cls, data: Any) -> Any:
        """Older shapes (and a stated ``schema_version``) become the current one: :func:`wmr_core.migrate.migrate`."""
        return migrate(data) if isinstance(data, Mapping) else data

    @model_validator(mode="after")
    def _within_budget(self) -> Scenario:
        samples = self.n_control_steps + 1
        if samples > MAX_SAMPLES:
            raise ScenarioError(
                "duration",
                f"duration × control rate = {samples} samples exceeds the budget of {MAX_SAMPLES}: allowed "
                f"duration <= {MAX_SAMPLES / self.controller.rate_hz:g} s at {self.controller.rate_hz:g} Hz",
            )
        if self.n_control_steps * self.substeps > MAX_PLANT_STEPS:
            raise ScenarioError(
                "duration", f"the run needs more than {MAX_PLANT_STEPS} plant steps (of at most 1 ms): shorten it"
            )
        return self

    @property
    def plant_model(self) -> ModelName:
        """The model that reports the plant's multipliers (read-only; the field is ``plant``)."""
        return self.plant.reported_model

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.controller.rate_hz

    @property
    def n_control_steps(self) -> int:
        """Number of control periods in the run."""
        return max(1, int(math.floor(self.duration * self.controller.rate_hz + 1e-9)))

    @property
    def substeps(self) -> int:
        """RK4 steps per control period, so that the plant step is at most 1 ms."""
        return max(1, int(math.ceil(self.dt / MAX_PLANT_STEP - 1e-9)))

    def plant_vehicle(self) -> VehicleParams:
        """The vehicle the plant simulates: the scenario's vehicle with the payload as the plant
        carries it (docs/physics.md §9)."""
        return self.plant.vehicle(self.vehicle, self.payload)
