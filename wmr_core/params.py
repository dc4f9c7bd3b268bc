"""Vehicle parameters of the tricycle and the constants derived from them (docs/physics.md §0, §2, §4, §9).

Symbols follow the paper:

========  =====================================================================
``m1``     mass of the vehicle frame [kg]
``J1``     yaw inertia of the frame about its mass centre c [kg m²]
``m_f``    front (steered, driven) wheel mass, fork lumped in [kg]
``m_r``    right rear wheel mass [kg];  ``m_l`` left rear wheel mass [kg]
``I_f``    front wheel spin inertia [kg m²]; ``I_r``, ``I_l`` rear wheels
``J_f1``   front wheel yaw inertia (about a diameter) [kg m²]; ``J_r1``, ``J_l1``
``r_f``    front wheel radius [m];  ``r_w`` rear wheel radius [m]
``l_f``    c to front wheel centre along the body axis [m]
``l_r``    c to rear axle midpoint along the body axis [m]
``d``      half track: rear axle midpoint to each rear wheel [m]
``h``      height of the robot's mass centre above the ground [m] (docs/physics.md §10)
``mu``     friction coefficient of every wheel; ``mu_front``, ``mu_rear`` override it per wheel
``g``      gravity [m/s²]
========  =====================================================================

Derived constants are read-only properties. Where the paper assumes equal rear wheels
(``I = I_r = I_l``), the general forms of docs/physics.md §9 are used, which reduce to the paper's.

Every field is bounded (:data:`MASS_RANGE`, :data:`LENGTH_RANGE`, :data:`MAX_INERTIA`): the ranges
hold any wheeled robot, from a toy to a loaded vehicle, and keep every derived constant (which
divides by ``r_w²``, ``r_f`` and ``l_a``) a finite, normal float. The contact parameters ``h``,
``mu`` (``mu_front``, ``mu_rear``) and ``g`` do not enter the motion; they decide the wheel loads,
the friction demand and tipping (:mod:`wmr_core.contact`, docs/physics.md §10).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict

from .errors import ScenarioError
from .fields import quantity

__all__ = [
    "VehicleParams",
    "PaperModelError",
    "MASS_RANGE",
    "LENGTH_RANGE",
    "MAX_INERTIA",
    "MIN_J_F1",
    "MU_RANGE",
    "GRAVITY_RANGE",
]


class PaperModelError(ScenarioError):
    """The paper's model was asked for a vehicle it does not describe (docs/physics.md §3, §9).

    Parameters
    ----------
    field : str
        The vehicle field that breaks the paper's assumption (``"vehicle.m_l"``); with one
        argument, that argument is the reason and the field is ``"vehicle"``.
    reason : str, optional
        What is wrong and what is allowed.
    """

    def __init__(self, field: str, reason: str | None = None) -> None:
        if reason is None:
            field, reason = "vehicle", field
        super().__init__(field, reason)


#: Allowed masses [kg]: a gram to ten tonnes (a wheel to a loaded vehicle).
MASS_RANGE = (1e-3, 1e4)
#: Allowed lengths [m]: a millimetre to ten metres (a wheel radius to a wheelbase).
LENGTH_RANGE = (1e-3, 10.0)
#: Largest inertia [kg m²]: ten tonnes at one metre.
MAX_INERTIA = 1e4
#: Smallest front-wheel yaw inertia [kg m²]: ``M_r`` is singular at ``J_f1 = 0`` (docs/physics.md §9).
MIN_J_F1 = 1e-6
#: Allowed friction coefficients: ice (about 0.05) is well inside, racing rubber (about 1.7) too.
MU_RANGE = (1e-3, 5.0)
#: Allowed gravity [m/s²]: from a small moon to several times the Earth's.
GRAVITY_RANGE = (0.1, 100.0)


def _mu(label: str, default: float | None, hint: str) -> Any:
    return quantity(
        default, label=label, hint=hint, ge=MU_RANGE[0], le=MU_RANGE[1], gui_min=0.05, gui_max=2.0, step=0.05
    )


def _bounded(
    label: str, unit: str, hint: str, default: float, lo: float, hi: float, gui: tuple[float, float, float]
) -> Any:
    """A field bounded by ``[lo, hi]`` (the model's range) with the vehicle panel's slider ``gui`` = (min, max, step)."""
    return quantity(
        default, label=label, unit=unit, hint=hint, ge=lo, le=hi, gui_min=gui[0], gui_max=gui[1], step=gui[2]
    )


def _mass(label: str, hint: str, default: float, gui: tuple[float, float, float]) -> Any:
    return _bounded(label, "kg", hint, default, *MASS_RANGE, gui)


def _length(label: str, hint: str, default: float, gui: tuple[float, float, float]) -> Any:
    return _bounded(label, "m", hint, default, *LENGTH_RANGE, gui)


def _inertia(label: str, hint: str, default: float, gui: tuple[float, float, float], lo: float = 0.0) -> Any:
    return _bounded(label, "kg m²", hint, default, lo, MAX_INERTIA, gui)


class VehicleParams(BaseModel):
    """The tricycle's physical parameters; defaults are the parameter set of docs/physics.md §0 (a small AGV)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # Labels and GUI ranges are the Vehicle panel's sliders (app/panels/vehicle.py builds them from here).
    m1: float = _mass("Frame mass m1", "mass of the vehicle frame", 50.0, (1.0, 200.0, 0.5))
    J1: float = _inertia(
        "Frame yaw J1", "yaw inertia of the frame about c", 50.0 * (1.0**2 + 0.6**2) / 12.0, (0.0, 50.0, 0.01)
    )
    m_f: float = _mass("Front wheel m_f", "front wheel mass (fork lumped in)", 2.0, (0.1, 20.0, 0.1))
    m_r: float = _mass("Right rear m_r", "right rear wheel mass", 2.0, (0.1, 20.0, 0.1))
    m_l: float = _mass("Left rear m_l", "left rear wheel mass", 2.0, (0.1, 20.0, 0.1))
    I_f: float = _inertia("Front spin I_f", "front wheel spin inertia", 0.01, (0.0, 0.5, 0.001))
    I_r: float = _inertia("Right spin I_r", "right rear wheel spin inertia", 0.01, (0.0, 0.5, 0.001))
    I_l: float = _inertia("Left spin I_l", "left rear wheel spin inertia", 0.01, (0.0, 0.5, 0.001))
    J_f1: float = _inertia(
        "Front yaw J_f1",
        "front wheel yaw inertia (M_r is singular at 0, docs/physics.md §9)",
        0.005,
        (0.0005, 0.5, 0.0005),
        lo=MIN_J_F1,
    )
    J_r1: float = _inertia("Right yaw J_r1", "right rear wheel yaw inertia", 0.005, (0.0, 0.5, 0.0005))
    J_l1: float = _inertia("Left yaw J_l1", "left rear wheel yaw inertia", 0.005, (0.0, 0.5, 0.0005))
    r_f: float = _length("Front radius r_f", "front wheel radius", 0.1, (0.02, 0.5, 0.01))
    r_w: float = _length("Rear radius r_w", "rear wheel radius", 0.1, (0.02, 0.5, 0.01))
    l_f: float = _length("c to front l_f", "c to front wheel centre along the body axis", 0.4, (0.05, 2.0, 0.01))
    l_r: float = _length("c to rear axle l_r", "c to rear axle midpoint along the body axis", 0.3, (0.05, 2.0, 0.01))
    d: float = _length("Half track d", "half track of the rear axle", 0.25, (0.05, 1.0, 0.01))
    # ---- contact (docs/physics.md §10): loads, friction demand, tipping; the motion ignores them ----
    h: float = quantity(
        0.3,
        label="Mass centre height h",
        unit="m",
        hint="height of the robot's mass centre above the ground (load transfer, tipping)",
        ge=0.0,
        le=LENGTH_RANGE[1],
        gui_min=0.0,
        gui_max=1.5,
        step=0.01,
    )
    mu: float = _mu("Friction μ", 0.7, "friction coefficient of every wheel (unless mu_front/mu_rear set)")
    mu_front: float | None = _mu("Friction μ front", None, "front wheel's friction coefficient; None: mu")
    mu_rear: float | None = _mu("Friction μ rear", None, "both rear wheels' friction coefficient; None: mu")
    g: float = quantity(
        9.81,
        label="Gravity g",
        unit="m/s²",
        hint="gravitational acceleration",
        ge=GRAVITY_RANGE[0],
        le=GRAVITY_RANGE[1],
        gui_min=1.0,
        gui_max=25.0,
        step=0.01,
    )

    # ---- symmetry -------------------------------------------------------------------------
    @property
    def rear_wheels_equal(self) -> bool:
        """True when ``m_r == m_l`` and ``I_r == I_l``, the paper model's assumption (docs/physics.md §2, §9)."""
        return self.m_r == self.m_l and self.I_r == self.I_l

    def require_paper_model(self) -> None:
        """Raise :class:`PaperModelError` unless the paper's model describes this vehicle."""
        if self.m_r != self.m_l or self.I_r != self.I_l:
            field = "vehicle.m_l" if self.m_r != self.m_l else "vehicle.I_l"
            raise PaperModelError(
                field,
                "the paper's model needs equal rear wheels (m_r == m_l and I_r == I_l); "
                f"got m_r={self.m_r}, m_l={self.m_l}, I_r={self.I_r}, I_l={self.I_l}. "
                "Use the exact model for unequal rear wheels (docs/physics.md §3, §9).",
            )

    @property
    def wheel_mu(self) -> tuple[float, float, float]:
        """Friction coefficients of the (front, right rear, left rear) wheels (docs/physics.md §10)."""
        front = self.mu if self.mu_front is None else self.mu_front
        rear = self.mu if self.mu_rear is None else self.mu_rear
        return front, rear, rear

    # ---- derived constants (docs/physics.md §0) ------------------------------------------------------
    @property
    def m(self) -> float:
        """Total mass ``m = m1 + m_f + m_r + m_l``."""
        return self.m1 + self.m_f + self.m_r + self.m_l

    @property
    def l_a(self) -> float:
        """Wheelbase ``l_a = l_f + l_r``."""
        return self.l_f + self.l_r

    @property
    def I(self) -> float:  # noqa: E743 - the paper's symbol
        """Rear spin inertia ``I``; the mean of ``I_r`` and ``I_l`` (equal for the paper's model)."""
        return 0.5 * (self.I_r + self.I_l)

    @property
    def k(self) -> float:
        """Wheel mass moment about c along the body axis, ``k = m_f l_f - (m_r + m_l) l_r`` (§0)."""
        return self.m_f * self.l_f - (self.m_r + self.m_l) * self.l_r

    @property
    def J(self) -> float:
        """Yaw inertia about c, ``J = J1 + m_f l_f² + J_f1 + (m_r+m_l)(l_r²+d²) + J_r1 + J_l1`` (§2)."""
        return (
            self.J1
            + self.m_f * self.l_f**2
            + self.J_f1
            + (self.m_r + self.m_l) * (self.l_r**2 + self.d**2)
            + self.J_r1
            + self.J_l1
        )

    @property
    def J_prime(self) -> float:
        """The paper's ``J' = J + 2 l_r k`` (§2; the paper's print assumes m_r = m_l, erratum 6)."""
        return self.J + 2.0 * self.l_r * self.k

    @property
    def J_P(self) -> float:
        """Yaw inertia about the rear-axle midpoint, ``J_P = J' + m l_r²`` (§0, §3)."""
        return self.J_prime + self.m * self.l_r**2

    @property
    def m_e(self) -> float:
        """Effective mass ``m_e = m + (I_r + I_l)/r_w²`` (§4, general form of §9)."""
        return self.m + (self.I_r + self.I_l) / self.r_w**2

    @property
    def J_e(self) -> float:
        """Effective yaw inertia ``J_e = J + 2 l_r k + m l_r² + (I_r + I_l) d²/r_w²`` (§4, §9)."""
        return self.J_P + (self.I_r + self.I_l) * self.d**2 / self.r_w**2

    @property
    def rear_asymmetry(self) -> float:
        """``(m_r - m_l) + (I_r - I_l)/r_w²``, the unequal-rear-wheel term of ``M_uu`` (§9); 0 for the paper."""
        return (self.m_r - self.m_l) + (self.I_r - self.I_l) / self.r_w**2

    @property
    def c1(self) -> float:
        """``c1 = J' + 2 I d²/r_w²`` (§2)."""
        return self.J_prime + 2.0 * self.I * self.d**2 / self.r_w**2

    @property
    def c2(self) -> float:
        """``c2 = l_f m + 2 I l_a/r_w²`` (§2)."""
        return self.l_f * self.m + 2.0 * self.I * self.l_a / self.r_w**2

    @property
    def c3(self) -> float:
        """``c3 = 2 I l_a l_r/r_w²`` (§2)."""
        return 2.0 * self.I * self.l_a * self.l_r / self.r_w**2

    @property
    def c4(self) -> float:
        """``c4 = (r_f/l_a) l_r m + I_f/r_f`` (§2, eq. (20))."""
        return self.r_f / self.l_a * self.l_r * self.m + self.I_f / self.r_f

    @property
    def c5(self) -> float:
        """``c5 = (I_f/r_f) l_f + (r_f/l_a) c1`` (§2, eq. (20))."""
        return self.I_f / self.r_f * self.l_f + self.r_f / self.l_a * self.c1

    @property
    def c6(self) -> float:
        """``c6 = -(I_f/r_f) l_f + (r_f/l_a) c3`` (§2, eq. (20))."""
        return -self.I_f / self.r_f * self.l_f + self.r_f / self.l_a * self.c3

    # ---- variants -------------------------------------------------------------------------
    def with_payload(self, mass: float) -> VehicleParams:
        """The vehicle carrying ``mass`` kg at c: added to ``m1``, ``J1`` scaled in proportion (§9)."""
        if not math.isfinite(mass) or mass < 0.0:
            raise ScenarioError("payload", f"must be a finite mass >= 0 kg, got {mass}")
        scale = (self.m1 + mass) / self.m1
        return self.model_copy(update={"m1": self.m1 + mass, "J1": self.J1 * scale})

    def reduced_constants(self) -> np.ndarray:
        """The constants the reduced model and the kernel read, in the order of :data:`wmr_core.reduced.RC`."""
        from .reduced import RC  # local: reduced imports nothing from here

        values = {
            "m_e": self.m_e,
            "if_rf2": self.I_f / self.r_f**2,
            "je_la2": self.J_e / self.l_a**2,
            "asym_la": 2.0 * self.d * self.rear_asymmetry / self.l_a,
            "J_f1": self.J_f1,
            "jf1_la": self.J_f1 / self.l_a,
            "r_f": self.r_f,
            "inv_r_f": 1.0 / self.r_f,
            "inv_r_w": 1.0 / self.r_w,
            "l_a": self.l_a,
            "inv_l_a": 1.0 / self.l_a,
            "l_r": self.l_r,
            "d": self.d,
        }
        return np.array([values[name] for name in RC._fields], dtype=np.float64)
