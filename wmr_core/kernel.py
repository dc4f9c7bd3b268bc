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
    "STIFF_ABOVE",
    "W_GAMMA",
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
def _friction_inverse_mass(cf, sin_a, cos_a):
    """The six entries ``(i11, i12, i13, i22, i23, i33)`` of the inverse of the friction plant's
    symmetric 3x3 mass matrix in ``(u, v, ω)`` (docs/physics.md §11), by Cramer's rule."""
    l_f = cf[FC.l_f]
    a_f = cf[FC.a_f]
    m = cf[FC.m]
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
    return c11 * inv_det, c12 * inv_det, c13 * inv_det, c22 * inv_det, c23 * inv_det, c33 * inv_det


@compiled
def friction_rates(cf, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, v, w, tau_f, tau_alpha):
    """Right-hand side of the friction plant (docs/physics.md §11) under held torques.

    Velocities: ``u`` and ``v`` of c along ``e_t`` and ``e_n``, yaw rate ``w``, ``alpha_dot``. The
    lateral slip speeds are ``v_lat_f = −u sinα + (v + l_f ω) cosα`` and ``v_lat_r = v − l_r ω``;
    the forces across the wheels ``F = −μN tanh(v_lat / v_ε)``. Returns the 11 rates, the two
    slip speeds and the two forces (the friction power is ``F_f v_lat_f + F_r v_lat_r <= 0``).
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
    i11, i12, i13, i22, i23, i33 = _friction_inverse_mass(cf, sin_a, cos_a)
    u_dot = i11 * f_u + i12 * f_v + i13 * f_w
    v_dot = i12 * f_u + i22 * f_v + i23 * f_w
    w_dot = i13 * f_u + i23 * f_v + i33 * f_w
    alpha_ddot = tau_alpha * cf[FC.inv_j_f1] - w_dot
    x_dot = u * cos_t - v * sin_t
    y_dot = u * sin_t + v * cos_t
    pf_dot = (u * cos_a + (v + l_f * w) * sin_a) * cf[FC.inv_r_f]
    pr_dot = (u + cf[FC.d] * w) * cf[FC.inv_r_w]
    pl_dot = (u - cf[FC.d] * w) * cf[FC.inv_r_w]
    rates = (x_dot, y_dot, w, alpha_dot, u_dot, alpha_ddot, pf_dot, pr_dot, pl_dot, v_dot, w_dot)
    return rates, v_lat_f, v_lat_r, F_f, F_r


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
    ``(sin θ, cos θ, sin α, cos α)`` of ``s``. Returns the rates and the friction power there."""
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], g * k[2])
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], g * k[3])
    rates, v_lat_f, v_lat_r, F_f, F_r = friction_rates(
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
    )
    return rates, F_f * v_lat_f + F_r * v_lat_r


@compiled
def _friction_rk4(cf, s, trig, k1, p1, tau_f, tau_alpha, h):
    """One classical RK4 step of the friction plant from the rates ``k1`` (friction power ``p1``)
    at ``s`` (``trig`` its angles'), in place on the 11-state ``s``; returns the friction work."""
    k2, p2 = _friction_stage(cf, s, trig, k1, 0.5 * h, tau_f, tau_alpha)
    k3, p3 = _friction_stage(cf, s, trig, k2, 0.5 * h, tau_f, tau_alpha)
    k4, p4 = _friction_stage(cf, s, trig, k3, h, tau_f, tau_alpha)
    w = h / 6.0
    for i in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)):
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


@compiled
def _friction_jacobian(cf, s, sin_a, cos_a, v_lat_f, v_lat_r, hg):
    """The stiff part of the friction plant's Jacobian for the W-method (docs/physics.md §11).

    The friction forces depend on the state through the two slip speeds only; their slopes
    ``K_j = dF_j/dv_lat_j = −μN_j/v_ε sech²(v_lat_j/v_ε)`` are the stiffness. The slip speeds are
    linear in the velocities, ``G_f = (−sinα, cosα, l_f cosα)``, ``G_r = (0, 1, −l_r)`` on
    ``(u, v, ω)``, and the front one also turns with the steering angle, ``∂v_lat_f/∂α =
    −u cosα − (v + l_f ω) sinα``: through α̇ → α that is a stiff loop too, and without it the step
    is neither accurate nor energy-consistent at large ``μN/v_ε``. So ``J`` has, on the velocities,
    the rank-2 part ``U Vᵀ`` (``U_j = M⁻¹ G_jᵀ K_j``, α̇'s entry minus ω's; ``Vᵀ`` the slip speeds'
    gradients in ``(u, v, ω, α)``), the exact rows of the coordinates (``α̇`` for α, the kinematic
    map for x, y, θ and the wheel angles) and the friction work's row ``dP/dv_lat_j = K_j v_lat_j + F_j``.

    Returns ``(jd, rate)``: the tuple the stages read and the trace of the slip block (an upper
    bound of its fastest rate [1/s]).
    """
    l_f = cf[FC.l_f]
    l_r = cf[FC.l_r]
    inv_ve = cf[FC.inv_v_eps]
    i11, i12, i13, i22, i23, i33 = _friction_inverse_mass(cf, sin_a, cos_a)
    gf0, gf1, gf2 = -sin_a, cos_a, l_f * cos_a
    dvf = -s[4] * cos_a - (s[9] + l_f * s[10]) * sin_a  # ∂v_lat_f/∂α
    mf0 = i11 * gf0 + i12 * gf1 + i13 * gf2
    mf1 = i12 * gf0 + i22 * gf1 + i23 * gf2
    mf2 = i13 * gf0 + i23 * gf1 + i33 * gf2
    mr0 = i12 - l_r * i13
    mr1 = i22 - l_r * i23
    mr2 = i23 - l_r * i33
    tf = np.tanh(v_lat_f * inv_ve)
    tr = np.tanh(v_lat_r * inv_ve)
    kf = -cf[FC.mun_f] * inv_ve * (1.0 - tf * tf)
    kr = -cf[FC.mun_r] * inv_ve * (1.0 - tr * tr)
    # W = G M⁻¹ Gᵀ (symmetric positive definite), K <= 0
    wff = gf0 * mf0 + gf1 * mf1 + gf2 * mf2
    wfr = gf0 * mr0 + gf1 * mr1 + gf2 * mr2
    wrr = mr1 - l_r * mr2
    # Eliminating k_α = r_α + hγ k_α̇ leaves (I − hγ U Ṽᵀ) k_w = r_w + hγ U V_α r_α, with Ṽ = V plus
    # hγ V_α on α̇'s entry: a rank-2 solve (Woodbury) with A = I − hγ ṼᵀU
    a11 = 1.0 - hg * kf * (wff - hg * dvf * mf2)
    a12 = -hg * kr * (wfr - hg * dvf * mr2)
    a21 = -hg * kf * wfr
    a22 = 1.0 - hg * kr * wrr
    idet = hg / (a11 * a22 - a12 * a21)
    z11, z12, z21, z22 = a22 * idet, -a12 * idet, -a21 * idet, a11 * idet
    uf0, uf1, uf2 = kf * mf0, kf * mf1, kf * mf2
    ur0, ur1, ur2 = kr * mr0, kr * mr1, kr * mr2
    # hγ U Z: columns for the two slip components
    y00 = uf0 * z11 + ur0 * z21
    y01 = uf0 * z12 + ur0 * z22
    y10 = uf1 * z11 + ur1 * z21
    y11 = uf1 * z12 + ur1 * z22
    y20 = uf2 * z11 + ur2 * z21
    y21 = uf2 * z12 + ur2 * z22
    pf = kf * v_lat_f - cf[FC.mun_f] * tf
    pr = kr * v_lat_r - cf[FC.mun_r] * tr
    jd = (gf0, gf1, gf2, l_r, dvf, uf0, uf1, uf2, ur0, ur1, ur2, y00, y01, y10, y11, y20, y21, pf, pr)
    return jd, -(wff * kf + wrr * kr)


@compiled
def _add_kinematic_rows(kb, i, cf, trig, scale, a_u, a_v, a_w):
    """``kb[i] += scale L a`` on the rows of ``x, y, θ, φ_f, φ_r, φ_l``: ``L`` is the kinematic map
    from the velocities ``(u, v, ω)`` to their rates at the step's start (docs/physics.md §11)."""
    sin_t, cos_t, sin_a, cos_a = trig
    kb[i, 0] += scale * (cos_t * a_u - sin_t * a_v)
    kb[i, 1] += scale * (sin_t * a_u + cos_t * a_v)
    kb[i, 2] += scale * a_w
    kb[i, 6] += scale * (cos_a * a_u + sin_a * (a_v + cf[FC.l_f] * a_w)) * cf[FC.inv_r_f]
    kb[i, 7] += scale * (a_u + cf[FC.d] * a_w) * cf[FC.inv_r_w]
    kb[i, 8] += scale * (a_u - cf[FC.d] * a_w) * cf[FC.inv_r_w]


@compiled
def _w_stage_finish(kb, i, jd, cf, trig, g3, g4, g5, g9, g10, hg, h):
    """Row ``i`` of ``kb`` holds ``h f(Y_i)``: add ``h J g`` (``g``: the α, u, α̇, v, ω entries of
    ``Σ γ_ij k_j``) and solve ``(I − hγJ) k_i = ...`` for ``k_i`` in place, with the ``J`` of
    :func:`_friction_jacobian` (a 2x2 solve); column 11 is the friction work."""
    gf0, gf1, gf2, l_r, dvf, uf0, uf1, uf2, ur0, ur1, ur2, y00, y01, y10, y11, y20, y21, pf, pr = jd
    # r_i = h f(Y_i) + h J g
    p0 = h * (gf0 * g4 + gf1 * g9 + gf2 * g10 + dvf * g3)
    p1 = h * (g9 - l_r * g10)
    dw = uf2 * p0 + ur2 * p1
    kb[i, 4] += uf0 * p0 + ur0 * p1
    kb[i, 9] += uf1 * p0 + ur1 * p1
    kb[i, 10] += dw
    kb[i, 5] -= dw
    kb[i, 3] += h * g5
    kb[i, 11] += pf * p0 + pr * p1
    _add_kinematic_rows(kb, i, cf, trig, h, g4, g9, g10)
    # the velocities: r' = r_w + hγ U V_α r_α, then k_w = r' + hγ U Z Ṽᵀ r'
    p0 = hg * dvf * kb[i, 3]
    kb[i, 4] += uf0 * p0
    kb[i, 9] += uf1 * p0
    kb[i, 10] += uf2 * p0
    kb[i, 5] -= uf2 * p0
    q0 = gf0 * kb[i, 4] + gf1 * kb[i, 9] + gf2 * kb[i, 10] + hg * dvf * kb[i, 5]
    q1 = kb[i, 9] - l_r * kb[i, 10]
    dw = y20 * q0 + y21 * q1
    kb[i, 4] += y00 * q0 + y01 * q1
    kb[i, 9] += y10 * q0 + y11 * q1
    kb[i, 10] += dw
    kb[i, 5] -= dw
    # then α, and the rows driven by the solved velocities: k_Q = r_Q + hγ L k_w
    kb[i, 3] += hg * kb[i, 5]
    q0 = gf0 * kb[i, 4] + gf1 * kb[i, 9] + gf2 * kb[i, 10] + dvf * kb[i, 3]
    q1 = kb[i, 9] - l_r * kb[i, 10]
    kb[i, 11] += hg * (pf * q0 + pr * q1)
    _add_kinematic_rows(kb, i, cf, trig, hg, kb[i, 4], kb[i, 9], kb[i, 10])


@compiled
def _w_stage_rates(cf, s, trig, kb, i, c0, c1, c2, tau_f, tau_alpha, h):
    """Row ``i`` of ``kb`` := ``h f`` and ``h P`` (friction power) at ``s + c0 k_0 + c1 k_1 + c2 k_2``."""
    d_t = c0 * kb[0, 2] + c1 * kb[1, 2] + c2 * kb[2, 2]
    d_a = c0 * kb[0, 3] + c1 * kb[1, 3] + c2 * kb[2, 3]
    sin_t, cos_t = shifted_sincos(trig[0], trig[1], s[2], d_t)
    sin_a, cos_a = shifted_sincos(trig[2], trig[3], s[3], d_a)
    rates, v_lat_f, v_lat_r, F_f, F_r = friction_rates(
        cf,
        sin_t,
        cos_t,
        sin_a,
        cos_a,
        s[4] + c0 * kb[0, 4] + c1 * kb[1, 4] + c2 * kb[2, 4],
        s[5] + c0 * kb[0, 5] + c1 * kb[1, 5] + c2 * kb[2, 5],
        s[9] + c0 * kb[0, 9] + c1 * kb[1, 9] + c2 * kb[2, 9],
        s[10] + c0 * kb[0, 10] + c1 * kb[1, 10] + c2 * kb[2, 10],
        tau_f,
        tau_alpha,
    )
    for j in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)):
        kb[i, j] = h * rates[j]
    kb[i, 11] = h * (F_f * v_lat_f + F_r * v_lat_r)


@compiled
def _w_gamma_sum(kb, j, g0, g1, g2):
    return g0 * kb[0, j] + g1 * kb[1, j] + g2 * kb[2, j]


@compiled
def _w_finish_with(kb, i, jd, cf, trig, g0, g1, g2, hg, h):
    """:func:`_w_stage_finish` of row ``i`` with ``g = g0 k_0 + g1 k_1 + g2 k_2``."""
    _w_stage_finish(
        kb,
        i,
        jd,
        cf,
        trig,
        _w_gamma_sum(kb, 3, g0, g1, g2),
        _w_gamma_sum(kb, 4, g0, g1, g2),
        _w_gamma_sum(kb, 5, g0, g1, g2),
        _w_gamma_sum(kb, 9, g0, g1, g2),
        _w_gamma_sum(kb, 10, g0, g1, g2),
        hg,
        h,
    )


@compiled
def _friction_w_step(cf, s, trig, k1, p1, slip, tau_f, tau_alpha, h, kb):
    """One ROS34PW2 step of the friction plant (docs/physics.md §11), in place on the 11-state ``s``.

    ``k1`` are the rates at ``s``, ``p1`` the friction power there, ``slip`` its two slip speeds and
    ``trig`` its angles' ``(sin θ, cos θ, sin α, cos α)``; ``kb`` is a (4, 12) scratch array. The
    matrix of the W-method is the stiff part of the Jacobian at the step's start
    (:func:`_friction_jacobian`): the step is stable and accurate however stiff the slip dynamics
    (``μN/v_ε``) are, order 3 in the step. Returns the friction work over the step, integrated
    alongside as the 12th component (so the energy balance closes to the integration error).
    """
    hg = h * W_GAMMA
    jd, _ = _friction_jacobian(cf, s, trig[2], trig[3], slip[0], slip[1], hg)
    for j in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)):
        kb[0, j] = h * k1[j]
    kb[0, 11] = h * p1
    _w_stage_finish(kb, 0, jd, cf, trig, 0.0, 0.0, 0.0, 0.0, 0.0, hg, h)
    _w_stage_rates(cf, s, trig, kb, 1, _W_A21, 0.0, 0.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 1, jd, cf, trig, _W_G21, 0.0, 0.0, hg, h)
    _w_stage_rates(cf, s, trig, kb, 2, _W_A31, _W_A32, 0.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 2, jd, cf, trig, _W_G31, _W_G32, 0.0, hg, h)
    _w_stage_rates(cf, s, trig, kb, 3, 0.0, 0.0, 1.0, tau_f, tau_alpha, h)
    _w_finish_with(kb, 3, jd, cf, trig, _W_G41, _W_G42, _W_G43, hg, h)
    # the local error of the kinetic energy, p·δw with the momenta p = M w at the step's start
    e = (_W_E1, _W_E2, _W_E3, _W_E4)
    err_u = e[0] * kb[0, 4] + e[1] * kb[1, 4] + e[2] * kb[2, 4] + e[3] * kb[3, 4]
    err_ad = e[0] * kb[0, 5] + e[1] * kb[1, 5] + e[2] * kb[2, 5] + e[3] * kb[3, 5]
    err_v = e[0] * kb[0, 9] + e[1] * kb[1, 9] + e[2] * kb[2, 9] + e[3] * kb[3, 9]
    err_w = e[0] * kb[0, 10] + e[1] * kb[1, 10] + e[2] * kb[2, 10] + e[3] * kb[3, 10]
    p_u, p_ad, p_v, p_w, energy = _friction_momenta(cf, trig[2], trig[3], s[4], s[5], s[9], s[10])
    err = abs(p_u * err_u + p_ad * err_ad + p_v * err_v + p_w * err_w) / (energy + 1e-300)
    for j in literal_unroll((0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)):
        s[j] = _flushed(s[j] + _W_B1 * kb[0, j] + _W_B2 * kb[1, j] + _W_B3 * kb[2, j] + _W_B4 * kb[3, j])
    return _W_B1 * kb[0, 11] + _W_B2 * kb[1, 11] + _W_B3 * kb[2, 11] + _W_B4 * kb[3, 11], err


@compiled
def _friction_momenta(cf, sin_a, cos_a, u, alpha_dot, v, w):
    """The momenta ``∂T/∂(u, α̇, v, ω)`` and the kinetic energy ``T`` of the friction plant (§11)."""
    l_f = cf[FC.l_f]
    a_f = cf[FC.a_f]
    m = cf[FC.m]
    ss = sin_a * sin_a
    cs = cos_a * sin_a
    a11 = m + cf[FC.beta] + a_f * cos_a * cos_a
    a12 = a_f * cs
    a13 = cf[FC.delta] + a_f * l_f * cs
    a22 = m + a_f * ss
    a23 = a_f * l_f * ss
    j_f1 = 1.0 / cf[FC.inv_j_f1]
    a33 = cf[FC.j_w] + j_f1 + a_f * l_f * l_f * ss
    p_u = a11 * u + a12 * v + a13 * w
    p_v = a12 * u + a22 * v + a23 * w
    p_w = a13 * u + a23 * v + a33 * w + j_f1 * alpha_dot
    p_ad = j_f1 * (w + alpha_dot)
    return p_u, p_ad, p_v, p_w, 0.5 * (p_u * u + p_v * v + p_w * w + p_ad * alpha_dot)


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
def _friction_steps(cf, s, trig, k1, p1, slip, tau_f, tau_alpha, h, n_sub, rate_max, kb, stiff, saved):
    """``n_sub`` steps of the friction plant under held torques, in place on the 11-state ``s``.

    ``k1``, ``p1``, ``slip`` are the rates, friction power and slip speeds at ``s`` and ``trig`` its
    angles' ``(sin θ, cos θ, sin α, cos α)`` (the caller has them already): the first step reuses
    them. ``stiff``: ROS34PW2 steps (:func:`_friction_w_step`), each split in 2, 4, ... up to
    :data:`MAX_SPLIT` parts while its error estimate exceeds :data:`W_TOLERANCE`; else RK4.
    ``saved`` is an 11-float scratch array. Returns the friction work and the energy the
    steering-rate limit removed.
    """
    j_f1 = 1.0 / cf[FC.inv_j_f1]
    work = 0.0
    removed = 0.0
    for step in range(n_sub):
        if step > 0:
            sin_t, cos_t = sincos(s[2])
            sin_a, cos_a = sincos(s[3])
            trig = (sin_t, cos_t, sin_a, cos_a)
            k1, v_lat_f, v_lat_r, F_f, F_r = friction_rates(
                cf, sin_t, cos_t, sin_a, cos_a, s[4], s[5], s[9], s[10], tau_f, tau_alpha
            )
            p1 = F_f * v_lat_f + F_r * v_lat_r
            slip = (v_lat_f, v_lat_r)
        if stiff:
            for j in range(11):
                saved[j] = s[j]
            parts = 1
            while True:
                part_work, err = _friction_w_step(cf, s, trig, k1, p1, slip, tau_f, tau_alpha, h / parts, kb)
                for _ in range(parts - 1):
                    if err > W_TOLERANCE and parts < MAX_SPLIT:
                        break
                    sin_t, cos_t = sincos(s[2])
                    sin_a, cos_a = sincos(s[3])
                    k1p, v_lat_f, v_lat_r, F_f, F_r = friction_rates(
                        cf, sin_t, cos_t, sin_a, cos_a, s[4], s[5], s[9], s[10], tau_f, tau_alpha
                    )
                    w_part, e_part = _friction_w_step(
                        cf,
                        s,
                        (sin_t, cos_t, sin_a, cos_a),
                        k1p,
                        F_f * v_lat_f + F_r * v_lat_r,
                        (v_lat_f, v_lat_r),
                        tau_f,
                        tau_alpha,
                        h / parts,
                        kb,
                    )
                    part_work += w_part
                    err = max(err, e_part)
                if err <= W_TOLERANCE or parts >= MAX_SPLIT:
                    break
                for j in range(11):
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
        np.empty((n + 1, N_EXTRA)),
    )


#: Columns of ``out_extra``: the friction plant's lateral velocity ``v`` and yaw rate ``ω`` and their
#: rates (zero for the rigid plant), then the work done up to each sample [J] by friction, by the
#: steering-rate limit (minus the kinetic energy it removed) and by the held torques
#: (``Σ τ_f Δφ_f + τ_α Δα`` over the control periods), docs/physics.md §4, §11.
EXTRA_FIELDS = ("v", "omega", "v_dot", "omega_dot", "friction_work", "rate_limit_work", "torque_work")
N_EXTRA = 7
#: Above this ``h λ`` (plant step times the fastest slip mode's rate, ``FC.stiffness``) the friction
#: plant steps with the ROS34PW2 W-method instead of RK4 (docs/physics.md §11).
STIFF_ABOVE = 1.0
#: A W-method step whose embedded estimate of the kinetic energy's local error exceeds this
#: fraction of the energy is split in two, four, ... parts (docs/physics.md §11).
W_TOLERANCE = 1e-8
#: The most parts a W-method step is split into.
MAX_SPLIT = 16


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
    out_extra : ndarray, shape (n + 1, N_EXTRA)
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
    kb = np.zeros((4, 12))  # the W-method's stages
    saved = np.zeros(N_STATE_FRICTION)
    friction_work = 0.0
    rate_work = 0.0
    torque_work = 0.0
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
        out_extra[k, 4] = friction_work
        out_extra[k, 5] = rate_work
        out_extra[k, 6] = torque_work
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
            rates, v_lat_f, v_lat_r, F_f, F_r = friction_rates(
                c_fric, p_sin_t, p_cos_t, p_sin_a, p_cos_a, s[4], s[5], s[9], s[10], tau_f, tau_alpha
            )
            out_slip[k, 0] = v_lat_f
            out_slip[k, 1] = v_lat_r
            u_dot, alpha_ddot = rates[4], rates[5]
            out_extra[k, 0] = s[9]
            out_extra[k, 1] = s[10]
            out_extra[k, 2] = rates[9]
            out_extra[k, 3] = rates[10]
            if k < n:
                trig = (p_sin_t, p_cos_t, p_sin_a, p_cos_a)
                work, removed = _friction_steps(
                    c_fric,
                    s,
                    trig,
                    rates,
                    F_f * v_lat_f + F_r * v_lat_r,
                    (v_lat_f, v_lat_r),
                    tau_f,
                    tau_alpha,
                    h,
                    n_sub,
                    rate_max,
                    kb,
                    stiff,
                    saved,
                )
                friction_work += work
                rate_work -= removed
        else:
            for i in range(4):
                out_extra[k, i] = 0.0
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
