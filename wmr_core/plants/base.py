"""What every plant model is: a frozen pydantic model that tells the compiled loop what it simulates.

A plant kind (one module of :mod:`wmr_core.plants`) has a literal ``kind``, its own parameters,
and implements :meth:`PlantBase.vehicle` (the vehicle the plant simulates, payload included) and
:attr:`PlantBase.reported_model` (the closed forms that report the constraint multipliers). The
simulation reads the kernel's plant constants through :meth:`PlantBase.constants` only.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..controllers.base import ModelName
from ..params import VehicleParams
from ..registry import Registry

__all__ = ["PLANTS", "PlantBase"]

#: The extra constants of a plant mode that needs none.
_NO_CONSTANTS = np.zeros(1)


class PlantBase(BaseModel):
    """A plant model. Subclasses add ``kind: Literal["..."] = "..."`` and their parameters."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: str  # each kind narrows it to its literal

    def vehicle(self, vehicle: VehicleParams, payload: float) -> VehicleParams:
        """The vehicle this plant simulates, given the scenario's vehicle and a payload [kg] the
        controller does not know (docs/physics.md §9)."""
        raise NotImplementedError(f"{type(self).__name__} does not say which vehicle it simulates")

    @property
    def reported_model(self) -> ModelName:
        """Which closed forms report the multipliers λ1..λ5 (docs/physics.md §2, §3)."""
        raise NotImplementedError(f"{type(self).__name__} does not say how its multipliers are reported")

    def check(self, vehicle: VehicleParams, payload: float) -> None:
        """Raise a :class:`~wmr_core.errors.ScenarioError` when this plant cannot simulate ``vehicle``."""
        if self.reported_model == "paper":
            self.vehicle(vehicle, payload).require_paper_model()

    def constants(self, vehicle: VehicleParams, payload: float) -> np.ndarray:
        """The reduced constants the kernel's plant steps with (:data:`wmr_core.reduced.RC`)."""
        return self.vehicle(vehicle, payload).reduced_constants()

    def kernel_plant(self, vehicle: VehicleParams, payload: float) -> tuple[int, np.ndarray]:
        """The kernel's plant mode and that mode's extra constants (docs/physics.md §11); the rigid
        plant's mode (0) needs none."""
        return 0, _NO_CONSTANTS


#: The registered plant models (each kind's module decorates its class with ``@PLANTS.register``).
PLANTS: Registry[PlantBase] = Registry("plant")
