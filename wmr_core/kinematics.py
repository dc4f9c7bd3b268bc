"""Rolling constraints and the kinematic map of the tricycle (docs/physics.md §1, §2).

Coordinates ``q = (x, y, theta, alpha, phi_f, phi_r, phi_l)``, minimal velocities ``nu = (u, alpha_dot)``.
Every function is vectorised over leading axes: ``q`` has shape ``(..., 7)``, ``nu`` shape ``(..., 2)``,
and the leading axes broadcast against each other.

The kinematic map ``q_dot = S(q) nu`` has a single implementation, :func:`wmr_core.reduced.coordinate_rates`
(its uncompiled source runs on arrays); ``S`` and ``S nu_dot`` are read off it, because the map is linear
in ``nu``. Only the derivative ``S_dot nu`` is written out here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._jit import uncompiled
from .params import VehicleParams
from .reduced import coordinate_rates

__all__ = [
    "constraint_residuals",
    "constraint_matrix",
    "constraint_bias",
    "S_matrix",
    "S_dot_nu",
    "q_dot_from_nu",
    "q_ddot_from_nu",
]

Array = NDArray[np.float64]

#: Row order of ``A(q)``: the multiplier order of (12), i.e. constraints (2), (3), (4), (5), (1).
#: ``A q_dot`` reindexed by this gives the residuals in the order (1)..(5).
_RESIDUAL_ORDER = (4, 0, 1, 2, 3)


def as_last_axis(value: ArrayLike, n: int, name: str) -> Array:
    """``value`` as a float array whose last axis has length ``n``; a clear ``ValueError`` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got shape {arr.shape}")
    return arr


def _rates(vehicle: VehicleParams, q: Array, u: ArrayLike, alpha_dot: ArrayLike) -> Array:
    """``S(q) (u, alpha_dot)`` stacked on a last axis of 7 (docs/physics.md §1, minimal velocities)."""
    rates = uncompiled(coordinate_rates)(vehicle.reduced_constants(), q[..., 2], q[..., 3], u, alpha_dot)
    return np.stack(np.broadcast_arrays(*rates), axis=-1)


def constraint_residuals(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike) -> Array:
    """Residuals of the rolling constraints (1), (2), (3), (4), (5), in that order (docs/physics.md §1).

    Each residual is the corresponding row of ``A(q) q_dot`` (docs/physics.md §2), e.g.
    (1) ``-x_dot sin(theta) + y_dot cos(theta) - l_r theta_dot`` (the ``g1`` of §3) and
    (2) ``x_dot cos(theta+alpha) + y_dot sin(theta+alpha) + l_f theta_dot sin(alpha) - r_f phi_f_dot``.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (..., 5)
        Zero (to rounding) for any admissible velocity, e.g. ``q_dot = S(q) nu``.
    """
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    a_qdot = np.einsum("...ij,...j->...i", constraint_matrix(vehicle, q), q_dot)
    return a_qdot[..., list(_RESIDUAL_ORDER)]


def constraint_matrix(vehicle: VehicleParams, q: ArrayLike) -> Array:
    """The constraint matrix ``A(q)`` of docs/physics.md §2, rows in the multiplier order (2), (3), (4), (5), (1).

    ``A(q) q_dot = 0`` restates (1)-(5); ``A^T lambda`` is the constraint force in (12).

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (..., 5, 7)
    """
    q = as_last_axis(q, 7, "q")
    v = vehicle
    theta, alpha = q[..., 2], q[..., 3]
    ct, st = np.cos(theta), np.sin(theta)
    cta, sta = np.cos(theta + alpha), np.sin(theta + alpha)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.zeros(q.shape[:-1] + (5, 7))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 4] = cta, sta, v.l_f * sa, -v.r_f  # (2)
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2] = sta, -cta, -v.l_f * ca  # (3)
    A[..., 2, 0], A[..., 2, 1], A[..., 2, 2], A[..., 2, 5] = ct, st, v.d, -v.r_w  # (4)
    A[..., 3, 0], A[..., 3, 1], A[..., 3, 2], A[..., 3, 6] = ct, st, -v.d, -v.r_w  # (5)
    A[..., 4, 0], A[..., 4, 1], A[..., 4, 2] = -st, ct, -v.l_r  # (1)
    return A


def constraint_bias(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike) -> Array:
    """``A_dot(q, q_dot) q_dot``, so that the acceleration constraints read ``A q_ddot = -bias`` (docs/physics.md §2).

    Exact time derivative of the rows of :func:`constraint_matrix` (no constraint substituted):

    * (2): ``(θ̇ + α̇)(−ẋ sin(θ+α) + ẏ cos(θ+α)) + l_f θ̇ α̇ cos α``
    * (3): ``(θ̇ + α̇)(ẋ cos(θ+α) + ẏ sin(θ+α)) + l_f θ̇ α̇ sin α``
    * (4), (5): ``θ̇ (−ẋ sin θ + ẏ cos θ)``
    * (1): ``−θ̇ (ẋ cos θ + ẏ sin θ)``

    On admissible velocities ``A q_ddot + bias = 0`` is exactly (7), (8), (9), (10), (6) of docs/physics.md §1: there
    (6)-(10) are these identities simplified with (1), (2), (3).

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (..., 5)
    """
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    theta, alpha = q[..., 2], q[..., 3]
    xd, yd, thd, ad = q_dot[..., 0], q_dot[..., 1], q_dot[..., 2], q_dot[..., 3]
    ct, st = np.cos(theta), np.sin(theta)
    cta, sta = np.cos(theta + alpha), np.sin(theta + alpha)
    ca, sa = np.cos(alpha), np.sin(alpha)
    wd = thd + ad  # yaw rate of the front wheel plane
    lat = -xd * st + yd * ct  # c_dot . e_n
    lon = xd * ct + yd * st  # c_dot . e_t
    l_f = vehicle.l_f
    return np.stack(
        np.broadcast_arrays(
            wd * (-xd * sta + yd * cta) + l_f * thd * ad * ca,  # (2)
            wd * (xd * cta + yd * sta) + l_f * thd * ad * sa,  # (3)
            thd * lat,  # (4)
            thd * lat,  # (5)
            -thd * lon,  # (1)
        ),
        axis=-1,
    )


def S_matrix(vehicle: VehicleParams, q: ArrayLike) -> Array:
    """The kinematic map ``S(q)`` with ``q_dot = S(q) nu`` (docs/physics.md §1, "Minimal velocities").

    Column 1 (``u``): ``[cos θ − (l_r T/l_a) sin θ, sin θ + (l_r T/l_a) cos θ, T/l_a, 0, 1/(r_f cos α),
    (1 + dT/l_a)/r_w, (1 − dT/l_a)/r_w]`` with ``T = tan α``; column 2 (``alpha_dot``): ``e_4``.

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)

    Returns
    -------
    ndarray, shape (..., 7, 2)
    """
    q = as_last_axis(q, 7, "q")
    # the map is linear in nu: its columns are the rates for nu = (1, 0) and (0, 1)
    return np.stack([_rates(vehicle, q, 1.0, 0.0), _rates(vehicle, q, 0.0, 1.0)], axis=-1)


def q_dot_from_nu(vehicle: VehicleParams, q: ArrayLike, nu: ArrayLike) -> Array:
    """Generalised velocities ``q_dot = S(q) nu`` (docs/physics.md §1).

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)
    nu : array_like, shape (..., 2)
        ``(u, alpha_dot)``.

    Returns
    -------
    ndarray, shape (..., 7)
    """
    q = as_last_axis(q, 7, "q")
    nu = as_last_axis(nu, 2, "nu")
    return _rates(vehicle, q, nu[..., 0], nu[..., 1])


def S_dot_nu(vehicle: VehicleParams, q: ArrayLike, nu: ArrayLike) -> Array:
    """``S_dot(q, q_dot) nu`` along ``q_dot = S nu`` (time derivative of the §1 map at fixed ``nu``).

    ``S`` depends on ``theta`` and ``alpha`` only, and only through its first column ``s1``, so
    ``S_dot nu = u (theta_dot ∂s1/∂θ + alpha_dot ∂s1/∂α)``. With ``T = tan α``, ``s2 = 1 + T²``,
    ``theta_dot = u T/l_a``:

    * ``(x, y)``: ``u [theta_dot e_n − (l_r T/l_a) theta_dot e_t + (l_r s2 alpha_dot/l_a) e_n]``
    * ``theta``: ``u s2 alpha_dot/l_a``;  ``alpha``: 0
    * ``phi_f``: ``u alpha_dot sin α/(r_f cos² α)``;  ``phi_{r,l}``: ``± d u s2 alpha_dot/(l_a r_w)``

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)
    nu : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 7)
    """
    q = as_last_axis(q, 7, "q")
    nu = as_last_axis(nu, 2, "nu")
    v = vehicle
    theta, alpha = q[..., 2], q[..., 3]
    u, ad = nu[..., 0], nu[..., 1]
    T = np.tan(alpha)
    s2 = 1.0 + T * T
    thd = u * T / v.l_a
    ct, st = np.cos(theta), np.sin(theta)
    along = -u * thd * v.l_r * T / v.l_a  # component along e_t
    across = u * (thd + v.l_r * s2 * ad / v.l_a)  # component along e_n
    wheel = v.d * u * s2 * ad / (v.l_a * v.r_w)
    return np.stack(
        np.broadcast_arrays(
            along * ct - across * st,
            along * st + across * ct,
            u * s2 * ad / v.l_a,
            0.0 * u,
            u * ad * T / (v.r_f * np.cos(alpha)),  # d/dα 1/cos α = tan α/cos α
            wheel,
            -wheel,
        ),
        axis=-1,
    )


def q_ddot_from_nu(vehicle: VehicleParams, q: ArrayLike, nu: ArrayLike, nu_dot: ArrayLike) -> Array:
    """Generalised accelerations ``q_ddot = S(q) nu_dot + S_dot nu`` (docs/physics.md §4, "Reconstruct").

    Satisfies the acceleration constraints (6)-(10), i.e. ``A q_ddot + A_dot q_dot = 0``.

    Parameters
    ----------
    vehicle : VehicleParams
    q : array_like, shape (..., 7)
    nu, nu_dot : array_like, shape (..., 2)
        ``(u, alpha_dot)`` and ``(u_dot, alpha_ddot)``.

    Returns
    -------
    ndarray, shape (..., 7)
    """
    q = as_last_axis(q, 7, "q")
    nu_dot = as_last_axis(nu_dot, 2, "nu_dot")
    # S nu_dot is the kinematic map evaluated at nu_dot (it is linear in nu)
    return _rates(vehicle, q, nu_dot[..., 0], nu_dot[..., 1]) + S_dot_nu(vehicle, q, nu)
