"""What every trajectory kind is: :class:`TrajectoryBase`, its registry and the shared bounds (docs/physics.md §9).

The tracking law of docs/physics.md §6.2 needs ``r_d, ṙ_d, r̈_d, r⃛_d`` at every control step, so a
kind evaluates all four at once: ``traj.evaluate(t)`` returns an array of shape ``(4, *t.shape, 2)``
holding ``r, r', r'', r'''``. The base class derives everything else from it, so that a kind that
only has ``evaluate`` is complete: the path geometry of docs/physics.md §12 (tangent angle,
curvature, arc length, nearest point, the geometric trackers' path table), the forward check and
the reference heading (eq. (18) integrated when there is no closed form).

The models are frozen pydantic models. ``model_copy(update=...)`` re-validates (pydantic's own
skips validation and would also carry over a cached object built for the old values, such as a
spline), so the GUI can edit a trajectory by copying it.

A reference whose speed reaches zero or reverses inside a run is rejected by
``check_forward(duration, vehicle)`` with :class:`ReferenceInvalid`: the zero dynamics, the heading
equation (1), are unstable in reverse (docs/physics.md §6.1, erratum 8). Every number is bounded
where it is declared (the bounds below, and each kind's own); anything outside raises
:class:`ReferenceInvalid`, a :class:`~wmr_core.errors.ScenarioError` naming the field and the
allowed range, so no overflow, underflow or NaN reaches the formulas.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import minimize_scalar
from typing_extensions import Self

from ..errors import ScenarioError
from ..params import VehicleParams
from ..registry import Registry

__all__ = [
    "TRAJECTORIES",
    "TrajectoryBase",
    "ReferenceInvalid",
    "MIN_SPEED",
    "MAX_SPEED",
    "MAX_EXTENT",
    "MAX_HEADING_STEPS",
    "PATH_TABLE_PER_METRE",
    "PATH_TABLE_MAX_ROWS",
    "Coordinate",
    "Point",
    "Velocity",
    "as_time_array",
    "check_duration",
    "stack_derivatives",
    "refine_min_speed",
]

#: Reference speeds below this [m/s] count as "stopped" in :meth:`check_forward`: the tracking law
#: loses lateral authority at u = 0 (docs/physics.md §6.1) and needs a large regulariser near it (docs/physics.md §6.2).
MIN_SPEED = 1e-3

#: Fastest reference [m/s] (180 km/h, far beyond any wheeled robot the lab models): bounds every
#: derivative the controller sees, so its torques stay finite floats.
MAX_SPEED = 50.0

#: Largest |x|, |y| of a start point or waypoint [m] (10 km: far from floats' precision limits).
MAX_EXTENT = 1e4

#: Most heading relaxation times ``l_r/u`` in one run (docs/physics.md §5b): the reference heading
#: is integrated with steps no longer than that, at about 1 ms of wall time each.
MAX_HEADING_STEPS = 20_000

#: Path-table resolution [rows per metre of arc length] for the geometric trackers (docs/physics.md §12):
#: chords 1 cm long deviate from the path by at most κ Δs²/8 (6 µm on the default circle, R = 2 m).
PATH_TABLE_PER_METRE = 100.0

#: Most rows of a path table (8 MB): a longer path is sampled more coarsely (docs/physics.md §12).
PATH_TABLE_MAX_ROWS = 200_000

#: Longest Gauss-Legendre panel of the default arc length [s].
_ARC_PANEL = 0.05

#: Below this speed [m/s] the path's direction is taken from r'' (then r''').
_REST_SPEED = 1e-9

#: A coordinate of a point [m], within ±:data:`MAX_EXTENT`.
Coordinate = Annotated[float, Field(ge=-MAX_EXTENT, le=MAX_EXTENT, allow_inf_nan=False)]
Point = tuple[Coordinate, Coordinate]
VelocityComponent = Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED, allow_inf_nan=False)]
Velocity = tuple[VelocityComponent, VelocityComponent]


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


def as_time_array(t: Any) -> np.ndarray:
    """``t`` as a float64 array; non-finite times are a caller error, not a reference property."""
    arr = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError("evaluation times must be finite")
    return arr


def check_duration(duration: float) -> float:
    """``duration`` as a float; a negative or non-finite one is a :class:`ScenarioError` naming it."""
    d = float(duration)
    if not math.isfinite(d) or d < 0.0:
        raise ScenarioError("duration", f"must be a finite number of seconds >= 0, got {duration!r}")
    return d


def stack_derivatives(r: np.ndarray, r1: np.ndarray, r2: np.ndarray, r3: np.ndarray) -> np.ndarray:
    """``r, r', r'', r'''`` as the one array :meth:`TrajectoryBase.evaluate` returns."""
    return np.stack([r, r1, r2, r3], axis=0)


def refine_min_speed(
    velocity: Callable[[float], np.ndarray], grid: np.ndarray, speed: np.ndarray
) -> tuple[float, float]:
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
        derivs = self.evaluate(as_time_array(t))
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
        derivs = self.evaluate(as_time_array(t))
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
        t = as_time_array(t)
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
        duration = check_duration(duration)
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
        t_min, v_min = refine_min_speed(self.velocity, grid, speed)  # a stop between two samples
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
