"""The straight line: start point, heading, initial speed, constant acceleration (docs/physics.md §5a, §9).

The paper's example (a) (docs/physics.md §5a) is the line from rest, ``v0 = 0, accel = 0.5``. Every
quantity of the path has a closed form here (the heading, the arc length, the nearest point), and
the forward check is on the speed at the end of the run, since ``v0 + a t`` is monotone.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field

from ..fields import quantity
from ..params import VehicleParams
from .base import (
    MAX_EXTENT,
    MAX_SPEED,
    MIN_SPEED,
    TRAJECTORIES,
    Point,
    ReferenceInvalid,
    TrajectoryBase,
    as_time_array,
    check_duration,
    stack_derivatives,
)

__all__ = ["LineTrajectory", "MAX_ACCEL", "MAX_HEADING"]

#: Largest line acceleration [m/s²] (about 5 g).
MAX_ACCEL = 50.0

#: Largest |heading| of a line [rad]: every direction lies within ±π, and an angle up to 100 rad
#: still carries its direction to 1e-14 rad (at 1e300 rad a float cannot tell directions apart).
MAX_HEADING = 100.0


@TRAJECTORIES.register
class LineTrajectory(TrajectoryBase):
    """Straight line ``r(t) = start + (v0 t + a t²/2) (cos h, sin h)`` (docs/physics.md §9 "Trajectories").

    The paper's example (a) (docs/physics.md §5a) is ``v0 = 0, accel = 0.5``: from rest, ``x_d = ½ a t²``.
    """

    kind: Literal["line"] = "line"
    start: Point = Field((0.0, 0.0), description=f"start point (x, y) [m], each within ±{MAX_EXTENT:g}")
    v0: float = quantity(
        1.0,
        label="Initial speed v0",
        unit="m/s",
        hint=f"initial speed, 0 to {MAX_SPEED:g}",
        ge=0.0,
        le=MAX_SPEED,
        gui_min=0.0,
        gui_max=5.0,
        step=0.05,
    )
    accel: float = quantity(
        0.0,
        label="Acceleration a",
        unit="m/s²",
        hint=f"constant acceleration along the line, within ±{MAX_ACCEL:g}; "
        f"the speed v0 + a·duration must stay within {MIN_SPEED:g} to {MAX_SPEED:g} m/s",
        ge=-MAX_ACCEL,
        le=MAX_ACCEL,
        gui_min=-1.0,
        gui_max=2.0,
        step=0.05,
    )
    heading: float = quantity(
        0.0,
        label="Line heading",
        unit="rad",
        hint=f"direction of travel, within ±{MAX_HEADING:g}",
        ge=-MAX_HEADING,
        le=MAX_HEADING,
        gui_min=-math.pi,
        gui_max=math.pi,
        step=0.01,
    )

    @property
    def end_time_hint(self) -> float | None:
        """A line has no natural end."""
        return None

    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t``; shape ``(4, *t.shape, 2)``."""
        t = as_time_array(t)
        e = np.array([math.cos(self.heading), math.sin(self.heading)])
        s = self.v0 * t + 0.5 * self.accel * t**2
        sd = self.v0 + self.accel * t
        r = np.asarray(self.start) + s[..., None] * e
        r1 = sd[..., None] * e
        r2 = np.broadcast_to(self.accel * e, r.shape).copy()
        return stack_derivatives(r, r1, r2, np.zeros_like(r))

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time (the cheap call the heading integration, eq. (18), makes)."""
        speed = self.v0 + self.accel * t
        return np.array([speed * math.cos(self.heading), speed * math.sin(self.heading)])

    def closed_form_heading(self, vehicle: VehicleParams, t: np.ndarray) -> np.ndarray:
        """θ_d = heading, constant: a straight path needs no steering (docs/physics.md §5a)."""
        return np.full(np.shape(t), self.heading)

    def arc_length(self, t: Any) -> np.ndarray:
        """s(t) = ∫₀ᵗ |v0 + a τ| dτ in closed form (past a stop the distance grows again as ½|a|(t − t_stop)²)."""
        t = as_time_array(t)
        t_stop = self.stop_time()
        before = np.minimum(t, t_stop)
        after = np.maximum(t - t_stop, 0.0) if math.isfinite(t_stop) else np.zeros_like(t)
        return self.v0 * before + 0.5 * self.accel * before**2 + 0.5 * abs(self.accel) * after**2

    def tangent_angle(self, t: Any) -> np.ndarray:
        """ψ = the line's heading (wrapped into (−π, π]) while it runs forward."""
        return np.full(np.shape(as_time_array(t)), math.atan2(math.sin(self.heading), math.cos(self.heading)))

    def curvature(self, t: Any) -> np.ndarray:
        """κ = 0: a straight line."""
        return np.zeros(np.shape(as_time_array(t)))

    def nearest_time(self, points: Any, t_guess: Any = None) -> np.ndarray:
        """The foot of the perpendicular, σ = (p − start)·e (clipped to the forward part), and the time
        at which the line has run σ: ``t = 2σ/(v0 + √(v0² + 2aσ))`` (the stable root of ½at² + v0 t = σ)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        e = np.array([math.cos(self.heading), math.sin(self.heading)])
        sigma = np.maximum((p - np.asarray(self.start)) @ e, 0.0)
        if self.accel < 0.0:  # a decelerating line reaches at most v0²/(2|a|)
            sigma = np.minimum(sigma, self.v0**2 / (2.0 * -self.accel))
        root = self.v0 + np.sqrt(np.maximum(self.v0**2 + 2.0 * self.accel * sigma, 0.0))
        return np.where(root > 0.0, 2.0 * sigma / np.where(root > 0.0, root, 1.0), 0.0)

    def stop_time(self) -> float:
        """First t > 0 at which the speed ``v0 + a t`` is zero (``inf`` if never, 0 if at rest)."""
        if self.accel < 0.0:
            return -self.v0 / self.accel
        if self.v0 == 0.0 and self.accel == 0.0:
            return 0.0
        return math.inf

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` if the speed reaches zero in ``(0, duration]``.

        Starting from rest (``v0 = 0``) is allowed when ``accel > 0`` (example (a), docs/physics.md §5a):
        the speed is zero only at t = 0. The speed ``v0 + a t`` is monotone, so the test is on its
        end value: a run that ends below ``MIN_SPEED`` is rejected (stopping, or never starting). The tracking law then needs ε ≳ 0.05 (docs/physics.md §6.2, §9).
        """
        duration = check_duration(duration)
        if self.v0 == 0.0 and self.accel <= 0.0:
            raise ReferenceInvalid(
                "trajectory.accel",
                f"line reference starts from rest with accel={self.accel:g} m/s^2 <= 0: it never moves "
                "forward; give v0 > 0 or accel > 0 (docs/physics.md §9)",
            )
        v_end = self.v0 + self.accel * duration
        if v_end > MAX_SPEED:
            raise ReferenceInvalid(
                "trajectory.accel",
                f"line reference speed reaches {v_end:.4g} m/s by the end of the run (t={duration:g} s), "
                f"above the allowed {MAX_SPEED:g} m/s; allowed accel <= {(MAX_SPEED - self.v0) / duration:.4g} m/s^2 "
                "for this run (docs/physics.md §9)",
            )
        if duration > 0.0 and v_end < MIN_SPEED:
            if self.accel < 0.0:
                raise ReferenceInvalid(
                    "trajectory.accel",
                    f"line reference stops at t={self.stop_time():.4g} s (v0={self.v0:g} m/s, "
                    f"accel={self.accel:g} m/s^2) within the run of {duration:g} s and would then reverse; "
                    "shorten the run or reduce the deceleration (docs/physics.md §6.1, §9)",
                )
            # accel >= 0: the speed only grows, and still never reaches a trackable value
            raise ReferenceInvalid(
                "trajectory.accel",
                f"line reference speed reaches only {v_end:.3g} m/s by the end of the run (t={duration:g} s), "
                f"below {MIN_SPEED:g} m/s; increase v0 or accel (docs/physics.md §6.1, §9)",
            )
