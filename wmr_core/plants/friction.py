"""The friction plant: the wheels may slide, spin and lock (docs/physics.md §11).

The rear wheels' rolling constraints (4), (5) stay; the front wheel's rolling (2) and the lateral
constraints (3) and (1) are replaced by regularised Coulomb forces: a friction circle at the front
wheel, ``F = −μN tanh(|s|/v_ε) s/|s|`` on its longitudinal and lateral slip, and ``−μN tanh(s3/v_ε)``
across the rear axle, with the normal loads the plant's own forces make (the contact report's
balances, :func:`wmr_core.kernel.friction_loads`; a lifted wheel has no grip). Three velocity states
are added, the lateral velocity ``v`` of c, the yaw rate ``ω`` and the front wheel's spin rate; the
compiled right-hand side is :func:`wmr_core.kernel.friction_rates`. Where the slip is stiff
(``FC.stiffness`` times the plant step above :data:`wmr_core.kernel.STIFF_ABOVE`: every grip but the
softest) the kernel steps it with a Rosenbrock W-method, elsewhere with RK4 (docs/physics.md §11
"Integration").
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
    mun_f: int  # μ_f N_f with the static load [N] (the stiffness estimate)
    mun_r: int  # μ_r (N_r + N_l), the rear axle's [N]
    inv_v_eps: int
    stiffness: int  # the fastest rate of the slip dynamics in stick, max over α of eig(W K) [1/s]
    r_f: int
    inv_i_f: int  # 1 / I_f: the front wheel spins freely under its torque and the ground's force
    i11: int  # the constant inverse mass matrix of (u, v, ω) with the front spin free (i12 = i23 = 0)
    i13: int
    i22: int
    i33: int
    mg: int  # the loads' balances (docs/physics.md §10): m g, the static front load and left-minus-right
    front_static: int
    lateral_static: int
    h_la: int  # h / l_a
    h_d: int  # h / d
    mu_f: int
    mu_r: int


#: Index of each entry in :func:`friction_constants`.
FC = _FrictionConstantIndex(*range(28))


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
        "r_f": v.r_f,
        "inv_i_f": 1.0 / v.I_f,
        "mg": v.m * v.g,
        "front_static": float(loads[0]),
        "lateral_static": float(loads[2] - loads[1]),
        "h_la": v.h / v.l_a,
        "h_d": v.h / v.d,
        "mu_f": mu_f,
        "mu_r": mu_r,
    }
    a11, a13, a22, a33 = values["m"] + values["beta"], values["delta"], values["m"], values["j_w"]
    det = a11 * a33 - a13 * a13
    values.update(i11=a33 / det, i13=-a13 / det, i22=1.0 / a22, i33=a11 / det)
    values["stiffness"] = _slip_stiffness(values, v_eps)
    return np.array([values[name] for name in FC._fields], dtype=np.float64)


def _slip_stiffness(c: dict[str, float], v_eps: float) -> float:
    """The fastest decay rate [1/s] of the slip speeds in stick, ``max eig(W K)`` over steering angles
    up to 1.55 rad (docs/physics.md §11): the stiffness a step has to take. ``W = Vᵀ B`` maps the
    three friction forces to the rates of the three slip speeds (the front wheel's spin adds
    ``r_f²/I_f`` to its longitudinal one), ``K = diag(μN_f, μN_f, μN_r)/v_ε``; an upper bound (the
    trace)."""
    alpha = np.linspace(-1.55, 1.55, 63)
    sa, ca = np.sin(alpha), np.cos(alpha)
    l_f, l_r = c["l_f"], c["l_r"]
    inv_mass = np.array([[c["i11"], 0.0, c["i13"]], [0.0, c["i22"], 0.0], [c["i13"], 0.0, c["i33"]]])
    g = np.stack(
        (
            np.stack((ca, sa, l_f * sa), axis=-1),
            np.stack((-sa, ca, l_f * ca), axis=-1),
            np.broadcast_to([0.0, 1.0, -l_r], (alpha.size, 3)),
        ),
        axis=1,
    )
    w = g @ inv_mass @ np.swapaxes(g, 1, 2)
    w[:, 0, 0] += c["r_f"] ** 2 * c["inv_i_f"]
    k = np.array([c["mun_f"], c["mun_f"], c["mun_r"]]) / v_eps
    # the eigenvalues are those of K^½ W K^½ (symmetric, positive semi-definite): the trace bounds
    # the largest within a factor of 3 and costs nothing
    return float(np.max(np.einsum("aii,i->a", w, k)))


@PLANTS.register
class FrictionPlant(PlantBase):
    """The wheels may slide: a friction circle at the front wheel, regularised Coulomb friction across
    the rear axle, loads from the plant's own forces (docs/physics.md §11).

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
