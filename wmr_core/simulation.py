"""Closed-loop simulation: scenario -> start state and sampled reference -> kernel -> result (docs/physics.md §9).

:func:`simulate` never raises for a run that goes wrong (a non-finite state, the steering limit):
such a run ends early and the result says why. A run that drives backwards goes on to its end
(the tracking law assumes forward motion) and is reported as ``"reversed"``, with the time. It
raises ``ValueError`` (pydantic's ``ValidationError``,
:class:`~wmr_core.trajectories.ReferenceInvalid`, :class:`~wmr_core.params.PaperModelError`) only
for a scenario that cannot be run at all, and :class:`~wmr_core.errors.ScenarioError` for a
controller kind whose mode the kernel has no step for.

The controller is dispatched once: its config prepares the kernel's inputs
(:meth:`~wmr_core.controllers.ControllerBase.kernel_inputs`); the plant gives its constants
(:meth:`~wmr_core.plants.PlantBase.constants`). Nothing here asks which kind either is.
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from ._jit import compiled
from .errors import ScenarioError
from .kernel import (
    N_EXTRA,
    N_EXTRA_ROLLING,
    N_STATE,
    STATUS_COMPLETED,
    STATUS_NOT_FINITE,
    STATUS_STEERING_LIMIT,
    STATUS_UNKNOWN_MODE,
    flush_tiny,
    run_loop,
)
from .params import VehicleParams
from .plants.friction import PLANT_FRICTION
from .reduced import coordinate_rates
from .reference import path_frame, reference_pose
from .results import SimulationResult
from .scenario import Scenario
from .trajectories import TrajectoryBase

__all__ = ["simulate", "initial_conditions", "first_reversal", "REVERSE_TOLERANCE"]

_STATUS_NAMES = {
    STATUS_COMPLETED: "completed",
    STATUS_NOT_FINITE: "not_finite",
    STATUS_STEERING_LIMIT: "steering_limit",
}

#: How far below zero the forward speed ``u`` may go before a run counts as driving backwards
#: [m/s]. The tracking law holds only for forward motion: in reverse the heading dynamics are
#: unstable (docs/physics.md §6.1, §8). Runs from rest (the paper's example (a)) start at exactly
#: u = 0, where rounding can leave u a few ulps of the step's increment below zero (~1e-19 m/s);
#: 1e-6 m/s is far above that and far below any real reversal: backing at it for the longest
#: run (600 s) moves the robot 0.6 mm.
REVERSE_TOLERANCE = 1e-6


@functools.lru_cache(maxsize=64)
def _start_on_reference(
    trajectory: TrajectoryBase, vehicle: VehicleParams
) -> tuple[float, float, float, float, float, float]:
    """``θ_d, α_d, u_d, α̇_d`` of the reference pose at t0 and the path's unit tangent there.

    A pure function of two frozen models, kept for the runs that follow: a slider drag changes the
    controller, not the path, and the pose at one instant costs as much as a short run's loop.
    Models equal field by field give one entry (two that differ only in the sign of a zero would
    share it; no such pair is a different path).
    """
    pose = reference_pose(trajectory, vehicle, np.zeros(1))
    tangent, _ = path_frame(trajectory, 0.0)
    return (
        float(pose.theta[0]),
        float(pose.alpha[0]),
        float(pose.u[0]),
        float(pose.alpha_dot[0]),
        float(tangent[0]),
        float(tangent[1]),
    )


def _start_pose(trajectory: TrajectoryBase, vehicle: VehicleParams) -> tuple[float, float, float, float, float, float]:
    """:func:`_start_on_reference`, cached when both models hash (a kind with a list field may not)."""
    try:
        return _start_on_reference(trajectory, vehicle)
    except TypeError:  # unhashable: compute it each time
        return _start_on_reference.__wrapped__(trajectory, vehicle)


#: The longest run whose sampled reference is kept for the runs that follow (60 s at 1 kHz, 3.8 MB);
#: with :data:`_KEPT_REFERENCES` entries at most about 15 MB stay cached.
_KEPT_REFERENCE_SAMPLES = 60_001
_KEPT_REFERENCES = 4


@functools.lru_cache(maxsize=_KEPT_REFERENCES)
def _kept_reference(trajectory: TrajectoryBase, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``t = k dt`` for k = 0..n and the reference sampled there, read-only (never handed out)."""
    t = np.arange(n + 1) * dt
    derivs = trajectory.evaluate(t)
    t.flags.writeable = derivs.flags.writeable = False
    return t, derivs


def sampled_reference(trajectory: TrajectoryBase, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The control instants ``t`` (k dt, k = 0..n) and ``trajectory.evaluate(t)``, as fresh arrays.

    A pure function of a frozen model and the grid, so the last few are kept and copied (a copy
    costs a fraction of the sines and cosines; a slider drag changes the controller, not the
    path). The caller owns what it gets: a kept result never shares the cached arrays.
    """
    if n + 1 <= _KEPT_REFERENCE_SAMPLES:
        try:
            t, derivs = _kept_reference(trajectory, n, dt)
        except TypeError:  # an unhashable model: sample it each time
            pass
        else:
            return t.copy(), derivs.copy()
    t = np.arange(n + 1) * dt
    return t, trajectory.evaluate(t)


def initial_conditions(scenario: Scenario, ref0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The start state on the reference's kinematic state, displaced in the path frame (docs/physics.md §9).

    Parameters
    ----------
    scenario : Scenario
    ref0 : ndarray, shape (4, 2)
        The reference position and its first three derivatives at t0.

    Returns
    -------
    state0 : ndarray, shape (9,)
        ``x, y, theta, alpha, u, alpha_dot, phi_f, phi_r, phi_l`` at t0 (wheel angles 0).
    e0, e0_dot : ndarray, shape (2,)
        The initial error ``r - r_d`` and its rate (non-zero with a heading error).
    """
    vehicle = scenario.vehicle
    init = scenario.initial
    theta_d, alpha, u, alpha_dot_d, t_x, t_y = _start_pose(scenario.trajectory, vehicle)
    tangent, normal = np.array([t_x, t_y]), np.array([-t_y, t_x])
    position = ref0[0] + init.longitudinal * tangent + init.lateral * normal
    theta = theta_d + init.heading
    state0 = np.array([position[0], position[1], theta, alpha, u, 0.0, 0.0, 0.0, 0.0])

    if init.steering_rate == "reference":
        state0[5] = alpha_dot_d
    elif init.steering_rate == "consistent":  # the controller's own α̇*(t0) (docs/physics.md §6.2 line 4)
        state0[5] = scenario.controller.steering_rate_target(vehicle.reduced_constants(), state0, ref0)
    else:
        state0[5] = float(init.steering_rate)

    c_plant = scenario.plant.constants(vehicle, scenario.payload)
    x_dot, y_dot = coordinate_rates(c_plant, theta, alpha, u, state0[5])[:2]
    e0 = position - ref0[0]
    e0_dot = np.array([x_dot, y_dot]) - ref0[1]
    return state0, e0, e0_dot


def _records(rows: int, widths: tuple[int, ...]) -> list[np.ndarray]:
    """Fresh C-contiguous ``(rows, w)`` float arrays, one per width, carved from one allocation.

    Why one: glibc serves a large array with a fresh ``mmap`` whose every page faults on first
    touch, and after freeing one it raises its mmap threshold to that size and keeps up to twice
    it of freed heap. One block per run (rather than six arrays) lets the next run's block and the
    sampled reference come from the memory the last run freed, with glibc's default settings: no
    fresh pages, no allocator opt-in (:mod:`wmr_core.memory`). Each run's block is its own: a result
    a caller keeps holds its block, which no later run writes.
    """
    block = np.empty(rows * sum(widths))
    out, start = [], 0
    for w in widths:
        out.append(block[start : start + rows * w].reshape(rows, w))
        start += rows * w
    return out


def _kernel_input(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float array with its tiny entries set to zero (see
    :data:`wmr_core.kernel.FLUSH_BELOW`): the compiled loop then never reads a subnormal float."""
    a = np.ascontiguousarray(a, dtype=float)
    flush_tiny(a.reshape(-1))  # a view of the contiguous array: flushes ``a`` itself
    return a


def first_reversal(u: np.ndarray) -> int | None:
    """Index of the first sample with ``u < -REVERSE_TOLERANCE`` (driving backwards), or None.

    Parameters
    ----------
    u : ndarray, shape (N,)
        The recorded forward speed [m/s]; non-finite samples never count.
    """
    k = _first_below(np.asarray(u, dtype=np.float64), -REVERSE_TOLERANCE)  # a column of the records: no copy
    return None if k < 0 else int(k)


@compiled
def _first_below(u, limit):
    """The first index with a finite ``u[k] < limit``, or -1: one pass, no temporaries, stops there."""
    for k in range(u.shape[0]):
        if u[k] < limit and np.isfinite(u[k]):  # a diverged -inf is not a reversal
            return k
    return -1


def _reversal_words(t: np.ndarray, u: np.ndarray, k: int) -> str:
    """``drove backwards from t = … s (u down to … m/s at t = … s)``, from the recorded ``u``."""
    lowest = k + int(np.nanargmin(u[k:]))
    return f"drove backwards from t = {t[k]:.3f} s (u down to {u[lowest]:.3g} m/s at t = {t[lowest]:.3f} s)"


def _reason(status: int, t_end: float, scenario: Scenario, reversal: str | None) -> str | None:
    """Why the run ended early or went wrong, in words; None for a clean run.

    An early end wins over a reversal (the reversal is then told as what happened before it).
    """
    if status == STATUS_NOT_FINITE:
        reason = f"the state or the torques became non-finite at t = {t_end:.3f} s: the run diverged"
    elif status == STATUS_STEERING_LIMIT:
        reason = (
            f"|alpha| exceeded the steering limit of {scenario.steering_limit:.3f} rad "
            f"at t = {t_end:.3f} s: the run was stopped"
        )
    elif reversal is not None:
        return f"{reversal}: the tracking law assumes forward motion (docs/physics.md §6.1)"
    else:
        return None
    return reason if reversal is None else f"{reason}; before that it {reversal}"


def simulate(scenario: Scenario, *, plant_step: float | None = None) -> SimulationResult:
    """Run one closed-loop simulation of ``scenario`` (docs/physics.md §6.3, §9).

    The plant is the reduced dynamics with the plant vehicle (payload included); the controller
    uses the scenario's vehicle (it does not know the payload). Torques are computed at the control
    rate and held (zero-order hold) over each period; the plant steps at most 1 ms long
    (:data:`~wmr_core.scenario.MAX_PLANT_STEP`).

    ``plant_step`` (internal, for convergence checks): the longest plant step [s] in place of
    that 1 ms, e.g. 1e-4 for a reference 10x finer at the same control rate (docs/physics.md §11).

    Returns
    -------
    SimulationResult
        Records at every control instant up to the end or to the first bad sample.
    """
    started = time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = Scenario.model_validate(scenario)
    ctrl = scenario.controller
    scenario.plant.check(scenario.vehicle, scenario.payload)
    if ctrl.model == "paper":
        scenario.vehicle.require_paper_model()
    scenario.trajectory.check_forward(scenario.duration, scenario.vehicle)

    n = scenario.n_control_steps
    dt = scenario.dt
    t, derivs = sampled_reference(scenario.trajectory, n, dt)
    state0, e0, e0_dot = initial_conditions(scenario, derivs[:, 0])

    inputs = ctrl.kernel_inputs(scenario, t, derivs, state0, e0, e0_dot)
    kernel_ref, planned = _kernel_input(inputs.ref), _kernel_input(inputs.planned)
    substeps = scenario.substeps if plant_step is None else max(1, int(math.ceil(dt / plant_step - 1e-9)))
    plant_mode, c_fric = scenario.plant.kernel_plant(scenario.vehicle, scenario.payload)
    out_state, out_tau, out_nu_dot, out_cmd, out_slip, out_extra = _records(
        n + 1, (N_STATE, 2, 2, 2, 2, N_EXTRA if plant_mode == PLANT_FRICTION else N_EXTRA_ROLLING)
    )
    robust = scenario.robustness
    loop = run_loop if inputs.loop is None else inputs.loop
    n_recorded, status = loop(
        scenario.plant.constants(scenario.vehicle, scenario.payload),
        scenario.vehicle.reduced_constants(),
        int(inputs.mode),
        inputs.gains,
        kernel_ref,
        state0,
        planned,
        dt,
        substeps,
        scenario.steering_limit,
        out_state,
        out_tau,
        out_nu_dot,
        plant_mode,
        c_fric,
        robust.limits(),
        robust.noise(n + 1),
        out_cmd,
        out_slip,
        out_extra,
    )
    if status == STATUS_UNKNOWN_MODE:  # a kind whose step the kernel lacks: never run another one
        raise ScenarioError(
            "controller.kind", f"the kernel has no step for controller kind {ctrl.kind!r} (mode {inputs.mode})"
        )
    # A run that fails at its first sample still reports that sample.
    keep = max(int(n_recorded), 1)
    if n_recorded == 0:
        out_tau[0] = np.nan
        out_nu_dot[0] = np.nan
        out_cmd[0] = np.nan
        out_slip[0] = np.nan
        out_extra[0] = np.nan
    # The run goes on in reverse (the plots show what happened), but its status says so. Only the
    # rows the kernel accepted count (a failed first sample is kept for the record, not judged).
    u = out_state[: int(n_recorded), 4]
    k_rev = first_reversal(u)
    status_name = _STATUS_NAMES[int(status)]
    if status == STATUS_COMPLETED and k_rev is not None:
        status_name = "reversed"
    reversal = None if k_rev is None else _reversal_words(t, u, k_rev)
    return SimulationResult(
        scenario=scenario,
        t=t[:keep],
        state=out_state[:keep],
        tau=out_tau[:keep],
        nu_dot=out_nu_dot[:keep],
        reference=derivs[:, :keep],
        e0=e0,
        e0_dot=e0_dot,
        status=status_name,
        reason=_reason(int(status), float(t[min(int(n_recorded), n)]), scenario, reversal),
        wall_time=time.perf_counter() - started,
        reversed_at=None if k_rev is None else float(t[k_rev]),
        tau_commanded=out_cmd[:keep],
        slip=out_slip[:keep],
        extra=out_extra[:keep],
    )
