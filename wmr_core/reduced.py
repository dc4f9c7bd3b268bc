"""Reduced (minimal) dynamics and the kinematic map, as tight scalar formulas (spec §1, §4, §9).

The state is reduced to ``q`` plus the minimal velocities ``nu = (u, alpha_dot)``:
``u`` is the frame centre's speed along the body axis, ``alpha_dot`` the steering rate.

Every function here is compiled with numba (``cache=True, nogil=True``) because the simulation
kernel calls them at every RK4 stage. They are branch-free and use only numpy ufuncs, so the
original Python function (``f.py_func``) also runs on whole numpy arrays: the result post-processing
calls it that way, which keeps one implementation of each formula.

``c`` is the constants vector from :meth:`VehicleParams.reduced_constants`, indexed by :data:`RC`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["RC", "coordinate_rates", "reduced_terms", "reduced_accelerations", "reduced_torques"]


class _ReducedConstantIndex(NamedTuple):
    m_e: int
    J_e: int
    I_f: int
    J_f1: int
    r_f: int
    r_w: int
    l_a: int
    l_r: int
    d: int
    asym: int


#: Index of each constant in the vector ``c`` (``asym`` is ``(m_r-m_l) + (I_r-I_l)/r_w²``, §9).
RC = _ReducedConstantIndex(*range(10))

# numba reads module-level ints as compile-time constants.
_M_E, _J_E, _I_F, _J_F1, _R_F, _R_W, _L_A, _L_R, _D, _ASYM = RC

_jit = njit(cache=True, nogil=True, fastmath=False)


@_jit
def coordinate_rates(c, theta, alpha, u, alpha_dot):
    """``q_dot = S(q) nu`` (spec §1): the rates of ``(x, y, theta, alpha, phi_f, phi_r, phi_l)``.

    ``theta_dot = u tan(alpha)/l_a``, ``c_dot = u e_t + l_r theta_dot e_n``,
    ``phi_f_dot = u/(r_f cos alpha)``, ``phi_{r,l}_dot = (u ± d theta_dot)/r_w``.
    """
    theta_dot = u * np.tan(alpha) / c[_L_A]
    lateral = c[_L_R] * theta_dot
    x_dot = u * np.cos(theta) - lateral * np.sin(theta)
    y_dot = u * np.sin(theta) + lateral * np.cos(theta)
    phi_f_dot = u / (c[_R_F] * np.cos(alpha))
    phi_r_dot = (u + c[_D] * theta_dot) / c[_R_W]
    phi_l_dot = (u - c[_D] * theta_dot) / c[_R_W]
    return x_dot, y_dot, theta_dot, alpha_dot, phi_f_dot, phi_r_dot, phi_l_dot


@_jit
def reduced_terms(c, alpha, u, alpha_dot):
    """``M_r(alpha)``, ``h(alpha, u, alpha_dot)`` and ``B_11`` of spec §4 (general rear wheels, §9).

    Returns ``(M_uu, M_ua, M_aa, h_1, h_2, B_11)`` with
    ``M_uu = m_e + I_f/(r_f² cos²α) + J_e T²/l_a² + 2 d T asym/l_a``, ``M_ua = J_f1 T/l_a``,
    ``M_aa = J_f1``, ``h_1 = ½ M_uu'(α) u α̇``, ``h_2 = J_f1 u α̇/(l_a cos²α)``, ``B = diag(1/(r_f cosα), 1)``.
    """
    cos_a = np.cos(alpha)
    T = np.tan(alpha)
    s2 = 1.0 + T * T  # 1/cos²α
    l_a = c[_L_A]
    if_rf2 = c[_I_F] / (c[_R_F] * c[_R_F])
    asym_term = 2.0 * c[_D] * c[_ASYM] / l_a
    M_uu = c[_M_E] + if_rf2 * s2 + c[_J_E] * T * T / (l_a * l_a) + asym_term * T
    M_ua = c[_J_F1] * T / l_a
    M_aa = c[_J_F1] + 0.0 * T
    # ½ dM_uu/dα = s2 (I_f T/r_f² + J_e T/l_a² + d asym/l_a)
    h_1 = u * alpha_dot * s2 * (if_rf2 * T + c[_J_E] * T / (l_a * l_a) + 0.5 * asym_term)
    h_2 = c[_J_F1] * u * alpha_dot * s2 / l_a
    B_11 = 1.0 / (c[_R_F] * cos_a)
    return M_uu, M_ua, M_aa, h_1, h_2, B_11


@_jit
def reduced_accelerations(c, alpha, u, alpha_dot, tau_f, tau_alpha):
    """Forward dynamics ``nu_dot = M_r⁻¹ (B tau - h)`` (spec §4): returns ``(u_dot, alpha_ddot)``."""
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = reduced_terms(c, alpha, u, alpha_dot)
    f_1 = B_11 * tau_f - h_1
    f_2 = tau_alpha - h_2
    det = M_uu * M_aa - M_ua * M_ua
    return (M_aa * f_1 - M_ua * f_2) / det, (M_uu * f_2 - M_ua * f_1) / det


@_jit
def reduced_torques(c, alpha, u, alpha_dot, u_dot, alpha_ddot):
    """Inverse dynamics ``tau = B⁻¹ (M_r nu_dot + h)`` (spec §4, §6.2 line 11): ``(tau_f, tau_alpha)``."""
    M_uu, M_ua, M_aa, h_1, h_2, B_11 = reduced_terms(c, alpha, u, alpha_dot)
    tau_f = (M_uu * u_dot + M_ua * alpha_ddot + h_1) / B_11
    tau_alpha = M_ua * u_dot + M_aa * alpha_ddot + h_2
    return tau_f, tau_alpha
