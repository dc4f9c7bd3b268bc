"""The friction plant: the wheels' lateral no-slip constraints become regularised Coulomb forces
(docs/physics.md §11).

The rolling constraints (2), (4), (5) stay; constraints (3) (the front wheel does not slide
sideways) and (1) (the rear axle does not) are replaced by the forces
``F = −μ N tanh(v_lat / v_ε)`` across each wheel, with the static normal loads of
:func:`wmr_core.contact.static_loads` (load transfer is not fed back into the sliding motion).
Two velocity states are added, the lateral velocity ``v`` of c and the yaw rate ``ω``; the compiled
step is :func:`wmr_core.kernel.friction_rates`.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from ..contact import static_loads
from ..controllers.base import ModelName
from ..fields import quantity
from ..params import VehicleParams
from .base import PLANTS, PlantBase

__all__ = ["FrictionPlant", "FC", "friction_constants", "PLANT_RIGID", "PLANT_FRICTION", "SLIDE_FACTOR"]

#: The kernel's plant modes.
PLANT_RIGID = 0
PLANT_FRICTION = 1

#: A wheel counts as sliding when its lateral slip speed exceeds ``SLIDE_FACTOR v_ε``: its force
#: is then ``tanh(3) = 99.5 %`` of the Coulomb limit μN.
SLIDE_FACTOR = 3.0


class _FrictionConstantIndex(NamedTuple):
    m: int  # total mass (lumped at c, the paper's mass matrix (12))
    a_f: int  # I_f / r_f²
    beta: int  # (I_r + I_l) / r_w²
    delta: int  # (I_r - I_l) d / r_w²
    j_w: int  # J' + (I_r + I_l) d²/r_w² - J_f1 (yaw row after eliminating α̈)
    inv_j_f1: int
    inv_r_f: int
    inv_r_w: int
    l_f: int
    l_r: int
    d: int
    mun_f: int  # μ_f N_f, the front wheel's Coulomb limit [N]
    mun_r: int  # μ_r (N_r + N_l), the rear axle's [N]
    inv_v_eps: int


#: Index of each entry in :func:`friction_constants`.
FC = _FrictionConstantIndex(*range(14))


def friction_constants(vehicle: VehicleParams, v_eps: float) -> np.ndarray:
    """The constants of the compiled friction step (:data:`FC`) for ``vehicle`` (payload included)."""
    v = vehicle
    loads = static_loads(v)
    mu_f, mu_r, mu_l = v.wheel_mu
    values = {
        "m": v.m,
        "a_f": v.I_f / v.r_f**2,
        "beta": (v.I_r + v.I_l) / v.r_w**2,
        "delta": (v.I_r - v.I_l) * v.d / v.r_w**2,
        "j_w": v.J_prime + (v.I_r + v.I_l) * v.d**2 / v.r_w**2 - v.J_f1,
        "inv_j_f1": 1.0 / v.J_f1,
        "inv_r_f": 1.0 / v.r_f,
        "inv_r_w": 1.0 / v.r_w,
        "l_f": v.l_f,
        "l_r": v.l_r,
        "d": v.d,
        "mun_f": mu_f * max(float(loads[0]), 0.0),
        "mun_r": mu_r * max(float(loads[1]), 0.0) + mu_l * max(float(loads[2]), 0.0),
        "inv_v_eps": 1.0 / v_eps,
    }
    return np.array([values[name] for name in FC._fields], dtype=np.float64)


@PLANTS.register
class FrictionPlant(PlantBase):
    """The wheels may slide sideways: regularised Coulomb friction across each wheel (docs/physics.md §11).

    The multipliers are reported from ``model``'s closed forms on the recorded motion, as for the
    rigid plant (they are the forces a rolling robot would need); the lateral slip speeds and
    where each wheel slides are in :attr:`wmr_core.results.SimulationResult.slip`.
    """

    kind: Literal["friction"] = "friction"
    model: ModelName = Field("exact", description="closed forms that report λ1..λ5 (docs/physics.md §2, §3)")
    v_eps: float = quantity(
        0.01,
        label="Slip speed v_ε",
        unit="m/s",
        hint="regularisation of Coulomb friction: F = −μN tanh(v_lat/v_ε); stable at 1 ms steps for v_ε ≥ 3 mm/s",
        ge=3e-3,
        le=1.0,
        gui_min=3e-3,
        gui_max=0.1,
        step=1e-3,
    )

    def vehicle(self, vehicle: VehicleParams, payload: float) -> VehicleParams:
        """The scenario's vehicle carrying ``payload`` at c, as for the rigid plant."""
        return vehicle.with_payload(payload) if payload > 0.0 else vehicle

    @property
    def reported_model(self) -> ModelName:
        return self.model

    def kernel_plant(self, vehicle: VehicleParams, payload: float) -> tuple[int, np.ndarray]:
        return PLANT_FRICTION, friction_constants(self.vehicle(vehicle, payload), self.v_eps)
