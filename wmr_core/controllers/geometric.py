"""What pure pursuit and Stanley share (docs/physics.md §12): the path table, its search, the speed profile
and the computed-torque inner loop.

A geometric tracker sets a steering angle from the path's geometry; the speed follows the trajectory's own
speed profile in time, ``u_d(t) = |ṙ_d(t)|``; an inner loop turns both into torques through the reduced
dynamics the tracking law uses (:func:`wmr_core.reduced.torques_from_trig`):

* ``u̇* = u̇_d + k_u (u_d − u)``,
* ``α̈* = ω² (α_ref − α) − 2ζω α̇`` (a second-order steering servo; the geometric command's own rates are
  not known in closed form and are taken as zero, which is exact in steady state on a circle),
* ``τ = B⁻¹ (M_r ν̇* + h)`` with the controller's model.

The kernel gets the path as a table (:meth:`wmr_core.trajectories.TrajectoryBase.path_table`, rows
``s, x, y, ψ, κ, t`` at uniform arc length, from the trajectory's own formulas), in the ``planned``
argument of :func:`wmr_core.kernel.run_loop`, and the six gains (the steering law's two, then ``k_u,
ω, ζ`` and the steering command limit) in its ``gains`` vector. The search for the nearest row
starts where the last one ended (monotone progress, amortised O(1) per step).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .._jit import compiled
from ..fields import quantity
from ..reduced import RC, torques_from_trig
from ..trajectories import MIN_SPEED, PATH_TABLE_PER_METRE
from .base import ControllerBase, KernelInputs
from .modes import Mode

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = [
    "GeometricController",
    "project",
    "point_at",
    "speed_profile",
    "inner_torques",
    "path_table_for",
    "trace_points",
]

_L_A = RC.l_a
_L_R = RC.l_r


def _inner(label: str, default: float, unit: str, hint: str, hi: float, gui_max: float, step: float) -> Any:
    return quantity(default, label=label, unit=unit, hint=hint, gt=0.0, le=hi, gui_min=step, gui_max=gui_max, step=step)


class GeometricController(ControllerBase):
    """A steering law on the path's geometry with the speed profile and the computed-torque inner loop (§12)."""

    #: The kernel's mode of the kind's step (each kind sets its own).
    kernel_mode: ClassVar[Mode]

    k_u: float = _inner("k_u", 5.0, "1/s", "speed loop gain: u̇* = u̇_d + k_u (u_d − u)", 1000.0, 50.0, 0.5)
    omega_alpha: float = _inner("ω_α", 20.0, "rad/s", "steering servo bandwidth ω", 1000.0, 100.0, 1.0)
    zeta_alpha: float = _inner("ζ_α", 1.0, "", "steering servo damping ζ", 10.0, 3.0, 0.05)
    max_steer: float = quantity(
        1.2,
        label="Steering command limit",
        unit="rad",
        hint="|α_ref| is clipped to this (keep it below the scenario's steering limit)",
        gt=0.0,
        lt=math.pi / 2,
        gui_min=0.1,
        gui_max=1.5,
        step=0.05,
    )

    def steering_rate_target(self, c_ctrl: np.ndarray, state0: np.ndarray, ref0: np.ndarray) -> float:
        """α̇* of the steering servo: it commands no rate of its own (α̇_ref = 0)."""
        return 0.0

    def steering_gains(self) -> tuple[float, float]:
        """The steering law's two gains (the first two of :meth:`gains`)."""
        raise NotImplementedError(f"controller kind {self.kind!r} has no steering gains")

    def gains(self) -> np.ndarray:
        """The steering law's two gains, then the inner loop's ``k_u, ω_α, ζ_α`` and the command limit."""
        g0, g1 = self.steering_gains()
        return np.array([g0, g1, self.k_u, self.omega_alpha, self.zeta_alpha, self.max_steer])

    def kernel_inputs(
        self,
        scenario: Scenario,
        t: np.ndarray,
        derivs: np.ndarray,
        state0: np.ndarray,
        e0: np.ndarray,
        e0_dot: np.ndarray,
    ) -> KernelInputs:
        """The path table in ``planned``; the sampled reference (for u_d, u̇_d) in ``ref``."""
        return KernelInputs(self.kernel_mode, self.gains(), derivs, path_table_for(scenario))


def path_table_for(scenario: Scenario, per_metre: float = PATH_TABLE_PER_METRE) -> np.ndarray:
    """The scenario's path table over the reachable range: the run, then half as long again plus 2 s
    (a robot ahead of its reference, and a look-ahead past it), cut where the reference stops after the run."""
    trajectory = scenario.trajectory
    t_end = 1.5 * scenario.duration + 2.0
    after = np.linspace(scenario.duration, t_end, 401)
    v = trajectory.evaluate(after)[1]
    slow = np.nonzero(np.hypot(v[:, 0], v[:, 1]) < MIN_SPEED)[0]
    if slow.size:
        t_end = float(after[max(int(slow[0]) - 1, 0)])
    return trajectory.path_table(max(t_end, scenario.duration), per_metre)


@compiled
def _dist2(planned, j, px, py):
    dx = planned[j, 1] - px
    dy = planned[j, 2] - py
    return dx * dx + dy * dy


@compiled
def project(planned, px, py, j0):
    """The point's projection on the path table ``planned``, searched from row ``j0``.

    Walks to the locally nearest row (forward first: progress is monotone in normal driving), then
    projects on its two chords. Returns ``j, s, lateral, ψ, κ``: the nearest row, the projection's arc
    length, the signed distance (> 0 left of the path's direction), and ψ, κ interpolated there.
    """
    n = planned.shape[0]
    j = min(max(j0, 0), n - 1)
    d = _dist2(planned, j, px, py)
    while j + 1 < n:
        dn = _dist2(planned, j + 1, px, py)
        if dn > d:
            break
        j += 1
        d = dn
    while j - 1 >= 0:
        dp = _dist2(planned, j - 1, px, py)
        if dp >= d:
            break
        j -= 1
        d = dp
    best = np.inf
    s = lateral = psi = kappa = 0.0
    for a in range(max(j - 1, 0), min(j + 1, n - 1)):
        ax, ay = planned[a, 1], planned[a, 2]
        dx, dy = planned[a + 1, 1] - ax, planned[a + 1, 2] - ay
        chord2 = dx * dx + dy * dy
        w = ((px - ax) * dx + (py - ay) * dy) / chord2 if chord2 > 0.0 else 0.0
        w = min(max(w, 0.0), 1.0)
        qx, qy = ax + w * dx - px, ay + w * dy - py
        dist2 = qx * qx + qy * qy
        if dist2 < best:
            best = dist2
            s = planned[a, 0] + w * (planned[a + 1, 0] - planned[a, 0])
            sign = 1.0 if dx * (py - ay) - dy * (px - ax) >= 0.0 else -1.0
            lateral = sign * math.sqrt(dist2)
            psi = planned[a, 3] + w * (planned[a + 1, 3] - planned[a, 3])
            kappa = planned[a, 4] + w * (planned[a + 1, 4] - planned[a, 4])
    return j, s, lateral, psi, kappa


@compiled
def point_at(planned, s_target, j):
    """The path point at arc length ``s_target`` (interpolated on the chord; straight on past the table's end)."""
    n = planned.shape[0]
    j = min(max(j, 0), n - 2)
    while j + 2 < n and planned[j + 1, 0] <= s_target:
        j += 1
    ds = planned[j + 1, 0] - planned[j, 0]
    w = (s_target - planned[j, 0]) / ds if ds > 0.0 else 0.0
    return (
        planned[j, 1] + w * (planned[j + 1, 1] - planned[j, 1]),
        planned[j, 2] + w * (planned[j + 1, 2] - planned[j, 2]),
    )


@compiled
def speed_profile(ref_k):
    """``u_d = |ṙ_d|`` and ``u̇_d = ṙ_d·r̈_d/|ṙ_d|`` at one instant (at rest ``u̇_d = |r̈_d|``)."""
    vx, vy = ref_k[1, 0], ref_k[1, 1]
    u_d = math.sqrt(vx * vx + vy * vy)
    if u_d > 1e-9:
        return u_d, (vx * ref_k[2, 0] + vy * ref_k[2, 1]) / u_d
    return u_d, math.sqrt(ref_k[2, 0] ** 2 + ref_k[2, 1] ** 2)


@compiled
def inner_torques(c, gains, sin_a, cos_a, alpha, u, alpha_dot, alpha_ref, ref_k):
    """The inner loop: speed profile and steering servo to ``ν̇*``, then ``τ = B⁻¹(M_r ν̇* + h)`` (§12)."""
    k_u, w, zeta, max_steer = gains[2], gains[3], gains[4], gains[5]
    alpha_ref = min(max(alpha_ref, -max_steer), max_steer)
    u_d, u_dot_d = speed_profile(ref_k)
    u_dot_star = u_dot_d + k_u * (u_d - u)
    alpha_ddot_star = w * w * (alpha_ref - alpha) - 2.0 * zeta * w * alpha_dot
    inv_cos_a = 1.0 / cos_a
    return torques_from_trig(c, sin_a * inv_cos_a, inv_cos_a, u, alpha_dot, u_dot_star, alpha_ddot_star)


@compiled
def trace_points(planned, offset, ahead, look0, look_v, states, out):
    """For every recorded state: the regulated point and its projection, with the kernel's own search.

    The point is ``c + offset e_t`` (0: the mass centre c); ``ahead`` (pure pursuit) also writes its
    look-ahead point at ``s + look0 + look_v u``. ``out`` rows: point x, y, projection s, lateral,
    look-ahead x, y (NaN without one).
    """
    j = 0
    for k in range(states.shape[0]):
        x, y, theta, u = states[k, 0], states[k, 1], states[k, 2], states[k, 4]
        ct, st = math.cos(theta), math.sin(theta)
        px = x + offset * ct
        py = y + offset * st
        j, s, lateral, _, _ = project(planned, px, py, j)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = px, py, s, lateral
        if ahead:
            gx, gy = point_at(planned, s + look0 + look_v * max(u, 0.0), j)
            out[k, 4], out[k, 5] = gx, gy
        else:
            out[k, 4], out[k, 5] = np.nan, np.nan
