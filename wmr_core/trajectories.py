"""Reference trajectories r_d(t) with analytic derivatives up to the third (spec §9 "Trajectories").

The tracking law of spec §6.2 needs ``r_d, ṙ_d, r̈_d, r⃛_d`` at every control step, so every
trajectory here evaluates all four at once: ``traj.evaluate(t)`` returns an array of shape
``(4, *t.shape, 2)`` holding ``r, r', r'', r'''``.

Three kinds, told apart by the ``kind`` field (the discriminator of :data:`Trajectory`):

* :class:`LineTrajectory`: start point, heading, initial speed, constant acceleration. The paper's
  example (a) (spec §5a) is the one from rest, ``v0 = 0, accel = 0.5``.
* :class:`CircleTrajectory`: the paper's example (b) (spec §5b): centre ``(R, 0)``, start at the
  origin; ``ω > 0`` heads +y and turns clockwise, ``ω < 0`` is its mirror image about the x axis.
* :class:`SplineTrajectory`: a quintic interpolating spline through waypoints (scipy
  ``make_interp_spline``, k = 5) with given end velocities and zero end accelerations; the default
  is the spline of spec §6.3. Past its last knot it continues straight at its end velocity.

The models are frozen pydantic models. ``model_copy(update=...)`` re-validates (pydantic's own
skips validation and would also carry over a cached spline built for the old waypoints), so the
GUI can edit a trajectory by copying it.

A reference whose speed reaches zero or reverses inside a run is rejected by
``check_forward(duration, vehicle)`` with :class:`ReferenceInvalid`: the zero dynamics, the heading
equation (1), are unstable in reverse (spec §6.1, erratum 8).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, FiniteFloat, field_validator, model_validator
from scipy.interpolate import BSpline, make_interp_spline
from scipy.optimize import minimize_scalar
from typing_extensions import Self

from .params import VehicleParams

__all__ = [
    "ReferenceInvalid",
    "LineTrajectory",
    "CircleTrajectory",
    "SplineTrajectory",
    "Trajectory",
    "MIN_SPEED",
    "MAX_WAYPOINTS",
]

#: Reference speeds below this [m/s] count as "stopped" in :meth:`check_forward`: the tracking law
#: loses lateral authority at u = 0 (spec §6.1) and needs a large regulariser near it (spec §6.2).
MIN_SPEED = 1e-3

#: Upper bound on the spline's waypoint count (keeps the GUI's rebuild-per-edit cheap).
MAX_WAYPOINTS = 200

#: Samples per knot interval when a spline's speed is checked (spec §9: reject stops/reversals).
_SAMPLES_PER_INTERVAL = 50

Point = tuple[FiniteFloat, FiniteFloat]


class ReferenceInvalid(ValueError):
    """The reference cannot be tracked forward: it stops, reverses, or is geometrically impossible."""


def _as_time_array(t: Any) -> np.ndarray:
    """``t`` as a float64 array; non-finite times are a caller error, not a reference property."""
    arr = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError("evaluation times must be finite")
    return arr


def _check_duration(duration: float) -> float:
    d = float(duration)
    if not math.isfinite(d) or d < 0.0:
        raise ValueError(f"duration must be a finite number of seconds >= 0, got {duration!r}")
    return d


def _stack(r: np.ndarray, r1: np.ndarray, r2: np.ndarray, r3: np.ndarray) -> np.ndarray:
    return np.stack([r, r1, r2, r3], axis=0)


class _TrajectoryBase(BaseModel):
    """Shared configuration: frozen, no unknown fields, finite floats, validating copies."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    def model_copy(self, *, update: Optional[Mapping[str, Any]] = None, deep: bool = False) -> Self:
        """A copy with ``update`` applied and **validated** (unlike pydantic's default).

        Re-validating also drops any cached, derived object (the spline) of the original.
        """
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump()
        data.update(update)
        return type(self).model_validate(data)

    # Implemented by each kind.
    def evaluate(self, t: Any) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:  # pragma: no cover
        raise NotImplementedError


# ------------------------------------------------------------------------------------------------
# Line (spec §5a, §9)
# ------------------------------------------------------------------------------------------------


class LineTrajectory(_TrajectoryBase):
    """Straight line ``r(t) = start + (v0 t + a t²/2) (cos h, sin h)`` (spec §9 "Trajectories").

    The paper's example (a) (spec §5a) is ``v0 = 0, accel = 0.5``: from rest, ``x_d = ½ a t²``.
    """

    kind: Literal["line"] = "line"
    start: Point = Field((0.0, 0.0), description="start point (x, y) [m]")
    heading: FiniteFloat = Field(0.0, description="direction of travel [rad]")
    v0: FiniteFloat = Field(1.0, ge=0.0, description="initial speed [m/s] (must be >= 0)")
    accel: FiniteFloat = Field(0.0, description="constant acceleration along the line [m/s²]")

    @property
    def end_time_hint(self) -> Optional[float]:
        """A line has no natural end."""
        return None

    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t``; shape ``(4, *t.shape, 2)``."""
        t = _as_time_array(t)
        e = np.array([math.cos(self.heading), math.sin(self.heading)])
        s = self.v0 * t + 0.5 * self.accel * t**2
        sd = self.v0 + self.accel * t
        r = np.asarray(self.start) + s[..., None] * e
        r1 = sd[..., None] * e
        r2 = np.broadcast_to(self.accel * e, r.shape).copy()
        return _stack(r, r1, r2, np.zeros_like(r))

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time (the cheap call the heading integration, eq. (18), makes)."""
        speed = self.v0 + self.accel * t
        return np.array([speed * math.cos(self.heading), speed * math.sin(self.heading)])

    def stop_time(self) -> float:
        """First t > 0 at which the speed ``v0 + a t`` is zero (``inf`` if never, 0 if at rest)."""
        if self.accel < 0.0:
            return -self.v0 / self.accel
        if self.v0 == 0.0 and self.accel == 0.0:
            return 0.0
        return math.inf

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` if the speed reaches zero in ``(0, duration]``.

        Starting from rest (``v0 = 0``) is allowed when ``accel > 0`` (example (a), spec §5a):
        the speed is zero only at t = 0. The speed ``v0 + a t`` is monotone, so the test is on its
        end value: a run that ends below ``MIN_SPEED`` is rejected (stopping, or never starting). The tracking law then needs ε ≳ 0.05 (spec §6.2, §9).
        """
        duration = _check_duration(duration)
        if self.v0 == 0.0 and self.accel <= 0.0:
            raise ReferenceInvalid(
                f"line reference starts from rest with accel={self.accel:g} m/s^2 <= 0: it never moves "
                "forward; give v0 > 0 or accel > 0 (spec §9)"
            )
        v_end = self.v0 + self.accel * duration
        if duration > 0.0 and v_end < MIN_SPEED:
            if self.accel < 0.0:
                raise ReferenceInvalid(
                    f"line reference stops at t={self.stop_time():.4g} s (v0={self.v0:g} m/s, "
                    f"accel={self.accel:g} m/s^2) within the run of {duration:g} s and would then reverse; "
                    "shorten the run or reduce the deceleration (spec §6.1, §9)"
                )
            # accel >= 0: the speed only grows, and still never reaches a trackable value
            raise ReferenceInvalid(
                f"line reference speed reaches only {v_end:.3g} m/s by the end of the run (t={duration:g} s), "
                f"below {MIN_SPEED:g} m/s; increase v0 or accel (spec §6.1, §9)"
            )


# ------------------------------------------------------------------------------------------------
# Circle (spec §5b, §9)
# ------------------------------------------------------------------------------------------------


class CircleTrajectory(_TrajectoryBase):
    """The paper's circle: ``x = R(1 − cos ωt)``, ``y = R sin ωt`` (spec §5b, §9).

    Centre ``(R, 0)``, start at the origin. For ``ω > 0`` the path heads +y and runs clockwise
    (the paper's case: θ0 > 0, α < 0); ``ω < 0`` is the mirror image about the x axis (heads −y,
    counter-clockwise, both signs flipped). The same formula covers both, since cos is even and
    sin is odd. Speed ``R|ω|``.
    """

    kind: Literal["circle"] = "circle"
    radius: FiniteFloat = Field(2.0, gt=0.0, description="radius R [m] (must be > 0; > l_r to be tracked)")
    omega: FiniteFloat = Field(1.0, description="angular rate ω [rad/s] (nonzero; > 0 is clockwise)")

    @field_validator("omega")
    @classmethod
    def _omega_nonzero(cls, value: float) -> float:
        if value == 0.0:
            raise ValueError("omega must be nonzero: a circle with omega = 0 never moves")
        return value

    @property
    def speed(self) -> float:
        """Path speed ``R|ω|`` [m/s]."""
        return self.radius * abs(self.omega)

    @property
    def end_time_hint(self) -> Optional[float]:
        """Time for one lap, ``2π/|ω|``."""
        return 2.0 * math.pi / abs(self.omega)

    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t`` (closed form); shape ``(4, *t.shape, 2)``."""
        t = _as_time_array(t)
        R, w = self.radius, self.omega
        c, s = np.cos(w * t), np.sin(w * t)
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

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` unless ``R > l_r`` (spec §5b) and the speed is not ~0.

        On the circle ``sin θ0 = l_r/R``: the centre is the instantaneous centre of rotation on the
        rear-axle line, at distance ``√(R² − l_r²)`` from the axle midpoint (spec §5b).
        """
        _check_duration(duration)
        if self.radius <= vehicle.l_r:
            raise ReferenceInvalid(
                f"circle radius R={self.radius:g} m must exceed l_r={vehicle.l_r:g} m (spec §5b): "
                "the heading equation (1) needs sin(theta0) = l_r/R < 1"
            )
        if self.speed < MIN_SPEED:
            raise ReferenceInvalid(
                f"circle reference speed R|omega|={self.speed:.3g} m/s is below {MIN_SPEED:g} m/s (spec §6.1)"
            )


# ------------------------------------------------------------------------------------------------
# Quintic spline (spec §6.3, §9)
# ------------------------------------------------------------------------------------------------

_SPEC_WAYPOINTS: tuple[Point, ...] = ((0.0, 0.0), (4.0, 1.0), (8.0, -1.0), (12.0, 0.5), (16.0, -0.5), (20.0, 0.0))
_SPEC_TIMES: tuple[float, ...] = (0.0, 4.0, 8.0, 12.0, 16.0, 20.0)


class _SplineData:
    """The built spline and its derivatives (derived from a :class:`SplineTrajectory`)."""

    __slots__ = ("knots", "splines", "v_start", "v_end", "r_start", "r_end")

    def __init__(self, knots: np.ndarray, spline: BSpline, v_start: np.ndarray, v_end: np.ndarray):
        self.knots = knots
        self.splines = (spline, spline.derivative(1), spline.derivative(2), spline.derivative(3))
        self.v_start = v_start
        self.v_end = v_end
        self.r_start = np.asarray(spline(knots[0]))
        self.r_end = np.asarray(spline(knots[-1]))


class SplineTrajectory(_TrajectoryBase):
    """Quintic interpolating spline through waypoints (spec §6.3, §9 "Trajectories").

    Built with ``make_interp_spline(t_knots, waypoints, k=5, bc_type=([(1, v_start), (2, 0)],
    [(1, v_end), (2, 0)]))``: given end velocities, zero acceleration at both ends. The default is
    the spline of spec §6.3 (knots 0, 4, …, 20 s; starts and ends straight at 1 m/s). Interior knots
    are simple, so the curve is C⁴ there (the controller needs C³).

    * ``times=None``: knot times are cumulative chord lengths divided by ``speed`` (1 m/s if none).
    * ``start_velocity``/``end_velocity=None``: ``speed`` times the unit direction of the first/last
      chord, where the speed is ``speed`` or, with given times, total chord length / total time.
    * For ``t`` past the last knot the reference continues straight at its end velocity
      (``r'' = r''' = 0``; it is C² there, r''' jumps). Before t = 0 it is the straight line at
      the start velocity, for symmetry (the lab never asks).
    """

    kind: Literal["spline"] = "spline"
    waypoints: tuple[Point, ...] = Field(
        _SPEC_WAYPOINTS, description=f"points (x, y) [m] to pass through, 2 to {MAX_WAYPOINTS}"
    )
    times: Optional[tuple[FiniteFloat, ...]] = Field(
        _SPEC_TIMES, description="knot time of each waypoint [s], from 0, strictly increasing; None: from speed"
    )
    speed: Optional[FiniteFloat] = Field(None, gt=0.0, description="nominal speed [m/s] (> 0)")
    start_velocity: Optional[Point] = Field((1.0, 0.0), description="r'(0) [m/s]; None: along the first chord")
    end_velocity: Optional[Point] = Field((1.0, 0.0), description="r'(T) [m/s]; None: along the last chord")

    @field_validator("waypoints")
    @classmethod
    def _check_waypoints(cls, pts: tuple[Point, ...]) -> tuple[Point, ...]:
        if len(pts) < 2:
            raise ValueError(f"a spline needs at least 2 waypoints, got {len(pts)}")
        if len(pts) > MAX_WAYPOINTS:
            raise ValueError(f"a spline takes at most {MAX_WAYPOINTS} waypoints, got {len(pts)}")
        for i in range(len(pts) - 1):
            if pts[i] == pts[i + 1]:
                raise ValueError(
                    f"waypoints {i} and {i + 1} are identical {tuple(pts[i])}: consecutive waypoints must differ"
                )
        return pts

    @model_validator(mode="after")
    def _check_times(self) -> Self:
        if self.times is None:
            return self
        n, times = len(self.waypoints), self.times
        if len(times) != n:
            raise ValueError(f"times must have one entry per waypoint: got {len(times)} times for {n} waypoints")
        if times[0] != 0.0:
            raise ValueError(f"times must start at 0, got times[0]={times[0]:g}")
        for i in range(n - 1):
            if not times[i + 1] > times[i]:
                raise ValueError(
                    f"times must be strictly increasing: times[{i}]={times[i]:g} >= times[{i + 1}]={times[i + 1]:g}"
                )
        return self

    # ---- construction -------------------------------------------------------------------------
    @cached_property
    def _data(self) -> _SplineData:
        # Built on first use, cached on this (immutable) instance; model_copy re-validates, so a
        # copy with new waypoints never sees this cache.
        pts = np.asarray(self.waypoints, dtype=np.float64)
        chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if self.times is None:
            speed = 1.0 if self.speed is None else self.speed
            knots = np.concatenate([[0.0], np.cumsum(chords) / speed])
        else:
            knots = np.asarray(self.times, dtype=np.float64)
            speed = float(chords.sum() / knots[-1]) if self.speed is None else self.speed
        v_start = (
            speed * (pts[1] - pts[0]) / chords[0] if self.start_velocity is None else np.asarray(self.start_velocity)
        )
        v_end = speed * (pts[-1] - pts[-2]) / chords[-1] if self.end_velocity is None else np.asarray(self.end_velocity)
        zero = np.zeros(2)
        spline = make_interp_spline(
            knots, pts, k=5, bc_type=([(1, v_start), (2, zero)], [(1, v_end), (2, zero)])
        )
        return _SplineData(knots, spline, v_start.astype(np.float64), v_end.astype(np.float64))

    @property
    def knot_times(self) -> np.ndarray:
        """The knot times actually used [s] (given, or from chord lengths / speed)."""
        return self._data.knots.copy()

    @property
    def end_time_hint(self) -> Optional[float]:
        """Time of the last knot [s]; past it the reference runs straight."""
        return float(self._data.knots[-1])

    @property
    def boundary_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """``(r'(0), r'(T))`` as used (given, or defaulted along the end chords)."""
        return self._data.v_start.copy(), self._data.v_end.copy()

    # ---- evaluation ---------------------------------------------------------------------------
    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t`` (scipy BSpline derivatives); shape ``(4, *t.shape, 2)``."""
        t = _as_time_array(t)
        data = self._data
        t0, t1 = data.knots[0], data.knots[-1]
        out = np.empty((4, *t.shape, 2))
        inside = (t >= t0) & (t <= t1)
        tin = t[inside]
        for n, spl in enumerate(data.splines):
            out[n][inside] = spl(tin)
        # Straight continuation at the end velocities (spec §9): r'' = r''' = 0 outside [0, T].
        for mask, t_ref, r_ref, v_ref in ((t > t1, t1, data.r_end, data.v_end), (t < t0, t0, data.r_start, data.v_start)):
            if np.any(mask):
                dt = t[mask] - t_ref
                out[0][mask] = r_ref + dt[:, None] * v_ref
                out[1][mask] = v_ref
                out[2][mask] = 0.0
                out[3][mask] = 0.0
        return out

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time: the cheap call the heading integration (eq. (18)) makes."""
        data = self._data
        if t > data.knots[-1]:
            return data.v_end.copy()  # copies: callers must not be able to edit the cached spline
        if t < data.knots[0]:
            return data.v_start.copy()
        return np.asarray(data.splines[1](t))

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` if the speed gets below ``MIN_SPEED`` or reverses in [0, duration].

        The speed is sampled at 50 points per knot interval (knots included); the minimum is then
        refined locally. A reversal is two consecutive samples whose velocities have a negative dot
        product (a turn of more than 90° in one sample step). Past the last knot the speed is the
        constant ``|r'(T)|``.
        """
        duration = _check_duration(duration)
        data = self._data
        knots = data.knots
        grid = np.concatenate(
            [np.linspace(a, b, _SAMPLES_PER_INTERVAL + 1)[:-1] for a, b in zip(knots[:-1], knots[1:])] + [knots[-1:]]
        )
        grid = grid[grid <= duration]
        if grid[-1] < duration:  # the end of the run (on the straight continuation if past T)
            grid = np.concatenate([grid, [duration]])
        vel = self.evaluate(grid)[1]
        speed = np.linalg.norm(vel, axis=1)

        t_min, v_min = _refine_min_speed(self.velocity, grid, speed)
        if v_min < MIN_SPEED:
            where = "at the start" if t_min == 0.0 else f"at t={t_min:.4g} s"
            raise ReferenceInvalid(
                f"spline reference speed falls to {v_min:.3g} m/s {where} (below {MIN_SPEED:g} m/s) within the "
                f"run of {duration:g} s; spread the waypoints or give more time between them (spec §6.1, §9)"
            )
        dots = np.einsum("ij,ij->i", vel[:-1], vel[1:])
        bad = np.nonzero(dots < 0.0)[0]
        if bad.size:
            j = int(bad[0])
            raise ReferenceInvalid(
                f"spline reference reverses direction between t={grid[j]:.4g} s and t={grid[j + 1]:.4g} s "
                "(consecutive velocities point in opposite directions); spread the waypoints or give more "
                "time between them (spec §6.1, §9)"
            )


def _refine_min_speed(velocity: Any, grid: np.ndarray, speed: np.ndarray) -> tuple[float, float]:
    """(time, value) of the minimum speed: the grid minimum, refined between its neighbours."""
    i = int(np.argmin(speed))
    t_min, v_min = float(grid[i]), float(speed[i])
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    if hi > lo:
        res = minimize_scalar(
            lambda s: float(np.linalg.norm(velocity(s))), bounds=(lo, hi), method="bounded", options={"xatol": 1e-9}
        )
        if res.fun < v_min:
            t_min, v_min = float(res.x), float(res.fun)
    return t_min, v_min


#: Any trajectory, told apart by ``kind`` (for scenario files and the GUI).
Trajectory = Annotated[Union[LineTrajectory, CircleTrajectory, SplineTrajectory], Field(discriminator="kind")]
