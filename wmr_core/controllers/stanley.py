"""The Stanley law on the dynamic tricycle (docs/physics.md §12; Hoffmann, Tomlin, Montemerlo, Thrun 2007).

The law regulates the front wheel's contact point ``p_f = c + l_f e_t``: with ``e`` its signed distance
from the path (> 0 left) and ``ψ_e = ψ(s_f) − θ`` the heading error against the path's tangent there,
``α_ref = ψ_e − atan(k e / (v_soft + u))``. The speed and the torques come from :mod:`.geometric`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from .._jit import compiled
from ..fields import quantity
from ..reduced import RC
from .base import CONTROLLERS
from .geometric import GeometricController, inner_torques, project
from .modes import Mode

if TYPE_CHECKING:
    from ..params import VehicleParams

__all__ = ["MODE_STANLEY", "StanleyController", "stanley_step"]

#: The kernel's mode of this step (an alias of :data:`Mode.STANLEY`, the name callers used).
MODE_STANLEY = Mode.STANLEY

_L_A = RC.l_a
_L_R = RC.l_r


@CONTROLLERS.register
class StanleyController(GeometricController):
    """Stanley's law at the front contact point (docs/physics.md §12)."""

    label = "Stanley"
    hue = "brown"
    regulated = "front contact"
    kernel_mode = Mode.STANLEY

    kind: Literal["stanley"] = "stanley"
    k: float = quantity(
        2.5,
        label="Stanley gain k",
        unit="1/s",
        hint="cross-track gain: α_ref = ψ_e − atan(k e/(v_soft + u))",
        ge=0.0,
        le=100.0,
        gui_min=0.0,
        gui_max=10.0,
        step=0.1,
    )
    v_soft: float = quantity(
        1.0,
        label="Softening speed",
        unit="m/s",
        hint="keeps the cross-track term bounded at low speed",
        gt=0.0,
        le=50.0,
        gui_min=0.05,
        gui_max=5.0,
        step=0.05,
    )

    def steering_gains(self) -> tuple[float, float]:
        return self.k, self.v_soft

    def regulated_offset(self, vehicle: VehicleParams) -> float:
        """The front wheel's contact point, ``c + l_f e_t``."""
        return vehicle.l_f


@compiled
def stanley_step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """The kernel's step (:func:`wmr_core.kernel.run_loop` dispatches on :data:`Mode`) on the path table ``planned``:
    ``(tau_f, tau_alpha, j)``, ``j`` the nearest table row (the next search's start)."""
    x, y, alpha, u, alpha_dot = m[0], m[1], m[3], m[4], m[5]
    st, ct = sin_t, cos_t
    l_f = c[_L_A] - c[_L_R]
    j, _, lateral, psi, _ = project(planned, x + l_f * ct, y + l_f * st, progress)
    d = psi - math.atan2(st, ct)
    psi_e = math.atan2(math.sin(d), math.cos(d))
    alpha_ref = psi_e - math.atan(gains[0] * lateral / (gains[1] + max(u, 0.0)))
    tau_f, tau_alpha = inner_torques(c, gains, sin_a, cos_a, alpha, u, alpha_dot, alpha_ref, ref[:, k])
    return tau_f, tau_alpha, j
