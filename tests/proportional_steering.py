"""A controller with its own compiled step, outside the package: proportional steering (test only).

The whole controller is this module, as wmr_core/controllers/__init__.py describes for a controller
the shipped kernel has no line for: the class (registered by the test, ``CONTROLLERS.registered``),
its compiled step in the kernel's step signature, and the loop that runs it,
:func:`wmr_core.kernel.loop_with` (run_loop's code with this step's one dispatch line).

The law steers on the errors of the mass centre c against the reference r_d(t): the lateral error
``e_n = (r_d − c)·n`` (> 0: the reference is to the left) and the heading error ``ψ_e`` against the
reference's direction of travel, ``α_ref = k_n e_n + k_ψ ψ_e``; the speed loop, the steering servo
and the computed torques are the geometric trackers' inner loop (docs/physics.md §12). Linearised on
a straight line at speed u (wheelbase l_a, c a distance l_r ahead of the rear axle),
``ψ̇_e = −(u/l_a) α`` and ``ė_n = u ψ_e − (l_r u/l_a) α``: the trace −(u/l_a)(k_ψ + l_r k_n) is
negative and the determinant (u²/l_a) k_n positive, so any positive gains remove an offset.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np

from wmr_core._jit import compiled
from wmr_core.controllers import KernelInputs
from wmr_core.controllers.geometric import GeometricController, inner_torques
from wmr_core.fields import quantity
from wmr_core.kernel import loop_with

if TYPE_CHECKING:
    from wmr_core.scenario import Scenario

__all__ = ["MODE", "ProportionalSteering", "proportional_step", "LOOP"]

#: The step's mode: none of wmr_core.controllers.Mode's (loop_with refuses a taken one).
MODE = 100


@compiled
def proportional_step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """``α_ref = k_n e_n + k_ψ ψ_e`` at instant ``k``, then the inner loop's torques."""
    r = ref[:, k]
    ex = r[0, 0] - m[0]
    ey = r[0, 1] - m[1]
    e_n = -ex * sin_t + ey * cos_t
    d = math.atan2(r[1, 1], r[1, 0]) - math.atan2(sin_t, cos_t)
    psi_e = math.atan2(math.sin(d), math.cos(d))
    alpha_ref = gains[0] * e_n + gains[1] * psi_e
    tau_f, tau_alpha = inner_torques(c, gains, sin_a, cos_a, m[3], m[4], m[5], alpha_ref, r)
    return tau_f, tau_alpha, progress


#: The compiled loop with this step's dispatch line (compiled on its first run in a process).
LOOP = loop_with(MODE, proportional_step)


class ProportionalSteering(GeometricController):
    """Steering proportional to the lateral and heading errors of c."""

    label = "proportional steering (test)"
    hue = "dark brown"

    kind: Literal["proportional"] = "proportional"
    k_n: float = quantity(1.0, label="Lateral gain k_n", unit="rad/m", ge=0.0, le=20.0, gui_max=5.0, step=0.1)
    k_psi: float = quantity(1.0, label="Heading gain k_ψ", unit="", ge=0.0, le=20.0, gui_max=5.0, step=0.1)

    def steering_gains(self) -> tuple[float, float]:
        return self.k_n, self.k_psi

    def kernel_inputs(
        self,
        scenario: Scenario,
        t: np.ndarray,
        derivs: np.ndarray,
        state0: np.ndarray,
        e0: np.ndarray,
        e0_dot: np.ndarray,
    ) -> KernelInputs:
        """The sampled reference, no table; the run goes through :data:`LOOP`."""
        return KernelInputs(MODE, self.gains(), derivs, loop=LOOP)
