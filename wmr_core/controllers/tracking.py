"""The tracking controller (docs/physics.md §6.2): its config and its compiled step.

``tracking_law`` is the recommended law of docs/physics.md §6.2, backstepping on the steering rate ("DE"). It is
a static state feedback evaluated at the control instants from the measured
``(x, y, theta, alpha, u, alpha_dot)`` and the reference ``r_d, r_d', r_d'', r_d'''``, with gains

* ``lam`` -- the paper's λ: the error obeys ``e'' + 2λe' + λ²e = 0`` (named ``lam`` because
  ``lambda_1..lambda_5`` are the constraint multipliers),
* ``k_s`` -- the steering-rate gain: ``δ = α̇ - α̇*`` decays as ``exp(-k_s t)``,
* ``eps`` -- the regulariser of the damped inverse near ``u = 0`` (line 4).

The torques come from the controller's own model (its constants vector ``c``, see
:func:`wmr_core.reduced.reduced_torques`), which may differ from the plant's. The paper's
open-loop route (:mod:`wmr_core.controllers.open_loop`) reuses the same law on its plan.
:func:`tracking_step` is the law in the kernel's step signature (:data:`Mode.TRACKING`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .._jit import compiled
from .._sincos import sincos
from ..fields import quantity
from ..reduced import RC, torques_from_trig
from .base import CONTROLLERS, ControllerBase, KernelInputs
from .modes import Mode

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = [
    "MODE_TRACKING",
    "TrackingController",
    "tracking_law",
    "tracking_law_trig",
    "tracking_step",
    "steering_rate_target",
    "LAM",
    "K_S",
    "EPS",
]

#: The kernel's mode of this step (an alias of :data:`Mode.TRACKING`, the name callers used).
MODE_TRACKING = Mode.TRACKING

_INV_L_A = RC.inv_l_a
_L_R = RC.l_r

#: λ's declaration, shared with the open-loop route (the same error design, docs/physics.md §9).
LAM: dict[str, Any] = {
    "label": "λ",
    "unit": "1/s",
    "hint": "pole of the error dynamics e'' + 2λe' + λ²e = 0",
    "gt": 0.0,
    "le": 50.0,
    "gui_min": 0.1,
    "gui_max": 10.0,
    "step": 0.1,
}
K_S: dict[str, Any] = {
    "label": "k_s",
    "unit": "1/s",
    "hint": "steering-rate gain: how fast α̇ is pulled onto α̇*",
    "ge": 0.0,
    "le": 1000.0,
    "gui_min": 0.0,
    "gui_max": 100.0,
    "step": 1.0,
}
#: ε is added to a speed, D = (l_r/l_a) u (1+T²) (docs/physics.md §6.2), so it is in m/s.
EPS: dict[str, Any] = {
    "label": "ε",
    "unit": "m/s",
    "hint": "regulariser of the damped inverse near u = 0; from rest use ε >= 0.05",
    "ge": 0.0,
    "le": 10.0,
    "gui_min": 0.0,
    "gui_max": 1.0,
    "step": 1e-4,
}


@CONTROLLERS.register
class TrackingController(ControllerBase):
    """The law of docs/physics.md §6.2 on the measured state (the lab's default controller)."""

    label = "closed-loop tracking"
    hue = "blue"

    kind: Literal["tracking"] = "tracking"
    lam: float = quantity(2.0, **LAM)
    k_s: float = quantity(30.0, **K_S)
    eps: float = quantity(1e-3, **EPS)

    def ideal_lambda(self) -> float | None:
        return self.lam

    def gains(self) -> np.ndarray:
        """``λ, k_s, ε``."""
        return np.array([self.lam, self.k_s, self.eps])

    def steering_rate_target(self, c_ctrl: np.ndarray, state0: np.ndarray, ref0: np.ndarray) -> float:
        """α̇*(t0) of §6.2 line 4 with this controller's ε (it does not depend on the measured α̇)."""
        return steering_rate_target(c_ctrl, self.lam, self.eps, state0, ref0)

    def kernel_inputs(
        self,
        scenario: Scenario,
        t: np.ndarray,
        derivs: np.ndarray,
        state0: np.ndarray,
        e0: np.ndarray,
        e0_dot: np.ndarray,
    ) -> KernelInputs:
        """The law tracks the sampled reference itself; there is no plan."""
        return KernelInputs(Mode.TRACKING, self.gains(), derivs)


def steering_rate_target(c: np.ndarray, lam: float, eps: float, state0: np.ndarray, ref0: np.ndarray) -> float:
    """α̇* of §6.2 line 4 at the state ``state0`` against ``ref0`` (shape (4, 2)), with gains λ, ε."""
    return float(tracking_law(c, lam, 0.0, eps, *state0[:6], np.ascontiguousarray(ref0))[2])


@compiled
def tracking_step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """The kernel's step (:func:`wmr_core.kernel.run_loop` dispatches on :data:`Mode`): the law at instant ``k`` on the
    measured state ``m``, gains ``λ, k_s, ε``; no plan, no path progress."""
    tau_f, tau_alpha, _ = tracking_law_trig(
        c, gains[0], gains[1], gains[2], m[0], m[1], sin_t, cos_t, sin_a, cos_a, m[4], m[5], ref[:, k]
    )
    return tau_f, tau_alpha, progress


@compiled
def tracking_law(c, lam, k_s, eps, x, y, theta, alpha, u, alpha_dot, ref):
    """docs/physics.md §6.2, lines 1-11: the torques and the steering-rate target.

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
