"""The rigid plant: the reduced rigid-body dynamics of docs/physics.md §4, payload rigidly at c (§9)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..controllers.base import ModelName
from ..params import VehicleParams
from .base import PLANTS, PlantBase

__all__ = ["RigidPlant"]


@PLANTS.register
class RigidPlant(PlantBase):
    """Rigid bodies, rolling without slipping; a payload is a mass at c added to the main body.

    ``model`` decides the reported multipliers (λ2, λ5): ``"exact"`` shifts the paper's closed
    forms (docs/physics.md §2, §3); the motion is the same for equal rear wheels (§4, §9).
    """

    kind: Literal["rigid"] = "rigid"
    model: ModelName = Field("exact", description="model the simulated robot obeys (decides the reported λ2, λ5)")

    def vehicle(self, vehicle: VehicleParams, payload: float) -> VehicleParams:
        """The scenario's vehicle carrying ``payload`` at c (:meth:`VehicleParams.with_payload`)."""
        return vehicle.with_payload(payload) if payload > 0.0 else vehicle

    @property
    def reported_model(self) -> ModelName:
        return self.model
