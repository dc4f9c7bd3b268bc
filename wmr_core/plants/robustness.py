"""Actuator limits and sensor noise (docs/physics.md §11): what the paper's controller is not told.

One model, :class:`Robustness`, is the scenario's ``robustness`` field; the GUI's Robustness folder
is built from :func:`wmr_core.fields.field_specs` of it. Limits act in the plant (the controller
still computes the torques it wants; the result keeps both), noise on what the controller measures.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from .._jit import compiled
from ..fields import quantity

__all__ = ["Robustness", "NOISE_FIELDS", "NO_NOISE"]

#: The measured state entries that get noise, in kernel order (x, y, θ, α, u, α̇) and their field.
NOISE_FIELDS = (
    "noise_position",
    "noise_position",
    "noise_heading",
    "noise_steering",
    "noise_speed",
    "noise_steering_rate",
)

#: The noise array of a noiseless run (one row: the kernel then measures the true state).
NO_NOISE = np.zeros((1, 6))


def _limit(label: str, unit: str, hint: str, hi: float, gui_max: float, step: float) -> Any:
    return quantity(
        None,
        label=label,
        unit=unit,
        hint=hint + "; None: unlimited",
        gt=0.0,
        le=hi,
        gui_min=step,
        gui_max=gui_max,
        step=step,
    )


def _sigma(label: str, unit: str, hint: str, hi: float, gui_max: float, step: float) -> Any:
    return quantity(0.0, label=label, unit=unit, hint=hint, ge=0.0, le=hi, gui_min=0.0, gui_max=gui_max, step=step)


class Robustness(BaseModel):
    """Actuator limits (applied in the plant) and Gaussian sensor noise (on the controller's measurement)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tau_f_max: float | None = _limit(
        "Drive torque limit |τ_f|", "N m", "saturation of the drive torque", 1e4, 50.0, 0.5
    )
    tau_alpha_max: float | None = _limit(
        "Steering torque limit |τ_α|", "N m", "saturation of the steering torque", 1e4, 5.0, 0.05
    )
    steering_rate_max: float | None = _limit(
        "Steering rate limit |α̇|", "rad/s", "largest steering speed the motor reaches", 100.0, 10.0, 0.1
    )
    noise_position: float = _sigma("Position noise σ", "m", "std. dev. of measured x and y (odometry)", 1.0, 0.05, 1e-3)
    noise_heading: float = _sigma("Heading noise σ", "rad", "std. dev. of the measured heading θ", 1.0, 0.05, 1e-3)
    noise_steering: float = _sigma("Steering noise σ", "rad", "std. dev. of the measured α (encoder)", 1.0, 0.05, 1e-3)
    noise_speed: float = _sigma("Speed noise σ", "m/s", "std. dev. of the measured u (wheel encoder)", 10.0, 0.2, 1e-3)
    noise_steering_rate: float = _sigma(
        "Steering rate noise σ", "rad/s", "std. dev. of the measured α̇", 10.0, 0.5, 1e-3
    )
    seed: int = Field(
        0, ge=0, le=2**63 - 1, description="seed of the noise generator (same seed: same run, bit for bit)"
    )

    @field_validator("seed", mode="before")
    @classmethod
    def _whole_number(cls, value: Any) -> Any:
        """A whole number, strictly: ``true`` or ``"1"`` in a file is refused (as the physical values
        are, :func:`wmr_core.fields.quantity`), while a sweep's ``2.0`` is the seed 2."""
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value)
        if isinstance(value, numbers.Real) and not isinstance(value, bool) and float(value).is_integer():
            return int(float(value))
        raise ValueError(f"should be a whole number, got {value!r}")

    @property
    def noisy(self) -> bool:
        """Whether any measured entry gets noise."""
        return any(getattr(self, name) > 0.0 for name in NOISE_FIELDS)

    def limits(self) -> np.ndarray:
        """``(|τ_f|max, |τ_α|max, |α̇|max)`` for the kernel, ``inf`` where unlimited."""
        return np.array(
            [math.inf if x is None else float(x) for x in (self.tau_f_max, self.tau_alpha_max, self.steering_rate_max)]
        )

    def noise(self, rows: int) -> np.ndarray:
        """The noise added to ``(x, y, θ, α, u, α̇)`` at each of ``rows`` control instants, drawn up front from
        ``numpy.random.default_rng(seed)``; :data:`NO_NOISE` when noiseless."""
        if not self.noisy:
            return NO_NOISE
        sigma = np.array([getattr(self, name) for name in NOISE_FIELDS])
        out = np.empty((rows, 6))
        _scaled_normals(np.random.default_rng(self.seed), sigma, out)
        return out


@compiled
def _scaled_normals(rng: np.random.Generator, sigma: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` with ``rng.standard_normal(out.shape) * sigma``, in place.

    Why compiled: numba's ``Generator.standard_normal`` draws the same numbers as NumPy's (the same
    bit generator and ziggurat) at a lower cost, and the scaling needs no temporary
    (docs/performance-history.md).
    """
    for k in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[k, i] = rng.standard_normal() * sigma[i]
