"""The reference pose along a trajectory: θ_d, α_d and their rates (docs/physics.md §9 "Reference pose along a path").

Along a path ``r_d(t)`` the vehicle frame centre must satisfy the rear-axle constraint (1),
``l_r θ̇ = −ẋ sinθ + ẏ cosθ`` (the paper's eq. (18) along the reference), and the front wheel the
lateral constraint (3), which with (1) is ``tan α = l_a θ̇ / u`` (docs/physics.md §1, ``u = ċ·e_t``).

* The start heading is ``θ_d(t0) = ψ(t0) − asin(l_r ψ̇(t0)/|ṙ_d(t0)|)`` with ψ the tangent angle;
  it is exact on a circle (θ0 of docs/physics.md §5b). At rest (the line of example (a)) the direction of
  ``r̈_d`` is used and there is no asin term.
* θ_d is then integrated forward with (18); on the forward branch (u > 0) a start-heading error
  decays at the rate u/l_r (docs/physics.md §5b, erratum 8).
* Everything else follows analytically from θ_d and ``r', r'', r'''`` (``c̈_t = r̈·e_t``,
  ``c̈_n = r̈·e_n``):

  ====================  ==================================================================
  ``θ̇``                 ``(r'·e_n)/l_r``                                          (1)
  ``u``, ``u̇``          ``r'·e_t``,  ``c̈_t + l_r θ̇²``
  ``θ̈``                 ``(c̈_n − θ̇ u)/l_r``                                       (6)
  ``θ⁽³⁾``, ``ü``       ``(c⃛_n − θ̇ c̈_t − θ̈ u − θ̇ u̇)/l_r``,  ``c⃛_t + θ̇ c̈_n + 2 l_r θ̇ θ̈``
  ``α``                 ``atan(l_a θ̇ / u)``                                       (3)
  ====================  ==================================================================

  and ``α̇``, ``α̈`` by differentiating ``α = atan2(p, q)`` with ``p = l_a θ̇``, ``q = u``.

A kind with a closed form for θ_d says so through its ``closed_form_heading`` method (the line:
constant; the circle: linear in t); it is used by default, and ``method="integrate"`` forces the
general path for it too (the tests compare both). Nothing here knows the kinds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from scipy.integrate import solve_ivp

from .params import VehicleParams
from .trajectories import MAX_HEADING_STEPS, ReferenceInvalid, TrajectoryBase

__all__ = ["Path", "ReferencePose", "reference_pose", "path_frame", "initial_heading"]

#: Below this speed [m/s] the path's tangent is taken from r'' (then r''') instead of r'.
_REST_SPEED = 1e-9

#: Integration tolerances for eq. (18) (docs/physics.md §9: DOP853, rtol 1e-11).
_RTOL, _ATOL = 1e-11, 1e-12

#: Heading rates below this [rad/s] are exactly zero in the integration of eq. (18).
_ZERO_RATE = 1e-100

#: Step cap [s]. On smooth paths DOP853 takes ~0.5 s steps whose dense-output interpolant is far
#: less accurate than the steps (circle: 4e-9 rad vs 1e-10); 0.2 s brings it to ~1e-14.
_MAX_STEP = 0.2
# The cap is also held below the heading's relaxation time l_r/u (the linearised rate of (18),
# docs/physics.md §5b): steps near DOP853's stability edge (h u/l_r ≈ 7) cost 1e-8 in α on a short wheelbase.


class Path(Protocol):
    """What the reference pose needs of a path: every trajectory kind, and the open-loop route's plan."""

    def evaluate(self, t: Any) -> np.ndarray:
        """``r, r', r'', r'''`` at times ``t``; shape ``(4, *t.shape, 2)``."""
        ...

    def velocity(self, t: float) -> np.ndarray:
        """``r'(t)`` at one time."""
        ...


@dataclass(frozen=True, eq=False)
class ReferencePose:
    """The reference's kinematic state at times ``t`` (docs/physics.md §9), all float64 arrays of length N.

    ``r``, ``r_dot`` are (N, 2); ``u = ṙ_d·e_t(θ_d)`` is the forward speed along the body axis.
    """

    t: np.ndarray
    r: np.ndarray
    r_dot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    alpha: np.ndarray
    alpha_dot: np.ndarray
    alpha_ddot: np.ndarray
    u: np.ndarray
    u_dot: np.ndarray
    theta_ddot: np.ndarray


# ------------------------------------------------------------------------------------------------
# Path frame and start heading
# ------------------------------------------------------------------------------------------------


def _direction(derivs: np.ndarray) -> tuple[np.ndarray, int]:
    """Unit direction of motion from ``(r, r', r'', r''')`` at one time, and the order used."""
    for order in (1, 2, 3):
        v = derivs[order]
        n = float(np.hypot(v[0], v[1]))
        if n > _REST_SPEED:
            return v / n, order
    raise ReferenceInvalid("trajectory", "the reference has no direction of motion at t0 (r', r'', r''' all zero)")


def path_frame(trajectory: Path, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent and left unit normal of the path at ``t0`` (docs/physics.md §9 "Offsets").

    Offsets of the start state are measured in this frame: longitudinal along the tangent,
    lateral along the left normal. At rest the tangent is the direction of ``r''`` (then ``r'''``).
    """
    tangent, _ = _direction(trajectory.evaluate(np.array([float(t0)]))[:, 0])
    return tangent, np.array([-tangent[1], tangent[0]])


def initial_heading(trajectory: Path, vehicle: VehicleParams, t0: float = 0.0) -> float:
    """``θ_d(t0) = ψ(t0) − asin(l_r ψ̇(t0)/|ṙ_d(t0)|)`` (docs/physics.md §9; exact on a circle, §5b).

    ``ψ̇ = (x'y'' − y'x'')/|r'|²``. At rest ψ is the direction of ``r''`` and the asin term is 0.
    The result is wrapped into (−π, π]. The asin argument ``l_r κ`` is clipped to [−1, 1] (a curvature radius below l_r at t0).
    """
    derivs = trajectory.evaluate(np.array([float(t0)]))[:, 0]
    tangent, order = _direction(derivs)
    psi = math.atan2(tangent[1], tangent[0])
    if order != 1:
        return psi
    v, a = derivs[1], derivs[2]
    speed = math.hypot(v[0], v[1])
    psi_dot = (v[0] * a[1] - v[1] * a[0]) / speed**2
    return _wrap(psi - math.asin(min(1.0, max(-1.0, vehicle.l_r * psi_dot / speed))))


# ------------------------------------------------------------------------------------------------
# Heading integration, eq. (18)
# ------------------------------------------------------------------------------------------------


def _wrap(angle: float) -> float:
    """``angle`` in (−π, π]."""
    if -math.pi < angle <= math.pi:
        return angle  # untouched: no rounding for the common case
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def _max_step(trajectory: Path, l_r: float, t0: float, t1: float) -> float:
    """Step cap ``min(_MAX_STEP, l_r/max speed)``: keeps ``h u/l_r <= 1`` (see ``_MAX_STEP``).

    Raises :class:`ReferenceInvalid` when the cap would take more than ``MAX_HEADING_STEPS`` steps:
    the heading relaxes in ``l_r/u`` (docs/physics.md §5b), and a run of very many relaxation
    times would take minutes to integrate.
    """
    vel = trajectory.evaluate(np.linspace(t0, t1, 201))[1]
    speed = float(np.hypot(vel[:, 0], vel[:, 1]).max())
    if speed * _MAX_STEP <= l_r:
        return _MAX_STEP
    if (t1 - t0) * speed > MAX_HEADING_STEPS * l_r:
        raise ReferenceInvalid(
            "duration",
            f"the reference heading relaxes in l_r/u = {l_r / speed:.3g} s (docs/physics.md §5b), "
            f"{(t1 - t0) * speed / l_r:.3g} times in {t1 - t0:.4g} s, more than the {MAX_HEADING_STEPS} allowed: "
            f"allowed duration <= {MAX_HEADING_STEPS * l_r / speed:.4g} s (or a slower reference, a longer l_r)",
        )
    return l_r / speed


def _integrate_heading(trajectory: Path, l_r: float, t: np.ndarray, theta0: float) -> np.ndarray:
    """θ_d(t) from ``l_r θ̇ = −ẋ_d sinθ + ẏ_d cosθ`` (eq. (18), i.e. constraint (1)), DOP853."""
    if t[-1] == t[0]:
        return np.full(t.shape, theta0)
    velocity: Callable[[float], np.ndarray] = trajectory.velocity  # a kind's fast scalar call, or the base's
    max_step = _max_step(trajectory, l_r, float(t[0]), float(t[-1]))

    def rhs(s: float, y: np.ndarray) -> np.ndarray:
        v = velocity(s)
        rate = (-v[0] * math.sin(y[0]) + v[1] * math.cos(y[0])) / l_r
        # Physically zero: once the heading has converged (long straight runs), rates of 1e-160
        # would underflow DOP853's squared error norms to 0/0 (a RuntimeWarning, a stalled step).
        return np.array([rate if abs(rate) > _ZERO_RATE else 0.0])

    sol = solve_ivp(
        rhs, (t[0], t[-1]), [theta0], method="DOP853", rtol=_RTOL, atol=_ATOL, max_step=max_step, dense_output=True
    )
    if not sol.success:  # pragma: no cover - a smooth scalar ODE; kept for a clear message
        raise ReferenceInvalid("trajectory", f"integrating the reference heading (eq. (18)) failed: {sol.message}")
    theta = sol.sol(t)[0]
    theta[0] = theta0
    return theta


# ------------------------------------------------------------------------------------------------
# Pose from heading and path derivatives
# ------------------------------------------------------------------------------------------------


def _pose_from_heading(t: np.ndarray, derivs: np.ndarray, theta: np.ndarray, vehicle: VehicleParams) -> ReferencePose:
    """All rates from θ_d and ``r', r'', r'''`` by analytic differentiation of (1) and (3)."""
    l_r, l_a = vehicle.l_r, vehicle.l_a
    r, r1, r2, r3 = derivs
    c, s = np.cos(theta), np.sin(theta)

    def along(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # components on e_t, e_n
        return v[:, 0] * c + v[:, 1] * s, -v[:, 0] * s + v[:, 1] * c

    u, w = along(r1)
    c2t, c2n = along(r2)
    c3t, c3n = along(r3)

    theta_dot = w / l_r  # (1)
    theta_ddot = (c2n - theta_dot * u) / l_r  # (6)
    u_dot = c2t + l_r * theta_dot**2
    theta_3 = (c3n - theta_dot * c2t - theta_ddot * u - theta_dot * u_dot) / l_r
    u_ddot = c3t + theta_dot * c2n + 2.0 * l_r * theta_dot * theta_ddot

    # tan α = l_a θ̇ / u (3): α = atan2(p, q) on the branch |α| <= π/2 (sign flip if u < 0).
    p, p1, p2 = l_a * theta_dot, l_a * theta_ddot, l_a * theta_3
    q, q1, q2 = u, u_dot, u_ddot
    sgn = np.where(q < 0.0, -1.0, 1.0)
    alpha = np.arctan2(sgn * p, sgn * q)
    den = p**2 + q**2
    ok = den > 1e-24  # at rest on a straight line (example (a), t = 0) α = 0 and is stationary
    den_safe = np.where(ok, den, 1.0)
    num = p1 * q - p * q1
    num_dot = p2 * q - p * q2
    alpha_dot = np.where(ok, num / den_safe, 0.0)
    alpha_ddot = np.where(ok, num_dot / den_safe - num * 2.0 * (p * p1 + q * q1) / den_safe**2, 0.0)

    return ReferencePose(
        t=t,
        r=r,
        r_dot=r1,
        theta=theta,
        theta_dot=theta_dot,
        alpha=alpha,
        alpha_dot=alpha_dot,
        alpha_ddot=alpha_ddot,
        u=u,
        u_dot=u_dot,
        theta_ddot=theta_ddot,
    )


def _closed_form_heading(trajectory: Path, vehicle: VehicleParams, t: np.ndarray) -> np.ndarray | None:
    """The kind's closed-form θ_d, on the integrated path's branch; ``None`` if it has none (or is no kind)."""
    theta = trajectory.closed_form_heading(vehicle, t) if isinstance(trajectory, TrajectoryBase) else None
    if theta is None:
        return None
    # Same branch as the integrated path: θ_d(t[0]) in (−π, π], continuous after.
    return theta + (_wrap(float(theta[0])) - float(theta[0]))


def reference_pose(
    trajectory: Path,
    vehicle: VehicleParams,
    t: Any,
    *,
    theta0: float | None = None,
    method: Literal["auto", "integrate"] = "auto",
) -> ReferencePose:
    """The reference pose (θ_d, α_d and rates) along ``trajectory`` at sorted times ``t`` (docs/physics.md §9).

    Parameters
    ----------
    trajectory
        Any trajectory kind (a :class:`~wmr_core.trajectories.TrajectoryBase`), or any :class:`Path`.
    vehicle
        Supplies ``l_r`` (constraint (1)) and ``l_a`` (constraint (3)).
    t
        1-D, non-decreasing, finite times [s]; the heading starts at ``t[0]``.
    theta0
        Start heading θ_d(t[0]) [rad], used as given; default :func:`initial_heading`, in (−π, π]
        (θ_d is continuous, not wrapped, after t[0]). A different value shows the forward branch
        converging (rate u/l_r, docs/physics.md §5b). Forces the integration.
    method
        ``"auto"``: the kind's closed form where it has one (line, circle), eq. (18) integrated otherwise;
        ``"integrate"``: always integrate.

    Returns
    -------
    ReferencePose
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    if np.any(np.diff(t) < 0.0):
        raise ValueError("t must be sorted (non-decreasing): the heading is integrated forward from t[0]")
    if method not in ("auto", "integrate"):
        raise ValueError(f"method must be 'auto' or 'integrate', got {method!r}")

    theta = None
    if method == "auto" and theta0 is None:
        theta = _closed_form_heading(trajectory, vehicle, t)
    if theta is None:
        start = initial_heading(trajectory, vehicle, float(t[0])) if theta0 is None else float(theta0)
        theta = _integrate_heading(trajectory, vehicle.l_r, t, start)
    return _pose_from_heading(t, trajectory.evaluate(t), theta, vehicle)
