"""Dynamics of the tricycle: the paper's model (12) and the exact multibody model (docs/physics.md §2, §3, §4).

Two models behind one interface, selected by name:

``"paper"``
    Deng & Brady's (12): ``M_p q_ddot + A^T lambda = E tau`` with ``C = 0`` and ``M_thth = J'`` (docs/physics.md §2).
    Needs equal rear wheels (``m_r == m_l``, ``I_r == I_l``); anything else raises
    :class:`~wmr_core.params.PaperModelError` (docs/physics.md §3, §9).
``"exact"``
    The Lagrange-d'Alembert model of the full kinetic energy ``T_ex`` (docs/physics.md §3):
    ``M_ex q_ddot + C_ex + A^T lambda = E tau``; valid for unequal rear wheels too.

Both have the same reduced dynamics for equal rear wheels (docs/physics.md §3, §4), so the public
:func:`inverse_dynamics` / :func:`forward_dynamics` use the reduced model of :mod:`wmr_core.reduced`
(which also covers unequal rear wheels, docs/physics.md §9) for the torques and accelerations, and closed forms
for the multipliers. The full 12x12 KKT solve (:func:`kkt_solve`) is the reference they are tested
against.

Arrays: ``q``, ``q_dot``, ``q_ddot`` have shape ``(..., 7)``, ``tau = (tau_f, tau_alpha)`` shape ``(..., 2)``,
and the multipliers ``lambda_1..lambda_5`` (of constraints (2), (3), (4), (5), (1)) shape ``(..., 5)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._jit import uncompiled
from .kinematics import as_last_axis, constraint_bias, constraint_matrix, q_ddot_from_nu, q_dot_from_nu
from .params import VehicleParams
from .reduced import reduced_accelerations, reduced_torques

__all__ = [
    "MODELS",
    "DynamicsResult",
    "check_model",
    "mass_matrix",
    "velocity_terms",
    "input_matrix",
    "kkt_solve",
    "multipliers",
    "torques_eq16",
    "torques_eq20",
    "kinetic_energy_exact",
    "kinetic_energy_paper",
    "kinetic_energy_of_paper_mass",
    "inverse_dynamics",
    "forward_dynamics",
]

Array = NDArray[np.float64]

#: The model names accepted by every function with a ``model`` argument.
MODELS = ("paper", "exact")


# ---- helpers --------------------------------------------------------------------------------


def check_model(vehicle: VehicleParams, model: str) -> str:
    """Validate a model name for ``vehicle`` and return it.

    Raises
    ------
    ValueError
        ``model`` is not one of :data:`MODELS`.
    PaperModelError
        ``model == "paper"`` for a vehicle with unequal rear wheels (docs/physics.md §3, §9).
    """
    if not isinstance(model, str) or model not in MODELS:
        raise ValueError(
            f"unknown model {model!r}: expected one of {MODELS} ('paper' = eq. (12), 'exact' = docs/physics.md §3)"
        )
    if model == "paper":
        vehicle.require_paper_model()
    return model


def _single(value: ArrayLike, n: int, name: str) -> Array:
    """One state vector of length ``n``, finite; a clear ``ValueError`` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a vector of length {n}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _w_components(vehicle: VehicleParams) -> tuple[float, float]:
    """Body-frame components of the coupling ``w(theta) = k e_n + (m_r - m_l) d e_t`` (docs/physics.md §3): ``(w·e_t, w·e_n)``."""
    return (vehicle.m_r - vehicle.m_l) * vehicle.d, vehicle.k


def _body(vec_x: Array, vec_y: Array, theta: Array) -> tuple[Array, Array]:
    """Components ``(v·e_t, v·e_n)`` of a planar vector, ``e_t = (cos θ, sin θ)``, ``e_n = (−sin θ, cos θ)``."""
    ct, st = np.cos(theta), np.sin(theta)
    return vec_x * ct + vec_y * st, -vec_x * st + vec_y * ct


# ---- matrices of (12) and of the exact model ------------------------------------------------


def mass_matrix(vehicle: VehicleParams, q: ArrayLike, model: str) -> Array:
    """Mass matrix ``M_p`` (docs/physics.md §2) or ``M_ex`` (docs/physics.md §3).

    ``M_p = blockdiag(m, m, [[J', J_f1], [J_f1, J_f1]], I_f, I_r, I_l)``. ``M_ex`` equals ``M_p`` except
    ``M_thth = J`` and the coupling ``M_xth = w_x(θ)``, ``M_yth = w_y(θ)`` with
    ``w = k e_n + (m_r − m_l) d e_t``.

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)
    model : {"paper", "exact"}

    Returns
    -------
    ndarray, shape (..., 7, 7)
    """
    check_model(vehicle, model)
    q = as_last_axis(q, 7, "q")
    v = vehicle
    M = np.zeros(q.shape[:-1] + (7, 7))
    M[..., 0, 0] = M[..., 1, 1] = v.m
    M[..., 2, 3] = M[..., 3, 2] = M[..., 3, 3] = v.J_f1
    M[..., 4, 4], M[..., 5, 5], M[..., 6, 6] = v.I_f, v.I_r, v.I_l
    if model == "paper":
        M[..., 2, 2] = v.J_prime
    else:
        M[..., 2, 2] = v.J
        w_t, w_n = _w_components(v)
        theta = q[..., 2]
        ct, st = np.cos(theta), np.sin(theta)
        M[..., 0, 2] = M[..., 2, 0] = w_t * ct - w_n * st
        M[..., 1, 2] = M[..., 2, 1] = w_t * st + w_n * ct
    return M


def velocity_terms(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, model: str) -> Array:
    """Velocity-dependent generalised forces ``C``: 0 for the paper (docs/physics.md §2), ``C_ex`` for the exact model (§3).

    ``C_ex = θ̇² (dw/dθ, 0, 0, 0, 0, 0)`` i.e. ``C_xy = −k θ̇² e_t + (m_r − m_l) d θ̇² e_n``, ``C_θ = 0``.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)
    model : {"paper", "exact"}

    Returns
    -------
    ndarray, shape (..., 7)
    """
    check_model(vehicle, model)
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    shape = np.broadcast_shapes(q.shape, q_dot.shape)
    C = np.zeros(shape)
    if model == "exact":
        w_t, w_n = _w_components(vehicle)
        theta, thd2 = q[..., 2], q_dot[..., 2] ** 2
        ct, st = np.cos(theta), np.sin(theta)
        # dw/dθ = −k e_t + (m_r − m_l) d e_n
        C[..., 0] = thd2 * (-w_n * ct - w_t * st)
        C[..., 1] = thd2 * (-w_n * st + w_t * ct)
    return C


def input_matrix() -> Array:
    """Input matrix ``E`` (7, 2) with ``Q = E tau``: ``Q_alpha = tau_alpha``, ``Q_phi_f = tau_f`` (docs/physics.md §0)."""
    E = np.zeros((7, 2))
    E[4, 0] = 1.0  # tau_f drives the front wheel spin
    E[3, 1] = 1.0  # tau_alpha acts on the relative steering angle, not on theta
    return E


def kkt_solve(
    vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, tau: ArrayLike, model: str
) -> tuple[Array, Array]:
    """Solve (12) with the acceleration constraints as one linear system (docs/physics.md §2).

    ``[[M, A^T], [A, 0]] [q_ddot; lambda] = [E tau − C; −A_dot q_dot]`` with :func:`numpy.linalg.solve`
    (batched over leading axes).

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)
        ``q_dot`` should be admissible (``A q_dot = 0``).
    tau : array_like, shape (..., 2)
        ``(tau_f, tau_alpha)``.
    model : {"paper", "exact"}

    Returns
    -------
    q_ddot : ndarray, shape (..., 7)
    lambdas : ndarray, shape (..., 5)
        Multipliers of constraints (2), (3), (4), (5), (1).
    """
    check_model(vehicle, model)
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    tau = as_last_axis(tau, 2, "tau")
    shape = np.broadcast_shapes(q.shape[:-1], q_dot.shape[:-1], tau.shape[:-1])
    A = constraint_matrix(vehicle, q)
    K = np.zeros(shape + (12, 12))
    K[..., :7, :7] = mass_matrix(vehicle, q, model)
    K[..., :7, 7:] = np.swapaxes(A, -1, -2)
    K[..., 7:, :7] = A
    rhs = np.zeros(shape + (12,))
    rhs[..., :7] = tau @ input_matrix().T - velocity_terms(vehicle, q, q_dot, model)
    rhs[..., 7:] = -constraint_bias(vehicle, q, q_dot)
    sol = np.asarray(np.linalg.solve(K, rhs[..., None])[..., 0], dtype=np.float64)
    return sol[..., :7], sol[..., 7:]


# ---- closed forms ---------------------------------------------------------------------------


def _multipliers_paper(vehicle: VehicleParams, q: Array, q_dot: Array, q_ddot: Array) -> Array:
    """(13) corrected (erratum 2), (15), and the spec's lambda_2, lambda_5 (docs/physics.md §2 table)."""
    v = vehicle
    theta, alpha = q[..., 2], q[..., 3]
    thd = q_dot[..., 2]
    xdd, ydd, thdd, add = q_ddot[..., 0], q_ddot[..., 1], q_ddot[..., 2], q_ddot[..., 3]
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    cta, sta = np.cos(theta + alpha), np.sin(theta + alpha)
    cdd_t, cdd_n = _body(xdd, ydd, theta)
    m, l_a, l_r, l_f, J_f1 = v.m, v.l_a, v.l_r, v.l_f, v.J_f1
    rear = v.I / v.r_w**2
    # (13), corrected: I (not l_r) multiplies; the bracket is r_w phi_ddot from (9), (10)
    lam3 = rear * (cdd_t + l_r * thd**2 + v.d * thdd)
    lam4 = rear * (cdd_t + l_r * thd**2 - v.d * thdd)
    # (15)
    lam1 = (
        -(xdd / l_a) * (l_r * m * cta + v.c2 * ct * ca)
        - (ydd / l_a) * (l_r * m * sta + v.c2 * st * ca)
        - (v.c1 / l_a) * thdd * sa
        - (v.c3 / l_a) * thd**2 * ca
        - (J_f1 / l_a) * add * sa
    )
    # docs/physics.md §2, "lambda_2, lambda_5 (not in paper)"
    moment = v.c1 * thdd + J_f1 * add
    lam2 = (ca / l_a) * (l_r * m * cdd_n + moment) - sa * (m * cdd_t + 2.0 * rear * (cdd_t + l_r * thd**2))
    lam5 = (-l_f * m * cdd_n + moment) / l_a
    return np.stack(np.broadcast_arrays(lam1, lam2, lam3, lam4, lam5), axis=-1)


def _exact_shift(vehicle: VehicleParams, q: Array, q_dot: Array, q_ddot: Array) -> Array:
    """``lambda_ex − lambda_p`` for ``m_r == m_l`` (docs/physics.md §3, "Relation"):

    ``Δλ2 = k θ̇ u/(l_a cos α)``, ``Δλ5 = −k θ̈ + k θ̇ u/l_a``, the others 0, with ``u = ċ·e_t``.
    """
    theta, alpha = q[..., 2], q[..., 3]
    thd, thdd = q_dot[..., 2], q_ddot[..., 2]
    u, _ = _body(q_dot[..., 0], q_dot[..., 1], theta)
    k, l_a = vehicle.k, vehicle.l_a
    zero = 0.0 * u
    d_lam2 = k * thd * u / (l_a * np.cos(alpha))
    d_lam5 = -k * thdd + k * thd * u / l_a
    return np.stack(np.broadcast_arrays(zero, d_lam2, zero, zero, d_lam5), axis=-1)


def _multipliers_exact_general(vehicle: VehicleParams, q: Array, q_dot: Array, q_ddot: Array) -> Array:
    """Exact multipliers for any rear wheels, by eliminating lambda from the τ-free rows of the exact model.

    The rows x, y, θ, φ_r, φ_l of ``M_ex q̈ + C_ex + A^T λ = E τ`` (docs/physics.md §3) contain no torque. With the
    inertial force ``F = −(M_ex q̈ + C_ex)`` in body components (``δ = (m_r − m_l) d``):
    ``F_t = −(m c̈_t + δ θ̈ − k θ̇²)``, ``F_n = −(m c̈_n + k θ̈ + δ θ̇²)``, ``F_θ = −(δ c̈_t + k c̈_n + J θ̈ + J_f1 α̈)``,
    and those rows read (the exact analogue of (13), (14) and the third row of (12)):

    * ``λ3 = I_r φ̈_r/r_w``, ``λ4 = I_l φ̈_l/r_w``
    * ``e_t``: ``λ1 cos α + λ2 sin α + λ3 + λ4 = F_t``
    * ``e_n``: ``λ1 sin α − λ2 cos α + λ5 = F_n``
    * ``θ``: ``l_f (λ1 sin α − λ2 cos α) + d(λ3 − λ4) − l_r λ5 = F_θ``

    The 3x3 block has determinant ``l_a``, so the solution is explicit.
    """
    v = vehicle
    theta, alpha = q[..., 2], q[..., 3]
    thd = q_dot[..., 2]
    thdd, add = q_ddot[..., 2], q_ddot[..., 3]
    cdd_t, cdd_n = _body(q_ddot[..., 0], q_ddot[..., 1], theta)
    delta, k = _w_components(v)
    F_t = -(v.m * cdd_t + delta * thdd - k * thd**2)
    F_n = -(v.m * cdd_n + k * thdd + delta * thd**2)
    F_th = -(delta * cdd_t + k * cdd_n + v.J * thdd + v.J_f1 * add)
    lam3 = v.I_r * q_ddot[..., 5] / v.r_w
    lam4 = v.I_l * q_ddot[..., 6] / v.r_w
    G = F_th - v.d * (lam3 - lam4)
    lam5 = (v.l_f * F_n - G) / v.l_a
    P = (v.l_r * F_n + G) / v.l_a  # λ1 sin α − λ2 cos α
    H = F_t - lam3 - lam4  # λ1 cos α + λ2 sin α
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.stack(np.broadcast_arrays(H * ca + P * sa, H * sa - P * ca, lam3, lam4, lam5), axis=-1)


def multipliers(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike, model: str) -> Array:
    """Lagrange multipliers ``lambda_1..lambda_5`` (of constraints (2), (3), (4), (5), (1)) in closed form.

    ``"paper"``: (13) corrected (erratum 2), (15), and the spec's λ2, λ5 (docs/physics.md §2).
    ``"exact"``, equal rear wheels: the paper's values plus the §3 shifts
    ``λ2 + k θ̇ u/(l_a cos α)`` and ``λ5 − k θ̈ + k θ̇ u/l_a`` (docs/physics.md §3, §9).
    ``"exact"``, unequal rear wheels: explicit elimination from the torque-free rows of the exact model
    (see :func:`_multipliers_exact_general`; it agrees with the shifted form when the wheels are equal).

    The inputs must be a constrained motion: ``q_dot`` admissible and ``q_ddot`` satisfying (6)-(10),
    e.g. from :func:`~wmr_core.kinematics.q_ddot_from_nu`. Vectorised, pure numpy.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot, q_ddot : array_like, shape (..., 7)
    model : {"paper", "exact"}

    Returns
    -------
    ndarray, shape (..., 5)
    """
    check_model(vehicle, model)
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    q_ddot = as_last_axis(q_ddot, 7, "q_ddot")
    if model == "exact" and not vehicle.rear_wheels_equal:
        return _multipliers_exact_general(vehicle, q, q_dot, q_ddot)
    lam = _multipliers_paper(vehicle, q, q_dot, q_ddot)
    if model == "exact":
        lam = lam + _exact_shift(vehicle, q, q_dot, q_ddot)
    return lam


def torques_eq16(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike) -> Array:
    """The paper's torques (16): ``τ_f = I_f φ̈_f − λ1 r_f`` with φ̈_f from (7), ``τ_α = J_f1(θ̈ + α̈)``.

    (7): ``r_f φ̈_f = ẍ cos(θ+α) + ÿ sin(θ+α) − l_f θ̇² cos α + l_f θ̈ sin α``; λ1 from (15).
    Paper model only (equal rear wheels); for those the torques are exact (docs/physics.md §3).

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot, q_ddot : array_like, shape (..., 7)
        A constrained motion.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(tau_f, tau_alpha)``.
    """
    v = vehicle
    v.require_paper_model()
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    q_ddot = as_last_axis(q_ddot, 7, "q_ddot")
    theta, alpha, thd = q[..., 2], q[..., 3], q_dot[..., 2]
    xdd, ydd, thdd, add = q_ddot[..., 0], q_ddot[..., 1], q_ddot[..., 2], q_ddot[..., 3]
    phi_f_ddot = (
        xdd * np.cos(theta + alpha)
        + ydd * np.sin(theta + alpha)
        - v.l_f * thd**2 * np.cos(alpha)
        + v.l_f * thdd * np.sin(alpha)
    ) / v.r_f
    lam1 = _multipliers_paper(v, q, q_dot, q_ddot)[..., 0]
    return np.stack(np.broadcast_arrays(v.I_f * phi_f_ddot - lam1 * v.r_f, v.J_f1 * (thdd + add)), axis=-1)


def torques_eq20(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike) -> Array:
    """The paper's torques (20) as printed (correct, docs/physics.md §2): (16) with θ̈ eliminated by (6).

    ``τ_f = ẍ[c4 cos(θ+α) + (r_f/l_a) c2 cos θ cos α − (c5/l_r) sin θ sin α]
    + ÿ[c4 sin(θ+α) + (r_f/l_a) c2 sin θ cos α + (c5/l_r) cos θ sin α] + θ̇² c6 cos α
    − (c5/l_r) θ̇ (ẋ cos θ + ẏ sin θ) sin α + J_f1 α̈ (r_f/l_a) sin α``, ``τ_α = J_f1(θ̈ + α̈)``.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot, q_ddot : array_like, shape (..., 7)
        A constrained motion.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(tau_f, tau_alpha)``.
    """
    v = vehicle
    v.require_paper_model()
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    q_ddot = as_last_axis(q_ddot, 7, "q_ddot")
    theta, alpha = q[..., 2], q[..., 3]
    xd, yd, thd = q_dot[..., 0], q_dot[..., 1], q_dot[..., 2]
    xdd, ydd, thdd, add = q_ddot[..., 0], q_ddot[..., 1], q_ddot[..., 2], q_ddot[..., 3]
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    c4, c5l, c2f = v.c4, v.c5 / v.l_r, v.r_f / v.l_a * v.c2
    tau_f = (
        xdd * (c4 * np.cos(theta + alpha) + c2f * ct * ca - c5l * st * sa)
        + ydd * (c4 * np.sin(theta + alpha) + c2f * st * ca + c5l * ct * sa)
        + thd**2 * v.c6 * ca
        - c5l * thd * (xd * ct + yd * st) * sa
        + v.J_f1 * add * (v.r_f / v.l_a) * sa
    )
    return np.stack(np.broadcast_arrays(tau_f, v.J_f1 * (thdd + add)), axis=-1)


# ---- energy ---------------------------------------------------------------------------------


def _kinetic_energy(vehicle: VehicleParams, q_dot: Array, c_dot_w: Array | float, yaw_inertia: float) -> Array:
    """``½ m|ċ|² + θ̇ ċ·w + ½ J_yaw θ̇² + J_f1 θ̇ α̇ + ½ J_f1 α̇² + ½ Σ I φ̇²`` (common form of §2 and §3)."""
    v = vehicle
    xd, yd, thd, ad, pf, pr, pl = np.moveaxis(q_dot, -1, 0)
    return (
        0.5 * v.m * (xd**2 + yd**2)
        + thd * c_dot_w
        + 0.5 * yaw_inertia * thd**2
        + v.J_f1 * thd * ad
        + 0.5 * v.J_f1 * ad**2
        + 0.5 * (v.I_f * pf**2 + v.I_r * pr**2 + v.I_l * pl**2)
    )


def kinetic_energy_exact(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike) -> Array:
    """Full kinetic energy ``T_ex = ½ q̇ᵀ M_ex q̇`` of docs/physics.md §3 (no constraint substituted), vectorised.

    ``T_ex = ½ m|ċ|² + θ̇ ċ·w(θ) + ½ J θ̇² + J_f1 θ̇ α̇ + ½ J_f1 α̇² + ½(I_f φ̇_f² + I_r φ̇_r² + I_l φ̇_l²)``,
    ``w = k e_n + (m_r − m_l) d e_t``. Valid for unequal rear wheels.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (...)
    """
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    w_t, w_n = _w_components(vehicle)
    cd_t, cd_n = _body(q_dot[..., 0], q_dot[..., 1], q[..., 2])
    return _kinetic_energy(vehicle, q_dot, w_t * cd_t + w_n * cd_n, vehicle.J)


def kinetic_energy_paper(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike) -> Array:
    """The paper's kinetic energy ``T_p = ½ q̇ᵀ M_p q̇`` (docs/physics.md §2, §3): no coupling, yaw inertia ``J'``.

    Equals :func:`kinetic_energy_exact` on admissible velocities (docs/physics.md §3: ``T_ex − T_p = k θ̇ g1``).
    Paper model only (equal rear wheels).

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (...)
    """
    vehicle.require_paper_model()
    as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    return _kinetic_energy(vehicle, q_dot, 0.0, vehicle.J_prime)


def kinetic_energy_of_paper_mass(vehicle: VehicleParams, q_dot: ArrayLike) -> Array:
    """``½ q̇ᵀ M_p q̇`` with the paper's mass matrix (12) for any ``q_dot`` (docs/physics.md §2): the
    friction plant's own kinetic energy (§11), whose velocities need not satisfy the lateral constraints."""
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    return _kinetic_energy(vehicle, q_dot, 0.0, vehicle.J_prime)


# ---- public single-state API ----------------------------------------------------------------


@dataclass(frozen=True)
class DynamicsResult:
    """Solution of the dynamics at one state.

    Attributes
    ----------
    tau : ndarray, shape (2,)
        ``(tau_f, tau_alpha)`` [N m].
    nu_dot : ndarray, shape (2,)
        ``(u_dot, alpha_ddot)``.
    multipliers : ndarray, shape (5,)
        ``lambda_1..lambda_5`` of constraints (2), (3), (4), (5), (1) [N].
    q_ddot : ndarray, shape (7,)
        ``S nu_dot + S_dot nu`` (docs/physics.md §4).
    """

    tau: Array
    nu_dot: Array
    multipliers: Array
    q_ddot: Array


def _result(vehicle: VehicleParams, q: Array, nu: Array, nu_dot: Array, tau: Array, model: str) -> DynamicsResult:
    q_dot = q_dot_from_nu(vehicle, q, nu)
    q_ddot = q_ddot_from_nu(vehicle, q, nu, nu_dot)
    lam = multipliers(vehicle, q, q_dot, q_ddot, model)
    return DynamicsResult(tau=tau, nu_dot=nu_dot, multipliers=lam, q_ddot=q_ddot)


def inverse_dynamics(
    vehicle: VehicleParams, q: ArrayLike, nu: ArrayLike, nu_dot: ArrayLike, model: str = "paper"
) -> DynamicsResult:
    """Torques and multipliers that produce ``nu_dot`` at ``(q, nu)``.

    ``tau = B⁻¹(M_r nu_dot + h)`` from the reduced model (docs/physics.md §4; unequal rear wheels per §9), the
    multipliers from :func:`multipliers`.

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, length 7
    nu, nu_dot : array_like, length 2
        ``(u, alpha_dot)``, ``(u_dot, alpha_ddot)``.
    model : {"paper", "exact"}

    Returns
    -------
    DynamicsResult

    Raises
    ------
    ValueError
        Wrong shape, non-finite input, unknown model.
    PaperModelError
        ``model="paper"`` with unequal rear wheels.
    """
    check_model(vehicle, model)
    q, nu, nu_dot = _single(q, 7, "q"), _single(nu, 2, "nu"), _single(nu_dot, 2, "nu_dot")
    tau = np.array(uncompiled(reduced_torques)(vehicle.reduced_constants(), q[3], nu[0], nu[1], nu_dot[0], nu_dot[1]))
    return _result(vehicle, q, nu, nu_dot, tau, model)


def forward_dynamics(
    vehicle: VehicleParams, q: ArrayLike, nu: ArrayLike, tau: ArrayLike, model: str = "paper"
) -> DynamicsResult:
    """Accelerations and multipliers under the torques ``tau`` at ``(q, nu)``.

    ``nu_dot = M_r⁻¹(B tau − h)`` from the reduced model (docs/physics.md §4; unequal rear wheels per §9), the
    multipliers from :func:`multipliers`.

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, length 7
    nu, tau : array_like, length 2
        ``(u, alpha_dot)``, ``(tau_f, tau_alpha)``.
    model : {"paper", "exact"}

    Returns
    -------
    DynamicsResult

    Raises
    ------
    ValueError
        Wrong shape, non-finite input, unknown model.
    PaperModelError
        ``model="paper"`` with unequal rear wheels.
    """
    check_model(vehicle, model)
    q, nu, tau = _single(q, 7, "q"), _single(nu, 2, "nu"), _single(tau, 2, "tau")
    nu_dot = np.array(
        uncompiled(reduced_accelerations)(vehicle.reduced_constants(), q[3], nu[0], nu[1], tau[0], tau[1])
    )
    return _result(vehicle, q, nu, nu_dot, tau, model)
