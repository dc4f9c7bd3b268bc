"""The tracking controller (docs/physics.md §6.2) and the paper's planned error curve (eq. (19)).

``tracking_law`` is the recommended law of docs/physics.md §6.2, backstepping on the steering rate ("DE"). It is
a static state feedback evaluated at the control instants from the measured
``(x, y, theta, alpha, u, alpha_dot)`` and the reference ``r_d, r_d', r_d'', r_d'''``, with gains

* ``lam`` -- the paper's λ: the error obeys ``e'' + 2λe' + λ²e = 0`` (named ``lam`` because
  ``lambda_1..lambda_5`` are the constraint multipliers),
* ``k_s`` -- the steering-rate gain: ``δ = α̇ - α̇*`` decays as ``exp(-k_s t)``,
* ``eps`` -- the regulariser of the damped inverse near ``u = 0`` (line 4).

The torques come from the controller's own model (its constants vector ``c``, see
:func:`wmr_core.reduced.reduced_torques`), which may differ from the plant's.

The paper's own open-loop route (docs/physics.md §9) reuses the same law: lines 1-9 on the *planned* state,
with ``r_d`` replaced by the planned closed-loop path (19), ``eps = 0`` and ``k_s = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import compiled
from ._sincos import sincos
from .reduced import RC, torques_from_trig

__all__ = ["tracking_law", "tracking_law_trig", "planned_error", "ideal_error_norm", "PlannedPath"]

_INV_L_A = RC.inv_l_a
_L_R = RC.l_r


@compiled
def tracking_law(c, lam, k_s, eps, x, y, theta, alpha, u, alpha_dot, ref):
    """Spec §6.2, lines 1-11: the torques and the steering-rate target.

    Parameters
    ----------
    c : ndarray
        The controller's reduced constants (:meth:`VehicleParams.reduced_constants`).
    lam, k_s, eps : float
        Gains λ, k_s and the regulariser ε.
    x, y, theta, alpha, u, alpha_dot : float
        The measured state (``u`` is line 1's ``ẋ cosθ + ẏ sinθ``).
    ref : ndarray, shape (4, 2)
        Rows ``r_d``, its first, second and third derivatives at this instant.

    Returns
    -------
    tau_f, tau_alpha, alpha_dot_star : float
        Line 11's torques and line 4's steering-rate target α̇*.
    """
    sin_t, cos_t = sincos(theta)
    sin_a, cos_a = sincos(alpha)
    return tracking_law_trig(c, lam, k_s, eps, x, y, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, ref)


@compiled
def tracking_law_trig(c, lam, k_s, eps, x, y, st, ct, sin_a, cos_a, u, alpha_dot, ref):
    """:func:`tracking_law` given sin θ, cos θ, sin α, cos α (the kernel shares them with RK4)."""
    inv_l_a = c[_INV_L_A]
    l_r = c[_L_R]
    lr_la = l_r * inv_l_a
    # line 1
    inv_cos_a = 1.0 / cos_a
    T = sin_a * inv_cos_a
    s2 = 1.0 + T * T
    theta_dot = u * T * inv_l_a
    # line 2: e, e', a = r_d'' - 2λe' - λ²e, resolved in the body frame (e_t, e_n)
    x_dot = u * ct - l_r * theta_dot * st
    y_dot = u * st + l_r * theta_dot * ct
    ex = x - ref[0, 0]
    ey = y - ref[0, 1]
    edx = x_dot - ref[1, 0]
    edy = y_dot - ref[1, 1]
    ax = ref[2, 0] - 2.0 * lam * edx - lam * lam * ex
    ay = ref[2, 1] - 2.0 * lam * edy - lam * lam * ey
    a_t = ax * ct + ay * st
    a_n = -ax * st + ay * ct
    # line 3: tangential part of c'' = a
    u_dot_star = a_t + lr_la * inv_l_a * u * u * T * T
    # line 4: lateral part, damped inverse
    N = a_n - u * u * T * inv_l_a - lr_la * T * u_dot_star
    D = lr_la * u * s2
    inv_den = 1.0 / (D * D + eps * eps)
    alpha_dot_star = N * D * inv_den
    # line 5: c'' with the MEASURED steering rate
    theta_ddot = (u_dot_star * T + u * alpha_dot * s2) * inv_l_a
    cdd_t = u_dot_star - l_r * theta_dot * theta_dot
    cdd_n = u * theta_dot + l_r * theta_ddot
    cddx = cdd_t * ct - cdd_n * st
    cddy = cdd_t * st + cdd_n * ct
    # line 6: a' and its body-frame components (the frame rotates at θ')
    adx = ref[3, 0] - 2.0 * lam * (cddx - ref[2, 0]) - lam * lam * edx
    ady = ref[3, 1] - 2.0 * lam * (cddy - ref[2, 1]) - lam * lam * edy
    ad_t = adx * ct + ady * st + theta_dot * a_n
    ad_n = -adx * st + ady * ct - theta_dot * a_t
    # line 7
    u_ddot_star = ad_t + lr_la * inv_l_a * (2.0 * u * u_dot_star * T * T + 2.0 * u * u * T * s2 * alpha_dot)
    # line 8
    N_dot = (
        ad_n
        - (2.0 * u * u_dot_star * T + u * u * s2 * alpha_dot) * inv_l_a
        - lr_la * (s2 * alpha_dot * u_dot_star + T * u_ddot_star)
    )
    D_dot = lr_la * (u_dot_star * s2 + 2.0 * u * T * s2 * alpha_dot)
    # line 9: d/dt of α̇* = N D/(D² + ε²)
    alpha_dot_star_dot = (N_dot * D + N * D_dot - 2.0 * N * D * D * D_dot * inv_den) * inv_den
    # line 10: backstepping on the steering rate
    alpha_ddot_star = alpha_dot_star_dot + k_s * (alpha_dot_star - alpha_dot)
    # line 11: τ = B⁻¹ (M_r ν̇* + h) with the controller's model
    tau_f, tau_alpha = torques_from_trig(c, T, inv_cos_a, u, alpha_dot, u_dot_star, alpha_ddot_star)
    return tau_f, tau_alpha, alpha_dot_star


def planned_error(t: np.ndarray, lam: float, e0: np.ndarray, e0_dot: np.ndarray) -> np.ndarray:
    """The closed-loop error of eq. (19) and its first three derivatives.

    ``e(t) = exp(-λt) [e0 + t (ė0 + λ e0)]``, the solution of ``e'' + 2λe' + λ²e = 0``.
    With ``A = e0``, ``B = ė0 + λe0``: ``e⁽ⁿ⁾ = (-λ)ⁿ exp(-λt) [A + B t - n B/λ]``.

    Returns
    -------
    ndarray, shape (4, N, 2)
        ``e, e', e'', e'''`` at the times ``t``.
    """
    t = np.asarray(t, dtype=float)[:, None]
    A = np.asarray(e0, dtype=float)[None, :]
    B = np.asarray(e0_dot, dtype=float)[None, :] + lam * A
    decay = np.exp(-lam * t)
    return np.stack([(-lam) ** n * decay * (A + B * t - n * B / lam) for n in range(4)])


def ideal_error_norm(t: np.ndarray, lam: float, e0: np.ndarray, e0_dot: np.ndarray) -> np.ndarray:
    """``|e(t)|`` of eq. (19); ``e0 (1 + λt) exp(-λt)`` when ``ė0 = 0`` (docs/physics.md §9)."""
    return np.linalg.norm(planned_error(t, lam, e0, e0_dot)[0], axis=-1)


class PlannedPath:
    """The paper's closed-loop reference (19): ``r_c(t) = r_d(t) + e(t)``, planned once at t0.

    It has the trajectories' ``evaluate(t) -> (4, N, 2)``, so the reference pose
    (:func:`wmr_core.reference.reference_pose`) integrates the kinematics (1)-(5) along it: that is
    the planned state of the paper's open-loop route (docs/physics.md §9, erratum 9).
    """

    def __init__(self, reference, lam: float, e0: np.ndarray, e0_dot: np.ndarray):
        self.reference = reference
        self.lam = float(lam)
        self.e0 = np.asarray(e0, dtype=float)
        self.e0_dot = np.asarray(e0_dot, dtype=float)

    def evaluate(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        out = self.reference.evaluate(flat) + planned_error(flat, self.lam, self.e0, self.e0_dot)
        return out.reshape((4,) + t.shape + (2,))

    def velocity(self, t: float) -> np.ndarray:
        """``r_c'(t)`` at one time (the heading integration's cheap call)."""
        base = getattr(self.reference, "velocity", None)
        v = base(t) if callable(base) else self.reference.evaluate(np.array([t]))[1, 0]
        A, B, lam = self.e0, self.e0_dot + self.lam * self.e0, self.lam
        return v + math.exp(-lam * t) * (B - lam * A - lam * B * t)
