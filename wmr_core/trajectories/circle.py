"""The paper's circle of example (b): centre ``(R, 0)``, start at the origin (docs/physics.md §5b, §9).

``ω > 0`` heads +y and turns clockwise (the paper's case), ``ω < 0`` is its mirror image about the
x axis. The reference heading has the closed form of docs/physics.md §5b when ``R > l_r``; the path
geometry (arc length, tangent, curvature, nearest point) is closed-form as well.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import field_validator, model_validator
from typing_extensions import Self

from ..errors import ScenarioError
from ..fields import quantity
from ..params import VehicleParams
from .base import MAX_SPEED, MIN_SPEED, TRAJECTORIES, ReferenceInvalid, TrajectoryBase, as_time_array, check_duration

__all__ = ["CircleTrajectory", "MAX_OMEGA", "MAX_RADIUS"]

#: Largest circle rate |ω| [rad/s]; ``R|ω|`` is bounded by ``MAX_SPEED`` as well.
MAX_OMEGA = 100.0

#: Largest circle radius [m].
MAX_RADIUS = 1e4


@TRAJECTORIES.register
class CircleTrajectory(TrajectoryBase):
    """The paper's circle: ``x = R(1 − cos ωt)``, ``y = R sin ωt`` (docs/physics.md §5b, §9).

    Centre ``(R, 0)``, start at the origin. For ``ω > 0`` the path heads +y and runs clockwise
    (the paper's case: θ0 > 0, α < 0); ``ω < 0`` is the mirror image about the x axis (heads −y,
    counter-clockwise, both signs flipped). The same formula covers both, since cos is even and
    sin is odd. Speed ``R|ω|``.
    """

    kind: Literal["circle"] = "circle"
    radius: float = quantity(
        2.0,
        label="Radius R",
        unit="m",
        hint=f"R must exceed l_r (docs/physics.md §5b); at most {MAX_RADIUS:g}",
        gt=0.0,
        le=MAX_RADIUS,
        gui_min=0.1,
        gui_max=10.0,
        step=0.05,
    )
    omega: float = quantity(
        1.0,
        label="Angular rate ω",
        unit="rad/s",
        hint=f"> 0 clockwise (the paper's case), < 0 mirrored; 0 is invalid; within ±{MAX_OMEGA:g}, "
        f"the speed R|ω| {MIN_SPEED:g} to {MAX_SPEED:g} m/s",
        ge=-MAX_OMEGA,
        le=MAX_OMEGA,
        gui_min=-3.0,
        gui_max=3.0,
        step=0.05,
    )

    @field_validator("omega")
    @classmethod
    def _omega_nonzero(cls, value: float) -> float:
        if value == 0.0:
            raise ScenarioError(
                "omega",
                f"must be nonzero (a circle with omega = 0 never moves); allowed 0 < |omega| <= {MAX_OMEGA:g} rad/s",
            )
        return value

    @model_validator(mode="after")
    def _speed_in_range(self) -> Self:
        # Derived bound: R and ω are each bounded, their product (the speed) must be too.
        speed = self.speed
        if not MIN_SPEED <= speed <= MAX_SPEED:
            lo, hi = MIN_SPEED / self.radius, min(MAX_OMEGA, MAX_SPEED / self.radius)
            raise ScenarioError(
                "omega",
                f"the speed R|omega| = {speed:.3g} m/s must be within {MIN_SPEED:g} to {MAX_SPEED:g} m/s: "
                f"with R = {self.radius:g} m, allowed |omega| is {lo:.3g} to {hi:.3g} rad/s",
            )
        return self

    @property
    def speed(self) -> float:
        """Path speed ``R|ω|`` [m/s]."""
        return self.radius * abs(self.omega)

    @property
    def end_time_hint(self) -> float | None:
        """Time for one lap, ``2π/|ω|``."""
        return 2.0 * math.pi / abs(self.omega)

    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t`` (closed form); shape ``(4, *t.shape, 2)``."""
        t = as_time_array(t)
        R, w = self.radius, self.omega
        wt = w * t
        c, s = np.cos(wt), np.sin(wt)
        # written into one preallocated array: the kernel samples 20 001 instants per run
        out = np.empty((4,) + t.shape + (2,))
        np.multiply(R, 1.0 - c, out=out[0, ..., 0])
        np.multiply(R, s, out=out[0, ..., 1])
        for n, (x_term, y_term) in enumerate(((s, c), (c, -s), (-s, -c)), start=1):
            np.multiply(R * w**n, x_term, out=out[n, ..., 0])  # the n-th derivatives
            np.multiply(R * w**n, y_term, out=out[n, ..., 1])
        return out

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time (the cheap call the heading integration, eq. (18), makes)."""
        R, w = self.radius, self.omega
        return np.array([R * w * math.sin(w * t), R * w * math.cos(w * t)])

    def closed_form_heading(self, vehicle: VehicleParams, t: np.ndarray) -> np.ndarray | None:
        """θ_d = ±(π/2 + θ0) − ωt with sin θ0 = l_r/R (docs/physics.md §5b); ``None`` unless R > l_r.

        The sign follows ω (the mirror image for ω < 0). With R <= l_r there is no steady
        solution; the integration of eq. (18) still gives a pose.
        """
        if self.radius <= vehicle.l_r:
            return None
        theta0 = math.asin(vehicle.l_r / self.radius)
        return math.copysign(0.5 * math.pi + theta0, self.omega) - self.omega * np.asarray(t, dtype=np.float64)

    def arc_length(self, t: Any) -> np.ndarray:
        """s(t) = R|ω| t (closed form)."""
        return self.speed * as_time_array(t)

    def tangent_angle(self, t: Any) -> np.ndarray:
        """ψ = atan2(ω cos ωt, ω sin ωt), the direction of r' = Rω(sin ωt, cos ωt)."""
        wt = self.omega * as_time_array(t)
        return np.arctan2(self.omega * np.cos(wt), self.omega * np.sin(wt))

    def curvature(self, t: Any) -> np.ndarray:
        """κ = −sign(ω)/R: ω > 0 turns clockwise (right)."""
        return np.full(np.shape(as_time_array(t)), -math.copysign(1.0, self.omega) / self.radius)

    def nearest_time(self, points: Any, t_guess: Any) -> np.ndarray:
        """Closed form: the point's angle about the centre, φ = atan2(y, R − x), and the lap nearest
        ``t_guess``: ``t = (φ + 2πk)/ω``. A point at the centre has every circle point nearest; then φ = 0."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        phi = np.arctan2(p[:, 1], self.radius - p[:, 0])
        t0 = phi / self.omega
        period = 2.0 * math.pi / abs(self.omega)
        guess = np.broadcast_to(np.asarray(t_guess, dtype=float).reshape(-1), t0.shape)
        return t0 + period * np.round((guess - t0) / period)

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` unless ``R > l_r`` (docs/physics.md §5b) and the speed is not ~0.

        On the circle ``sin θ0 = l_r/R``: the centre is the instantaneous centre of rotation on the
        rear-axle line, at distance ``√(R² − l_r²)`` from the axle midpoint (docs/physics.md §5b).
        """
        check_duration(duration)
        if self.radius <= vehicle.l_r:
            raise ReferenceInvalid(
                "trajectory.radius",
                f"circle radius R={self.radius:g} m must exceed l_r={vehicle.l_r:g} m (docs/physics.md §5b): "
                "the heading equation (1) needs sin(theta0) = l_r/R < 1",
            )
        if self.speed < MIN_SPEED:
            raise ReferenceInvalid(
                "trajectory.omega",
                f"circle reference speed R|omega|={self.speed:.3g} m/s is below {MIN_SPEED:g} m/s (docs/physics.md §6.1)",
            )
