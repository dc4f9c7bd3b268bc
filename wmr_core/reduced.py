"""Reduced (minimal) dynamics and the kinematic map, as tight scalar formulas (docs/physics.md §1, §4, §9).

The state is reduced to ``q`` plus the minimal velocities ``nu = (u, alpha_dot)``:
``u`` is the frame centre's speed along the body axis, ``alpha_dot`` the steering rate.

Every function here is compiled with numba (``cache=True, nogil=True``) because the simulation
kernel calls them at every RK4 stage. They are branch-free and use only numpy ufuncs, so the
original Python function (``_jit.uncompiled(f)``) also runs on whole numpy arrays: the result post-processing
calls it that way, which keeps one implementation of each formula.

``c`` is the constants vector from :meth:`VehicleParams.reduced_constants`, indexed by :data:`RC`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._jit import compiled

__all__ = [
    "RC",
    "coordinate_rates",
    "reduced_terms",
    "reduced_accelerations",
    "reduced_torques",
    "rates_from_trig",
    "terms_from_trig",
    "accelerations_from_trig",
    "torques_from_trig",
]


class _ReducedConstantIndex(NamedTuple):
    m_e: int  # m + (I_r + I_l)/r_w²
    if_rf2: int  # I_f/r_f²
    je_la2: int  # J_e/l_a²
    asym_la: int  # 2 d [(m_r - m_l) + (I_r - I_l)/r_w²]/l_a, zero for equal rear wheels (§9)
    J_f1: int
    jf1_la: int  # J_f1/l_a
    r_f: int
    inv_r_f: int
    inv_r_w: int
    l_a: int
    inv_l_a: int
    l_r: int
    d: int


#: Index of each entry in the constants vector ``c``. Quotients of constants are stored
#: precomputed because divisions, not trigonometry, dominated the cost of an RK4 stage.
RC = _ReducedConstantIndex(*range(13))

# numba reads module-level ints as compile-time constants.
(_M_E, _IF_RF2, _JE_LA2, _ASYM_LA, _J_F1, _JF1_LA, _R_F, _INV_R_F, _INV_R_W, _L_A, _INV_L_A, _L_R, _D) = RC


@compiled
def rates_from_trig(c, cos_t, sin_t, T, inv_cos_a, u, alpha_dot):
    """``q_dot = S(q) nu`` (docs/physics.md §1) from ``cos θ, sin θ, T = tan α, 1/cos α``.

    ``theta_dot = u T/l_a``, ``c_dot = u e_t + l_r theta_dot e_n``,
    ``phi_f_dot = u/(r_f cos alpha)``, ``phi_{r,l}_dot = (u ± d theta_dot)/r_w``.
    """
    theta_dot = u * T * c[_INV_L_A]
    lateral = c[_L_R] * theta_dot
    x_dot = u * cos_t - lateral * sin_t
    y_dot = u * sin_t + lateral * cos_t
    phi_f_dot = u * c[_INV_R_F] * inv_cos_a
    phi_r_dot = (u + c[_D] * theta_dot) * c[_INV_R_W]
    phi_l_dot = (u - c[_D] * theta_dot) * c[_INV_R_W]
    return x_dot, y_dot, theta_dot, alpha_dot, phi_f_dot, phi_r_dot, phi_l_dot


@compiled
def terms_from_trig(c, T, inv_cos_a, u, alpha_dot):
    """``M_r``, ``h`` and ``B_11`` (docs/physics.md §4, §9) from ``T = tan α`` and ``1/cos α``.

    ``M_uu = m_e + I_f/(r_f² cos²α) + J_e T²/l_a² + 2 d T asym/l_a``, ``M_ua = J_f1 T/l_a``,
    ``M_aa = J_f1``, ``h_1 = ½ M_uu'(α) u α̇``, ``h_2 = J_f1 u α̇/(l_a cos²α)``, ``B = diag(1/(r_f cosα), 1)``.
    """
    s2 = 1.0 + T * T  # 1/cos²α
    M_uu = c[_M_E] + c[_IF_RF2] * s2 + c[_JE_LA2] * T * T + c[_ASYM_LA] * T
    M_ua = c[_JF1_LA] * T
    M_aa = c[_J_F1] + 0.0 * T
    # ½ dM_uu/dα = s2 (I_f T/r_f² + J_e T/l_a² + d asym/l_a)
    h_1 = u * alpha_dot * s2 * ((c[_IF_RF2] + c[_JE_LA2]) * T + 0.5 * c[_ASYM_LA])
    h_2 = c[_JF1_LA] * u * alpha_dot * s2
    B_11 = c[_INV_R_F] * inv_cos_a
    return M_uu, M_ua, M_aa, h_1, h_2, B_11


@compiled
def accelerations_from_trig(c, T, inv_cos_a, u, alpha_dot, tau_f, tau_alpha):
    """Forward dynamics ``nu_dot = M_r⁻¹ (B tau - h)`` (docs/physics.md §4) from ``tan α`` and ``1/cos α``."""
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = terms_from_trig(c, T, inv_cos_a, u, alpha_dot)
    f_1 = B_11 * tau_f - h_1
    f_2 = tau_alpha - h_2
    inv_det = 1.0 / (M_uu * M_aa - M_ua * M_ua)  # det M_r > 0 for |α| < π/2 (§4)
    return (M_aa * f_1 - M_ua * f_2) * inv_det, (M_uu * f_2 - M_ua * f_1) * inv_det


@compiled
def torques_from_trig(c, T, inv_cos_a, u, alpha_dot, u_dot, alpha_ddot):
    """Inverse dynamics ``tau = B⁻¹ (M_r nu_dot + h)`` (docs/physics.md §4, §6.2 line 11) from ``tan α``, ``1/cos α``."""
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = terms_from_trig(c, T, inv_cos_a, u, alpha_dot)
    tau_f = (M_uu * u_dot + M_ua * alpha_ddot + h_1) / B_11
    tau_alpha = M_ua * u_dot + M_aa * alpha_ddot + h_2
    return tau_f, tau_alpha


# ---- the same formulas, taking the angles ------------------------------------------------
@compiled
def coordinate_rates(c, theta, alpha, u, alpha_dot):
    """``q_dot = S(q) nu`` (docs/physics.md §1): the rates of ``(x, y, theta, alpha, phi_f, phi_r, phi_l)``."""
    inv_cos_a = 1.0 / np.cos(alpha)
    return rates_from_trig(c, np.cos(theta), np.sin(theta), np.sin(alpha) * inv_cos_a, inv_cos_a, u, alpha_dot)


@compiled
def reduced_terms(c, alpha, u, alpha_dot):
    """``(M_uu, M_ua, M_aa, h_1, h_2, B_11)`` of docs/physics.md §4 (general rear wheels, §9)."""
    inv_cos_a = 1.0 / np.cos(alpha)
    return terms_from_trig(c, np.sin(alpha) * inv_cos_a, inv_cos_a, u, alpha_dot)


@compiled
def reduced_accelerations(c, alpha, u, alpha_dot, tau_f, tau_alpha):
    """Forward dynamics ``nu_dot = M_r⁻¹ (B tau - h)`` (docs/physics.md §4): returns ``(u_dot, alpha_ddot)``."""
    inv_cos_a = 1.0 / np.cos(alpha)
    return accelerations_from_trig(c, np.sin(alpha) * inv_cos_a, inv_cos_a, u, alpha_dot, tau_f, tau_alpha)


@compiled
def reduced_torques(c, alpha, u, alpha_dot, u_dot, alpha_ddot):
    """Inverse dynamics ``tau = B⁻¹ (M_r nu_dot + h)`` (docs/physics.md §4, §6.2 line 11): ``(tau_f, tau_alpha)``."""
    inv_cos_a = 1.0 / np.cos(alpha)
    return torques_from_trig(c, np.sin(alpha) * inv_cos_a, inv_cos_a, u, alpha_dot, u_dot, alpha_ddot)
