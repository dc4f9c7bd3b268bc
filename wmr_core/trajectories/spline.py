"""The quintic interpolating spline through waypoints (docs/physics.md §6.3, §9 "Trajectories").

scipy's ``make_interp_spline`` (k = 5) with given end velocities and zero end accelerations; the
default is the spline of docs/physics.md §6.3. Past its last knot it continues straight at its end
velocity. The built spline is cached on the (frozen) instance; its knot times, chord speeds and
waypoint spacing are checked where they are declared, and its speed along the run in
:meth:`SplineTrajectory.check_forward`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator
from scipy.interpolate import BSpline, make_interp_spline
from typing_extensions import Self

from ..errors import ScenarioError
from ..fields import quantity
from ..params import VehicleParams
from .base import (
    MAX_EXTENT,
    MAX_HEADING_STEPS,
    MAX_SPEED,
    MIN_SPEED,
    TRAJECTORIES,
    Point,
    ReferenceInvalid,
    TrajectoryBase,
    Velocity,
    as_time_array,
    check_duration,
    refine_min_speed,
)

__all__ = ["SplineTrajectory", "MIN_CHORD", "MAX_KNOT_TIME", "MAX_WAYPOINTS"]

#: Shortest distance between consecutive waypoints [m]: closer ones would make coincident knots.
MIN_CHORD = 1e-3

#: Latest knot time of a spline [s] (a day): the run itself lasts at most 600 s.
MAX_KNOT_TIME = 86_400.0

#: Upper bound on the spline's waypoint count (keeps the GUI's rebuild-per-edit cheap).
MAX_WAYPOINTS = 200

#: Samples per knot interval when a spline's speed is checked (docs/physics.md §9: reject stops/reversals).
_SAMPLES_PER_INTERVAL = 50

KnotTime = Annotated[float, Field(ge=0.0, le=MAX_KNOT_TIME, allow_inf_nan=False)]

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
        t = as_time_array(t)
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
        duration = check_duration(duration)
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
        t_min, v_min = refine_min_speed(self.velocity, grid, speed)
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
