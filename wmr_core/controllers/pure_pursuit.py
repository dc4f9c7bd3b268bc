"""Pure pursuit on the dynamic tricycle (docs/physics.md §12; Coulter 1992): its config and its compiled step.

The law steers the rear-axle midpoint ``p_r = c − l_r e_t`` toward the look-ahead point ``g`` on the path,
an arc length ``L = L0 + k_v u`` past ``p_r``'s nearest path point: the arc through ``p_r`` tangent to the
heading and through ``g`` has curvature ``2 sin η / L_d`` (η the angle from the heading to ``g − p_r``,
``L_d = |g − p_r|``), so the kinematic bicycle of wheelbase ``l_a`` needs ``α_ref = atan(2 l_a sin η / L_d)``.
The speed and the torques come from :mod:`.geometric` (speed profile, computed-torque inner loop).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from .._jit import compiled
from ..fields import quantity
from ..reduced import RC
from .base import CONTROLLERS
from .geometric import GeometricController, inner_torques, point_at, project
from .modes import Mode

if TYPE_CHECKING:
    from ..params import VehicleParams

__all__ = ["MODE_PURE_PURSUIT", "PurePursuitController", "pure_pursuit_step"]

#: The kernel's mode of this step (an alias of :data:`Mode.PURE_PURSUIT`, the name callers used).
MODE_PURE_PURSUIT = Mode.PURE_PURSUIT

_L_A = RC.l_a
_L_R = RC.l_r


@CONTROLLERS.register
class PurePursuitController(GeometricController):
    """Pure pursuit of the rear-axle midpoint (docs/physics.md §12)."""

    label = "pure pursuit"
    hue = "green"
    regulated = "rear-axle midpoint"
    kernel_mode = Mode.PURE_PURSUIT

    kind: Literal["pure_pursuit"] = "pure_pursuit"
    lookahead: float = quantity(
        0.5,
        label="Look-ahead L0",
        unit="m",
        hint="look-ahead distance at rest; L = L0 + k_v u",
        gt=0.0,
        le=100.0,
        gui_min=0.05,
        gui_max=5.0,
        step=0.05,
    )
    k_v: float = quantity(
        0.3,
        label="Look-ahead per speed k_v",
        unit="s",
        hint="speed scaling of the look-ahead: L = L0 + k_v u",
        ge=0.0,
        le=10.0,
        gui_min=0.0,
        gui_max=2.0,
        step=0.05,
    )

    def steering_gains(self) -> tuple[float, float]:
        return self.lookahead, self.k_v

    def regulated_offset(self, vehicle: VehicleParams) -> float:
        """The rear-axle midpoint, ``c − l_r e_t``."""
        return -vehicle.l_r

    def look_ahead(self) -> tuple[float, float] | None:
        return self.lookahead, self.k_v


@compiled
def pure_pursuit_step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """The kernel's step (:func:`wmr_core.kernel.run_loop` dispatches on :data:`Mode`) on the path table ``planned``:
    ``(tau_f, tau_alpha, j)``, ``j`` the nearest table row (the next search's start)."""
    x, y, alpha, u, alpha_dot = m[0], m[1], m[3], m[4], m[5]
    st, ct = sin_t, cos_t
    l_r = c[_L_R]
    px = x - l_r * ct
    py = y - l_r * st
    j, s_near, _, _, _ = project(planned, px, py, progress)
    gx, gy = point_at(planned, s_near + gains[0] + gains[1] * max(u, 0.0), j)
    dx, dy = gx - px, gy - py
    l_d = math.sqrt(dx * dx + dy * dy)
    sin_eta = (ct * dy - st * dx) / l_d if l_d > 0.0 else 0.0
    alpha_ref = math.atan(2.0 * c[_L_A] * sin_eta / l_d) if l_d > 0.0 else 0.0
    tau_f, tau_alpha = inner_torques(c, gains, sin_a, cos_a, alpha, u, alpha_dot, alpha_ref, ref[:, k])
    return tau_f, tau_alpha, j
