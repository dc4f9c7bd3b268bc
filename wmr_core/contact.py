"""Wheel loads, friction demand and tipping of a run (docs/physics.md §10). The motion is not changed.

The planar model has no height, so it never asks whether the ground can hold the wheels. This module
asks, for every run, after the fact:

* :func:`wheel_loads`: the normal loads of the three wheels, statically determinate from the vertical
  force balance and the roll and pitch moment balances with the inertial force ``m a_G`` of the
  robot's mass centre ``G`` at the height ``h`` (docs/physics.md §10);
* :func:`friction_demand`: per wheel ``|tangential force| / (μ N)`` from the exact model's multipliers
  (docs/physics.md §2 "Signs of the multipliers", §3), whatever model the plant or the controller uses;
  a demand above 1 means the wheel would slide, a negative load that it lifts (the tricycle tips);
* :func:`contact_report`: the per-wheel figures of one :class:`~wmr_core.results.SimulationResult`,
  computed cheaply on a subsample plus an exact search where it matters, as a :class:`ContactReport`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._jit import compiled, uncompiled
from .kinematics import as_last_axis
from .params import VehicleParams

if TYPE_CHECKING:
    from .results import SimulationResult

__all__ = [
    "WHEELS",
    "mass_centre_offset",
    "mass_centre_acceleration",
    "loads_from_acceleration",
    "static_loads",
    "wheel_loads",
    "tangential_forces",
    "friction_demand",
    "CC",
    "contact_constants",
    "contact_from_reduced",
    "exact_multipliers_from_reduced",
    "multipliers_from_state",
    "ContactSamples",
    "contact_samples",
    "WheelContact",
    "ContactReport",
    "UNLOADED_FRACTION",
    "contact_report",
]

Array = NDArray[np.float64]

#: The wheels, in the order of every ``(3, ...)`` array of this module.
WHEELS = ("front", "right rear", "left rear")
#: Buckets of the subsample :func:`contact_report` evaluates first (a 20 s run at 1 kHz: 100 samples each).
BUCKETS = 200
#: Runs this short are evaluated at every sample.
EXACT_BELOW = 2000
#: Between two subsampled demands within this distance of 1 (or on both sides of it) every sample is evaluated.
DEMAND_MARGIN = 0.1
#: The same for loads, relative to the wheel's static load: within 10 % of lifting, every sample is evaluated.
LOAD_MARGIN = 0.1
#: Subsampled peaks per wheel around which every sample is evaluated (the exact peak search).
PEAK_CANDIDATES = 3
#: A wheel carrying less than this share of its static load is unloading: it is about to lift, and its
#: ``|F|/(μN)`` grows without bound as ``N -> 0`` whatever the friction (a tipping, not a friction, story).
#: The loaded demand (:attr:`WheelContact.peak_loaded_demand`) leaves such samples out. At most
#: :data:`LOAD_MARGIN`, so every sample near this threshold is evaluated exactly.
UNLOADED_FRACTION = 0.1
#: Stand-in for a lifted wheel's infinite demand where a finite number is needed (comparisons, interpolation).
DEMAND_CAP = 1e12


# ---- loads ------------------------------------------------------------------------------------
def mass_centre_offset(vehicle: VehicleParams) -> tuple[float, float]:
    """Body components ``(a, b)`` of the robot's mass centre G relative to c: ``G = c + a e_t + b e_n``.

    ``a = k/m`` (docs/physics.md §0) and ``b = (m_l − m_r) d/m`` (0 for equal rear wheels).
    """
    return vehicle.k / vehicle.m, (vehicle.m_l - vehicle.m_r) * vehicle.d / vehicle.m


def mass_centre_acceleration(
    vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike
) -> tuple[Array, Array]:
    """Body components ``(a_t, a_n)`` of the acceleration of G (rigidly attached to the frame).

    ``a_G = c̈ + a(θ̈ e_n − θ̇² e_t) + b(−θ̈ e_t − θ̇² e_n)`` with ``(a, b)`` of :func:`mass_centre_offset`.

    Parameters
    ----------
    vehicle : VehicleParams
    q, q_dot, q_ddot : array_like, shape (..., 7)
        A constrained motion (e.g. from :func:`~wmr_core.kinematics.q_ddot_from_nu`).

    Returns
    -------
    a_t, a_n : ndarray, shape (...)
        Along e_t and e_n [m/s²].
    """
    q = as_last_axis(q, 7, "q")
    q_dot = as_last_axis(q_dot, 7, "q_dot")
    q_ddot = as_last_axis(q_ddot, 7, "q_ddot")
    theta, thd, thdd = q[..., 2], q_dot[..., 2], q_ddot[..., 2]
    ct, st = np.cos(theta), np.sin(theta)
    cdd_t = q_ddot[..., 0] * ct + q_ddot[..., 1] * st
    cdd_n = -q_ddot[..., 0] * st + q_ddot[..., 1] * ct
    a, b = mass_centre_offset(vehicle)
    return cdd_t - a * thd**2 - b * thdd, cdd_n + a * thdd - b * thd**2


def loads_from_acceleration(vehicle: VehicleParams, a_t: ArrayLike, a_n: ArrayLike) -> Array:
    """Normal loads ``(N_front, N_right, N_left)`` [N] when G accelerates by ``(a_t, a_n)`` (docs/physics.md §10).

    With the contact points relative to the ground point below G (front ``(l_f − a, −b)``, right
    rear ``(−l_r − a, −d − b)``, left rear ``(−l_r − a, d − b)``), the balances
    ``ΣN = m g``, ``Σ x_i N_i = −h m a_t`` (pitch) and ``Σ y_i N_i = −h m a_n`` (roll) give

    ``N_f = m[(l_r + a) g − h a_t]/l_a``, ``N_r + N_l = m g − N_f``, ``N_l − N_r = m(b g − h a_n)/d``.

    Returns
    -------
    ndarray, shape (3, ...)
        Unpacks as ``N_front, N_right, N_left``; a negative load means that wheel lifts.
    """
    v = vehicle
    a_t, a_n = np.broadcast_arrays(np.asarray(a_t, dtype=np.float64), np.asarray(a_n, dtype=np.float64))
    a, b = mass_centre_offset(v)
    weight = v.m * v.g
    front = v.m * ((v.l_r + a) * v.g - v.h * a_t) / v.l_a
    rear = weight - front
    left_minus_right = v.m * (b * v.g - v.h * a_n) / v.d
    return np.stack((front, 0.5 * (rear - left_minus_right), 0.5 * (rear + left_minus_right)))


def static_loads(vehicle: VehicleParams) -> Array:
    """Normal loads at rest (or at constant velocity along a line), shape (3,) [N]."""
    return loads_from_acceleration(vehicle, 0.0, 0.0)


def wheel_loads(vehicle: VehicleParams, q: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike) -> Array:
    """Normal loads ``(N_front, N_right, N_left)`` [N], shape (3, ...), of a constrained motion.

    :func:`loads_from_acceleration` at the acceleration of G (:func:`mass_centre_acceleration`).
    Their sum is ``m g`` at every state.
    """
    return loads_from_acceleration(vehicle, *mass_centre_acceleration(vehicle, q, q_dot, q_ddot))


# ---- friction demand --------------------------------------------------------------------------
@compiled
def _rear_share(right, left):
    """The right rear wheel's share of the rear lateral force, from the loads on the ground (>= 0).

    With both rear wheels in the air no split exists; half each keeps the numbers finite (the run tips
    anyway). The tiny terms change nothing else (1e-300 against loads of a newton or more).
    """
    return (right + 0.5e-300) / (right + left + 1e-300)


def tangential_forces(multipliers_exact: ArrayLike, loads: ArrayLike) -> Array:
    """Ground forces in each wheel's plane [N], shape (3, 2, ...): ``[wheel, (along, across)]``.

    Signs of docs/physics.md §2: front traction ``−λ1`` along e_w and lateral ``λ2`` along e_wn;
    rear rolling ``−λ3``, ``−λ4`` along e_t; the total rear lateral force ``−λ5`` along e_n is split
    between the rear wheels in proportion to their normal loads (a lifted wheel carries none): the
    split of the smallest worst-wheel demand (on the default circle 0.29 at both rear wheels, where
    50/50 would ask 0.51 of the inner one; docs/physics.md §10 "Contact forces").

    Parameters
    ----------
    multipliers_exact : array_like, shape (..., 5)
        The exact model's ``λ1..λ5`` (``dynamics.multipliers(..., "exact")``).
    loads : array_like, shape (3, ...)
        From :func:`wheel_loads`.
    """
    lam = as_last_axis(multipliers_exact, 5, "multipliers_exact")
    loads = np.asarray(loads, dtype=np.float64)
    right, left = np.maximum(loads[1], 0.0), np.maximum(loads[2], 0.0)
    share = uncompiled(_rear_share)(right, left)
    lateral = -lam[..., 4]
    return np.stack(
        (
            np.stack((-lam[..., 0], lam[..., 1])),
            np.stack((-lam[..., 2], share * lateral)),
            np.stack((-lam[..., 3], (1.0 - share) * lateral)),
        )
    )


def friction_demand(vehicle: VehicleParams, multipliers_exact: ArrayLike, loads: ArrayLike) -> Array:
    """Friction demand ``|F| / (μ N)`` of each wheel, shape (3, ...); above 1 the wheel would slide.

    ``|F|`` combines both in-plane components (the friction circle of docs/physics.md §10): traction
    and lateral force at the front, rolling force and the load-proportional share of the lateral force
    at the rear. A wheel with ``N <= 0`` is off the ground: its demand is ``inf``.
    """
    loads = np.asarray(loads, dtype=np.float64)
    forces = tangential_forces(multipliers_exact, loads)
    magnitude = np.hypot(forces[:, 0], forces[:, 1])
    mu = np.asarray(vehicle.wheel_mu, dtype=np.float64).reshape((3,) + (1,) * (loads.ndim - 1))
    capacity = mu * loads
    return np.divide(magnitude, capacity, out=np.full_like(magnitude, np.inf), where=capacity > 0.0)


# ---- the compiled path of a run (docs/physics.md §10) ---------------------------------------
class _ContactConstantIndex(NamedTuple):
    m: int
    mg: int  # m g
    front_static: int  # m (l_r + a) g / l_a
    lateral_static: int  # m b g / d
    h_la: int  # h / l_a
    h_d: int  # h / d
    k: int
    delta: int  # (m_r − m_l) d
    J: int
    J_f1: int
    l_f: int
    l_r: int
    inv_l_a: int
    d: int
    ir_rw2: int  # I_r / r_w²
    il_rw2: int  # I_l / r_w²
    mu_f: int
    mu_r: int


#: Index of each entry of :func:`contact_constants`.
CC = _ContactConstantIndex(*range(18))
(
    _M,
    _MG,
    _FRONT_STATIC,
    _LATERAL_STATIC,
    _H_LA,
    _H_D,
    _K,
    _DELTA,
    _J,
    _JF1,
    _LF,
    _LR,
    _INV_LA,
    _D,
    _IR_RW2,
    _IL_RW2,
    _MU_F,
    _MU_R,
) = CC


def contact_constants(vehicle: VehicleParams) -> Array:
    """The constants :func:`contact_from_reduced` reads, in the order of :data:`CC`."""
    v = vehicle
    a, b = mass_centre_offset(v)
    mu_f, mu_r, _ = v.wheel_mu
    values = {
        "m": v.m,
        "mg": v.m * v.g,
        "front_static": v.m * (v.l_r + a) * v.g / v.l_a,
        "lateral_static": v.m * b * v.g / v.d,
        "h_la": v.h / v.l_a,
        "h_d": v.h / v.d,
        "k": v.k,
        "delta": (v.m_r - v.m_l) * v.d,
        "J": v.J,
        "J_f1": v.J_f1,
        "l_f": v.l_f,
        "l_r": v.l_r,
        "inv_l_a": 1.0 / v.l_a,
        "d": v.d,
        "ir_rw2": v.I_r / v.r_w**2,
        "il_rw2": v.I_l / v.r_w**2,
        "mu_f": mu_f,
        "mu_r": mu_r,
    }
    return np.array([values[name] for name in CC._fields], dtype=np.float64)


@compiled
def _exact_forces(c, alpha, u, alpha_dot, u_dot, alpha_ddot):
    """The exact model's forces in body components from the reduced state (docs/physics.md §3, §10):
    ``(F_t, F_n, H, P, λ3, λ4, λ5, θ̇, θ̈)``, where ``F`` is the inertial force ``−(M_ex q̈ + C_ex)``,
    ``H = λ1 cos α + λ2 sin α`` and ``P = λ1 sin α − λ2 cos α`` (the front wheel's force in the
    body frame). Shared by :func:`contact_from_reduced` and :func:`exact_multipliers_from_reduced`."""
    T = np.sin(alpha) / np.cos(alpha)
    theta_dot = u * T * c[_INV_LA]
    theta_ddot = (u_dot * T + u * alpha_dot * (1.0 + T * T)) * c[_INV_LA]
    cdd_t = u_dot - c[_LR] * theta_dot * theta_dot
    cdd_n = u * theta_dot + c[_LR] * theta_ddot
    # F = −(M_ex q̈ + C_ex) in body components (= −m a_G for t and n)
    F_t = -(c[_M] * cdd_t + c[_DELTA] * theta_ddot - c[_K] * theta_dot * theta_dot)
    F_n = -(c[_M] * cdd_n + c[_K] * theta_ddot + c[_DELTA] * theta_dot * theta_dot)
    F_th = -(c[_DELTA] * cdd_t + c[_K] * cdd_n + c[_J] * theta_ddot + c[_JF1] * alpha_ddot)
    lam3 = c[_IR_RW2] * (u_dot + c[_D] * theta_ddot)
    lam4 = c[_IL_RW2] * (u_dot - c[_D] * theta_ddot)
    G = F_th - c[_D] * (lam3 - lam4)
    lam5 = (c[_LF] * F_n - G) * c[_INV_LA]
    P = (c[_LR] * F_n + G) * c[_INV_LA]
    H = F_t - lam3 - lam4
    return F_t, F_n, H, P, lam3, lam4, lam5, theta_dot, theta_ddot


@compiled
def exact_multipliers_from_reduced(c, alpha, u, alpha_dot, u_dot, alpha_ddot):
    """The exact model's ``λ1..λ5`` (docs/physics.md §3) from the reduced state, and ``θ̇``, ``θ̈``:
    what ``_multipliers_exact_general`` of :mod:`wmr_core.dynamics` gives, with θ eliminated."""
    _, _, H, P, lam3, lam4, lam5, theta_dot, theta_ddot = _exact_forces(c, alpha, u, alpha_dot, u_dot, alpha_ddot)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return H * ca + P * sa, H * sa - P * ca, lam3, lam4, lam5, theta_dot, theta_ddot


@compiled
def contact_from_reduced(c, alpha, u, alpha_dot, u_dot, alpha_ddot):
    """Loads and in-plane force magnitudes of the three wheels from the reduced state (docs/physics.md §10).

    The exact model's multipliers in body components (``_multipliers_exact_general`` of
    :mod:`wmr_core.dynamics` with θ eliminated, §1, §3, §6.1): ``θ̇ = uT/l_a``,
    ``θ̈ = (u̇T + u α̇ (1+T²))/l_a``, ``c̈_t = u̇ − l_r θ̇²``, ``c̈_n = u θ̇ + l_r θ̈``,
    ``r_w φ̈_{r,l} = u̇ ± d θ̈``. The front magnitude ``|(λ1, λ2)|`` equals ``|(H, P)|`` (a rotation by α).
    Branch-free: the uncompiled source runs on arrays.

    Returns
    -------
    N_f, N_r, N_l, F_f, F_r, F_l
        Normal loads [N] and ``|tangential force|`` [N] of the front, right rear and left rear wheels.
    """
    F_t, F_n, H, P, lam3, lam4, lam5, _, _ = _exact_forces(c, alpha, u, alpha_dot, u_dot, alpha_ddot)
    # loads: −h m a_t = h F_t, −h m a_n = h F_n
    N_f = c[_FRONT_STATIC] + c[_H_LA] * F_t
    rear = c[_MG] - N_f
    left_minus_right = c[_LATERAL_STATIC] + c[_H_D] * F_n
    N_r = 0.5 * (rear - left_minus_right)
    N_l = 0.5 * (rear + left_minus_right)
    share = _rear_share(np.maximum(N_r, 0.0), np.maximum(N_l, 0.0))
    lat_r, lat_l = share * lam5, (1.0 - share) * lam5
    F_f = np.sqrt(H * H + P * P)
    return N_f, N_r, N_l, F_f, np.sqrt(lam3 * lam3 + lat_r * lat_r), np.sqrt(lam4 * lam4 + lat_l * lat_l)


@compiled
def _evaluate(c, state, nu_dot, idx):
    """Loads (3, k) and demands (3, k) at the samples ``idx`` (demand ``inf`` off the ground)."""
    k = idx.size
    loads = np.empty((3, k))
    demand = np.empty((3, k))
    for j in range(k):
        i = idx[j]
        N_f, N_r, N_l, F_f, F_r, F_l = contact_from_reduced(
            c, state[i, 3], state[i, 4], state[i, 5], nu_dot[i, 0], nu_dot[i, 1]
        )
        loads[0, j], loads[1, j], loads[2, j] = N_f, N_r, N_l
        demand[0, j] = F_f / (c[_MU_F] * N_f) if N_f > 0.0 else np.inf
        demand[1, j] = F_r / (c[_MU_R] * N_r) if N_r > 0.0 else np.inf
        demand[2, j] = F_l / (c[_MU_R] * N_l) if N_l > 0.0 else np.inf
    return loads, demand


@compiled
def _multipliers_at(c, state, nu_dot, paper):
    """``λ1..λ5`` (N, 5) at every sample: the exact model's, or the paper model's (``paper``) by
    the docs/physics.md §3 shifts ``λ2_p = λ2_ex − k θ̇ u/(l_a cos α)``, ``λ5_p = λ5_ex + k θ̈ − k θ̇ u/l_a``."""
    n = state.shape[0]
    out = np.empty((n, 5))
    for i in range(n):
        alpha, u = state[i, 3], state[i, 4]
        lam1, lam2, lam3, lam4, lam5, theta_dot, theta_ddot = exact_multipliers_from_reduced(
            c, alpha, u, state[i, 5], nu_dot[i, 0], nu_dot[i, 1]
        )
        if paper:
            lam2 -= c[_K] * theta_dot * u * c[_INV_LA] / np.cos(alpha)
            lam5 += c[_K] * theta_ddot - c[_K] * theta_dot * u * c[_INV_LA]
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = lam1, lam2, lam3, lam4, lam5
    return out


def multipliers_from_state(vehicle: VehicleParams, state: ArrayLike, nu_dot: ArrayLike, model: str) -> Array:
    """``λ1..λ5`` [N] (N, 5) of a run's samples (its ``state`` rows ``(x, y, θ, α, u, α̇, ...)`` and
    ``ν̇ = (u̇, α̈)``) in ``model`` (``"paper"`` or ``"exact"``): the closed forms of
    :func:`wmr_core.dynamics.multipliers` (docs/physics.md §2, §3), compiled and without building
    ``q̇`` and ``q̈``. The charts' multipliers come from here."""
    from .dynamics import check_model

    check_model(vehicle, model)
    return _multipliers_at(contact_constants(vehicle), _float_rows(state), _float_rows(nu_dot), model == "paper")


@compiled
def _extremes(y, start, stop):
    """Positions of the smallest and the largest of ``y[start:stop]``."""
    lo = hi = start
    y_lo = y_hi = y[start]
    for i in range(start + 1, stop):
        if y[i] < y_lo:
            y_lo, lo = y[i], i
        elif y[i] > y_hi:
            y_hi, hi = y[i], i
    return lo, hi


@compiled
def _candidates(nu_dot, state, buckets):
    """Bucket starts, each bucket's extremes of ``u̇`` and ``α̈``, and the last sample (sorted).

    The forces are linear in ``u̇`` and ``α̈``, which jump with the held torques; the velocities they
    also depend on are continuous, so the bucket starts follow them.
    """
    n = state.shape[0]
    size = (n + buckets - 1) // buckets
    mark = np.zeros(n, dtype=np.bool_)
    mark[n - 1] = True
    for start in range(0, n, size):
        stop = min(start + size, n)
        mark[start] = True
        for s in range(2):
            lo, hi = _extremes(nu_dot[:, s], start, stop)
            mark[lo] = True
            mark[hi] = True
    return np.flatnonzero(mark)


@compiled
def _top(values, p, largest):
    """Positions of the ``p`` largest (or smallest) non-NaN values, by repeated scans (p is tiny)."""
    taken = np.zeros(values.size, dtype=np.bool_)
    out = []
    for _ in range(min(p, values.size)):
        best, best_j = np.nan, -1
        for j in range(values.size):
            x = values[j]
            if taken[j] or np.isnan(x):
                continue
            if best_j < 0 or (x > best if largest else x < best):
                best, best_j = x, j
        if best_j < 0:
            break
        taken[best_j] = True
        out.append(best_j)
    return out


@compiled
def _refine(n, idx, loads, demand, static, demand_margin, load_margin, peaks, unloaded):
    """Every sample to evaluate: ``idx`` plus the stretches between neighbours near a limit, and the peaks."""
    k = idx.size
    flag = np.zeros(max(k - 1, 1), dtype=np.bool_)
    for j in range(k - 1):
        for w in range(3):
            d0, d1 = min(demand[w, j], DEMAND_CAP), min(demand[w, j + 1], DEMAND_CAP)  # inf: far above
            l0, l1 = loads[w, j] / static[w], loads[w, j + 1] / static[w]
            near_d = max(d0, d1) > 1.0 - demand_margin and min(d0, d1) < 1.0 + demand_margin
            near_l = min(l0, l1) < load_margin and max(l0, l1) > -load_margin
            if near_d or near_l or np.isnan(d0 + d1 + l0 + l1):
                flag[j] = True
                break
    # the exact peak search: the stretches beside each wheel's largest demands and smallest loads
    for w in range(3):
        on_ground = np.where(loads[w] > 0.0, np.minimum(demand[w], DEMAND_CAP), np.nan)
        loaded = np.where(loads[w] >= unloaded * static[w], np.minimum(demand[w], DEMAND_CAP), np.nan)
        for j in _top(on_ground, peaks, True) + _top(loaded, peaks, True) + _top(loads[w], peaks, False):
            flag[min(j, k - 2)] = True
            flag[max(j - 1, 0)] = True
    mark = np.zeros(n, dtype=np.bool_)
    for j in range(k):
        mark[idx[j]] = True
    for j in range(k - 1):
        if flag[j]:
            mark[idx[j] : idx[j + 1] + 1] = True
    return np.flatnonzero(mark)


@compiled
def _figures(t, idx, load, demand, floor):
    """One wheel's figures over evaluated samples, each holding until the next evaluated one.

    Returns ``(peak, peak_time, time_above, first_above, min_load, lifts_at, time_lifted, peak_loaded)``
    (nan for none); ``peak_loaded`` is the peak over the samples with a load of at least ``floor`` > 0.
    """
    peak, peak_time, time_above, first_above = -np.inf, np.nan, 0.0, np.nan
    peak_loaded = -np.inf
    min_load, lifts_at, time_lifted = np.inf, np.nan, 0.0
    k = idx.size
    for j in range(k):
        ti = t[idx[j]]
        span = t[idx[j + 1]] - ti if j + 1 < k else 0.0
        N, D = load[j], demand[j]
        if min_load > N:
            min_load = N
        if N < 0.0:
            time_lifted += span
            if np.isnan(lifts_at):
                lifts_at = ti
        elif N > 0.0 and D > 1.0:
            time_above += span
            if np.isnan(first_above):
                first_above = ti
        if N > 0.0 and np.isfinite(D) and peak < D:
            peak, peak_time = D, ti
        if floor <= N and np.isfinite(D) and peak_loaded < D:
            peak_loaded = D
    if peak == -np.inf:
        peak = np.nan
    if peak_loaded == -np.inf:
        peak_loaded = np.nan
    if min_load == np.inf:
        min_load = np.nan
    return peak, peak_time, time_above, first_above, min_load, lifts_at, time_lifted, peak_loaded


# ---- one run ----------------------------------------------------------------------------------
class ContactSamples(NamedTuple):
    """Loads and demand of a run at some of its samples (for plots and for the report)."""

    indices: NDArray[np.intp]
    t: Array
    loads: Array  # (3, k) [N]
    demand: Array  # (3, k)


def contact_samples(
    result: SimulationResult, indices: ArrayLike | None = None, vehicle: VehicleParams | None = None
) -> ContactSamples:
    """Loads and friction demand of ``result`` at ``indices`` (every sample when None).

    The loads and forces are those of the plant's vehicle (payload included) with the exact model's
    multipliers (:func:`contact_from_reduced`, compiled). The plots can call this on their decimated
    indices to draw each wheel's demand against the limit 1.
    """
    v = result.scenario.plant_vehicle() if vehicle is None else vehicle
    idx = np.arange(result.t.size) if indices is None else np.ascontiguousarray(indices, dtype=np.int64)
    loads, demand = _evaluate(contact_constants(v), _float_rows(result.state), _float_rows(result.nu_dot), idx)
    return ContactSamples(idx, np.asarray(result.t)[idx], loads, demand)


def _float_rows(a: ArrayLike) -> Array:
    return np.ascontiguousarray(a, dtype=np.float64)


@dataclass(frozen=True)
class WheelContact:
    """What one wheel went through in a run.

    Attributes
    ----------
    wheel : str
        One of :data:`WHEELS`.
    mu : float
        Its friction coefficient.
    peak_demand : float
        Largest ``|F|/(μN)`` while on the ground (nan if it never was).
    peak_time : float or None
        When that peak occurred [s].
    time_above : float
        Sum of the sample intervals (sample-and-hold) on the ground with demand above 1 [s].
    first_above : float or None
        First time the demand exceeded 1 on the ground [s].
    min_load : float
        Smallest normal load [N].
    lifts_at : float or None
        First time the load was negative (the wheel lifts) [s].
    time_lifted : float
        Sum of the sample intervals with a negative load [s].
    static_load : float
        Its normal load at rest [N] (nan when unknown).
    peak_loaded_demand : float
        Largest ``|F|/(μN)`` while the wheel carries at least :data:`UNLOADED_FRACTION` of its static
        load (nan if it never did): the friction demand that stays meaningful as the wheel unloads,
        where :attr:`peak_demand` grows without bound just before a lift.
    peak_used, time_slid, first_slid : float or None
        A friction run only (docs/physics.md §11): the largest share of its grip the wheel used in
        the plant (``|F|/(μN)`` with the plant's own forces and loads, at most 1 at every wheel), the time
        it slid and when it first slid. None for a rolling run. The demand above is then what the
        rolling (rigid) closed forms need for the recorded motion: it can exceed 1 where the plant slid.
    """

    wheel: str
    mu: float
    peak_demand: float
    peak_time: float | None
    time_above: float
    first_above: float | None
    min_load: float
    lifts_at: float | None
    time_lifted: float = 0.0
    static_load: float = math.nan
    peak_loaded_demand: float = math.nan
    peak_used: float | None = None
    time_slid: float | None = None
    first_slid: float | None = None

    @property
    def mu_needed(self) -> float:
        """The friction coefficient the wheel needed at its peak, ``max |F|/N``."""
        return self.peak_demand * self.mu

    @property
    def min_load_fraction(self) -> float:
        """The smallest normal load as a share of the static load (1 at rest, 0 or less: lifts)."""
        return self.min_load / self.static_load if self.static_load > 0 else math.nan

    @property
    def unloads(self) -> bool:
        """Whether the load fell below :data:`UNLOADED_FRACTION` of the static load (nearly lifts, or lifts)."""
        return self.min_load_fraction < UNLOADED_FRACTION or self.lifts_at is not None

    @property
    def slides(self) -> bool:
        """Whether the demand exceeded 1 at some sample."""
        return self.first_above is not None

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe figures (non-finite numbers as None)."""
        return {
            "mu": self.mu,
            "peak_demand": _finite_or_none(self.peak_demand),
            "peak_time": self.peak_time,
            "time_above": self.time_above,
            "first_above": self.first_above,
            "min_load": _finite_or_none(self.min_load),
            "lifts_at": self.lifts_at,
            "time_lifted": self.time_lifted,
            "mu_needed": _finite_or_none(self.mu_needed),
            "peak_used": self.peak_used,
            "time_slid": self.time_slid,
            "first_slid": self.first_slid,
        }


@dataclass(frozen=True)
class ContactReport:
    """Friction demand and tipping of one run, per wheel (docs/physics.md §10); for a friction run also
    the friction the plant used and where each wheel slid (§11)."""

    wheels: tuple[WheelContact, WheelContact, WheelContact]
    evaluated: int  # samples at which the loads and forces were computed
    samples: int  # samples of the run

    @property
    def known(self) -> bool:
        """Whether any wheel's loads were computed (False for a run stopped at its first sample)."""
        return any(math.isfinite(w.min_load) for w in self.wheels)

    @property
    def tips_at(self) -> float | None:
        """First time any wheel lifts [s], or None."""
        times = [w.lifts_at for w in self.wheels if w.lifts_at is not None]
        return min(times) if times else None

    @property
    def tipping_wheel(self) -> str | None:
        """The wheel that lifts first, or None."""
        lifted = [w for w in self.wheels if w.lifts_at is not None]
        return min(lifted, key=lambda w: w.lifts_at or 0.0).wheel if lifted else None

    @property
    def peak_demand(self) -> float:
        """The largest demand of any wheel on the ground."""
        return max((w.peak_demand for w in self.wheels if math.isfinite(w.peak_demand)), default=math.nan)

    @property
    def peak_loaded_demand(self) -> float:
        """The largest loaded demand of any wheel (:attr:`WheelContact.peak_loaded_demand`)."""
        return max((w.peak_loaded_demand for w in self.wheels if math.isfinite(w.peak_loaded_demand)), default=math.nan)

    @property
    def min_load_fraction(self) -> float:
        """The smallest load of any wheel as a share of its static load (0 or less: a wheel lifts)."""
        return min((w.min_load_fraction for w in self.wheels if math.isfinite(w.min_load_fraction)), default=math.nan)

    @property
    def feasible(self) -> bool:
        """No wheel exceeds friction and none lifts: the rolling, planar model holds."""
        return not any(w.slides or w.lifts_at is not None for w in self.wheels)

    def summary_lines(self) -> list[str]:
        """The figures in plain words, one line per finding (a single line when all is well)."""
        lines = []
        if self.tips_at is not None:
            w = next(w for w in self.wheels if w.wheel == self.tipping_wheel)
            lines.append(
                f"tips at t = {self.tips_at:.2f} s: {w.wheel} wheel lifts (off the ground for {_duration(w.time_lifted)})"
            )
        for w in self.wheels:
            if w.slides:
                lines.append(
                    f"{w.wheel} wheel exceeds friction for {_duration(w.time_above)} from t = {w.first_above:.2f} s "
                    f"(peak {w.peak_demand:.2g}: needs μ ≥ {w.mu_needed:.2g}, has {w.mu:g})"
                )
        for w in self.wheels:
            if w.time_slid and w.first_slid is not None and w.peak_used is not None:
                lines.append(
                    f"{w.wheel} wheel slid for {_duration(w.time_slid)} from t = {w.first_slid:.2f} s "
                    f"(friction used up to {w.peak_used:.2f} of μN)"
                )
        if not lines and not self.known:
            lines.append("friction and tipping not known: no loads were computed (the run took no step)")
        if not lines:
            worst = max(self.wheels, key=lambda w: w.peak_demand if math.isfinite(w.peak_demand) else -1.0)
            lines.append(
                f"within friction: peak demand {worst.peak_demand:.2f} of the limit 1 at the {worst.wheel} wheel "
                f"(needs μ ≥ {worst.mu_needed:.2f}, has {worst.mu:g}); no wheel lifts"
            )
        return lines

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe summary: ``feasible``, ``tips_at``, ``tipping_wheel``, ``peak_demand``, per-wheel figures, lines."""
        return {
            "feasible": self.feasible,
            "tips_at": self.tips_at,
            "tipping_wheel": self.tipping_wheel,
            "peak_demand": _finite_or_none(self.peak_demand),
            "wheels": {w.wheel: w.as_dict() for w in self.wheels},
            "lines": self.summary_lines(),
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _duration(seconds: float) -> str:
    return f"{seconds * 1e3:.0f} ms" if seconds < 1.0 else f"{seconds:.2f} s"


def contact_report(result: SimulationResult) -> ContactReport:
    """The per-wheel friction and tipping figures of one run, computed cheaply (docs/physics.md §10).

    Runs of at most :data:`EXACT_BELOW` samples are evaluated at every sample. Longer ones first at a
    subsample (the first sample of each of :data:`BUCKETS` buckets and its extremes of ``u̇`` and
    ``α̈``, which the forces follow, plus the last sample); then at every sample between two
    subsampled neighbours where a demand comes within :data:`DEMAND_MARGIN` of 1 (or crosses it) or
    a load within :data:`LOAD_MARGIN` of lifting, and around each wheel's :data:`PEAK_CANDIDATES`
    largest demands and smallest loads (the exact peak search). Every evaluated sample holds until
    the next one: a stretch left out lies on one side of every limit at both its ends.
    """
    v = result.scenario.plant_vehicle()
    c = contact_constants(v)
    t = _float_rows(result.t)
    state, nu_dot = _float_rows(result.state), _float_rows(result.nu_dot)
    n = t.size
    if n <= EXACT_BELOW:
        idx = np.arange(n, dtype=np.int64)
    else:
        first = _candidates(nu_dot, state, BUCKETS)
        loads, demand = _evaluate(c, state, nu_dot, first)
        static = np.abs(static_loads(v))
        static = np.where(static > 0.0, static, 1.0)
        idx = _refine(n, first, loads, demand, static, DEMAND_MARGIN, LOAD_MARGIN, PEAK_CANDIDATES, UNLOADED_FRACTION)
    loads, demand = _evaluate(c, state, nu_dot, idx)
    at_rest = static_loads(v)
    wheels = []
    for w, name in enumerate(WHEELS):
        floor = UNLOADED_FRACTION * at_rest[w] if at_rest[w] > 0 else math.inf
        figures = _figures(t, idx, loads[w], demand[w], floor)
        peak, peak_time, above, first_above, min_load, lifts_at, lifted, peak_loaded = figures
        wheels.append(
            WheelContact(
                wheel=name,
                mu=float(v.wheel_mu[w]),
                peak_demand=float(peak),
                peak_time=_none_if_nan(peak_time),
                time_above=float(above),
                first_above=_none_if_nan(first_above),
                min_load=float(min_load),
                lifts_at=_none_if_nan(lifts_at),
                time_lifted=float(lifted),
                static_load=float(at_rest[w]),
                peak_loaded_demand=float(peak_loaded),
            )
        )
    used = result.friction_used
    if used is not None and n:
        dt = np.diff(t, append=t[-1])
        sliding = result.sliding
        for w in range(3):
            slid = sliding[:, w]
            wheels[w] = dataclasses.replace(
                wheels[w],
                peak_used=float(np.nanmax(used[:, w])),
                time_slid=float(dt[slid].sum()),
                first_slid=float(t[np.argmax(slid)]) if slid.any() else None,
            )
    return ContactReport(wheels=(wheels[0], wheels[1], wheels[2]), evaluated=int(idx.size), samples=int(n))


def _none_if_nan(x: float) -> float | None:
    return None if math.isnan(x) else float(x)
