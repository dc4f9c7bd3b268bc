"""Reference trajectories r_d(t) with analytic derivatives up to the third (docs/physics.md §9 "Trajectories").

The tracking law of docs/physics.md §6.2 needs ``r_d, ṙ_d, r̈_d, r⃛_d`` at every control step, so every
trajectory here evaluates all four at once: ``traj.evaluate(t)`` returns an array of shape
``(4, *t.shape, 2)`` holding ``r, r', r'', r'''``.

Every kind is a subclass of :class:`TrajectoryBase` registered with ``@TRAJECTORIES.register``;
:data:`Trajectory` is the union of the registered kinds, told apart by the ``kind`` field, and the
scenario schema, the JSON schema, the CLI's choices and the GUI's dropdown all read
:data:`TRAJECTORIES`. Adding a kind is one class here (or in its own module) and its test: a
``kind`` literal, ``evaluate`` (``r`` and three derivatives), and, where the defaults of the base
class do not fit, ``check_forward``, ``velocity``, ``closed_form_heading`` and ``end_time_hint``.
Its user-facing numbers are declared with :func:`~wmr_core.fields.quantity`, so the GUI builds
their controls from the class.

The three kinds of the lab:

* :class:`LineTrajectory`: start point, heading, initial speed, constant acceleration. The paper's
  example (a) (docs/physics.md §5a) is the one from rest, ``v0 = 0, accel = 0.5``.
* :class:`CircleTrajectory`: the paper's example (b) (docs/physics.md §5b): centre ``(R, 0)``, start at the
  origin; ``ω > 0`` heads +y and turns clockwise, ``ω < 0`` is its mirror image about the x axis.
* :class:`SplineTrajectory`: a quintic interpolating spline through waypoints (scipy
  ``make_interp_spline``, k = 5) with given end velocities and zero end accelerations; the default
  is the spline of docs/physics.md §6.3. Past its last knot it continues straight at its end velocity.

The models are frozen pydantic models. ``model_copy(update=...)`` re-validates (pydantic's own
skips validation and would also carry over a cached spline built for the old waypoints), so the
GUI can edit a trajectory by copying it.

A reference whose speed reaches zero or reverses inside a run is rejected by
``check_forward(duration, vehicle)`` with :class:`ReferenceInvalid`: the zero dynamics, the heading
equation (1), are unstable in reverse (docs/physics.md §6.1, erratum 8).

Every number is bounded where it is declared: coordinates within ±:data:`MAX_EXTENT`, speeds up to
:data:`MAX_SPEED`, |ω| up to :data:`MAX_OMEGA`, knot times up to :data:`MAX_KNOT_TIME`; quantities
derived from several fields (a circle's speed ``R|ω|``, a line's speed at the end of the run, a
spline's chord speeds) are checked too. Anything outside raises :class:`ReferenceInvalid`, a
:class:`~wmr_core.errors.ScenarioError` naming the field and the allowed range, so no overflow,
underflow or NaN reaches the formulas.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from scipy.interpolate import BSpline, make_interp_spline
from scipy.optimize import minimize_scalar
from typing_extensions import Self

from .errors import ScenarioError
from .fields import quantity
from .params import VehicleParams
from .registry import Registry

__all__ = [
    "TRAJECTORIES",
    "TrajectoryBase",
    "ReferenceInvalid",
    "LineTrajectory",
    "CircleTrajectory",
    "SplineTrajectory",
    "Trajectory",
    "MIN_SPEED",
    "MAX_SPEED",
    "MAX_ACCEL",
    "MAX_OMEGA",
    "MAX_RADIUS",
    "MAX_EXTENT",
    "MAX_HEADING",
    "MIN_CHORD",
    "MAX_KNOT_TIME",
    "MAX_HEADING_STEPS",
    "MAX_WAYPOINTS",
    "PATH_TABLE_PER_METRE",
    "PATH_TABLE_MAX_ROWS",
]

#: Reference speeds below this [m/s] count as "stopped" in :meth:`check_forward`: the tracking law
#: loses lateral authority at u = 0 (docs/physics.md §6.1) and needs a large regulariser near it (docs/physics.md §6.2).
MIN_SPEED = 1e-3

#: Fastest reference [m/s] (180 km/h, far beyond any wheeled robot the lab models): bounds every
#: derivative the controller sees, so its torques stay finite floats.
MAX_SPEED = 50.0

#: Largest line acceleration [m/s²] (about 5 g).
MAX_ACCEL = 50.0

#: Largest circle rate |ω| [rad/s]; ``R|ω|`` is bounded by ``MAX_SPEED`` as well.
MAX_OMEGA = 100.0

#: Largest circle radius [m].
MAX_RADIUS = 1e4

#: Largest |x|, |y| of a start point or waypoint [m] (10 km: far from floats' precision limits).
MAX_EXTENT = 1e4

#: Largest |heading| of a line [rad]: every direction lies within ±π, and an angle up to 100 rad
#: still carries its direction to 1e-14 rad (at 1e300 rad a float cannot tell directions apart).
MAX_HEADING = 100.0

#: Shortest distance between consecutive waypoints [m]: closer ones would make coincident knots.
MIN_CHORD = 1e-3

#: Latest knot time of a spline [s] (a day): the run itself lasts at most 600 s.
MAX_KNOT_TIME = 86_400.0

#: Most heading relaxation times ``l_r/u`` in one run (docs/physics.md §5b): the reference heading
#: is integrated with steps no longer than that, at about 1 ms of wall time each.
MAX_HEADING_STEPS = 20_000

#: Upper bound on the spline's waypoint count (keeps the GUI's rebuild-per-edit cheap).
MAX_WAYPOINTS = 200

#: Path-table resolution [rows per metre of arc length] for the geometric trackers (docs/physics.md §12):
#: chords 1 cm long deviate from the path by at most κ Δs²/8 (6 µm on the default circle, R = 2 m).
PATH_TABLE_PER_METRE = 100.0

#: Most rows of a path table (8 MB): a longer path is sampled more coarsely (docs/physics.md §12).
PATH_TABLE_MAX_ROWS = 200_000

#: Longest Gauss-Legendre panel of the default arc length [s].
_ARC_PANEL = 0.05

#: Below this speed [m/s] the path's direction is taken from r'' (then r''').
_REST_SPEED = 1e-9

#: Samples per knot interval when a spline's speed is checked (docs/physics.md §9: reject stops/reversals).
_SAMPLES_PER_INTERVAL = 50

Coordinate = Annotated[float, Field(ge=-MAX_EXTENT, le=MAX_EXTENT, allow_inf_nan=False)]
Point = tuple[Coordinate, Coordinate]
VelocityComponent = Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED, allow_inf_nan=False)]
Velocity = tuple[VelocityComponent, VelocityComponent]
KnotTime = Annotated[float, Field(ge=0.0, le=MAX_KNOT_TIME, allow_inf_nan=False)]


class ReferenceInvalid(ScenarioError):
    """The reference cannot be tracked forward: it stops, reverses, or is geometrically impossible.

    Parameters
    ----------
    field : str
        The scenario field to change (``"trajectory.radius"``); with one argument, that argument is
        the reason and the field is ``"trajectory"``.
    reason : str, optional
        What is wrong and what is allowed.
    """

    def __init__(self, field: str, reason: str | None = None) -> None:
        if reason is None:
            field, reason = "trajectory", field
        super().__init__(field, reason)


def _as_time_array(t: Any) -> np.ndarray:
    """``t`` as a float64 array; non-finite times are a caller error, not a reference property."""
    arr = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError("evaluation times must be finite")
    return arr


def _check_duration(duration: float) -> float:
    d = float(duration)
    if not math.isfinite(d) or d < 0.0:
        raise ScenarioError("duration", f"must be a finite number of seconds >= 0, got {duration!r}")
    return d


def _stack(r: np.ndarray, r1: np.ndarray, r2: np.ndarray, r3: np.ndarray) -> np.ndarray:
    return np.stack([r, r1, r2, r3], axis=0)


class TrajectoryBase(BaseModel):
    """What every trajectory kind is: a frozen model with a ``kind`` literal and ``r_d(t)``.

    A kind implements :meth:`evaluate`; the other methods have defaults that fit any smooth
    forward path and are overridden where a kind knows better (a closed form, a cheaper call, a
    check with a sharper message). Frozen, no unknown fields, finite floats, validating copies.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kind: str

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Self:
        """A copy with ``update`` applied and **validated** (unlike pydantic's default).

        Re-validating also drops any cached, derived object (the spline) of the original.
        """
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump()
        data.update(update)
        return type(self).model_validate(data)

    def evaluate(self, t: Any) -> np.ndarray:  # pragma: no cover - abstract
        """``r, r', r'', r'''`` at times ``t``; shape ``(4, *t.shape, 2)``. Every kind implements it."""
        raise NotImplementedError(f"{type(self).__name__} must implement evaluate(t)")

    @property
    def end_time_hint(self) -> float | None:
        """A natural length of a run [s] (one lap, the last knot), or ``None``."""
        return None

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time (called once per step of the heading integration, eq. (18))."""
        return np.asarray(self.evaluate(np.array([float(t)]))[1, 0])

    # ---- path geometry (docs/physics.md §12): from the kind's own r_d(t), never from a plotted polyline ----
    def tangent_angle(self, t: Any) -> np.ndarray:
        """Angle ψ of the path's tangent at times ``t`` [rad], in (−π, π] (at rest: the direction of r'', then r''')."""
        derivs = self.evaluate(_as_time_array(t))
        v = derivs[1]
        for order in (2, 3):  # at rest the direction of motion is that of the first non-zero derivative
            slow = np.hypot(v[..., 0], v[..., 1]) <= _REST_SPEED
            if not np.any(slow):
                break
            v = np.where(slow[..., None], derivs[order], v)
        return np.arctan2(v[..., 1], v[..., 0])

    def curvature(self, t: Any) -> np.ndarray:
        """Signed curvature κ = (x'y'' − y'x'')/|r'|³ at times ``t`` [1/m] (> 0 turning left).

        At rest (|r'| = 0, a run from rest) the limit along the path is the same formula in r'', r'''.
        """
        derivs = self.evaluate(_as_time_array(t))
        out = np.zeros(derivs.shape[1:-1])
        for lo in (1, 2):
            v, a = derivs[lo], derivs[lo + 1]
            speed = np.hypot(v[..., 0], v[..., 1])
            ok = (speed > _REST_SPEED) & (out == 0.0)
            out = np.where(ok, (v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]) / np.where(ok, speed, 1.0) ** 3, out)
        return out

    def arc_length(self, t: Any) -> np.ndarray:
        """Arc length s(t) = ∫₀ᵗ |r'| dτ [m] at times ``t`` >= 0.

        The default integrates the kind's own |r'| with 8-point Gauss-Legendre panels of at most
        :data:`_ARC_PANEL` s (the spline is a polynomial on each knot interval: its speed is smooth
        there, and the quadrature error is below 1e-12 m per panel for the lab's paths).
        """
        t = _as_time_array(t)
        flat = t.reshape(-1)
        if flat.size == 0:
            return np.zeros(t.shape)
        end = float(flat.max())
        edges = np.union1d(np.linspace(0.0, end, max(2, math.ceil(end / _ARC_PANEL) + 1)), np.clip(flat, 0.0, None))
        nodes, weights = np.polynomial.legendre.leggauss(8)
        a, b = edges[:-1], edges[1:]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        tau = mid[:, None] + half[:, None] * nodes[None, :]
        v = self.evaluate(tau)[1]
        panel = half * (np.hypot(v[..., 0], v[..., 1]) @ weights)
        cumulative = np.concatenate([[0.0], np.cumsum(panel)])
        return cumulative[np.searchsorted(edges, np.clip(flat, 0.0, None))].reshape(t.shape)

    def nearest_time(self, points: Any, t_guess: Any) -> np.ndarray:
        """Times of the path points nearest to ``points`` (shape (N, 2)), each the local minimum of
        |r(t) − p| nearest ``t_guess`` (shape (N,)): Newton's method on (r − p)·r' = 0.

        Kinds with a closed form (line, circle) override it. The guess must lie in the right basin
        (within about a curvature radius of arc length), e.g. a path table's nearest row.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        t = np.asarray(t_guess, dtype=float).reshape(-1).copy()
        for _ in range(8):
            d = self.evaluate(t)
            rel = d[0] - p
            f = np.einsum("ij,ij->i", rel, d[1])
            df = np.einsum("ij,ij->i", d[1], d[1]) + np.einsum("ij,ij->i", rel, d[2])
            step = np.where(df > 0.0, f / np.where(df > 0.0, df, 1.0), 0.0)
            t = np.maximum(t - step, 0.0)
            if np.all(np.abs(step) < 1e-13):
                break
        return t

    def path_table(self, t_end: float, per_metre: float = PATH_TABLE_PER_METRE) -> np.ndarray:
        """The path sampled at uniform arc length from t = 0 to ``t_end``: rows ``s, x, y, ψ, κ, t``.

        ψ is unwrapped (continuous), so a controller can difference it. Every entry comes from the kind's
        own formulas (:meth:`evaluate`, :meth:`arc_length`, :meth:`tangent_angle`, :meth:`curvature`);
        the sampling only decides where the rows lie. At most :data:`PATH_TABLE_MAX_ROWS` rows: a
        longer path gets a coarser spacing (docs/physics.md §12 gives the resulting error bound).
        """
        t_fine = np.linspace(0.0, float(t_end), max(2001, math.ceil(float(t_end) / 0.005) + 1))
        s_fine = self.arc_length(t_fine)
        length = float(s_fine[-1])
        n = int(min(PATH_TABLE_MAX_ROWS, max(2, math.ceil(length * per_metre) + 1)))
        s_rows = np.linspace(0.0, length, n)
        t_rows = np.interp(s_rows, s_fine, t_fine)
        r = self.evaluate(t_rows)[0]
        return np.column_stack(
            [
                self.arc_length(t_rows),
                r[:, 0],
                r[:, 1],
                np.unwrap(self.tangent_angle(t_rows)),
                self.curvature(t_rows),
                t_rows,
            ]
        )

    def closed_form_heading(self, vehicle: VehicleParams, t: np.ndarray) -> np.ndarray | None:
        """θ_d at times ``t`` in closed form, or ``None``: then eq. (18) is integrated (docs/physics.md §9).

        The caller moves the result to its branch (θ_d(t[0]) in (−π, π]); ``None`` by default.
        """
        return None

    def check_forward(self, duration: float, vehicle: VehicleParams) -> None:
        """Raise :class:`ReferenceInvalid` unless the reference runs forward through ``[0, duration]``.

        The default samples the velocity (at least 201 points, at most 20 ms apart, the slowest
        refined between its neighbours): the speed must stay within ``[MIN_SPEED, MAX_SPEED]``, never turn by more than 90° between samples
        (a reversal, docs/physics.md §6.1) and the run must stay within ``MAX_HEADING_STEPS``
        heading relaxation times ``l_r/u`` (docs/physics.md §5b).
        """
        duration = _check_duration(duration)
        grid = np.linspace(0.0, duration, min(max(201, math.ceil(duration / 0.02) + 1), 30_001))
        derivs = self.evaluate(grid)
        if not np.all(np.isfinite(derivs)):
            raise ReferenceInvalid(f"the {self.kind} reference is not finite within the run of {duration:g} s")
        vel = derivs[1]
        speed = np.hypot(vel[:, 0], vel[:, 1])
        i_max = int(np.argmax(speed))
        if speed[i_max] > MAX_SPEED:
            raise ReferenceInvalid(
                f"the {self.kind} reference speed reaches {speed[i_max]:.4g} m/s at t={grid[i_max]:.4g} s, "
                f"above the allowed {MAX_SPEED:g} m/s (docs/physics.md §9)"
            )
        t_min, v_min = _refine_min_speed(self.velocity, grid, speed)  # a stop between two samples
        if duration > 0.0 and v_min < MIN_SPEED:
            raise ReferenceInvalid(
                f"the {self.kind} reference speed falls to {v_min:.3g} m/s at t={t_min:.4g} s, "
                f"below {MIN_SPEED:g} m/s, within the run of {duration:g} s (docs/physics.md §6.1, §9)"
            )
        turned = np.nonzero(np.einsum("ij,ij->i", vel[:-1], vel[1:]) < 0.0)[0]
        if turned.size:
            j = int(turned[0])
            raise ReferenceInvalid(
                f"the {self.kind} reference reverses between t={grid[j]:.4g} s and t={grid[j + 1]:.4g} s "
                "(docs/physics.md §6.1, §9)"
            )
        if duration * speed[i_max] > MAX_HEADING_STEPS * vehicle.l_r:
            raise ReferenceInvalid(
                "duration",
                f"the reference heading relaxes in l_r/u = {vehicle.l_r / speed[i_max]:.3g} s (docs/physics.md §5b), "
                f"more than {MAX_HEADING_STEPS} times in the run: allowed duration <= "
                f"{MAX_HEADING_STEPS * vehicle.l_r / speed[i_max]:.4g} s",
            )


#: The registered trajectory kinds: the one list the scenario, the schema, the CLI and the GUI read.
TRAJECTORIES: Registry[TrajectoryBase] = Registry("trajectory")


# ------------------------------------------------------------------------------------------------
# Line (docs/physics.md §5a, §9)
# ------------------------------------------------------------------------------------------------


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

    def closed_form_heading(self, vehicle: VehicleParams, t: np.ndarray) -> np.ndarray:
        """θ_d = heading, constant: a straight path needs no steering (docs/physics.md §5a)."""
        return np.full(np.shape(t), self.heading)

    def arc_length(self, t: Any) -> np.ndarray:
        """s(t) = ∫₀ᵗ |v0 + a τ| dτ in closed form (past a stop the distance grows again as ½|a|(t − t_stop)²)."""
        t = _as_time_array(t)
        t_stop = self.stop_time()
        before = np.minimum(t, t_stop)
        after = np.maximum(t - t_stop, 0.0) if math.isfinite(t_stop) else np.zeros_like(t)
        return self.v0 * before + 0.5 * self.accel * before**2 + 0.5 * abs(self.accel) * after**2

    def tangent_angle(self, t: Any) -> np.ndarray:
        """ψ = the line's heading (wrapped into (−π, π]) while it runs forward."""
        return np.full(np.shape(_as_time_array(t)), math.atan2(math.sin(self.heading), math.cos(self.heading)))

    def curvature(self, t: Any) -> np.ndarray:
        """κ = 0: a straight line."""
        return np.zeros(np.shape(_as_time_array(t)))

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
        duration = _check_duration(duration)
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


# ------------------------------------------------------------------------------------------------
# Circle (docs/physics.md §5b, §9)
# ------------------------------------------------------------------------------------------------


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
        return self.speed * _as_time_array(t)

    def tangent_angle(self, t: Any) -> np.ndarray:
        """ψ = atan2(ω cos ωt, ω sin ωt), the direction of r' = Rω(sin ωt, cos ωt)."""
        wt = self.omega * _as_time_array(t)
        return np.arctan2(self.omega * np.cos(wt), self.omega * np.sin(wt))

    def curvature(self, t: Any) -> np.ndarray:
        """κ = −sign(ω)/R: ω > 0 turns clockwise (right)."""
        return np.full(np.shape(_as_time_array(t)), -math.copysign(1.0, self.omega) / self.radius)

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
        _check_duration(duration)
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


# ------------------------------------------------------------------------------------------------
# Quintic spline (docs/physics.md §6.3, §9)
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


@TRAJECTORIES.register
class SplineTrajectory(TrajectoryBase):
    """Quintic interpolating spline through waypoints (docs/physics.md §6.3, §9 "Trajectories").

    Built with ``make_interp_spline(t_knots, waypoints, k=5, bc_type=([(1, v_start), (2, 0)],
    [(1, v_end), (2, 0)]))``: given end velocities, zero acceleration at both ends. The default is
    the spline of docs/physics.md §6.3 (knots 0, 4, …, 20 s; starts and ends straight at 1 m/s). Interior knots
    are simple, so the curve is C⁴ there (the controller needs C³).

    * ``times=None``: knot times are cumulative chord lengths divided by ``speed`` (1 m/s if none).
    * ``start_velocity``/``end_velocity=None``: ``speed`` times the unit direction of the first/last
      chord, where the speed is ``speed`` or, with given times, total chord length / total time.
    * The defaults of ``times``, ``start_velocity`` and ``end_velocity`` belong to the default
      waypoints: waypoints given without them (in a dict, a file, or ``model_copy(update=...)``)
      get them from the waypoints as above, since the §6.3 knot times and end velocities do not fit
      other waypoints (docs/physics.md §9). ``model_copy`` with new waypoints also drops the old
      knot times, which belong to the old waypoints.
    * For ``t`` past the last knot the reference continues straight at its end velocity
      (``r'' = r''' = 0``; it is C² there, r''' jumps). Before t = 0 it is the straight line at
      the start velocity, for symmetry (the lab never asks).
    """

    kind: Literal["spline"] = "spline"
    waypoints: tuple[Point, ...] = Field(
        _SPEC_WAYPOINTS,
        description=f"points (x, y) [m] to pass through, 2 to {MAX_WAYPOINTS}, each coordinate within "
        f"±{MAX_EXTENT:g}, consecutive ones at least {MIN_CHORD:g} m apart",
    )
    times: tuple[KnotTime, ...] | None = Field(
        _SPEC_TIMES,
        description="knot time of each waypoint [s], from 0, strictly increasing, at most "
        f"{MAX_KNOT_TIME:g}, chord speeds at most {MAX_SPEED:g} m/s; None: chord lengths / speed. "
        "The default goes with the default waypoints only: waypoints given without times get None",
    )
    speed: float | None = quantity(
        None,
        label="Spline speed",
        unit="m/s",
        hint=f"nominal speed, > 0 and <= {MAX_SPEED:g}: knot times from chord lengths / speed when times are None",
        gt=0.0,
        le=MAX_SPEED,
        gui_min=0.1,
        gui_max=3.0,
        step=0.05,
    )
    start_velocity: Velocity | None = Field(
        (1.0, 0.0),
        description=f"r'(0) [m/s], |r'(0)| <= {MAX_SPEED:g}; None: along the first chord. "
        "The default goes with the default waypoints only",
    )
    end_velocity: Velocity | None = Field(
        (1.0, 0.0),
        description=f"r'(T) [m/s], |r'(T)| <= {MAX_SPEED:g}; None: along the last chord. "
        "The default goes with the default waypoints only",
    )

    @model_validator(mode="before")
    @classmethod
    def _defaults_follow_waypoints(cls, data: Any) -> Any:
        # The §6.3 knot times and end velocities fit the §6.3 waypoints only (docs/physics.md §9).
        if isinstance(data, Mapping) and "waypoints" in data:
            missing = [name for name in ("times", "start_velocity", "end_velocity") if name not in data]
            if missing:
                data = {**data, **{name: None for name in missing}}
        return data

    @field_validator("waypoints")
    @classmethod
    def _check_waypoints(cls, pts: tuple[Point, ...]) -> tuple[Point, ...]:
        if not 2 <= len(pts) <= MAX_WAYPOINTS:
            raise ScenarioError("waypoints", f"a spline takes 2 to {MAX_WAYPOINTS} waypoints, got {len(pts)}")
        for i in range(len(pts) - 1):
            if pts[i] == pts[i + 1]:
                raise ScenarioError(
                    "waypoints",
                    f"waypoints {i} and {i + 1} are identical {tuple(pts[i])}: consecutive waypoints must differ",
                )
            chord = math.hypot(pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1])
            if chord < MIN_CHORD:
                raise ScenarioError(
                    "waypoints",
                    f"waypoints {i} and {i + 1} are {chord:.3g} m apart: consecutive waypoints must be at least "
                    f"{MIN_CHORD:g} m apart",
                )
        return pts

    @model_validator(mode="after")
    def _check_knots(self) -> Self:
        chords = _chords(self.waypoints)
        if self.times is None:
            end = float(chords.sum()) / (1.0 if self.speed is None else self.speed)
            if end > MAX_KNOT_TIME:
                raise ScenarioError(
                    "speed",
                    f"the knot times from chord lengths / speed end at {end:.4g} s, after the allowed "
                    f"{MAX_KNOT_TIME:g} s: allowed speed >= {chords.sum() / MAX_KNOT_TIME:.3g} m/s",
                )
        else:
            self._check_given_times(chords, self.times)
        for name in ("start_velocity", "end_velocity"):
            v = getattr(self, name)
            if v is not None and math.hypot(*v) > MAX_SPEED:
                raise ScenarioError(name, f"|{name}| = {math.hypot(*v):.4g} m/s must be at most {MAX_SPEED:g} m/s")
        data = self._data  # build it now: a spline that cannot be built is an input error, not a crash
        if not all(np.all(np.isfinite(spl.c)) for spl in data.splines):
            raise ScenarioError(
                "times", "the spline through these waypoints and times is not finite: spread the knot times more evenly"
            )
        return self

    def _check_given_times(self, chords: np.ndarray, times: tuple[float, ...]) -> None:
        """Knot times: one per waypoint, from 0, strictly increasing, chord speeds at most ``MAX_SPEED``."""
        n = len(self.waypoints)
        if len(times) != n:
            raise ScenarioError("times", f"must have one entry per waypoint: got {len(times)} times for {n} waypoints")
        if times[0] != 0.0:
            raise ScenarioError("times", f"must start at 0, got times[0]={times[0]:g}")
        for i in range(n - 1):
            if not times[i + 1] > times[i]:
                raise ScenarioError(
                    "times",
                    f"must be strictly increasing: times[{i}]={times[i]:g} >= times[{i + 1}]={times[i + 1]:g}",
                )
            # a chord crossed faster than MAX_SPEED on average: the spline is faster still somewhere
            if chords[i] > MAX_SPEED * (times[i + 1] - times[i]):
                raise ScenarioError(
                    "times",
                    f"waypoints {i} and {i + 1} are {chords[i]:.4g} m apart and {times[i + 1] - times[i]:.4g} s apart "
                    f"(a mean speed above {MAX_SPEED:g} m/s): allowed times[{i + 1}] >= "
                    f"{times[i] + chords[i] / MAX_SPEED:.6g} s",
                )

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Self:
        """A validated copy; new ``waypoints`` without ``times`` get knot times from chords / speed.

        Fields left at their defaults stay defaulted (so the §6.3 end velocities do not follow new
        waypoints either, see the class docstring).
        """
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump(include=self.model_fields_set)
        data.update(update)
        if "waypoints" in update and "times" not in update:
            data.pop("times", None)  # the old knot times belong to the old waypoints
        return type(self).model_validate(data)

    # ---- construction -------------------------------------------------------------------------
    @cached_property
    def _data(self) -> _SplineData:
        # Built on first use, cached on this (immutable) instance; model_copy re-validates, so a
        # copy with new waypoints never sees this cache.
        pts = np.asarray(self.waypoints, dtype=np.float64)
        chords = _chords(self.waypoints)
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
        spline = make_interp_spline(knots, pts, k=5, bc_type=([(1, v_start), (2, zero)], [(1, v_end), (2, zero)]))
        return _SplineData(knots, spline, v_start.astype(np.float64), v_end.astype(np.float64))

    @property
    def knot_times(self) -> np.ndarray:
        """The knot times actually used [s] (given, or from chord lengths / speed)."""
        return self._data.knots.copy()

    @property
    def end_time_hint(self) -> float | None:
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
        # Straight continuation at the end velocities (docs/physics.md §9): r'' = r''' = 0 outside [0, T].
        for mask, t_ref, r_ref, v_ref in (
            (t > t1, t1, data.r_end, data.v_end),
            (t < t0, t0, data.r_start, data.v_start),
        ):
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
        """Raise :class:`ReferenceInvalid` if the speed leaves ``[MIN_SPEED, MAX_SPEED]`` or reverses in [0, duration].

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
        speed = np.hypot(vel[:, 0], vel[:, 1])

        i_max = int(np.argmax(speed))
        if speed[i_max] > MAX_SPEED:
            raise ReferenceInvalid(
                "trajectory.times",
                f"spline reference speed reaches {speed[i_max]:.4g} m/s at t={grid[i_max]:.4g} s, above the allowed "
                f"{MAX_SPEED:g} m/s; give more time between the waypoints (docs/physics.md §9)",
            )
        if duration * speed[i_max] > MAX_HEADING_STEPS * vehicle.l_r:  # the reference pose integrates (18)
            raise ReferenceInvalid(
                "duration",
                f"the reference heading relaxes in l_r/u = {vehicle.l_r / speed[i_max]:.3g} s (docs/physics.md §5b), "
                f"{duration * speed[i_max] / vehicle.l_r:.3g} times in the run, more than the {MAX_HEADING_STEPS} "
                f"allowed: allowed duration <= {MAX_HEADING_STEPS * vehicle.l_r / speed[i_max]:.4g} s "
                "(or a slower reference, a longer l_r)",
            )
        t_min, v_min = _refine_min_speed(self.velocity, grid, speed)
        if v_min < MIN_SPEED:
            where = "at the start" if t_min == 0.0 else f"at t={t_min:.4g} s"
            raise ReferenceInvalid(
                "trajectory.start_velocity" if t_min == 0.0 else "trajectory.times",
                f"spline reference speed falls to {v_min:.3g} m/s {where} (below {MIN_SPEED:g} m/s) within the "
                f"run of {duration:g} s; spread the waypoints or give more time between them (docs/physics.md §6.1, §9)",
            )
        dots = np.einsum("ij,ij->i", vel[:-1], vel[1:])
        bad = np.nonzero(dots < 0.0)[0]
        if bad.size:
            j = int(bad[0])
            raise ReferenceInvalid(
                "trajectory.waypoints",
                f"spline reference reverses direction between t={grid[j]:.4g} s and t={grid[j + 1]:.4g} s "
                "(consecutive velocities point in opposite directions); spread the waypoints or give more "
                "time between them (docs/physics.md §6.1, §9)",
            )


def _chords(waypoints: tuple[Point, ...]) -> np.ndarray:
    """Lengths of the straight segments between consecutive waypoints [m]."""
    return np.hypot(*np.diff(np.asarray(waypoints, dtype=np.float64), axis=0).T)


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


#: Any registered trajectory, told apart by ``kind`` (for scenario files and the GUI): validates as
#: the discriminated union of :data:`TRAJECTORIES` at the time the enclosing model is built.
Trajectory = Annotated[TrajectoryBase, TRAJECTORIES.field()]
