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
are scalars and tuples (kept in registers), not scratch arrays. The friction plant's step
(docs/physics.md §11) reuses the rates and trig its slip speeds needed and takes its stage points'
trig from :func:`shifted_sincos`; with angle noise, the true angles' trig is shifted back from the
measured ones the same way. Without limits, noise and the friction plant the loop costs what it did.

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
from .plants.friction import FC, PLANT_FRICTION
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
    "N_STATE_FRICTION",
    "friction_rates",
    "plant_off",
    "shifted_sincos",
    "SHIFT_SERIES_BELOW",
]

STATE_FIELDS = ("x", "y", "theta", "alpha", "u", "alpha_dot", "phi_f", "phi_r", "phi_l")
N_STATE = 9
#: The friction plant's state: the 9 above plus the lateral velocity ``v`` of c and the yaw rate ``ω``
#: (docs/physics.md §11); the records keep the first 9, the slip speeds go to ``out_slip``.
N_STATE_FRICTION = 11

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
def _rk4_steps(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h, n_sub, rate_max):
    """``n_sub`` RK4 steps under held torques; the first uses the given trig of ``s``.

    After each step ``|α̇|`` is held at ``rate_max`` (the steering motor's speed limit, docs/physics.md §11).
    Returns the accelerations at the start (the first stage's ``u_dot, alpha_ddot``).
    """
    u_dot, alpha_ddot = _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
    s[5] = min(max(s[5], -rate_max), rate_max)
    for _ in range(n_sub - 1):
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
        s[5] = min(max(s[5], -rate_max), rate_max)
    return u_dot, alpha_ddot


@compiled
def friction_rates(cf, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, v, w, tau_f, tau_alpha):
    """Right-hand side of the friction plant (docs/physics.md §11) under held torques.

    Velocities: ``u`` and ``v`` of c along ``e_t`` and ``e_n``, yaw rate ``w``, ``alpha_dot``. The
    lateral slip speeds are ``v_lat_f = −u sinα + (v + l_f ω) cosα`` and ``v_lat_r = v − l_r ω``;
    the forces across the wheels ``F = −μN tanh(v_lat / v_ε)``. Returns the 11 rates and the two
    slip speeds.
    """
    l_f = cf[FC.l_f]
    l_r = cf[FC.l_r]
    a_f = cf[FC.a_f]
    m = cf[FC.m]
    v_lat_f = -u * sin_a + (v + l_f * w) * cos_a
    v_lat_r = v - l_r * w
    F_f = -cf[FC.mun_f] * np.tanh(v_lat_f * cf[FC.inv_v_eps])
    F_r = -cf[FC.mun_r] * np.tanh(v_lat_r * cf[FC.inv_v_eps])
    t_f = tau_f * cf[FC.inv_r_f]  # the drive's force along the wheel plane
    q = a_f * alpha_dot * v_lat_f  # the front spin's term of Ṡν (the wheel plane turns with α̇)
    f_u = cos_a * t_f - sin_a * F_f + m * w * v - q * cos_a
    f_v = sin_a * t_f + cos_a * F_f + F_r - m * w * u - q * sin_a
    f_w = l_f * (sin_a * t_f + cos_a * F_f - q * sin_a) - l_r * F_r - tau_alpha  # α̈ row subtracted
    ss = sin_a * sin_a
    cs = cos_a * sin_a
    a11 = m + cf[FC.beta] + a_f * cos_a * cos_a
    a12 = a_f * cs
    a13 = cf[FC.delta] + a_f * l_f * cs
    a22 = m + a_f * ss
    a23 = a_f * l_f * ss
    a33 = cf[FC.j_w] + a_f * l_f * l_f * ss
    # Cramer's rule on the symmetric 3x3 mass matrix (positive definite: kinetic energy)
    c11 = a22 * a33 - a23 * a23
    c12 = a13 * a23 - a12 * a33
    c13 = a12 * a23 - a13 * a22
    inv_det = 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)
    c22 = a11 * a33 - a13 * a13
    c23 = a12 * a13 - a11 * a23
    c33 = a11 * a22 - a12 * a12
    u_dot = (c11 * f_u + c12 * f_v + c13 * f_w) * inv_det
    v_dot = (c12 * f_u + c22 * f_v + c23 * f_w) * inv_det
    w_dot = (c13 * f_u + c23 * f_v + c33 * f_w) * inv_det
    alpha_ddot = tau_alpha * cf[FC.inv_j_f1] - w_dot
    x_dot = u * cos_t - v * sin_t
    y_dot = u * sin_t + v * cos_t
    pf_dot = (u * cos_a + (v + l_f * w) * sin_a) * cf[FC.inv_r_f]
    pr_dot = (u + cf[FC.d] * w) * cf[FC.inv_r_w]
    pl_dot = (u - cf[FC.d] * w) * cf[FC.inv_r_w]
    rates = (x_dot, y_dot, w, alpha_dot, u_dot, alpha_ddot, pf_dot, pr_dot, pl_dot, v_dot, w_dot)
    return rates, v_lat_f, v_lat_r


#: Largest angle increment [rad] whose sine and cosine :func:`shifted_sincos` takes from its series.
SHIFT_SERIES_BELOW = 1e-2


@compiled
def shifted_sincos(sin0, cos0, x0, d):
    """``(sin(x0 + d), cos(x0 + d))`` from the trig of ``x0``, for the small increments of an RK4 stage.

    Why: a friction step needs the trig of θ and α at three stage points a fraction of a step
    apart, and libm's ``sincos`` is the step's dearest call. For ``|d| <=``
    :data:`SHIFT_SERIES_BELOW` the sine and cosine of ``d`` come from their Taylor series (the
    first omitted terms, ``d⁹/9!`` and ``d¹⁰/10!``, are below 1e-22 of the result) and the angle-sum
    formulas; the result agrees with ``sincos(x0 + d)`` to a few units in the last place. Larger
    increments call ``sincos``.
    """
    if abs(d) > SHIFT_SERIES_BELOW:
        return sincos(x0 + d)
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    return sin0 * cd + cos0 * sd, cos0 * cd - sin0 * sd


@compiled
def _friction_stage(cf, s, trig, k, g, tau_f, tau_alpha):
    """The rates of :func:`friction_rates` at the state ``s + g k`` (one RK4 stage); ``trig`` is
    ``(sin θ, cos θ, sin α, cos α)`` of ``s``."""
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], g * k[2])
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], g * k[3])
    return friction_rates(
        cf,
        sin_t,
        cos_t,
        sin_a,
        cos_a,
        s[4] + g * k[4],
        s[5] + g * k[5],
        s[9] + g * k[9],
        s[10] + g * k[10],
        tau_f,
        tau_alpha,
    )[0]


@compiled
def _friction_rk4(cf, s, trig, k1, tau_f, tau_alpha, h, rate_max):
    """One RK4 step of the friction plant from the rates ``k1`` at ``s`` (``trig`` its angles'),
    in place on the 11-state ``s``."""
    k2 = _friction_stage(cf, s, trig, k1, 0.5 * h, tau_f, tau_alpha)
    k3 = _friction_stage(cf, s, trig, k2, 0.5 * h, tau_f, tau_alpha)
    k4 = _friction_stage(cf, s, trig, k3, h, tau_f, tau_alpha)
    w = h / 6.0
    for i in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)):
        s[i] = _flushed(s[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    s[5] = min(max(s[5], -rate_max), rate_max)


@compiled
def _friction_steps(cf, s, trig, k1, tau_f, tau_alpha, h, n_sub, rate_max):
    """``n_sub`` RK4 steps of the friction plant under held torques, in place on the 11-state ``s``.

    ``k1`` is the rates at ``s`` and ``trig`` its angles' ``(sin θ, cos θ, sin α, cos α)`` (the
    caller has both already, for the slip speeds): the first step reuses them, so a step costs
    four stages and one pair of ``sincos`` calls.
    """
    _friction_rk4(cf, s, trig, k1, tau_f, tau_alpha, h, rate_max)
    for _ in range(n_sub - 1):
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        trig = (sin_t, cos_t, sin_a, cos_a)
        k1 = friction_rates(cf, sin_t, cos_t, sin_a, cos_a, s[4], s[5], s[9], s[10], tau_f, tau_alpha)[0]
        _friction_rk4(cf, s, trig, k1, tau_f, tau_alpha, h, rate_max)


def plant_off(n: int) -> tuple:
    """The trailing arguments of :func:`run_loop` for a rigid plant without limits or noise, and ``n + 1``
    rows of records: ``plant_mode, c_fric, limits, noise, out_cmd, out_slip``."""
    inf = np.inf
    return 0, np.zeros(1), np.array([inf, inf, inf]), np.zeros((1, 6)), np.empty((n + 1, 2)), np.empty((n + 1, 2))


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
    plant_mode,
    c_fric,
    limits,
    noise,
    out_cmd,
    out_slip,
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
        ``t_k``, the torques the plant got (applied, after the limits) from ``t_k`` and the resulting
        accelerations at ``t_k``.
    plant_mode : int
        ``PLANT_RIGID`` (0) or ``PLANT_FRICTION`` (1, docs/physics.md §11); ``c_fric`` its constants.
    limits : ndarray, shape (3,)
        ``|τ_f|, |τ_α|, |α̇|`` limits applied in the plant (``inf``: none); the controller does not know them.
    noise : ndarray, shape (n + 1, 6) or (1, 6)
        Added to the measured ``x, y, θ, α, u, α̇`` the controller sees; one row: no noise.
    out_cmd, out_slip : ndarray, shapes (n + 1, 2)
        The commanded torques, and the front and rear lateral slip speeds [m/s] (zero for the rigid plant).

    Returns
    -------
    n_recorded, status : int
        How many complete rows were written, and a ``STATUS_*`` code.
    """
    n = out_state.shape[0] - 1
    h = dt / n_sub
    s = np.zeros(N_STATE_FRICTION)
    for i in range(N_STATE):
        s[i] = _flushed(state0[i])
    friction = plant_mode == PLANT_FRICTION
    if friction:  # starts rolling: v = l_r ω, ω = u tanα / l_f+l_r (docs/physics.md §1)
        s[10] = s[4] * np.tan(s[3]) / (c_fric[FC.l_f] + c_fric[FC.l_r])
        s[9] = c_fric[FC.l_r] * s[10]
    noisy = noise.shape[0] > 1
    tau_f_max, tau_alpha_max, rate_max = limits[0], limits[1], limits[2]
    m = s.copy()  # what the controller measures
    progress = 1  # the geometric trackers' path-table row: each search starts where the last ended
    for k in range(n + 1):
        for i in range(N_STATE):
            out_state[k, i] = s[i]
            if not np.isfinite(s[i]):
                return k, STATUS_NOT_FINITE
        if abs(s[3]) > alpha_limit:
            return k, STATUS_STEERING_LIMIT
        # The controllers read the measured state ``m`` and its trig (docs/physics.md §11 noise);
        # the plant steps the true state ``s`` (p_sin_t ... its trig).
        if noisy:
            for i in range(6):
                m[i] = s[i] + noise[k, i]
        else:
            for i in range(6):
                m[i] = s[i]
        sin_t, cos_t = sincos(m[2])
        sin_a, cos_a = sincos(m[3])
        # The true angles' trig: the measured one where no noise moved them, else shifted back by the
        # (small) noise, cheaper than two more sincos calls.
        p_sin_t, p_cos_t, p_sin_a, p_cos_a = sin_t, cos_t, sin_a, cos_a
        if m[2] != s[2]:
            p_sin_t, p_cos_t = shifted_sincos(sin_t, cos_t, m[2], s[2] - m[2])
        if m[3] != s[3]:
            p_sin_a, p_cos_a = shifted_sincos(sin_a, cos_a, m[3], s[3] - m[3])
        # One dispatch line per controller kind's compiled step (wmr_core.controllers).
        if mode == MODE_TRACKING:
            tau_f, tau_alpha, _ = tracking_law_trig(
                c_ctrl, lam, k_s, eps, m[0], m[1], sin_t, cos_t, sin_a, cos_a, m[4], m[5], ref[:, k]
            )
        elif mode == MODE_OPEN_LOOP:
            tau_f, tau_alpha = planned_torque(c_ctrl, lam, eps, planned, ref, k, n)
        elif mode == MODE_PURE_PURSUIT:
            tau_f, tau_alpha, progress = pure_pursuit_step(
                c_ctrl, planned, m[0], m[1], sin_t, cos_t, sin_a, cos_a, m[3], m[4], m[5], ref[:, k], progress
            )
        elif mode == MODE_STANLEY:
            tau_f, tau_alpha, progress = stanley_step(
                c_ctrl, planned, m[0], m[1], sin_t, cos_t, sin_a, cos_a, m[3], m[4], m[5], ref[:, k], progress
            )
        else:
            return 0, STATUS_UNKNOWN_MODE
        if not (np.isfinite(tau_f) and np.isfinite(tau_alpha)):
            return k, STATUS_NOT_FINITE
        tau_f = _flushed(tau_f)
        tau_alpha = _flushed(tau_alpha)
        out_cmd[k, 0] = tau_f
        out_cmd[k, 1] = tau_alpha
        # actuator limits act in the plant: the controller never learns of them
        tau_f = min(max(tau_f, -tau_f_max), tau_f_max)
        tau_alpha = min(max(tau_alpha, -tau_alpha_max), tau_alpha_max)
        out_tau[k, 0] = tau_f
        out_tau[k, 1] = tau_alpha
        if friction:
            rates, v_lat_f, v_lat_r = friction_rates(
                c_fric, p_sin_t, p_cos_t, p_sin_a, p_cos_a, s[4], s[5], s[9], s[10], tau_f, tau_alpha
            )
            out_slip[k, 0] = v_lat_f
            out_slip[k, 1] = v_lat_r
            u_dot, alpha_ddot = rates[4], rates[5]
            if k < n:
                trig = (p_sin_t, p_cos_t, p_sin_a, p_cos_a)
                _friction_steps(c_fric, s, trig, rates, tau_f, tau_alpha, h, n_sub, rate_max)
        elif k == n:  # last sample: its accelerations only
            rates = _plant_rates(c_plant, p_sin_t, p_cos_t, p_sin_a, p_cos_a, s[4], s[5], tau_f, tau_alpha)
            u_dot, alpha_ddot = rates[4], rates[5]
            out_slip[k, 0] = 0.0
            out_slip[k, 1] = 0.0
        else:
            u_dot, alpha_ddot = _rk4_steps(
                c_plant, s, p_sin_t, p_cos_t, p_sin_a, p_cos_a, tau_f, tau_alpha, h, n_sub, rate_max
            )
            out_slip[k, 0] = 0.0
            out_slip[k, 1] = 0.0
        out_nu_dot[k, 0] = _flushed(u_dot)
        out_nu_dot[k, 1] = _flushed(alpha_ddot)
    return n + 1, STATUS_COMPLETED
