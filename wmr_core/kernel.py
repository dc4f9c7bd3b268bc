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
(docs/physics.md §11 "Integration") is RK4 where its slip is soft and the ROS34PW2 W-method where it
is stiff (:func:`_friction_w_step`: the friction forces linearised, a 2x2 solve per stage); it
reuses the rates and trig its slip speeds needed and takes its stage points' trig from
:func:`shifted_sincos`; with angle noise, the true angles' trig is shifted back from the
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
]

STATE_FIELDS = ("x", "y", "theta", "alpha", "u", "alpha_dot", "phi_f", "phi_r", "phi_l")
N_STATE = 9
#: The friction plant's state: the 9 above plus the lateral velocity ``v`` of c, the yaw rate ``ω`` and
#: the front wheel's spin rate ``φ̇_f`` (docs/physics.md §11); the records keep the first 9, the
#: slip speeds go to ``out_slip`` and the rest to ``out_extra``.
N_STATE_FRICTION = 12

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
def friction_rates(cf, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, v, w, spin, tau_f, tau_alpha):
    """Right-hand side of the friction plant (docs/physics.md §11) under held torques.

    Velocities: ``u`` and ``v`` of c along ``e_t`` and ``e_n``, the yaw rate ``w``, ``alpha_dot`` and
    the front wheel's spin rate ``spin`` (φ̇_f, free: the wheel can spin or lock). The slip speeds
    are the front contact point's along and across the wheel, ``s1 = v_w − r_f φ̇_f`` with
    ``v_w = u cosα + (v + l_f ω) sinα`` and ``s2 = −u sinα + (v + l_f ω) cosα``, and the rear
    axle's across it, ``s3 = v − l_r ω``. The front wheel's force is a friction circle,
    ``F = −μN tanh(|s|/v_ε) s/|s|`` on ``(s1, s2)``; the rear axle's ``F3 = −μN tanh(s3/v_ε)``.
    Returns the 12 rates (the 11 of the state rows 0..10 and φ̈_f), the slips and the forces; the
    friction power ``F1 s1 + F2 s2 + F3 s3`` is never positive.
    """
    l_f = cf[FC.l_f]
    l_r = cf[FC.l_r]
    m = cf[FC.m]
    inv_ve = cf[FC.inv_v_eps]
    lat = v + l_f * w
    v_w = u * cos_a + lat * sin_a
    s1 = v_w - cf[FC.r_f] * spin
    s2 = -u * sin_a + lat * cos_a
    s3 = v - l_r * w
    # the forces per unit of each wheel's grip μN (|φ| <= 1)
    g = _circle_gain(np.sqrt(s1 * s1 + s2 * s2), inv_ve)
    phi1 = -g * s1
    phi2 = -g * s2
    phi3 = -np.tanh(s3 * inv_ve)
    N_f, N_r, N_l = friction_loads(cf, sin_a, cos_a, phi1, phi2, phi3)
    grip_f = cf[FC.mu_f] * N_f
    F1 = grip_f * phi1
    F2 = grip_f * phi2
    F3 = cf[FC.mu_r] * (N_r + N_l) * phi3
    f_u = cos_a * F1 - sin_a * F2 + m * w * v
    f_v = sin_a * F1 + cos_a * F2 + F3 - m * w * u
    f_w = l_f * (sin_a * F1 + cos_a * F2) - l_r * F3 - tau_alpha  # α̈ row subtracted
    u_dot = cf[FC.i11] * f_u + cf[FC.i13] * f_w
    v_dot = cf[FC.i22] * f_v
    w_dot = cf[FC.i13] * f_u + cf[FC.i33] * f_w
    alpha_ddot = tau_alpha * cf[FC.inv_j_f1] - w_dot
    spin_dot = (tau_f - cf[FC.r_f] * F1) * cf[FC.inv_i_f]
    x_dot = u * cos_t - v * sin_t
    y_dot = u * sin_t + v * cos_t
    pr_dot = (u + cf[FC.d] * w) * cf[FC.inv_r_w]
    pl_dot = (u - cf[FC.d] * w) * cf[FC.inv_r_w]
    rates = (x_dot, y_dot, w, alpha_dot, u_dot, alpha_ddot, spin, pr_dot, pl_dot, v_dot, w_dot, spin_dot)
    return rates, (s1, s2, s3), (F1, F2, F3), (N_f, N_r, N_l)


@compiled
def friction_loads(cf, sin_a, cos_a, phi1, phi2, phi3):
    """The normal loads ``(N_f, N_r, N_l)`` [N] of the friction plant under its own friction forces
    (docs/physics.md §10, §11): the balances of the contact report, with the horizontal forces the
    ground applies (``m a_G``) being the friction forces themselves,

    ``N_f = N_f0 − (h/l_a) ΣF_t``, ``N_l − N_r = ΔN_0 − (h/d) ΣF_n``, ``N_r + N_l = m g − N_f``.

    The forces are the grips times ``φ`` (``F1, F2 = μ_f N_f φ1, φ2`` at the front, ``F3 = μ_r (N_r +
    N_l) φ3`` on the rear axle), so the front balance is linear in ``N_f`` and solved in closed form
    (no iteration). A wheel whose load comes out negative lifts: its load is zero (no grip), the
    rest of the rear load goes to the other rear wheel (the roll-over itself is outside the
    model; the contact report says the robot tips). The rear wheels' rolling forces (a few newtons)
    are left out of ``ΣF_t``.
    """
    mg = cf[FC.mg]
    ft = cos_a * phi1 - sin_a * phi2
    den = 1.0 + cf[FC.h_la] * cf[FC.mu_f] * ft
    N_f = cf[FC.front_static] / den if den > 1e-9 else mg
    N_f = min(max(N_f, 0.0), mg)
    rear = mg - N_f
    fn = cf[FC.mu_f] * N_f * (sin_a * phi1 + cos_a * phi2) + cf[FC.mu_r] * rear * phi3
    diff = cf[FC.lateral_static] - cf[FC.h_d] * fn
    N_r = 0.5 * (rear - diff)
    N_l = 0.5 * (rear + diff)
    if N_r < 0.0:
        N_r, N_l = 0.0, rear
    elif N_l < 0.0:
        N_r, N_l = rear, 0.0
    return N_f, N_r, N_l


@compiled
def _circle_gain(mag, inv_ve):
    """``tanh(|s|/v_ε)/|s|`` (its limit ``1/v_ε`` at 0, from the series below 1e-4 of v_ε)."""
    x = mag * inv_ve
    if x < 1e-4:
        return inv_ve * (1.0 - x * x / 3.0)
    return np.tanh(x) / mag


@compiled
def _circle_slope(mag, inv_ve):
    """``(g, g'/|s|)`` of :func:`_circle_gain` ``g(|s|)``: the slope of the front force is
    ``−μN (g I + (g'/|s|) s sᵀ)``."""
    x = mag * inv_ve
    if x < 1e-3:
        return inv_ve * (1.0 - x * x / 3.0), inv_ve**3 * (-2.0 / 3.0 + 8.0 * x * x / 15.0)
    t = np.tanh(x)
    g = t / mag
    return g, ((1.0 - t * t) * inv_ve - g) / (mag * mag)


@compiled
def friction_power(slips, forces):
    """``F1 s1 + F2 s2 + F3 s3`` [W], never positive (docs/physics.md §11)."""
    return forces[0] * slips[0] + forces[1] * slips[1] + forces[2] * slips[2]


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


#: The friction plant's rows of the state (and of its rates).
_ROWS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11)


@compiled
def _friction_stage(cf, s, trig, k, g, tau_f, tau_alpha):
    """The rates of :func:`friction_rates` at the state ``s + g k`` (one RK4 stage); ``trig`` is
    ``(sin θ, cos θ, sin α, cos α)`` of ``s``. Returns the rates and the friction power there."""
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], g * k[2])
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], g * k[3])
    rates, slips, forces, _ = friction_rates(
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
        tau_f,
        tau_alpha,
    )
    return rates, friction_power(slips, forces)


@compiled
def _friction_rk4(cf, s, trig, k1, p1, tau_f, tau_alpha, h):
    """One classical RK4 step of the friction plant from the rates ``k1`` (friction power ``p1``)
    at ``s`` (``trig`` its angles'), in place on the 12-state ``s``; returns the friction work."""
    k2, p2 = _friction_stage(cf, s, trig, k1, 0.5 * h, tau_f, tau_alpha)
    k3, p3 = _friction_stage(cf, s, trig, k2, 0.5 * h, tau_f, tau_alpha)
    k4, p4 = _friction_stage(cf, s, trig, k3, h, tau_f, tau_alpha)
    w = h / 6.0
    for i in literal_unroll(_ROWS):
        s[i] = _flushed(s[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    return w * (p1 + 2.0 * p2 + 2.0 * p3 + p4)


# ROS34PW2 (Rang & Angermann 2005): a Rosenbrock W-method, 4 stages, order 3 with any matrix in
# place of the Jacobian, L-stable and stiffly accurate (docs/physics.md §11). Coefficients in the
# form (I − hγJ) k_i = h f(y0 + Σ α_ij k_j) + h J Σ γ_ij k_j,  y1 = y0 + Σ b_i k_i.
W_GAMMA = 0.435866521508459
_W_A21 = 0.87173304301691801
_W_A31 = 0.84457060015369423
_W_A32 = -0.11299064236484185
_W_G21 = -0.87173304301691801
_W_G31 = -0.90338057013044082
_W_G32 = 0.054180672388095326
_W_G41 = 0.24212380706095346
_W_G42 = -1.2232505839045147
_W_G43 = 0.54526025533510214
_W_B1 = 0.24212380706095346
_W_B2 = -1.2232505839045147
_W_B3 = 1.5452602553351020
_W_B4 = 0.435866521508459
# b − b̂ with the embedded order-2 weights b̂ = (0.37810903145819369, −0.096042292212423178, 0.5,
# 0.2179332607542295): the local error estimate.
_W_E1 = _W_B1 - 0.37810903145819369
_W_E2 = _W_B2 + 0.096042292212423178
_W_E3 = _W_B3 - 0.5
_W_E4 = _W_B4 - 0.2179332607542295
#: The state rows the friction forces act on: u, v, ω, φ̇_f, α̇ (α̈ = τ_α/J_f1 − ω̇).
_VEL = (4, 9, 10, 11, 5)
#: The friction work's column of the W-method's stages.
_WORK = 12


@compiled
def _friction_jacobian(cf, s, sin_a, cos_a, slips, forces, loads, hg, jm):
    """The stiff part of the friction plant's Jacobian for the W-method (docs/physics.md §11).

    The friction forces depend on the state only through the three slip speeds ``σ``; their slopes
    ``K = dF/dσ`` (the front circle's 2x2 block and the rear axle's) are the stiffness. ``σ`` is
    linear in the velocities ``(u, v, ω, φ̇_f)`` (``Vᵀ``), and the front slips turn with the steering
    angle too (``∂s1/∂α = s2``, ``∂s2/∂α = −v_w``): through α̇ → α that is a stiff loop as well, and
    without it the step is neither accurate nor energy-consistent at large ``μN/v_ε``. So ``J`` has,
    on the velocities, the rank-3 part ``U Ṽᵀ`` (``U = B K``, ``B`` the rates per unit force), the
    coordinates' exact rows and the friction work's row ``dP/dσ = F + Kᵀσ``. Fills ``jm`` (a (5, 14)
    scratch): in columns 0..4 rows 0-2 ``Vᵀ`` over the five velocity rows, row 3 ``V_α`` and
    ``dP/dσ``; ``hγ U (I − hγ ṼᵀU)⁻¹`` (5x3) in columns 5..7, ``U`` in 8..10, ``B`` in 11..13.
    """
    l_f = cf[FC.l_f]
    l_r = cf[FC.l_r]
    inv_ve = cf[FC.inv_v_eps]
    r_f = cf[FC.r_f]
    s1, s2, s3 = slips
    v_w = s1 + r_f * s[11]
    # Vᵀ over (u, v, ω, φ̇_f, α̇)
    jm[0, 0], jm[0, 1], jm[0, 2], jm[0, 3], jm[0, 4] = cos_a, sin_a, l_f * sin_a, -r_f, 0.0
    jm[1, 0], jm[1, 1], jm[1, 2], jm[1, 3], jm[1, 4] = -sin_a, cos_a, l_f * cos_a, 0.0, 0.0
    jm[2, 0], jm[2, 1], jm[2, 2], jm[2, 3], jm[2, 4] = 0.0, 1.0, -l_r, 0.0, 0.0
    jm[3, 0], jm[3, 1], jm[3, 2] = s2, -v_w, 0.0  # V_α
    # the slopes K = dF/dσ (3x3): F = grip φ(σ), and the grips move with the loads, which the
    # forces move in turn (friction_loads: dN_f = −(N_f/den) (h/l_a) μ_f d(φ_t))
    g, c2 = _circle_slope(np.sqrt(s1 * s1 + s2 * s2), inv_ve)
    p11 = -(g + c2 * s1 * s1)
    p12 = -c2 * s1 * s2
    p22 = -(g + c2 * s2 * s2)
    t3 = np.tanh(s3 * inv_ve)
    p33 = -inv_ve * (1.0 - t3 * t3)
    mu_f, mu_r = cf[FC.mu_f], cf[FC.mu_r]
    n_f, rear = loads[0], loads[1] + loads[2]
    phi1, phi2, phi3 = g * -s1, g * -s2, -t3
    n1 = 0.0
    n2 = 0.0
    if 0.0 < n_f < cf[FC.mg]:
        den = 1.0 + cf[FC.h_la] * mu_f * (cos_a * phi1 - sin_a * phi2)
        scale = -(n_f / den) * cf[FC.h_la] * mu_f
        n1 = scale * (cos_a * p11 - sin_a * p12)
        n2 = scale * (cos_a * p12 - sin_a * p22)
    k00 = mu_f * (n_f * p11 + phi1 * n1)
    k01 = mu_f * (n_f * p12 + phi1 * n2)
    k10 = mu_f * (n_f * p12 + phi2 * n1)
    k11 = mu_f * (n_f * p22 + phi2 * n2)
    k20 = -mu_r * phi3 * n1
    k21 = -mu_r * phi3 * n2
    k22 = mu_r * rear * p33
    jm[3, 3] = forces[0] + k00 * s1 + k10 * s2 + k20 * s3  # dP/dσ = F + Kᵀσ
    jm[3, 4] = forces[1] + k01 * s1 + k11 * s2 + k21 * s3
    jm[4, 4] = forces[2] + k22 * s3
    # B: the rates of (u, v, ω, φ̇_f, α̇) per unit F1, F2, F3 (columns 11..13)
    i11, i13, i22, i33 = cf[FC.i11], cf[FC.i13], cf[FC.i22], cf[FC.i33]
    jm[0, 11], jm[1, 11], jm[2, 11] = i11 * cos_a + i13 * l_f * sin_a, i22 * sin_a, i13 * cos_a + i33 * l_f * sin_a
    jm[0, 12], jm[1, 12], jm[2, 12] = -i11 * sin_a + i13 * l_f * cos_a, i22 * cos_a, -i13 * sin_a + i33 * l_f * cos_a
    jm[0, 13], jm[1, 13], jm[2, 13] = -i13 * l_r, i22, -i33 * l_r
    jm[3, 11], jm[3, 12], jm[3, 13] = -r_f * cf[FC.inv_i_f], 0.0, 0.0
    jm[4, 11], jm[4, 12], jm[4, 13] = -jm[2, 11], -jm[2, 12], -jm[2, 13]
    # U = B K (columns 8..10)
    for r in range(5):
        jm[r, 8] = jm[r, 11] * k00 + jm[r, 12] * k10 + jm[r, 13] * k20
        jm[r, 9] = jm[r, 11] * k01 + jm[r, 12] * k11 + jm[r, 13] * k21
        jm[r, 10] = jm[r, 13] * k22
    # A = I − hγ ṼᵀU, Ṽ = V with hγ V_α on α̇'s entry
    a00, a01, a02 = _a_row(jm, 0, hg)
    a10, a11, a12 = _a_row(jm, 1, hg)
    a20, a21, a22 = _a_row(jm, 2, hg)
    # Z = A⁻¹ by Cramer's rule, then hγ U Z (columns 5..7)
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    idet = hg / (a00 * c00 + a01 * c01 + a02 * c02)
    z00, z10, z20 = c00 * idet, c01 * idet, c02 * idet
    z01 = (a02 * a21 - a01 * a22) * idet
    z11 = (a00 * a22 - a02 * a20) * idet
    z21 = (a01 * a20 - a00 * a21) * idet
    z02 = (a01 * a12 - a02 * a11) * idet
    z12 = (a02 * a10 - a00 * a12) * idet
    z22 = (a00 * a11 - a01 * a10) * idet
    for r in range(5):
        u0, u1, u2 = jm[r, 8], jm[r, 9], jm[r, 10]
        jm[r, 5] = u0 * z00 + u1 * z10 + u2 * z20
        jm[r, 6] = u0 * z01 + u1 * z11 + u2 * z21
        jm[r, 7] = u0 * z02 + u1 * z12 + u2 * z22


@compiled
def _a_row(jm, i, hg):
    """Row ``i`` of ``A = I − hγ ṼᵀU`` (:func:`_friction_jacobian`)."""
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    for r in range(4):
        out0 += jm[i, r] * jm[r, 8]
        out1 += jm[i, r] * jm[r, 9]
        out2 += jm[i, r] * jm[r, 10]
    out0 += hg * jm[3, i] * jm[4, 8]
    out1 += hg * jm[3, i] * jm[4, 9]
    out2 += hg * jm[3, i] * jm[4, 10]
    return (
        (1.0 if i == 0 else 0.0) - hg * out0,
        (1.0 if i == 1 else 0.0) - hg * out1,
        (1.0 if i == 2 else 0.0) - hg * out2,
    )


@compiled
def _add_kinematic_rows(kb, i, cf, trig, scale, a_u, a_v, a_w, a_spin):
    """``kb[i] += scale L a`` on the rows of ``x, y, θ, φ_f, φ_r, φ_l``: ``L`` is the map from the
    velocities ``(u, v, ω, φ̇_f)`` to their rates at the step's start (docs/physics.md §11)."""
    sin_t, cos_t, _, _ = trig
    kb[i, 0] += scale * (cos_t * a_u - sin_t * a_v)
    kb[i, 1] += scale * (sin_t * a_u + cos_t * a_v)
    kb[i, 2] += scale * a_w
    kb[i, 6] += scale * a_spin
    kb[i, 7] += scale * (a_u + cf[FC.d] * a_w) * cf[FC.inv_r_w]
    kb[i, 8] += scale * (a_u - cf[FC.d] * a_w) * cf[FC.inv_r_w]


@compiled
def _slip_change(jm, g_u, g_v, g_w, g_spin, g_alpha):
    """``Vᵀ g + V_α g_α``: the change of the three slip speeds for a change ``g`` of the state."""
    d0 = jm[0, 0] * g_u + jm[0, 1] * g_v + jm[0, 2] * g_w + jm[0, 3] * g_spin + jm[3, 0] * g_alpha
    d1 = jm[1, 0] * g_u + jm[1, 1] * g_v + jm[1, 2] * g_w + jm[3, 1] * g_alpha
    d2 = g_v + jm[2, 2] * g_w
    return d0, d1, d2


@compiled
def _w_stage_finish(kb, i, jm, cf, trig, g, hg, h):
    """Row ``i`` of ``kb`` holds ``h f(Y_i)``: add ``h J g`` (``g``: the state change ``Σ γ_ij k_j``,
    13 entries) and solve ``(I − hγJ) k_i = ...`` for ``k_i`` in place, with the ``J`` of
    :func:`_friction_jacobian` (a 3x3 solve); column 12 is the friction work."""
    # r_i = h f(Y_i) + h J g
    d0, d1, d2 = _slip_change(jm, g[4], g[9], g[10], g[11], g[3])
    for r in range(5):
        kb[i, _VEL[r]] += h * (jm[r, 8] * d0 + jm[r, 9] * d1 + jm[r, 10] * d2)
    kb[i, 3] += h * g[5]
    kb[i, _WORK] += h * (jm[3, 3] * d0 + jm[3, 4] * d1 + jm[4, 4] * d2)
    _add_kinematic_rows(kb, i, cf, trig, h, g[4], g[9], g[10], g[11])
    # the velocities: r' = r_w + hγ U V_α r_α, then k_w = r' + hγ U Z Ṽᵀ r'
    ra = hg * kb[i, 3]
    for r in range(5):
        kb[i, _VEL[r]] += ra * (jm[r, 8] * jm[3, 0] + jm[r, 9] * jm[3, 1])
    q0, q1, q2 = _slip_change(jm, kb[i, 4], kb[i, 9], kb[i, 10], kb[i, 11], hg * kb[i, 5])
    for r in range(5):
        kb[i, _VEL[r]] += jm[r, 5] * q0 + jm[r, 6] * q1 + jm[r, 7] * q2
    # then α, and the rows driven by the solved velocities: k_Q = r_Q + hγ L k_w
    kb[i, 3] += hg * kb[i, 5]
    q0, q1, q2 = _slip_change(jm, kb[i, 4], kb[i, 9], kb[i, 10], kb[i, 11], kb[i, 3])
    kb[i, _WORK] += hg * (jm[3, 3] * q0 + jm[3, 4] * q1 + jm[4, 4] * q2)
    _add_kinematic_rows(kb, i, cf, trig, hg, kb[i, 4], kb[i, 9], kb[i, 10], kb[i, 11])


@compiled
def _w_stage_rates(cf, s, trig, kb, i, c0, c1, c2, tau_f, tau_alpha, h):
    """Row ``i`` of ``kb`` := ``h f`` and ``h P`` (friction power) at ``s + c0 k_0 + c1 k_1 + c2 k_2``."""
    d_t = c0 * kb[0, 2] + c1 * kb[1, 2] + c2 * kb[2, 2]
    d_a = c0 * kb[0, 3] + c1 * kb[1, 3] + c2 * kb[2, 3]
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], d_t)
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], d_a)
    rates, slips, forces, _ = friction_rates(
        cf,
        sin_t,
        cos_t,
        sin_a,
        cos_a,
        s[4] + c0 * kb[0, 4] + c1 * kb[1, 4] + c2 * kb[2, 4],
        s[5] + c0 * kb[0, 5] + c1 * kb[1, 5] + c2 * kb[2, 5],
        s[9] + c0 * kb[0, 9] + c1 * kb[1, 9] + c2 * kb[2, 9],
        s[10] + c0 * kb[0, 10] + c1 * kb[1, 10] + c2 * kb[2, 10],
        s[11] + c0 * kb[0, 11] + c1 * kb[1, 11] + c2 * kb[2, 11],
        tau_f,
        tau_alpha,
    )
    for j in literal_unroll(_ROWS):
        kb[i, j] = h * rates[j]
    kb[i, _WORK] = h * friction_power(slips, forces)


@compiled
def _w_finish_with(kb, i, jm, cf, trig, g0, g1, g2, hg, h, g):
    """:func:`_w_stage_finish` of row ``i`` with ``g = g0 k_0 + g1 k_1 + g2 k_2`` (``g`` a scratch row)."""
    for j in range(13):
        g[j] = g0 * kb[0, j] + g1 * kb[1, j] + g2 * kb[2, j]
    _w_stage_finish(kb, i, jm, cf, trig, g, hg, h)


@compiled
def _friction_w_step(cf, s, trig, k1, p1, slips, forces, loads, tau_f, tau_alpha, h, kb, jm):
    """One ROS34PW2 step of the friction plant (docs/physics.md §11), in place on the 12-state ``s``.

    ``k1`` are the rates at ``s``, ``p1`` the friction power there, ``slips`` and ``forces`` its slip
    speeds and friction forces and ``trig`` its angles' ``(sin θ, cos θ, sin α, cos α)``; ``kb`` is a
    (5, 13) scratch array, ``jm`` a (5, 14) one. The matrix of the W-method is the stiff part of
    the Jacobian at the step's start (:func:`_friction_jacobian`): the step is stable and accurate
    however stiff the slip dynamics (``μN/v_ε``, and the front wheel's spin) are, order 3 in the
    step. Returns the friction work over the step, integrated alongside as the 13th component
    (so the energy balance closes to the integration error), and the embedded estimate of the
    step's local error: above 1 when the kinetic energy's exceeds :data:`W_TOLERANCE` of it or a
    slip speed's :data:`SLIP_TOLERANCE` of v_ε.
    """
    hg = h * W_GAMMA
    _friction_jacobian(cf, s, trig[2], trig[3], slips, forces, loads, hg, jm)
    g = kb[4]
    for j in literal_unroll(_ROWS):
        kb[0, j] = h * k1[j]
    kb[0, _WORK] = h * p1
    for j in range(13):
        g[j] = 0.0
    _w_stage_finish(kb, 0, jm, cf, trig, g, hg, h)
    _w_stage_rates(cf, s, trig, kb, 1, _W_A21, 0.0, 0.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 1, jm, cf, trig, _W_G21, 0.0, 0.0, hg, h, g)
    _w_stage_rates(cf, s, trig, kb, 2, _W_A31, _W_A32, 0.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 2, jm, cf, trig, _W_G31, _W_G32, 0.0, hg, h, g)
    _w_stage_rates(cf, s, trig, kb, 3, 0.0, 0.0, 1.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 3, jm, cf, trig, _W_G41, _W_G42, _W_G43, hg, h, g)
    # the local error (embedded estimate) of the kinetic energy, p·δw with the momenta p = M w at the
    # step's start, relative to the energy, and of the slip speeds, relative to v_ε
    e = (_W_E1, _W_E2, _W_E3, _W_E4)
    d = kb[4]
    for j in literal_unroll(_ROWS):
        d[j] = e[0] * kb[0, j] + e[1] * kb[1, j] + e[2] * kb[2, j] + e[3] * kb[3, j]
    p = _friction_momenta(cf, s)
    energy_err = 0.0
    for r in range(5):
        energy_err += p[r] * d[_VEL[r]]
    d0, d1, d2 = _slip_change(jm, d[4], d[9], d[10], d[11], d[3])
    slip_err = max(abs(d0), abs(d1), abs(d2)) * cf[FC.inv_v_eps]
    err = max(abs(energy_err) / (p[5] + 1e-300) / W_TOLERANCE, slip_err / SLIP_TOLERANCE)
    # a slip speed that crosses the stiff band |σ| < v_ε by more than v_ε in one step (a torque jump
    # at a rolling start): the linearisation at the step's start does not hold over it
    c0, c1, c2 = _slip_change(
        jm,
        _w_sum(kb, 4),
        _w_sum(kb, 9),
        _w_sum(kb, 10),
        _w_sum(kb, 11),
        _w_sum(kb, 3),
    )
    v_eps = 1.0 / cf[FC.inv_v_eps]
    for old, change in ((slips[0], c0), (slips[1], c1), (slips[2], c2)):
        if abs(change) > v_eps and min(abs(old), abs(old + change)) < v_eps:
            err = max(err, abs(change) / v_eps)
    for j in literal_unroll(_ROWS):
        s[j] = _flushed(s[j] + _W_B1 * kb[0, j] + _W_B2 * kb[1, j] + _W_B3 * kb[2, j] + _W_B4 * kb[3, j])
    return _W_B1 * kb[0, _WORK] + _W_B2 * kb[1, _WORK] + _W_B3 * kb[2, _WORK] + _W_B4 * kb[3, _WORK], err


@compiled
def _w_sum(kb, j):
    """The step's change of state row ``j``: ``Σ b_i k_i``."""
    return _W_B1 * kb[0, j] + _W_B2 * kb[1, j] + _W_B3 * kb[2, j] + _W_B4 * kb[3, j]


@compiled
def _friction_momenta(cf, s):
    """The momenta ``∂T/∂(u, v, ω, φ̇_f, α̇)`` and the kinetic energy ``T`` of the friction plant (§11)."""
    u, alpha_dot, v, w, spin = s[4], s[5], s[9], s[10], s[11]
    m = cf[FC.m]
    j_f1 = 1.0 / cf[FC.inv_j_f1]
    p_u = (m + cf[FC.beta]) * u + cf[FC.delta] * w
    p_v = m * v
    p_w = cf[FC.delta] * u + (cf[FC.j_w] + j_f1) * w + j_f1 * alpha_dot
    p_spin = cf[FC.r_f] * cf[FC.r_f] * cf[FC.a_f] * spin  # I_f φ̇_f
    p_ad = j_f1 * (w + alpha_dot)
    energy = 0.5 * (p_u * u + p_v * v + p_w * w + p_spin * spin + p_ad * alpha_dot)
    return p_u, p_v, p_w, p_spin, p_ad, energy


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
    """The trig of ``s``, and the rates, slips and forces there."""
    sin_t, cos_t = sincos(s[2])
    sin_a, cos_a = sincos(s[3])
    rates, slips, forces, loads = friction_rates(
        cf, sin_t, cos_t, sin_a, cos_a, s[4], s[5], s[9], s[10], s[11], tau_f, tau_alpha
    )
    return (sin_t, cos_t, sin_a, cos_a), rates, slips, forces, loads


@compiled
def _friction_steps(cf, s, trig, k1, slips, forces, loads, tau_f, tau_alpha, h, n_sub, rate_max, kb, jm, stiff, saved):
    """``n_sub`` steps of the friction plant under held torques, in place on the 12-state ``s``.

    ``k1``, ``slips``, ``forces`` are the rates, slip speeds and forces at ``s`` and ``trig`` its
    angles' ``(sin θ, cos θ, sin α, cos α)`` (the caller has them already): the first step reuses
    them. ``stiff``: ROS34PW2 steps (:func:`_friction_w_step`), each split in 2, 4, ... up to
    :data:`MAX_SPLIT` parts while its error estimate exceeds its tolerances; else RK4.
    ``saved`` is a 12-float scratch array. Returns the friction work and the energy the
    steering-rate limit removed.
    """
    j_f1 = 1.0 / cf[FC.inv_j_f1]
    work = 0.0
    removed = 0.0
    for step in range(n_sub):
        if step > 0:
            trig, k1, slips, forces, loads = _friction_at(cf, s, tau_f, tau_alpha)
        p1 = friction_power(slips, forces)
        if stiff:
            for j in range(N_STATE_FRICTION):
                saved[j] = s[j]
            parts = 1
            while True:
                part_work, err = _friction_w_step(
                    cf, s, trig, k1, p1, slips, forces, loads, tau_f, tau_alpha, h / parts, kb, jm
                )
                for _ in range(parts - 1):
                    if err > 1.0 and parts < MAX_SPLIT:
                        break
                    trig_p, k1p, slips_p, forces_p, loads_p = _friction_at(cf, s, tau_f, tau_alpha)
                    w_part, e_part = _friction_w_step(
                        cf,
                        s,
                        trig_p,
                        k1p,
                        friction_power(slips_p, forces_p),
                        slips_p,
                        forces_p,
                        loads_p,
                        tau_f,
                        tau_alpha,
                        h / parts,
                        kb,
                        jm,
                    )
                    part_work += w_part
                    err = max(err, e_part)
                if err <= 1.0 or parts >= MAX_SPLIT:
                    break
                for j in range(N_STATE_FRICTION):
                    s[j] = saved[j]
                parts *= 2
            work += part_work
        else:
            work += _friction_rk4(cf, s, trig, k1, p1, tau_f, tau_alpha, h)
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
#: and its rate, the front contact's longitudinal slip speed ``v_w − r_f φ̇_f`` and the three wheels'
#: normal loads [N] under the plant's own forces (docs/physics.md §4, §11).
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
)
N_EXTRA = 13
#: The rolling plant records the first three (the works) only.
N_EXTRA_ROLLING = 3
#: Above this ``h λ`` (plant step times the fastest slip mode's rate, ``FC.stiffness``) the friction
#: plant steps with the ROS34PW2 W-method instead of RK4 (docs/physics.md §11).
STIFF_ABOVE = 1.0
#: A W-method step whose embedded estimate of the kinetic energy's local error exceeds this
#: fraction of the energy is split in two, four, ... parts (docs/physics.md §11).
W_TOLERANCE = 1e-9
#: ... and one whose estimate of the slip speeds' local error exceeds this fraction of v_ε.
SLIP_TOLERANCE = 0.1
#: The most parts a W-method step is split into.
MAX_SPLIT = 64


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
    out_extra,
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
    kb = np.zeros((5, 13))  # the W-method's stages and a scratch row
    jm = np.zeros((5, 14))  # its Jacobian's parts
    saved = np.zeros(N_STATE_FRICTION)
    friction_work = 0.0
    rate_work = 0.0
    torque_work = 0.0
    if friction:  # starts rolling: v = l_r ω, ω = u tanα / l_f+l_r (docs/physics.md §1)
        s[10] = s[4] * np.tan(s[3]) / (c_fric[FC.l_f] + c_fric[FC.l_r])
        s[9] = c_fric[FC.l_r] * s[10]
        s[11] = (s[4] * np.cos(s[3]) + (s[9] + c_fric[FC.l_f] * s[10]) * np.sin(s[3])) / c_fric[FC.r_f]
    noisy = noise.shape[0] > 1
    tau_f_max, tau_alpha_max, rate_max = limits[0], limits[1], limits[2]
    m = s.copy()  # what the controller measures
    progress = 1  # the geometric trackers' path-table row: each search starts where the last ended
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
        phi_f0, alpha0 = s[6], s[3]
        if friction:
            rates, slips, forces, loads = friction_rates(
                c_fric, p_sin_t, p_cos_t, p_sin_a, p_cos_a, s[4], s[5], s[9], s[10], s[11], tau_f, tau_alpha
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
                    tau_f,
                    tau_alpha,
                    h,
                    n_sub,
                    rate_max,
                    kb,
                    jm,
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
