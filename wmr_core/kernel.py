"""The compiled closed loop: controller at the control rate, zero-order hold, RK4 plant (docs/physics.md §9).

One numba function runs the whole loop over preallocated arrays, so a 20 s run at 1 kHz costs a
few milliseconds. It knows nothing of pydantic models or trajectories: the caller
(:mod:`wmr_core.simulation`) samples the reference at the control instants and reads the records.

Plant state (9 floats): ``x, y, theta, alpha, u, alpha_dot, phi_f, phi_r, phi_l``. The plant is the
reduced dynamics of docs/physics.md §4 (``ν̇ = M_r⁻¹(Bτ - h)``, kinematic map of §1); both dynamic models share
it for equal rear wheels, and the §9 general terms cover unequal ones.

Cost: a step is bound by trigonometry, divisions and memory traffic. Constant quotients are
precomputed in the constants vector, sin and cos of an angle come from one libm ``sincos`` call,
the controller shares the step's sines and cosines with the first RK4 stage, and the RK4 stages
are scalars and tuples (kept in registers), not scratch arrays.

Set ``NUMBA_DISABLE_JIT=1`` to run the same source as plain Python (debugging, coverage).
"""

from __future__ import annotations

import numpy as np
from numba import literal_unroll

from ._jit import compiled
from ._sincos import sincos
from .controllers.open_loop import MODE_OPEN_LOOP, planned_torque
from .controllers.pure_pursuit import MODE_PURE_PURSUIT, pure_pursuit_step
from .controllers.stanley import MODE_STANLEY, stanley_step
from .controllers.tracking import MODE_TRACKING, tracking_law_trig
from .reduced import accelerations_from_trig, rates_from_trig

__all__ = [
    "STATE_FIELDS",
    "N_STATE",
    "MODE_TRACKING",
    "MODE_OPEN_LOOP",
    "STATUS_COMPLETED",
    "STATUS_NOT_FINITE",
    "STATUS_STEERING_LIMIT",
    "FLUSH_BELOW",
    "flush_tiny",
    "STATUS_UNKNOWN_MODE",
    "run_loop",
]

STATE_FIELDS = ("x", "y", "theta", "alpha", "u", "alpha_dot", "phi_f", "phi_r", "phi_l")
N_STATE = 9

# The controllers' compiled steps, one mode each, are declared in their modules (wmr_core.controllers):
# MODE_TRACKING (the docs/physics.md §6.2 law on the measured state) and MODE_OPEN_LOOP (the paper's
# route: torques computed on the planned state, fed forward, docs/physics.md §9).

STATUS_COMPLETED = 0
STATUS_NOT_FINITE = 1
STATUS_STEERING_LIMIT = 2
#: The ``mode`` names no compiled step: nothing ran (never a silent fallback to another controller).
STATUS_UNKNOWN_MODE = 3

#: Magnitude below which the kernel sets a value to exactly zero (SI units: m, rad, m/s, rad/s,
#: N m, m/s², rad/s²). Why: a decaying tracking error reaches the subnormal floats (below
#: 2.2e-308) after a few hundred seconds, and every operation on a subnormal costs a CPU
#: microcode assist, which made a 600 s line 10x slower than thirty 20 s ones. Why this value
#: cannot change the physics: 1e-100 is 65 orders of magnitude below the Planck length, and it
#: is 84 orders below the rounding error of any O(1) quantity, so it vanishes from every sum
#: with such a quantity anyway; a value this small matters only in products of such values,
#: terms that are zero in every sense. Why not 1e-300: the formulas multiply up to three small
#: quantities (``u u̇* T²`` in line 7 of the law, docs/physics.md §6.2), and
#: (1e-100)³ = 1e-300 is still a normal float, so no intermediate goes subnormal either.
FLUSH_BELOW = 1e-100


@compiled
def _flushed(v):
    """``v``, or exactly 0.0 when ``|v| <`` :data:`FLUSH_BELOW` (NaN and inf pass unchanged)."""
    return 0.0 if abs(v) < FLUSH_BELOW else v


@compiled
def flush_tiny(a):
    """Set the entries of the 1-D array ``a`` below :data:`FLUSH_BELOW` to zero, in place.

    The caller flushes the kernel's input arrays (reference, plan) once, so that the loop never
    reads a subnormal float either.
    """
    for i in range(a.shape[0]):
        a[i] = _flushed(a[i])


@compiled
def _plant_rates(c, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, tau_f, tau_alpha):
    """Right-hand side of the reduced plant under held torques (docs/physics.md §1, §4).

    Only ``theta, alpha, u, alpha_dot`` (here through their trig) drive the rates; ``x, y`` and the
    wheel angles are quadratures. Returns the rates of the 9 state entries as a tuple (scalars
    stay in registers: no scratch arrays in the step).
    """
    inv_cos_a = 1.0 / cos_a
    T = sin_a * inv_cos_a
    x_dot, y_dot, theta_dot, _, pf_dot, pr_dot, pl_dot = rates_from_trig(c, cos_t, sin_t, T, inv_cos_a, u, alpha_dot)
    u_dot, alpha_ddot = accelerations_from_trig(c, T, inv_cos_a, u, alpha_dot, tau_f, tau_alpha)
    return x_dot, y_dot, theta_dot, alpha_dot, u_dot, alpha_ddot, pf_dot, pr_dot, pl_dot


@compiled
def _plant_rates_at(c, theta, alpha, u, alpha_dot, tau_f, tau_alpha):
    """:func:`_plant_rates` at the given angles (one fused sincos per angle)."""
    sin_t, cos_t = sincos(theta)
    sin_a, cos_a = sincos(alpha)
    return _plant_rates(c, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, tau_f, tau_alpha)


@compiled
def _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h):
    """One classical RK4 step of length ``h``, in place on the state ``s`` (trig of ``s`` given).

    Returns the first stage's ``(u_dot, alpha_ddot)``: the accelerations at the start of the step.
    """
    theta, alpha, u, alpha_dot = s[2], s[3], s[4], s[5]
    k1 = _plant_rates(c, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, tau_f, tau_alpha)
    g = 0.5 * h
    k2 = _plant_rates_at(
        c, theta + g * k1[2], alpha + g * k1[3], u + g * k1[4], alpha_dot + g * k1[5], tau_f, tau_alpha
    )
    k3 = _plant_rates_at(
        c, theta + g * k2[2], alpha + g * k2[3], u + g * k2[4], alpha_dot + g * k2[5], tau_f, tau_alpha
    )
    k4 = _plant_rates_at(
        c, theta + h * k3[2], alpha + h * k3[3], u + h * k3[4], alpha_dot + h * k3[5], tau_f, tau_alpha
    )
    w = h / 6.0
    for i in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8)):
        s[i] = _flushed(s[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    return k1[4], k1[5]


@compiled
def _rk4_steps(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h, n_sub):
    """``n_sub`` RK4 steps under held torques; the first uses the given trig of ``s``.

    Returns the accelerations at the start (the first stage's ``u_dot, alpha_ddot``).
    """
    u_dot, alpha_ddot = _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
    for _ in range(n_sub - 1):
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
    return u_dot, alpha_ddot


@compiled
def run_loop(
    c_plant,
    c_ctrl,
    mode,
    lam,
    k_s,
    eps,
    ref,
    state0,
    planned,
    dt,
    n_sub,
    alpha_limit,
    out_state,
    out_tau,
    out_nu_dot,
):
    """Run the loop over the ``out_state.shape[0] - 1`` control periods of length ``dt``.

    Parameters
    ----------
    c_plant, c_ctrl : ndarray
        Reduced constants of the plant and of the controller's model.
    mode : int
        The controller's compiled step: :data:`MODE_TRACKING` or :data:`MODE_OPEN_LOOP`; any other
        value records nothing and returns :data:`STATUS_UNKNOWN_MODE`.
    lam, k_s, eps : float
        Controller gains (see :func:`wmr_core.controllers.tracking.tracking_law`).
    ref : ndarray, shape (4, n + 1, 2)
        Reference position and its first three derivatives at each control instant; for the
        open-loop route the planned path ``r_c`` of eq. (19).
    state0 : ndarray, shape (9,)
        Initial plant state.
    planned : ndarray, shape (2n + 1, 6)
        Open-loop mode: the planned state ``x, y, theta, alpha, u, alpha_dot`` along eq. (19),
        from the kinematics (1)-(5), at the control instants and the midpoints between them
        (``ref`` then holds the plan at the same 2n + 1 times). Ignored in tracking mode.
    dt : float
        Control period; torques are held over it (zero-order hold).
    n_sub : int
        RK4 steps per control period.
    alpha_limit : float
        Steering limit: ``|alpha|`` beyond it ends the run.
    out_state, out_tau, out_nu_dot : ndarray
        Preallocated records, shapes (n + 1, 9), (n + 1, 2), (n + 1, 2). Row k holds the state at
        ``t_k``, the torques held from ``t_k`` and the resulting accelerations at ``t_k``.

    Returns
    -------
    n_recorded, status : int
        How many complete rows were written, and a ``STATUS_*`` code.
    """
    n = out_state.shape[0] - 1
    h = dt / n_sub
    s = state0.copy()
    for i in range(N_STATE):
        s[i] = _flushed(s[i])
    progress = 1  # the geometric trackers' path-table row: each search starts where the last ended
    for k in range(n + 1):
        for i in range(N_STATE):
            out_state[k, i] = s[i]
            if not np.isfinite(s[i]):
                return k, STATUS_NOT_FINITE
        if abs(s[3]) > alpha_limit:
            return k, STATUS_STEERING_LIMIT
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        # One dispatch line per controller kind's compiled step (wmr_core.controllers).
        if mode == MODE_TRACKING:
            tau_f, tau_alpha, _ = tracking_law_trig(
                c_ctrl, lam, k_s, eps, s[0], s[1], sin_t, cos_t, sin_a, cos_a, s[4], s[5], ref[:, k]
            )
        elif mode == MODE_OPEN_LOOP:
            tau_f, tau_alpha = planned_torque(c_ctrl, lam, eps, planned, ref, k, n)
        elif mode == MODE_PURE_PURSUIT:
            tau_f, tau_alpha, progress = pure_pursuit_step(
                c_ctrl, planned, s[0], s[1], sin_t, cos_t, sin_a, cos_a, s[3], s[4], s[5], ref[:, k], progress
            )
        elif mode == MODE_STANLEY:
            tau_f, tau_alpha, progress = stanley_step(
                c_ctrl, planned, s[0], s[1], sin_t, cos_t, sin_a, cos_a, s[3], s[4], s[5], ref[:, k], progress
            )
        else:
            return 0, STATUS_UNKNOWN_MODE
        if not (np.isfinite(tau_f) and np.isfinite(tau_alpha)):
            return k, STATUS_NOT_FINITE
        tau_f = _flushed(tau_f)
        tau_alpha = _flushed(tau_alpha)
        out_tau[k, 0] = tau_f
        out_tau[k, 1] = tau_alpha
        if k == n:  # last sample: its accelerations only
            rates = _plant_rates(c_plant, sin_t, cos_t, sin_a, cos_a, s[4], s[5], tau_f, tau_alpha)
            u_dot, alpha_ddot = rates[4], rates[5]
        else:
            u_dot, alpha_ddot = _rk4_steps(c_plant, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h, n_sub)
        out_nu_dot[k, 0] = _flushed(u_dot)
        out_nu_dot[k, 1] = _flushed(alpha_ddot)
    return n + 1, STATUS_COMPLETED
