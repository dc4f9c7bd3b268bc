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
(docs/physics.md §11 "Integration") is RK4 where its slip is soft and the ROS2 W-method where it
is stiff (:func:`_friction_w_step`: two stages, the friction forces linearised in a matrix kept
from step to step while it serves, a 5x5 solve per stage through its stored inverse); it reuses
the rates and trig its slip speeds needed and takes its stage point's trig from
:func:`shifted_sincos`; with angle noise, the true angles' trig is shifted back from the
measured ones the same way. Without limits, noise and the friction plant the loop costs what it did.

Set ``NUMBA_DISABLE_JIT=1`` to run the same source as plain Python (debugging, coverage).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import cast

import numpy as np
from numba import literal_unroll, njit

from ._jit import JIT_OPTIONS, compiled, uncompiled
from ._sincos import sincos
from .controllers.modes import Mode
from .controllers.open_loop import MODE_OPEN_LOOP, open_loop_step
from .controllers.pure_pursuit import pure_pursuit_step
from .controllers.stanley import stanley_step
from .controllers.tracking import MODE_TRACKING, tracking_step
from .plants.friction import FC, PLANT_FRICTION
from .reduced import RC, accelerations_from_trig, rates_from_trig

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
    "NO_STEP",
    "unlisted_step",
    "loop_with",
    "run_loop",
    "N_STATE_FRICTION",
    "friction_rates",
    "plant_off",
    "shifted_sincos",
    "SHIFT_SERIES_BELOW",
    "EXTRA_FIELDS",
    "N_EXTRA",
    "N_EXTRA_ROLLING",
    "STIFF_ABOVE",
    "W_GAMMA",
    "friction_loads",
]

STATE_FIELDS = ("x", "y", "theta", "alpha", "u", "alpha_dot", "phi_f", "phi_r", "phi_l")
N_STATE = 9
#: The friction plant's state: the 9 above plus the lateral velocity ``v`` of c, the yaw rate ``ω`` and
#: the three wheels' spin rates ``φ̇_f, φ̇_r, φ̇_l`` (docs/physics.md §11); the records keep the first 9,
#: the slip speeds go to ``out_slip`` and the rest to ``out_extra``.
N_STATE_FRICTION = 14

# The controllers' compiled steps are declared in their modules (wmr_core.controllers), one
# wmr_core.controllers.modes.Mode each; run_loop dispatches on it, one line per step.

STATUS_COMPLETED = 0
STATUS_NOT_FINITE = 1
STATUS_STEERING_LIMIT = 2
#: The ``mode`` names no compiled step: nothing ran (never a silent fallback to another controller).
STATUS_UNKNOWN_MODE = 3

#: Magnitude below which the kernel sets a value to exactly zero (SI units: m, rad, m/s, rad/s,
#: N m, m/s², rad/s²). Why: a decaying tracking error reaches the subnormal floats (below
#: 2.2e-308) after a few hundred seconds, and every operation on a subnormal costs a CPU
#: microcode assist, which made a 600 s line far slower than thirty 20 s ones
#: (docs/performance-history.md). Why this value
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
    Returns the accelerations at the start (the first stage's ``u_dot, alpha_ddot``) and the kinetic
    energy the limit removed.
    """
    u_dot, alpha_ddot = _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
    removed = 0.0
    if abs(s[5]) > rate_max:
        removed += _clamp_rate(s, rate_max, c[RC.J_f1], s[4] * np.tan(s[3]) * c[RC.inv_l_a])
    for _ in range(n_sub - 1):
        sin_t, cos_t = sincos(s[2])
        sin_a, cos_a = sincos(s[3])
        _rk4_step(c, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h)
        if abs(s[5]) > rate_max:
            removed += _clamp_rate(s, rate_max, c[RC.J_f1], s[4] * np.tan(s[3]) * c[RC.inv_l_a])
    return u_dot, alpha_ddot, removed


@compiled
def friction_rates(cf, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, v, w, spin_f, spin_r, spin_l, tau_f, tau_alpha):
    """Right-hand side of the friction plant (docs/physics.md §11) under held torques.

    Velocities: ``u`` and ``v`` of c along ``e_t`` and ``e_n``, the yaw rate ``w``, ``alpha_dot`` and
    the wheels' spin rates ``spin_f``, ``spin_r``, ``spin_l`` (φ̇_f, φ̇_r, φ̇_l: each wheel can spin or
    lock; the rear ones are idle). The five slip speeds are the front contact point's along and
    across the wheel, ``s1 = v_w − r_f φ̇_f`` with ``v_w = u cosα + (v + l_f ω) sinα`` and
    ``s2 = −u sinα + (v + l_f ω) cosα``, the rear contact points' across the axle, ``s3 = v − l_r ω``
    (the same at both), and along it, ``s4 = u + d ω − r_w φ̇_r``, ``s5 = u − d ω − r_w φ̇_l``. Each
    wheel's force is a friction circle ``F = −μN tanh(|s|/v_ε) s/|s|`` on its own slip vector
    (front ``(s1, s2)``, right ``(s4, s3)``, left ``(s5, s3)``), with the loads of
    :func:`friction_loads`. Returns the 14 rates of the state, the slips, the forces in slip space
    ``(F1, F2, F3, F4, F5)`` (``F3`` the two rear lateral forces' sum; the friction power is
    ``Σ F_i s_i``, never positive), the loads ``(N_f, N_r, N_l)`` and each wheel's circle values
    ``(g, tanh(|s|/v_ε), |s|)`` (front, right, left; the W-method's slopes come from them).
    """
    l_f = cf[FC.l_f]
    l_r = cf[FC.l_r]
    d = cf[FC.d]
    r_w = cf[FC.r_w]
    inv_ve = cf[FC.inv_v_eps]
    lat = v + l_f * w
    v_w = u * cos_a + lat * sin_a
    s1 = v_w - cf[FC.r_f] * spin_f
    s2 = -u * sin_a + lat * cos_a
    s3 = v - l_r * w
    s4 = u + d * w - r_w * spin_r
    s5 = u - d * w - r_w * spin_l
    # each wheel's force per unit of its grip μN is −g s, |g s| <= 1
    m_f = np.sqrt(s1 * s1 + s2 * s2)
    m_r = np.sqrt(s4 * s4 + s3 * s3)
    m_l = np.sqrt(s5 * s5 + s3 * s3)
    g_f, t_f = _circle_gain(m_f, inv_ve)
    g_r, t_r = _circle_gain(m_r, inv_ve)
    g_l, t_l = _circle_gain(m_l, inv_ve)
    loads = friction_loads(cf, sin_a, cos_a, -g_f * s1, -g_f * s2, -g_r * s4, -g_r * s3, -g_l * s5, -g_l * s3)
    a_f = cf[FC.mu_f] * loads[0] * g_f
    a_r = cf[FC.mu_r] * loads[1] * g_r
    a_l = cf[FC.mu_l] * loads[2] * g_l
    F1 = -a_f * s1
    F2 = -a_f * s2
    F3 = -(a_r + a_l) * s3
    F4 = -a_r * s4
    F5 = -a_l * s5
    f_n = sin_a * F1 + cos_a * F2  # the front force across the frame
    u_dot = (cos_a * F1 - sin_a * F2 + F4 + F5) * cf[FC.inv_m] + w * v
    v_dot = (f_n + F3) * cf[FC.inv_m] - w * u
    w_dot = (l_f * f_n - l_r * F3 + d * (F4 - F5) - tau_alpha) * cf[FC.inv_j_w]  # α̈ row subtracted
    alpha_ddot = tau_alpha * cf[FC.inv_j_f1] - w_dot
    spin_f_dot = (tau_f - cf[FC.r_f] * F1) * cf[FC.inv_i_f]
    spin_r_dot = -r_w * F4 * cf[FC.inv_i_r]
    spin_l_dot = -r_w * F5 * cf[FC.inv_i_l]
    x_dot = u * cos_t - v * sin_t
    y_dot = u * sin_t + v * cos_t
    rates = (
        x_dot,
        y_dot,
        w,
        alpha_dot,
        u_dot,
        alpha_ddot,
        spin_f,
        spin_r,
        spin_l,
        v_dot,
        w_dot,
        spin_f_dot,
        spin_r_dot,
        spin_l_dot,
    )
    circles = (g_f, t_f, m_f, g_r, t_r, m_r, g_l, t_l, m_l)
    return rates, (s1, s2, s3, s4, s5), (F1, F2, F3, F4, F5), loads, circles


@compiled
def friction_loads(cf, sin_a, cos_a, p1, p2, p4, p3r, p5, p3l):
    """The normal loads ``(N_f, N_r, N_l)`` [N] of the friction plant under its own friction forces
    (docs/physics.md §10, §11): the balances of the contact report, with the horizontal forces the
    ground applies (``m a_G``) being the friction forces themselves,

    ``N_f = N_f0 − (h/l_a) ΣF_t``, ``N_l − N_r = ΔN_0 − (h/d) ΣF_n``, ``N_f + N_r + N_l = m g``.

    Each wheel's force is its grip times ``p`` (front ``μ_f N_f (p1, p2)`` along and across the
    wheel, right rear ``μ_r N_r (p4, p3r)`` and left rear ``μ_l N_l (p5, p3l)`` along and across the
    frame), so each balance is linear in the loads. They are solved in closed form, no iteration:
    first the pitch balance for ``N_f`` (the two rear wheels' longitudinal forces at their mean per
    unit load: the idle wheels' forces are what spinning them up takes, a few newtons, and equal
    but for a wheel landing), then the roll balance for the split of the rest, with each rear
    wheel's own lateral force. :func:`_load_between` keeps each load between 0 and what there is:
    a wheel whose load would come out negative lifts and has no grip; the roll-over itself is
    outside the model and the contact report says the robot tips.
    """
    mg = cf[FC.mg]
    big_h = cf[FC.h_la]
    big_d = cf[FC.h_d]
    mu_f = cf[FC.mu_f]
    a_f = mu_f * (cos_a * p1 - sin_a * p2)  # the front force along e_t and e_n per unit load
    b_f = mu_f * (sin_a * p1 + cos_a * p2)
    a_rear = 0.5 * (cf[FC.mu_r] * p4 + cf[FC.mu_l] * p5)
    b_r = cf[FC.mu_r] * p3r
    b_l = cf[FC.mu_l] * p3l
    n_f = _load_between(1.0 + big_h * (a_f - a_rear), cf[FC.front_static] - big_h * a_rear * mg, mg, 1.0)
    rear = mg - n_f
    n_l = _load_between(
        2.0 + big_d * (b_l - b_r), cf[FC.lateral_static] - big_d * b_f * n_f + rear * (1.0 - big_d * b_r), rear, 2.0
    )
    return n_f, rear - n_l, n_l


@compiled
def _load_between(den, num, most, den0):
    """The load ``x`` of a balance ``den x = num`` kept in ``[0, most]``; ``den0`` is ``den`` without
    friction. Where the friction forces the load brings raise it nearly as fast as it or faster
    (``den`` below :data:`LOAD_FEEDBACK_FLOOR` of ``den0``: the robot pitches or rolls over, outside
    the model) ``den`` is held at that floor, so the load stays a continuous function of the forces."""
    return min(max(num / max(den, LOAD_FEEDBACK_FLOOR * den0), 0.0), most)


#: The smallest share of its frictionless value a load balance's coefficient is given
#: (:func:`_load_between`; docs/physics.md §11 "Normal loads").
LOAD_FEEDBACK_FLOOR = 0.2


@compiled
def _load_slopes(cf, sin_a, cos_a, p1, p2, p4, p3r, p5, p3l, loads):
    """How the loads of :func:`friction_loads` move with the forces per unit grip: ``dN_j/dp`` over
    ``(p1, p2, p4, p3r, p5, p3l)`` for ``N_f, N_r, N_l`` (zero where a load is held at 0 or at all
    there is), for the W-method's matrix: at a large ``μ h`` the loads' feedback is stiff too."""
    mg = cf[FC.mg]
    big_h = cf[FC.h_la]
    big_d = cf[FC.h_d]
    mu_f, mu_r, mu_l = cf[FC.mu_f], cf[FC.mu_r], cf[FC.mu_l]
    n_f, n_l = loads[0], loads[2]
    rear = mg - n_f
    # pitch: den N_f = num, den = 1 + H(a_f − a_rear), num = N_f0 − H a_rear m g
    den = 1.0 + big_h * (mu_f * (cos_a * p1 - sin_a * p2) - 0.5 * (mu_r * p4 + mu_l * p5))
    d_f = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if 0.0 < n_f < mg:
        floor = den <= LOAD_FEEDBACK_FLOOR
        e = max(den, LOAD_FEEDBACK_FLOOR)
        k_den = 0.0 if floor else n_f * big_h / e
        k_num = -big_h * mg / e
        d_f = (
            -k_den * mu_f * cos_a,
            k_den * mu_f * sin_a,
            0.5 * mu_r * (k_num + k_den),
            0.0,
            0.5 * mu_l * (k_num + k_den),
            0.0,
        )
    # roll: den N_l = num, den = 2 + D(b_l − b_r), num = ΔN_0 − D b_f N_f + R (1 − D b_r), R = m g − N_f
    b_f = mu_f * (sin_a * p1 + cos_a * p2)
    b_r = mu_r * p3r
    den = 2.0 + big_d * (mu_l * p3l - b_r)
    floor = den <= 2.0 * LOAD_FEEDBACK_FLOOR
    e = max(den, 2.0 * LOAD_FEEDBACK_FLOOR)
    d_l = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if rear > 0.0 and n_l >= rear:  # the right wheel is off the ground: N_l = R
        d_l = (-d_f[0], -d_f[1], -d_f[2], -d_f[3], -d_f[4], -d_f[5])
    elif 0.0 < n_l < rear:
        c_nf = -(big_d * b_f + 1.0 - big_d * b_r) / e  # num's change per unit N_f, over den
        d_num = (
            big_d * mu_f * sin_a * -n_f / e,
            big_d * mu_f * cos_a * -n_f / e,
            0.0,
            -rear * big_d * mu_r / e,
            0.0,
            0.0,
        )
        d_den = (
            0.0,
            0.0,
            0.0,
            0.0 if floor else -big_d * mu_r * n_l / e,
            0.0,
            0.0 if floor else big_d * mu_l * n_l / e,
        )
        d_l = (
            d_num[0] + c_nf * d_f[0],
            d_num[1] + c_nf * d_f[1],
            c_nf * d_f[2],
            d_num[3] - d_den[3],
            c_nf * d_f[4],
            -d_den[5],
        )
    d_r = (
        -d_f[0] - d_l[0],
        -d_f[1] - d_l[1],
        -d_f[2] - d_l[2],
        -d_f[3] - d_l[3],
        -d_f[4] - d_l[4],
        -d_f[5] - d_l[5],
    )
    if loads[1] <= 0.0:
        d_r = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return d_f, d_r, d_l


@compiled
def _circle_gain(mag, inv_ve):
    """``(g, t)``: ``g = tanh(|s|/v_ε)/|s|`` (its limit ``1/v_ε`` at 0, from the series below 1e-4 of
    v_ε) and ``t = tanh(|s|/v_ε)``, a wheel's force per unit grip being ``−g s``."""
    x = mag * inv_ve
    if x < 1e-4:
        return inv_ve * (1.0 - x * x / 3.0), x * (1.0 - x * x / 3.0)
    t = np.tanh(x)
    return t / mag, t


@compiled
def friction_power(slips, forces):
    """``Σ F_i s_i`` [W] over the five slip speeds, never positive (docs/physics.md §11)."""
    return (
        forces[0] * slips[0] + forces[1] * slips[1] + forces[2] * slips[2] + forces[3] * slips[3] + forces[4] * slips[4]
    )


#: Largest angle increment [rad] whose sine and cosine :func:`shifted_sincos` takes from its series.
SHIFT_SERIES_BELOW = 1e-2


@compiled
def shifted_sincos(sin0, cos0, x0, d):
    """``(sin(x0 + d), cos(x0 + d))`` from the trig of ``x0``, for the small increments of a stage.

    Why: a friction step needs the trig of θ and α at stage points a fraction of a step apart,
    and libm's ``sincos`` is the step's dearest call. For ``|d| <=`` :data:`SHIFT_SERIES_BELOW`
    the sine and cosine of ``d`` come from their Taylor series (the first omitted terms,
    ``d⁹/9!`` and ``d¹⁰/10!``, are below 1e-22 of the result) and the angle-sum formulas; the
    result agrees with ``sincos(x0 + d)`` to a few units in the last place. Larger increments
    call ``sincos``.
    """
    if abs(d) > SHIFT_SERIES_BELOW:
        return sincos(x0 + d)
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    return sin0 * cd + cos0 * sd, cos0 * cd - sin0 * sd


#: The friction plant's rows of the state (and of its rates).
_ROWS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13)


@compiled
def _friction_stage(cf, s, trig, k, g, tau_f, tau_alpha):
    """The rates of :func:`friction_rates` at the state ``s + g k`` (one RK4 stage); ``trig`` is
    ``(sin θ, cos θ, sin α, cos α)`` of ``s``. Returns the rates and the friction power there."""
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], g * k[2])
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], g * k[3])
    rates, slips, forces, _, _ = friction_rates(
        cf,
        sin_t,
        cos_t,
        sin_a,
        cos_a,
        s[4] + g * k[4],
        s[5] + g * k[5],
        s[9] + g * k[9],
        s[10] + g * k[10],
        s[11] + g * k[11],
        s[12] + g * k[12],
        s[13] + g * k[13],
        tau_f,
        tau_alpha,
    )
    return rates, friction_power(slips, forces)


@compiled
def _friction_rk4(cf, s, trig, k1, p1, tau_f, tau_alpha, h):
    """One classical RK4 step of the friction plant from the rates ``k1`` (friction power ``p1``)
    at ``s`` (``trig`` its angles'), in place on the 14-state ``s``; returns the friction work."""
    k2, p2 = _friction_stage(cf, s, trig, k1, 0.5 * h, tau_f, tau_alpha)
    k3, p3 = _friction_stage(cf, s, trig, k2, 0.5 * h, tau_f, tau_alpha)
    k4, p4 = _friction_stage(cf, s, trig, k3, h, tau_f, tau_alpha)
    w = h / 6.0
    for i in literal_unroll(_ROWS):
        s[i] = _flushed(s[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    return w * (p1 + 2.0 * p2 + 2.0 * p3 + p4)


# ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999): a 2-stage Rosenbrock W-method, order 2 with any
# matrix W in place of the Jacobian, L-stable, its stability function positive on the negative
# axis (a stiff slip decays without overshoot) (docs/physics.md §11). With K_i = h k_i:
#   (I − hγW) K1 = h f(y0),  (I − hγW) K2 = h f(y0 + K1) − 2 K1,  y1 = y0 + 3/2 K1 + 1/2 K2;
# y0 + K1 is of order 1, so ½(K1 + K2) estimates the local error of that (an upper bound of ROS2's).
W_GAMMA = 1.0 + 0.5 * np.sqrt(2.0)
#: The velocity rows the friction forces act on, in the W-matrix's order: u, v, ω, φ̇_f, φ̇_r, φ̇_l, α̇
#: (α̈ = τ_α/J_f1 − ω̇).
_VEL = (4, 9, 10, 11, 12, 13, 5)
#: The friction work's column of the W-method's stages (after the 14 state rows).
_WORK = 14
#: The W-method's stage rows: the 14 state rows and the friction work.
N_STAGE = 15
#: The W-matrix's scratch ``jm`` (5 rows, 16 columns, rebuilt at every step's start by
#: :func:`_w_matrix`): columns 0-4 the slopes ``K = dF/dσ``, 5-9 the LU factors of ``A``, 10-14 ``W̃``
#: while ``A`` is formed, 15 ``dP/dσ``; ``ws`` (9 floats): ``sin α, cos α``, ``V_α`` (2) and ``K V_α`` (5).
N_JM = 16
N_WS = 20


@compiled
def _slip_map(cf, sin_a, cos_a, du, dv, dw, df, dr, dl):
    """``G Δw``: the five slip speeds' change for a change of the velocities ``(u, v, ω, φ̇_f, φ̇_r,
    φ̇_l)`` at the steering angle of ``sin_a, cos_a`` (the slips are linear in the velocities)."""
    lat = dv + cf[FC.l_f] * dw
    return (
        du * cos_a + lat * sin_a - cf[FC.r_f] * df,
        -du * sin_a + lat * cos_a,
        dv - cf[FC.l_r] * dw,
        du + cf[FC.d] * dw - cf[FC.r_w] * dr,
        du - cf[FC.d] * dw - cf[FC.r_w] * dl,
    )


@compiled
def _force_rates(cf, sin_a, cos_a, f1, f2, f3, f4, f5):
    """``B f``: the rates of the velocities ``(u, v, ω, φ̇_f, φ̇_r, φ̇_l, α̇)`` that the slip-space forces
    ``f`` cause (``B = M⁻¹ Gᵀ``, and α̈ = −ω̇ besides the steering torque), as in :func:`friction_rates`."""
    f_n = sin_a * f1 + cos_a * f2
    w_dot = (cf[FC.l_f] * f_n - cf[FC.l_r] * f3 + cf[FC.d] * (f4 - f5)) * cf[FC.inv_j_w]
    return (
        (cos_a * f1 - sin_a * f2 + f4 + f5) * cf[FC.inv_m],
        (f_n + f3) * cf[FC.inv_m],
        w_dot,
        -cf[FC.r_f] * f1 * cf[FC.inv_i_f],
        -cf[FC.r_w] * f4 * cf[FC.inv_i_r],
        -cf[FC.r_w] * f5 * cf[FC.inv_i_l],
        -w_dot,
    )


@compiled
def _circle_slope(mag, g, t, inv_ve):
    """``g'/|s|`` of a wheel's :func:`_circle_gain` ``g(|s|)`` from its ``g`` and ``t = tanh(|s|/v_ε)``
    (a series below 1e-3 of v_ε): the slope of its force is ``−μN (g I + (g'/|s|) s sᵀ)``."""
    x = mag * inv_ve
    if x < 1e-3:
        return inv_ve**3 * (-2.0 / 3.0 + 8.0 * x * x / 15.0)
    return ((1.0 - t * t) * inv_ve - g) / (mag * mag)


@compiled
def _w_matrix(cf, sin_a, cos_a, alpha, v_w, slips, forces, loads, circles, hg, jm, ws):
    """The W-method's matrix at a step's start (docs/physics.md §11 "Integration"): the stiff part of
    the friction plant's Jacobian, factored for the stage solves of :func:`_w_solve`.

    The friction forces depend on the state only through the five slip speeds ``σ`` (linear in the
    velocities, ``G``); their slopes ``K = dF/dσ`` (each wheel's circle a 2x2 block, from the gains
    and tanh values ``circles`` the rates already computed) are the stiffness. The front slips turn
    with the steering angle too (``∂s1/∂α = s2``, ``∂s2/∂α = −v_w``: ``V_α``), a stiff loop through
    α̇ → α. On the velocities the stiff part is ``B K Ṽ`` (``B = M⁻¹ Gᵀ`` the rates per unit force,
    ``Ṽ = G`` with ``hγ V_α`` on α̇); Woodbury turns ``I − hγ B K Ṽ`` into the 5x5
    ``A = I − hγ W̃ K``, ``W̃ = Ṽ B = G M⁻¹ Gᵀ + hγ V_α B_α̇`` (closed forms), LU-factored here (no
    pivoting: ``A`` is ``I`` plus a positive semi-definite part in stick). Also ``dP/dσ = F + Kᵀσ``,
    the friction work's row.
    """
    inv_ve = cf[FC.inv_v_eps]
    s1, s2, s3, s4, s5 = slips
    # each wheel's force per unit grip p = −g s and its slope P = dp/ds = −(g I + (g'/|s|) s sᵀ)
    g, c2 = circles[0], _circle_slope(circles[2], circles[0], circles[1], inv_ve)
    p1, p2 = -g * s1, -g * s2
    f11, f12, f22 = -(g + c2 * s1 * s1), -c2 * s1 * s2, -(g + c2 * s2 * s2)
    g, c2 = circles[3], _circle_slope(circles[5], circles[3], circles[4], inv_ve)
    p4, p3r = -g * s4, -g * s3
    r44, r43, r33 = -(g + c2 * s4 * s4), -c2 * s4 * s3, -(g + c2 * s3 * s3)
    g, c2 = circles[6], _circle_slope(circles[8], circles[6], circles[7], inv_ve)
    p5, p3l = -g * s5, -g * s3
    l55, l53, l33 = -(g + c2 * s5 * s5), -c2 * s5 * s3, -(g + c2 * s3 * s3)
    # K (rows: the forces F1..F5, columns: the slips s1..s5; F3 is both rear wheels' lateral force):
    # the grips times P, plus the forces per unit load times how the loads move with the slips
    mu_f, mu_r, mu_l = cf[FC.mu_f], cf[FC.mu_r], cf[FC.mu_l]
    gf, gr, gl = mu_f * loads[0], mu_r * loads[1], mu_l * loads[2]
    for i in range(5):
        for j in range(5):
            jm[i, j] = 0.0
    jm[0, 0], jm[0, 1], jm[1, 0], jm[1, 1] = gf * f11, gf * f12, gf * f12, gf * f22
    jm[2, 2] = gr * r33 + gl * l33
    jm[2, 3], jm[3, 2], jm[3, 3] = gr * r43, gr * r43, gr * r44
    jm[2, 4], jm[4, 2], jm[4, 4] = gl * l53, gl * l53, gl * l55
    dn = _load_slopes(cf, sin_a, cos_a, p1, p2, p4, p3r, p5, p3l, loads)
    for j in range(3):  # dN_j/dσ through p
        d0, d1, d2, d3, d4, d5 = dn[j]
        n_s = (
            d0 * f11 + d1 * f12,
            d0 * f12 + d1 * f22,
            d2 * r43 + d3 * r33 + d4 * l53 + d5 * l33,
            d2 * r44 + d3 * r43,
            d4 * l55 + d5 * l53,
        )
        for k in range(5):
            if j == 0:
                jm[0, k] += mu_f * p1 * n_s[k]
                jm[1, k] += mu_f * p2 * n_s[k]
            elif j == 1:
                jm[2, k] += mu_r * p3r * n_s[k]
                jm[3, k] += mu_r * p4 * n_s[k]
            else:
                jm[2, k] += mu_l * p3l * n_s[k]
                jm[4, k] += mu_l * p5 * n_s[k]
    # W̃ = G M⁻¹ Gᵀ + hγ V_α B_α̇ (columns 10-14)
    im, ij, i_f = cf[FC.inv_m], cf[FC.inv_j_w], cf[FC.inv_i_f]
    l_f, l_r, d, r_f, r_w = cf[FC.l_f], cf[FC.l_r], cf[FC.d], cf[FC.r_f], cf[FC.r_w]
    fs, fc = l_f * sin_a, l_f * cos_a
    w = jm[:, 10:15]
    w[0, 0] = im + ij * fs * fs + i_f * r_f * r_f
    w[0, 1] = w[1, 0] = ij * fs * fc
    w[0, 2] = w[2, 0] = im * sin_a - ij * fs * l_r
    w[0, 3] = w[3, 0] = im * cos_a + ij * fs * d
    w[0, 4] = w[4, 0] = im * cos_a - ij * fs * d
    w[1, 1] = im + ij * fc * fc
    w[1, 2] = w[2, 1] = im * cos_a - ij * fc * l_r
    w[1, 3] = w[3, 1] = -im * sin_a + ij * fc * d
    w[1, 4] = w[4, 1] = -im * sin_a - ij * fc * d
    w[2, 2] = im + ij * l_r * l_r
    w[2, 3] = w[3, 2] = -ij * l_r * d
    w[2, 4] = w[4, 2] = ij * l_r * d
    w[3, 3] = im + ij * d * d + cf[FC.inv_i_r] * r_w * r_w
    w[3, 4] = w[4, 3] = im - ij * d * d
    w[4, 4] = im + ij * d * d + cf[FC.inv_i_l] * r_w * r_w
    va0, va1 = s2, -v_w
    b_alpha = (-ij * fs, -ij * fc, ij * l_r, -ij * d, ij * d)  # α̈ per unit slip-space force
    for j in range(5):
        w[0, j] += hg * va0 * b_alpha[j]
        w[1, j] += hg * va1 * b_alpha[j]
    # A = I − hγ W̃ K (columns 5-9), then its LU factors in place (unit lower L, U on and above the diagonal)
    for i in range(5):
        for j in range(5):
            acc = 0.0
            for k in range(5):
                acc += w[i, k] * jm[k, j]
            jm[i, 5 + j] = (1.0 if i == j else 0.0) - hg * acc
    for p in range(5):
        inv_pivot = 1.0 / jm[p, 5 + p]
        jm[p, 5 + p] = inv_pivot  # kept as its reciprocal: the solves multiply
        for i in range(p + 1, 5):
            f = jm[i, 5 + p] * inv_pivot
            jm[i, 5 + p] = f
            for j in range(p + 1, 5):
                jm[i, 5 + j] -= f * jm[p, 5 + j]
    # dP/dσ = F + Kᵀσ (P = Σ F_i σ_i)
    for j in range(5):
        acc = forces[j]
        for i in range(5):
            acc += jm[i, j] * slips[i]
        jm[j, 15] = acc
    ws[0] = sin_a
    ws[1] = cos_a
    ws[2] = va0
    ws[3] = va1
    for i in range(5):  # K V_α
        ws[4 + i] = jm[i, 0] * va0 + jm[i, 1] * va1
    ws[9] = 1.0  # what it was built at (:func:`_w_serves`)
    ws[10] = hg
    ws[11] = alpha
    for j in range(5):
        ws[12 + j] = slips[j]
    for j in range(3):
        ws[17 + j] = loads[j]


@compiled
def _mat5(jm, z):
    """``K z`` with the slopes ``K`` of :func:`_w_matrix` (columns 0-4 of ``jm``)."""
    return (
        jm[0, 0] * z[0] + jm[0, 1] * z[1] + jm[0, 2] * z[2] + jm[0, 3] * z[3] + jm[0, 4] * z[4],
        jm[1, 0] * z[0] + jm[1, 1] * z[1] + jm[1, 2] * z[2] + jm[1, 3] * z[3] + jm[1, 4] * z[4],
        jm[2, 0] * z[0] + jm[2, 1] * z[1] + jm[2, 2] * z[2] + jm[2, 3] * z[3] + jm[2, 4] * z[4],
        jm[3, 0] * z[0] + jm[3, 1] * z[1] + jm[3, 2] * z[2] + jm[3, 3] * z[3] + jm[3, 4] * z[4],
        jm[4, 0] * z[0] + jm[4, 1] * z[1] + jm[4, 2] * z[2] + jm[4, 3] * z[3] + jm[4, 4] * z[4],
    )


#: A W-matrix built at an earlier step serves a step (docs/physics.md §11 "Integration") while the
#: steering angle is within this [rad] of where it was built, ...
MATRIX_ALPHA = 2e-3
#: ... every slip speed within this fraction of ``max(v_ε, |slip|)`` there, ...
MATRIX_SLIP = 0.05
#: ... and every load within this fraction of ``max(load there, m g / 30)``, for the same step length.
MATRIX_LOAD = 0.01


@compiled
def _w_serves(cf, ws, hg, alpha, slips, loads):
    """Whether the W-matrix in ``jm``, ``ws`` (built at an earlier step) serves a step of ``hγ`` from this state."""
    if ws[9] == 0.0 or ws[10] != hg or abs(alpha - ws[11]) > MATRIX_ALPHA:
        return False
    v_eps = 1.0 / cf[FC.inv_v_eps]
    for j in range(5):
        old = ws[12 + j]
        if abs(slips[j] - old) > MATRIX_SLIP * max(v_eps, abs(old)):
            return False
    floor = cf[FC.mg] / 30.0
    for j in range(3):
        old = ws[17 + j]
        if abs(loads[j] - old) > MATRIX_LOAD * max(old, floor):
            return False
    return True


@compiled
def _lu_solve(jm, q0, q1, q2, q3, q4):
    """``A⁻¹ q`` with the LU factors of :func:`_w_matrix` (columns 5-9 of ``jm``, the pivots as reciprocals)."""
    y1 = q1 - jm[1, 5] * q0
    y2 = q2 - jm[2, 5] * q0 - jm[2, 6] * y1
    y3 = q3 - jm[3, 5] * q0 - jm[3, 6] * y1 - jm[3, 7] * y2
    y4 = q4 - jm[4, 5] * q0 - jm[4, 6] * y1 - jm[4, 7] * y2 - jm[4, 8] * y3
    z4 = y4 * jm[4, 9]
    z3 = (y3 - jm[3, 9] * z4) * jm[3, 8]
    z2 = (y2 - jm[2, 8] * z3 - jm[2, 9] * z4) * jm[2, 7]
    z1 = (y1 - jm[1, 7] * z2 - jm[1, 8] * z3 - jm[1, 9] * z4) * jm[1, 6]
    z0 = (q0 - jm[0, 6] * z1 - jm[0, 7] * z2 - jm[0, 8] * z3 - jm[0, 9] * z4) * jm[0, 5]
    return z0, z1, z2, z3, z4


@compiled
def _w_solve(kb, i, jm, ws, cf, trig, hg):
    """Row ``i`` of ``kb`` holds the right-hand side ``r`` (14 state rows and the friction work):
    solve ``(I − hγW) k = r`` for ``k`` in place, with the W-matrix of :func:`_w_matrix` (Woodbury:
    ``k_w = r' + hγ B K A⁻¹ Ṽ r'``, one 5x5 LU solve) and the kinematic rows at the step's start
    (``trig``)."""
    sin_a, cos_a, va0, va1 = ws[0], ws[1], ws[2], ws[3]
    ra = kb[i, 3]
    # r' = r + hγ B K V_α r_α on the velocities
    c = hg * ra
    bk = _force_rates(cf, sin_a, cos_a, c * ws[4], c * ws[5], c * ws[6], c * ws[7], c * ws[8])
    for r in literal_unroll((0, 1, 2, 3, 4, 5, 6)):
        kb[i, _VEL[r]] += bk[r]
    q = _slip_map(cf, sin_a, cos_a, kb[i, 4], kb[i, 9], kb[i, 10], kb[i, 11], kb[i, 12], kb[i, 13])
    qa = hg * kb[i, 5]
    z = _lu_solve(jm, q[0] + qa * va0, q[1] + qa * va1, q[2], q[3], q[4])
    kz = _mat5(jm, z)  # hγ K z
    bk = _force_rates(cf, sin_a, cos_a, hg * kz[0], hg * kz[1], hg * kz[2], hg * kz[3], hg * kz[4])
    for r in literal_unroll((0, 1, 2, 3, 4, 5, 6)):
        kb[i, _VEL[r]] += bk[r]
    kb[i, 3] = ra + hg * kb[i, 5]  # then α, and the rows the solved velocities drive
    ds = _slip_map(cf, sin_a, cos_a, kb[i, 4], kb[i, 9], kb[i, 10], kb[i, 11], kb[i, 12], kb[i, 13])
    ka = kb[i, 3]
    kb[i, _WORK] += hg * (
        jm[0, 15] * (ds[0] + va0 * ka)
        + jm[1, 15] * (ds[1] + va1 * ka)
        + jm[2, 15] * ds[2]
        + jm[3, 15] * ds[3]
        + jm[4, 15] * ds[4]
    )
    sin_t, cos_t = trig[0], trig[1]
    k_u, k_v = kb[i, 4], kb[i, 9]
    kb[i, 0] += hg * (cos_t * k_u - sin_t * k_v)
    kb[i, 1] += hg * (sin_t * k_u + cos_t * k_v)
    kb[i, 2] += hg * kb[i, 10]
    kb[i, 6] += hg * kb[i, 11]
    kb[i, 7] += hg * kb[i, 12]
    kb[i, 8] += hg * kb[i, 13]


@compiled
def _friction_w_step(cf, s, trig, k1, slips, forces, loads, circles, tau_f, tau_alpha, h, kb, jm, ws, rebuild):
    """One ROS2 step of the friction plant (docs/physics.md §11), in place on the 14-state ``s``.

    ``k1`` are the rates at ``s``, ``slips``, ``forces``, ``loads`` and ``circles`` its slip speeds,
    forces, loads and the wheels' circle values, ``trig`` its angles' ``(sin θ, cos θ, sin α,
    cos α)``; ``kb`` is a (2, 15) scratch array, ``jm`` and ``ws`` the W-matrix's
    (:func:`_w_matrix`, built here from this state). Returns the friction work over the step,
    integrated alongside as the 15th component (so the energy balance closes to the integration
    error), and the error measure: above 1 when the embedded estimate of the local error of the
    energy balance exceeds :data:`W_TOLERANCE` of the kinetic energy, a slip speed's
    :data:`SLIP_TOLERANCE` of v_ε, or a slip crosses the stiff band ``|σ| < v_ε`` by more than v_ε.
    """
    hg = h * W_GAMMA
    if rebuild or not _w_serves(cf, ws, hg, s[3], slips, loads):
        _w_matrix(cf, trig[2], trig[3], s[3], slips[0] + cf[FC.r_f] * s[11], slips, forces, loads, circles, hg, jm, ws)
    for j in literal_unroll(_ROWS):
        kb[0, j] = h * k1[j]
    kb[0, _WORK] = h * friction_power(slips, forces)
    _w_solve(kb, 0, jm, ws, cf, trig, hg)
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], kb[0, 2])
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], kb[0, 3])
    rates, slips2, forces2, _, _ = friction_rates(
        cf,
        sin_t,
        cos_t,
        sin_a,
        cos_a,
        s[4] + kb[0, 4],
        s[5] + kb[0, 5],
        s[9] + kb[0, 9],
        s[10] + kb[0, 10],
        s[11] + kb[0, 11],
        s[12] + kb[0, 12],
        s[13] + kb[0, 13],
        tau_f,
        tau_alpha,
    )
    for j in literal_unroll(_ROWS):
        kb[1, j] = h * rates[j] - 2.0 * kb[0, j]
    kb[1, _WORK] = h * friction_power(slips2, forces2) - 2.0 * kb[0, _WORK]
    _w_solve(kb, 1, jm, ws, cf, trig, hg)
    # the local error (the embedded order-1 estimate ½(K1 + K2)) of the energy balance, p·δw with the
    # momenta p at the step's start less the works' errors, relative to the kinetic energy, and of
    # the slip speeds, relative to v_ε
    p = _friction_momenta(cf, s)
    energy_err = -(kb[0, _WORK] + kb[1, _WORK]) - tau_f * (kb[0, 6] + kb[1, 6]) - tau_alpha * (kb[0, 3] + kb[1, 3])
    for r in literal_unroll((0, 1, 2, 3, 4, 5, 6)):
        energy_err += p[r] * (kb[0, _VEL[r]] + kb[1, _VEL[r]])
    energy_err *= 0.5
    sin_a, cos_a = trig[2], trig[3]
    e = _slip_map(
        cf,
        sin_a,
        cos_a,
        kb[0, 4] + kb[1, 4],
        kb[0, 9] + kb[1, 9],
        kb[0, 10] + kb[1, 10],
        kb[0, 11] + kb[1, 11],
        kb[0, 12] + kb[1, 12],
        kb[0, 13] + kb[1, 13],
    )
    v_eps = 1.0 / cf[FC.inv_v_eps]
    slip_err = 0.5 * max(abs(e[0]), abs(e[1]), abs(e[2]), abs(e[3]), abs(e[4])) / v_eps
    err = max(abs(energy_err) / (p[7] + 1e-300) / W_TOLERANCE, slip_err / SLIP_TOLERANCE)
    d_alpha = 1.5 * kb[0, 3] + 0.5 * kb[1, 3]
    for j in literal_unroll(_ROWS):
        s[j] = _flushed(s[j] + 1.5 * kb[0, j] + 0.5 * kb[1, j])
    # a slip speed that crosses the stiff band |σ| < v_ε by more than v_ε in one step (a torque jump
    # at a rolling start, a wheel landing): the matrix at the step's start does not hold over it
    ends = _slip_map(cf, sin_a, cos_a, s[4], s[9], s[10], s[11], s[12], s[13])
    for j in literal_unroll((0, 1, 2, 3, 4)):
        old = slips[j]
        new = ends[j] + d_alpha * (ws[2] if j == 0 else ws[3] if j == 1 else 0.0)
        change = new - old
        if abs(change) > v_eps and min(abs(old), abs(new)) < v_eps:
            err = max(err, abs(change) / v_eps)
    return 1.5 * kb[0, _WORK] + 0.5 * kb[1, _WORK], err


@compiled
def _friction_momenta(cf, s):
    """The momenta ``∂T/∂w`` over the velocities of :data:`_VEL` (u, v, ω, φ̇_f, φ̇_r, φ̇_l, α̇) and the
    kinetic energy ``T`` of the friction plant (docs/physics.md §11)."""
    u, alpha_dot, v, w = s[4], s[5], s[9], s[10]
    m = cf[FC.m]
    j_f1 = cf[FC.j_f1]
    p_u = m * u
    p_v = m * v
    p_w = (cf[FC.j_w] + j_f1) * w + j_f1 * alpha_dot  # J' ω + J_f1 α̇
    p_f = cf[FC.i_f] * s[11]
    p_r = cf[FC.i_r] * s[12]
    p_l = cf[FC.i_l] * s[13]
    p_ad = j_f1 * (w + alpha_dot)
    energy = 0.5 * (p_u * u + p_v * v + p_w * w + p_f * s[11] + p_r * s[12] + p_l * s[13] + p_ad * alpha_dot)
    return p_u, p_v, p_w, p_f, p_r, p_l, p_ad, energy


@compiled
def _clamp_rate(s, rate_max, j_f1, yaw_rate):
    """Hold ``|α̇|`` at ``rate_max`` (the steering motor's speed limit, docs/physics.md §11); returns
    the kinetic energy the clamp removed, ``J_f1 (ω Δ + ½ Δ(α̇²))`` (α̇ enters the kinetic energy
    only through ``J_f1 (ω α̇ + ½ α̇²)``, ω the yaw rate, in both plants)."""
    old = s[5]
    new = min(max(old, -rate_max), rate_max)
    if new == old:
        return 0.0
    s[5] = new
    return j_f1 * (yaw_rate * (old - new) + 0.5 * (old * old - new * new))


@compiled
def _friction_at(cf, s, tau_f, tau_alpha):
    """The trig of ``s``, and the rates, slips, forces, loads and circle values there."""
    sin_t, cos_t = sincos(s[2])
    sin_a, cos_a = sincos(s[3])
    rates, slips, forces, loads, circles = friction_rates(
        cf, sin_t, cos_t, sin_a, cos_a, s[4], s[5], s[9], s[10], s[11], s[12], s[13], tau_f, tau_alpha
    )
    return (sin_t, cos_t, sin_a, cos_a), rates, slips, forces, loads, circles


@compiled
def _friction_steps(
    cf, s, trig, k1, slips, forces, loads, circles, tau_f, tau_alpha, h, n_sub, rate_max, kb, jm, ws, stiff, saved
):
    """``n_sub`` steps of the friction plant under held torques, in place on the 14-state ``s``.

    ``k1``, ``slips``, ``forces``, ``loads``, ``circles`` are the rates, slip speeds, forces, loads
    and circle values at ``s`` and ``trig`` its angles' ``(sin θ, cos θ, sin α, cos α)`` (the caller
    has them already): the first step reuses them. ``stiff``: ROS2 steps
    (:func:`_friction_w_step`), each split in 2, 4, ... up to :data:`MAX_SPLIT` parts while its
    error measure exceeds 1; else RK4. ``saved`` is a 14-float scratch array. Returns the friction
    work and the energy the steering-rate limit removed.
    """
    j_f1 = cf[FC.j_f1]
    work = 0.0
    removed = 0.0
    for step in range(n_sub):
        if step > 0:
            trig, k1, slips, forces, loads, circles = _friction_at(cf, s, tau_f, tau_alpha)
        if stiff:
            for j in range(N_STATE_FRICTION):
                saved[j] = s[j]
            parts = 1
            rebuild = False
            while True:
                part_work, err = _friction_w_step(
                    cf, s, trig, k1, slips, forces, loads, circles, tau_f, tau_alpha, h / parts, kb, jm, ws, rebuild
                )
                for _ in range(parts - 1):
                    if err > 1.0 and parts < MAX_SPLIT:
                        break
                    trig_p, k1p, slips_p, forces_p, loads_p, circles_p = _friction_at(cf, s, tau_f, tau_alpha)
                    w_part, e_part = _friction_w_step(
                        cf,
                        s,
                        trig_p,
                        k1p,
                        slips_p,
                        forces_p,
                        loads_p,
                        circles_p,
                        tau_f,
                        tau_alpha,
                        h / parts,
                        kb,
                        jm,
                        ws,
                        rebuild,
                    )
                    part_work += w_part
                    err = max(err, e_part)
                if err <= 1.0 or parts >= MAX_SPLIT:
                    break
                for j in range(N_STATE_FRICTION):
                    s[j] = saved[j]
                if rebuild:  # a fresh matrix did not do: split the step
                    parts *= 2
                rebuild = True
            work += part_work
        else:
            work += _friction_rk4(cf, s, trig, k1, friction_power(slips, forces), tau_f, tau_alpha, h)
        removed += _clamp_rate(s, rate_max, j_f1, s[10])
    return work, removed


def plant_off(n: int) -> tuple:
    """The trailing arguments of :func:`run_loop` for a rigid plant without limits or noise, and ``n + 1``
    rows of records: ``plant_mode, c_fric, limits, noise, out_cmd, out_slip, out_extra``."""
    inf = np.inf
    return (
        0,
        np.zeros(1),
        np.array([inf, inf, inf]),
        np.zeros((1, 6)),
        np.empty((n + 1, 2)),
        np.empty((n + 1, 2)),
        np.empty((n + 1, N_EXTRA_ROLLING)),
    )


#: Columns of ``out_extra``: the work done up to each sample [J] by friction, by the steering-rate
#: limit (the kinetic energy it changed) and by the held torques (``Σ τ_f Δφ_f + τ_α Δα`` over the
#: control periods); then, for the friction plant only (a rolling run's array has the three works
#: only), its lateral velocity ``v``, yaw rate ``ω`` and their rates, the front wheel's spin rate φ̇_f
#: and its rate, the front contact's longitudinal slip speed ``v_w − r_f φ̇_f``, the three wheels'
#: normal loads [N] under the plant's own forces, the rear wheels' spin rates and their rates, and
#: the rear contacts' longitudinal slip speeds ``u ± d ω − r_w φ̇_{r,l}`` (docs/physics.md §4, §11).
EXTRA_FIELDS = (
    "friction_work",
    "rate_limit_work",
    "torque_work",
    "v",
    "omega",
    "v_dot",
    "omega_dot",
    "spin",
    "spin_dot",
    "slip_long",
    "load_front",
    "load_right",
    "load_left",
    "spin_right",
    "spin_left",
    "spin_right_dot",
    "spin_left_dot",
    "slip_long_right",
    "slip_long_left",
)
N_EXTRA = 19
#: The rolling plant records the first three (the works) only.
N_EXTRA_ROLLING = 3
#: Above this ``h λ`` (plant step times the fastest slip mode's rate, ``FC.stiffness``) the friction
#: plant steps with the ROS2 W-method instead of RK4 (docs/physics.md §11).
STIFF_ABOVE = 1.0
#: A W-method step whose embedded estimate of the kinetic energy's local error exceeds this
#: fraction of the energy is split in two, four, ... parts (docs/physics.md §11).
W_TOLERANCE = 1e-7
#: ... and one whose estimate of the slip speeds' local error exceeds this fraction of v_ε.
SLIP_TOLERANCE = 0.3
#: The most parts a W-method step is split into.
MAX_SPLIT = 64


#: What :func:`unlisted_step` returns as the path progress for a mode it has no step for.
NO_STEP = -1


@compiled
def unlisted_step(mode, c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
    """The step of a mode :func:`run_loop` has no dispatch line for: none here (progress :data:`NO_STEP`).

    Its arguments after ``mode`` are every step's: the controller's constants ``c``, its ``gains``
    vector, ``ref`` and ``planned`` (:class:`~wmr_core.controllers.KernelInputs`), the measured state
    ``m`` (``x, y, θ, α, u, α̇`` first) and its trig, the instant ``k`` of ``n``, and the path
    ``progress`` (the table row a geometric tracker's search starts from); a step returns ``(τ_f,
    τ_α, progress)``. :func:`loop_with` puts a step here.
    """
    return np.nan, np.nan, NO_STEP


def loop_with(mode: int, step: Callable[..., tuple[float, float, int]]) -> Callable[..., tuple[int, int]]:
    """:func:`run_loop` with one more dispatch line: ``mode`` runs ``step`` (a compiled function of
    the step signature, :func:`unlisted_step`), every other mode what run_loop runs.

    For a controller whose step the shipped kernel has no line for (one outside this package, the
    extension test). The variant is :func:`run_loop`'s own code with :func:`unlisted_step`
    replaced, compiled on its first call in each process (as long as run_loop's own first compile)
    and not kept in numba's disk cache, which keys a function by its source: the variant shares
    run_loop's. ``mode`` must be none of :class:`~wmr_core.controllers.modes.Mode`'s.
    """
    taken = {int(member): member for member in Mode}
    if mode in taken:
        raise ValueError(f"mode {mode} is taken by Mode.{taken[mode].name}")
    options = {**JIT_OPTIONS, "cache": False}

    def dispatch(mode_, c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress):
        if mode_ == mode:
            return step(c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress)
        return np.nan, np.nan, NO_STEP

    source = cast(types.FunctionType, uncompiled(run_loop))
    scope = {**source.__globals__, "unlisted_step": njit(**options)(dispatch)}
    variant = types.FunctionType(source.__code__, scope, source.__name__, source.__defaults__, source.__closure__)
    return cast(Callable[..., tuple[int, int]], njit(**options)(variant))


@compiled
def run_loop(
    c_plant,
    c_ctrl,
    mode,
    gains,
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
    out_extra,
):
    """Run the loop over the ``out_state.shape[0] - 1`` control periods of length ``dt``.

    Parameters
    ----------
    c_plant, c_ctrl : ndarray
        Reduced constants of the plant and of the controller's model.
    mode : int
        The controller's compiled step, a :class:`~wmr_core.controllers.modes.Mode` (one dispatch
        line each); a mode without a step records nothing and returns :data:`STATUS_UNKNOWN_MODE`.
    gains : ndarray, shape (G,)
        The step's gains vector (:meth:`wmr_core.controllers.ControllerBase.gains`).
    ref : ndarray, shape (4, n + 1, 2)
        Reference position and its first three derivatives at each control instant; for the
        open-loop route the planned path ``r_c`` of eq. (19).
    state0 : ndarray, shape (9,)
        Initial plant state.
    planned : ndarray, shape (P, 6)
        The step's table: for the open-loop route the planned state ``x, y, theta, alpha, u,
        alpha_dot`` along eq. (19), from the kinematics (1)-(5), at the control instants and the
        midpoints between them (``ref`` then holds the plan at the same 2n + 1 times); for the
        geometric trackers the path table. Ignored in tracking mode.
    dt : float
        Control period; torques are held over it (zero-order hold).
    n_sub : int
        Plant steps per control period (RK4, or the friction plant's W-method where it is stiff).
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
    out_extra : ndarray, shape (n + 1, N_EXTRA) or, for the rigid plant, (n + 1, N_EXTRA_ROLLING)
        The columns of :data:`EXTRA_FIELDS` at each sample.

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
    stiff = friction and h * c_fric[FC.stiffness] > STIFF_ABOVE
    kb = np.zeros((2, N_STAGE))  # the W-method's stages
    jm = np.zeros((5, N_JM))  # its matrix
    ws = np.zeros(N_WS)
    saved = np.zeros(N_STATE_FRICTION)
    friction_work = 0.0
    rate_work = 0.0
    torque_work = 0.0
    if friction:  # starts rolling: v = l_r ω, ω = u tanα / l_f+l_r, the wheels roll (docs/physics.md §1)
        s[10] = s[4] * np.tan(s[3]) / (c_fric[FC.l_f] + c_fric[FC.l_r])
        s[9] = c_fric[FC.l_r] * s[10]
        s[11] = (s[4] * np.cos(s[3]) + (s[9] + c_fric[FC.l_f] * s[10]) * np.sin(s[3])) / c_fric[FC.r_f]
        s[12] = (s[4] + c_fric[FC.d] * s[10]) / c_fric[FC.r_w]
        s[13] = (s[4] - c_fric[FC.d] * s[10]) / c_fric[FC.r_w]
    noisy = noise.shape[0] > 1
    tau_f_max, tau_alpha_max, rate_max = limits[0], limits[1], limits[2]
    m = s.copy()  # what the controller measures
    progress = 0  # the geometric trackers' path-table row: each search starts where the last ended
    for k in range(n + 1):
        for i in range(N_STATE):
            out_state[k, i] = s[i]
            if not np.isfinite(s[i]):
                return k, STATUS_NOT_FINITE
        out_extra[k, 0] = friction_work
        out_extra[k, 1] = rate_work
        out_extra[k, 2] = torque_work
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
        if friction:  # the speed from the idle rear wheels' encoders (docs/physics.md §11)
            m[4] += 0.5 * c_fric[FC.r_w] * (s[12] + s[13]) - s[4]
        sin_t, cos_t = sincos(m[2])
        sin_a, cos_a = sincos(m[3])
        # The true angles' trig: the measured one where no noise moved them, else shifted back by the
        # (small) noise, cheaper than two more sincos calls.
        p_sin_t, p_cos_t, p_sin_a, p_cos_a = sin_t, cos_t, sin_a, cos_a
        if m[2] != s[2]:
            p_sin_t, p_cos_t = shifted_sincos(sin_t, cos_t, m[2], s[2] - m[2])
        if m[3] != s[3]:
            p_sin_a, p_cos_a = shifted_sincos(sin_a, cos_a, m[3], s[3] - m[3])
        # One dispatch line per compiled step, here in the loop: a dispatch function of their own,
        # one call deeper, made the default run's loop measurably slower (bench/bench_simulate.py).
        if mode == Mode.TRACKING:
            tau_f, tau_alpha, progress = tracking_step(
                c_ctrl, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress
            )
        elif mode == Mode.OPEN_LOOP:
            tau_f, tau_alpha, progress = open_loop_step(
                c_ctrl, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress
            )
        elif mode == Mode.PURE_PURSUIT:
            tau_f, tau_alpha, progress = pure_pursuit_step(
                c_ctrl, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress
            )
        elif mode == Mode.STANLEY:
            tau_f, tau_alpha, progress = stanley_step(
                c_ctrl, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress
            )
        else:
            tau_f, tau_alpha, progress = unlisted_step(
                mode, c_ctrl, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress
            )
            if progress == NO_STEP:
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
        phi_f0, alpha0 = s[6], s[3]
        if friction:
            rates, slips, forces, loads, circles = friction_rates(
                c_fric,
                p_sin_t,
                p_cos_t,
                p_sin_a,
                p_cos_a,
                s[4],
                s[5],
                s[9],
                s[10],
                s[11],
                s[12],
                s[13],
                tau_f,
                tau_alpha,
            )
            out_extra[k, 10] = loads[0]
            out_extra[k, 11] = loads[1]
            out_extra[k, 12] = loads[2]
            out_slip[k, 0] = slips[1]
            out_slip[k, 1] = slips[2]
            u_dot, alpha_ddot = rates[4], rates[5]
            out_extra[k, 3] = s[9]
            out_extra[k, 4] = s[10]
            out_extra[k, 5] = rates[9]
            out_extra[k, 6] = rates[10]
            out_extra[k, 7] = s[11]
            out_extra[k, 8] = rates[11]
            out_extra[k, 9] = slips[0]
            out_extra[k, 13] = s[12]
            out_extra[k, 14] = s[13]
            out_extra[k, 15] = rates[12]
            out_extra[k, 16] = rates[13]
            out_extra[k, 17] = slips[3]
            out_extra[k, 18] = slips[4]
            if k < n:
                trig = (p_sin_t, p_cos_t, p_sin_a, p_cos_a)
                work, removed = _friction_steps(
                    c_fric,
                    s,
                    trig,
                    rates,
                    slips,
                    forces,
                    loads,
                    circles,
                    tau_f,
                    tau_alpha,
                    h,
                    n_sub,
                    rate_max,
                    kb,
                    jm,
                    ws,
                    stiff,
                    saved,
                )
                friction_work += work
                rate_work -= removed
        else:
            out_slip[k, 0] = 0.0
            out_slip[k, 1] = 0.0
            if k == n:  # last sample: its accelerations only
                rates = _plant_rates(c_plant, p_sin_t, p_cos_t, p_sin_a, p_cos_a, s[4], s[5], tau_f, tau_alpha)
                u_dot, alpha_ddot = rates[4], rates[5]
            else:
                u_dot, alpha_ddot, removed = _rk4_steps(
                    c_plant, s, p_sin_t, p_cos_t, p_sin_a, p_cos_a, tau_f, tau_alpha, h, n_sub, rate_max
                )
                rate_work -= removed
        torque_work += tau_f * (s[6] - phi_f0) + tau_alpha * (s[3] - alpha0)  # exact for held torques
        out_nu_dot[k, 0] = _flushed(u_dot)
        out_nu_dot[k, 1] = _flushed(alpha_ddot)
    return n + 1, STATUS_COMPLETED
