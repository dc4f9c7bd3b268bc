"""The friction plant: the wheels may slide, spin and lock (docs/physics.md §11).

The rolling constraints (1)-(5) are all replaced by regularised Coulomb forces: a friction circle
at every wheel, ``F_j = −μ_j N_j tanh(|s_j|/v_ε) s_j/|s_j|`` on the wheel's longitudinal and
lateral slip, with the normal loads the plant's own forces make (the contact report's balances,
:func:`wmr_core.kernel.friction_loads`; a lifted wheel has no grip). Five velocity states are
added, the lateral velocity ``v`` of c, the yaw rate ``ω`` and the three wheels' spin rates (the
rear wheels are idle: no torque, no rolling resistance); the compiled right-hand side is
:func:`wmr_core.kernel.friction_rates`. Where the slip is stiff (``FC.stiffness`` times the plant
step above :data:`wmr_core.kernel.STIFF_ABOVE`: every grip but the softest) the kernel steps it
with a Rosenbrock W-method, elsewhere with RK4 (docs/physics.md §11 "Integration").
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

#: A wheel counts as sliding when its slip speed exceeds ``SLIDE_FACTOR v_ε``: its force is then
#: ``tanh(3) = 99.5 %`` of the Coulomb limit μN.
SLIDE_FACTOR = 3.0


class _FrictionConstantIndex(NamedTuple):
    inv_m: int  # 1 / m, the total mass (lumped at c, the paper's mass matrix (12))
    m: int
    j_w: int  # J' - J_f1: the yaw row after eliminating α̈ (the rear spins are states of their own)
    inv_j_w: int
    j_f1: int
    inv_j_f1: int
    l_f: int
    l_r: int
    d: int
    r_f: int
    r_w: int
    i_f: int  # the wheels' spin inertias: each spins under its torque (the rear ones: none) and its ground force
    i_r: int
    i_l: int
    inv_i_f: int
    inv_i_r: int
    inv_i_l: int
    inv_v_eps: int
    stiffness: int  # the fastest rate of the slip dynamics in stick, max over α of eig(W K) [1/s]
    mg: int  # the loads' balances (docs/physics.md §10): m g, the static front load and left-minus-right
    front_static: int
    lateral_static: int
    h_la: int  # h / l_a
    h_d: int  # h / d
    mu_f: int
    mu_r: int
    mu_l: int


#: Index of each entry in :func:`friction_constants`.
FC = _FrictionConstantIndex(*range(len(_FrictionConstantIndex._fields)))


def friction_constants(vehicle: VehicleParams, v_eps: float) -> np.ndarray:
    """The constants of the compiled friction step (:data:`FC`) for ``vehicle`` (payload included)."""
    v = vehicle
    loads = static_loads(v)
    mu_f, mu_r, mu_l = v.wheel_mu
    j_w = v.J_prime - v.J_f1
    values = {
        "inv_m": 1.0 / v.m,
        "m": v.m,
        "j_w": j_w,
        "inv_j_w": 1.0 / j_w,
        "j_f1": v.J_f1,
        "inv_j_f1": 1.0 / v.J_f1,
        "l_f": v.l_f,
        "l_r": v.l_r,
        "d": v.d,
        "r_f": v.r_f,
        "r_w": v.r_w,
        "i_f": v.I_f,
        "i_r": v.I_r,
        "i_l": v.I_l,
        "inv_i_f": 1.0 / v.I_f,
        "inv_i_r": 1.0 / v.I_r,
        "inv_i_l": 1.0 / v.I_l,
        "inv_v_eps": 1.0 / v_eps,
        "mg": v.m * v.g,
        "front_static": float(loads[0]),
        "lateral_static": float(loads[2] - loads[1]),
        "h_la": v.h / v.l_a,
        "h_d": v.h / v.d,
        "mu_f": mu_f,
        "mu_r": mu_r,
        "mu_l": mu_l,
    }
    grips = np.array([mu_f, mu_r, mu_l]) * np.maximum(loads, 0.0)
    values["stiffness"] = _slip_stiffness(values, grips, v_eps)
    return np.array([values[name] for name in FC._fields], dtype=np.float64)


def _slip_stiffness(c: dict[str, float], grips: np.ndarray, v_eps: float) -> float:
    """The fastest decay rate [1/s] of the slip speeds in stick, ``max eig(W K)`` over steering angles
    up to 1.55 rad (docs/physics.md §11): the stiffness a step has to take. ``W = G M⁻¹ Gᵀ`` maps the
    five slip-space forces to the rates of the five slip speeds (``G`` the slips' rows over the
    velocities ``(u, v, ω, φ̇_f, φ̇_r, φ̇_l)``, ``M`` their diagonal mass matrix), ``K = diag(μN_f,
    μN_f, μN_r + μN_l, μN_r, μN_l)/v_ε`` with the static loads; an upper bound (the trace)."""
    alpha = np.linspace(-1.55, 1.55, 63)
    sa, ca = np.sin(alpha), np.cos(alpha)
    l_f, l_r, d, r_f, r_w = c["l_f"], c["l_r"], c["d"], c["r_f"], c["r_w"]
    g = np.zeros((alpha.size, 5, 6))
    g[:, 0, :4] = np.stack((ca, sa, l_f * sa, np.full_like(sa, -r_f)), axis=-1)
    g[:, 1, :3] = np.stack((-sa, ca, l_f * ca), axis=-1)
    g[:, 2, :3] = [0.0, 1.0, -l_r]
    g[:, 3] = [1.0, 0.0, d, 0.0, -r_w, 0.0]
    g[:, 4] = [1.0, 0.0, -d, 0.0, 0.0, -r_w]
    inv_mass = np.array([c["inv_m"], c["inv_m"], c["inv_j_w"], c["inv_i_f"], c["inv_i_r"], c["inv_i_l"]])
    w = np.einsum("aiv,v,ajv->aij", g, inv_mass, g)
    k = np.array([grips[0], grips[0], grips[1] + grips[2], grips[1], grips[2]]) / v_eps
    # the eigenvalues are those of K^½ W K^½ (symmetric, positive semi-definite): the trace bounds
    # the largest within a factor of 5 and costs nothing
    return float(np.max(np.einsum("aii,i->a", w, k)))


@PLANTS.register
class FrictionPlant(PlantBase):
    """The wheels may slide: a friction circle at every wheel, loads from the plant's own forces
    (docs/physics.md §11).

    The multipliers are reported from ``model``'s closed forms on the recorded motion, as for the
    rigid plant (they are the forces a rolling robot would need: the contact report's demand); the
    plant's own forces, loads and the friction each wheel used are
    :attr:`~wmr_core.results.SimulationResult.friction_forces`, ``plant_loads`` and ``friction_used``.
    """

    kind: Literal["friction"] = "friction"
    model: ModelName = Field("exact", description="closed forms that report λ1..λ5 (docs/physics.md §2, §3)")
    v_eps: float = quantity(
        0.01,
        label="Slip speed v_ε",
        unit="m/s",
        hint="regularisation of Coulomb friction: F = −μN tanh(|s|/v_ε) at each wheel; the stiff slip is stepped implicitly, converged down to 3 mm/s",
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
