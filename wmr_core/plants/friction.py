"""The friction plant: the wheels' lateral no-slip constraints become regularised Coulomb forces
(docs/physics.md §11).

The rolling constraints (2), (4), (5) stay; constraints (3) (the front wheel does not slide
sideways) and (1) (the rear axle does not) are replaced by the forces
``F = −μ N tanh(v_lat / v_ε)`` across each wheel, with the static normal loads of
:func:`wmr_core.contact.static_loads` (load transfer is not fed back into the sliding motion).
Two velocity states are added, the lateral velocity ``v`` of c and the yaw rate ``ω``; the compiled
right-hand side is :func:`wmr_core.kernel.friction_rates`. Where the slip is stiff (``FC.stiffness``
times the plant step above :data:`wmr_core.kernel.STIFF_ABOVE`) the kernel steps it with a
Rosenbrock W-method, elsewhere with RK4 (docs/physics.md §11 "Integration").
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
    stiffness: int  # the fastest rate of the slip dynamics in stick, max over α of eig(W K) [1/s]


#: Index of each entry in :func:`friction_constants`.
FC = _FrictionConstantIndex(*range(15))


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
    values["stiffness"] = _slip_stiffness(values, v_eps)
    return np.array([values[name] for name in FC._fields], dtype=np.float64)


def _slip_stiffness(c: dict[str, float], v_eps: float) -> float:
    """The fastest decay rate [1/s] of the slip speeds in stick, ``max eig(G M⁻¹ Gᵀ diag(μN)/v_ε)``
    over steering angles up to 1.55 rad (docs/physics.md §11): the stiffness a step has to take.

    ``W = G M⁻¹ Gᵀ`` is symmetric positive definite and ``K = diag(μN)/v_ε`` non-negative, so the
    eigenvalues of ``W K`` are real and non-negative; the larger one of the 2x2 in closed form, with
    the kernel's own inverse mass matrix on an array of angles.
    """
    from .._jit import uncompiled
    from ..kernel import _friction_inverse_mass

    cf = np.array([c.get(name, 0.0) for name in FC._fields], dtype=np.float64)
    alpha = np.linspace(-1.55, 1.55, 63)
    sa, ca = np.sin(alpha), np.cos(alpha)
    i11, i12, i13, i22, i23, i33 = uncompiled(_friction_inverse_mass)(cf, sa, ca)
    l_f, l_r = c["l_f"], c["l_r"]
    gf0, gf1, gf2 = -sa, ca, l_f * ca
    mf = (i11 * gf0 + i12 * gf1 + i13 * gf2, i12 * gf0 + i22 * gf1 + i23 * gf2, i13 * gf0 + i23 * gf1 + i33 * gf2)
    mr = (i12 - l_r * i13, i22 - l_r * i23, i23 - l_r * i33)
    wff = gf0 * mf[0] + gf1 * mf[1] + gf2 * mf[2]
    wfr = gf0 * mr[0] + gf1 * mr[1] + gf2 * mr[2]
    wrr = mr[1] - l_r * mr[2]
    kf, kr = c["mun_f"] / v_eps, c["mun_r"] / v_eps
    trace = wff * kf + wrr * kr
    det = (wff * wrr - wfr * wfr) * kf * kr
    return float(np.max(0.5 * trace + np.sqrt(np.maximum(0.25 * trace**2 - det, 0.0))))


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
        hint="regularisation of Coulomb friction: F = −μN tanh(v_lat/v_ε); the stiff slip is stepped implicitly, converged down to 3 mm/s",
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
