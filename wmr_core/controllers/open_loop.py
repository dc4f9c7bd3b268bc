"""The paper's open-loop route (docs/physics.md §9): its config, its plan and its compiled step.

The route plans the closed-loop error curve (19) once at t0, ``r_c(t) = r_d(t) + e(t)``, integrates
the kinematics (1)-(5) along it (the planned state), and feeds forward the torques of the tracking
law's lines 1-9 and 11 computed on that planned state, with ``r_d`` replaced by ``r_c``, ``k_s = 0``
and ε ≈ 0 (:data:`OPEN_LOOP_EPS`). It has no feedback: it is exact only with a perfect model and a
consistent start. :func:`open_loop_step` is the kernel's step (:data:`Mode.OPEN_LOOP`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import ValidationError, model_validator

from .._jit import compiled
from ..errors import ScenarioError, describe_error
from ..fields import quantity
from ..reference import reference_pose
from .base import CONTROLLERS, ControllerBase, KernelInputs
from .modes import Mode
from .tracking import LAM, TrackingController, steering_rate_target, tracking_law

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = [
    "MODE_OPEN_LOOP",
    "OPEN_LOOP_EPS",
    "LEGACY_KEYS",
    "OpenLoopController",
    "planned_error",
    "ideal_error_norm",
    "PlannedPath",
    "planned_torque",
    "open_loop_step",
]

#: The kernel's mode of this step (an alias of :data:`Mode.OPEN_LOOP`, the name callers used).
MODE_OPEN_LOOP = Mode.OPEN_LOOP

#: The open-loop route's regulariser: the ε = 0 of docs/physics.md §9, except that α̇* = N D/(D² + ε²) is then
#: 0/0 at rest (the paper's example 1); 1e-9 changes nothing where D is not ~0.
OPEN_LOOP_EPS = 1e-9

#: Keys that scenario files written before the controllers became one model per kind carry for an
#: open-loop controller (the old single model dumped every gain). The route never read them
#: (k_s = 0 and ε ≈ 0 by construction), so they are dropped on loading, after the range check
#: they always had; any other unknown key is still an error.
LEGACY_KEYS = ("k_s", "eps")


@CONTROLLERS.register
class OpenLoopController(ControllerBase):
    """The paper's route: plan (19) once, feed forward the torques on the planned state (§9)."""

    label = "open-loop plan (paper §4)"
    hue = "purple"

    kind: Literal["open_loop"] = "open_loop"
    lam: float = quantity(2.0, **LAM)

    @model_validator(mode="before")
    @classmethod
    def _drop_legacy_keys(cls, data: Any) -> Any:
        """Drop :data:`LEGACY_KEYS`, each after the check the old model made of it (so a bad value
        is still an error naming its field, never silently ignored)."""
        if not isinstance(data, dict) or not any(key in data for key in LEGACY_KEYS):
            return data
        for key in LEGACY_KEYS:
            if key in data:
                try:
                    TrackingController.model_validate({key: data[key]})
                except ValidationError as err:
                    raise ScenarioError(key, describe_error(err).removeprefix(f"{key}: ")) from None
        return {key: value for key, value in data.items() if key not in LEGACY_KEYS}

    def ideal_lambda(self) -> float | None:
        return self.lam

    def gains(self) -> np.ndarray:
        """``λ`` and the route's ``ε`` (:data:`OPEN_LOOP_EPS`)."""
        return np.array([self.lam, OPEN_LOOP_EPS])

    def steering_rate_target(self, c_ctrl: np.ndarray, state0: np.ndarray, ref0: np.ndarray) -> float:
        """α̇*(t0) of §6.2 line 4 with ε ≈ 0: at t0 the plan (19) gives the same
        ``a = r_d'' - 2λė0 - λ²e0`` as the reference."""
        return steering_rate_target(c_ctrl, self.lam, OPEN_LOOP_EPS, state0, ref0)

    def kernel_inputs(
        self,
        scenario: Scenario,
        t: np.ndarray,
        derivs: np.ndarray,
        state0: np.ndarray,
        e0: np.ndarray,
        e0_dot: np.ndarray,
    ) -> KernelInputs:
        """The plan (19) and the planned state at the control instants and the midpoints between them.

        A feed-forward is known in advance: the kernel holds over each period the plan's mean
        torque, from the plan at the period's ends and midpoint (:func:`planned_torque`).
        """
        plan = PlannedPath(scenario.trajectory, self.lam, e0, e0_dot)
        dt = scenario.dt
        t_plan = np.arange(2 * (t.size - 1) + 1) * (0.5 * dt)
        # reference_pose reads only evaluate() and velocity() (its Path protocol), which the plan has
        pose = reference_pose(plan, scenario.vehicle, t_plan, theta0=float(state0[2]))
        planned = np.column_stack([pose.r, pose.theta, pose.alpha, pose.u, pose.alpha_dot])
        return KernelInputs(Mode.OPEN_LOOP, self.gains(), plan.evaluate(t_plan), planned)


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
    """``|e(t)|`` of eq. (19); ``e0 (1 + λt) exp(-λt)`` when ``ė0 = 0`` (docs/physics.md §9).

    ``e(t)`` alone, as :func:`planned_error`'s first row (the same floating-point operations),
    without its three derivatives: a chart evaluates it at every sample of a run. Column by column
    and the norm as ``sqrt(x² + y²)``: the same values as ``np.linalg.norm(e, axis=-1)`` bit for bit
    (tests/test_simulation.py), about four times faster than its reduction over pairs."""
    t = np.asarray(t, dtype=float)
    A = np.asarray(e0, dtype=float)
    B = np.asarray(e0_dot, dtype=float) + lam * A
    decay = np.exp(-lam * t)
    ex = decay * (A[0] + B[0] * t)
    ey = decay * (A[1] + B[1] * t)
    return np.sqrt(ex * ex + ey * ey)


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


@compiled
def _plan_torque_at(c, lam, eps, planned, ref, j):
    """docs/physics.md §9: lines 1-9 and 11 on the planned state ``planned[j]`` (ε ≈ 0, no k_s term)."""
    p = planned[j]
    tau_f, tau_alpha, _ = tracking_law(c, lam, 0.0, eps, p[0], p[1], p[2], p[3], p[4], p[5], ref[:, j])
    return tau_f, tau_alpha


@compiled
def planned_torque(c, lam, eps, planned, ref, k, n):
    """The feed-forward torque held over period k: the plan's mean over it (Simpson's rule).

    ``planned`` and ``ref`` hold the plan at the period ends and midpoints (rows 2k, 2k+1, 2k+2).
    Holding the mean, not the start value, keeps the velocity increments of the open loop
    exact to high order; with no feedback any bias of the hold would accumulate.
    """
    f0, a0 = _plan_torque_at(c, lam, eps, planned, ref, 2 * k)
    if k == n:
        return f0, a0
    f1, a1 = _plan_torque_at(c, lam, eps, planned, ref, 2 * k + 1)
    f2, a2 = _plan_torque_at(c, lam, eps, planned, ref, 2 * k + 2)
    return (f0 + 4.0 * f1 + f2) / 6.0, (a0 + 4.0 * a1 + a2) / 6.0


@compiled
def open_loop_step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """The kernel's step (:func:`wmr_core.kernel.run_loop` dispatches on :data:`Mode`): period ``k``'s feed-forward
    torque from the plan (gains ``λ, ε``); the measured state is not read (no feedback)."""
    tau_f, tau_alpha = planned_torque(c, gains[0], gains[1], planned, ref, k, n)
    return tau_f, tau_alpha, progress
