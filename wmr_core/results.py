"""The outcome of one closed-loop run: time series, derived quantities and a summary.

The kernel records the state, the held torques and the accelerations at every control instant;
everything else (tracking error, the ideal error curve (19), the five multipliers, the exact
kinetic energy, the input power, the reference pose for the ghost vehicle) is derived from those
records by vectorised formulas, computed once on first access and cached.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import dynamics, kinematics
from .contact import ContactReport, ContactSamples, contact_report, contact_samples, multipliers_from_state
from .controllers.open_loop import ideal_error_norm
from .plants.friction import SLIDE_FACTOR, FrictionPlant
from .reference import reference_pose
from .scenario import Scenario
from .summary import RobustnessSummary, RunSummary, WheelSliding

__all__ = ["SimulationResult", "STATUSES", "ENDED_EARLY_STATUSES"]

#: Every status a run can have. ``"completed"``: ran to its duration, nothing wrong;
#: ``"reversed"``: ran to its duration but drove backwards, where the tracking law does not hold
#: (docs/physics.md §6.1); ``"not_finite"``, ``"steering_limit"``: stopped before its duration.
STATUSES = ("completed", "reversed", "not_finite", "steering_limit")
#: The statuses of a run that stopped before its duration (they win over ``"reversed"``).
ENDED_EARLY_STATUSES = frozenset({"not_finite", "steering_limit"})


#: The columns of ``state`` that make ``q`` (x, y, theta, alpha, phi_f, phi_r, phi_l).
_Q_COLUMNS = np.array([0, 1, 2, 3, 6, 7, 8])
#: The columns of a friction run's ``extra`` with the wheels' longitudinal slip speeds (front, right, left).
_SLIP_LONG_COLUMNS = np.array([9, 17, 18])


class _derived:
    """A series computed on first access and stored on the instance (``cached_property`` minus its lock).

    Why not ``functools.cached_property``: before Python 3.12 it holds one lock per class, so the
    derived series of every session's result would be computed one at a time. Two threads racing
    on one result at worst compute the same pure value twice.
    """

    def __init__(self, compute: Callable[[Any], Any]):
        self.compute = compute
        self.__doc__ = compute.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        value = self.compute(instance)
        instance.__dict__[self.name] = value  # shadows this non-data descriptor from now on
        return value


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One run. Arrays share the time axis ``t`` (N samples at the control instants).

    Attributes
    ----------
    scenario : Scenario
        What was run.
    t : ndarray, shape (N,)
        Time [s].
    state : ndarray, shape (N, 9)
        ``x, y, theta, alpha, u, alpha_dot, phi_f, phi_r, phi_l`` (see :mod:`wmr_core.kernel`).
    tau : ndarray, shape (N, 2)
        ``tau_f, tau_alpha`` held from ``t_k`` to ``t_{k+1}`` [N m].
    nu_dot : ndarray, shape (N, 2)
        ``u_dot, alpha_ddot`` at ``t_k`` under those torques.
    reference : ndarray, shape (4, N, 2)
        ``r_d, r_d', r_d'', r_d'''`` at ``t``.
    e0, e0_dot : ndarray, shape (2,)
        Initial tracking error and its rate (they fix the ideal curve (19)).
    status : str
        One of :data:`STATUSES`: ``"completed"``, ``"reversed"``, ``"not_finite"``,
        ``"steering_limit"``.
    reason : str or None
        Why the run ended early or drove backwards, in words; None when it completed.
    wall_time : float
        Seconds spent in :func:`wmr_core.simulate`.
    reversed_at : float or None
        First recorded time with the speed ``u`` below ``-REVERSE_TOLERANCE`` (driving
        backwards, :mod:`wmr_core.simulation`), also when the run then ended early; None if never.
    tau_commanded : ndarray, shape (N, 2), or None
        ``tau_f, tau_alpha`` the controller asked for; ``tau`` is what the plant got after the
        actuator limits (docs/physics.md §11). None: the same as ``tau``.
    slip : ndarray, shape (N, 2), or None
        Lateral slip speeds of the front wheel and of the rear contacts (both alike) [m/s]
        (docs/physics.md §11); zero for the rigid plant, None: not recorded (zero).
    extra : ndarray, shape (N, 19) or (N, 3), or None
        The kernel's further records (:data:`wmr_core.kernel.EXTRA_FIELDS`): the work done up to each
        sample by friction, by the steering-rate limit and by the torques [J]; for the friction plant
        also its lateral velocity ``v``, yaw rate ``ω`` and their rates, the wheels' spin rates and
        their rates, the longitudinal slip speeds and the three loads. None: not recorded.
    """

    scenario: Scenario
    t: np.ndarray
    state: np.ndarray
    tau: np.ndarray
    nu_dot: np.ndarray
    reference: np.ndarray
    e0: np.ndarray
    e0_dot: np.ndarray
    status: str
    reason: str | None
    wall_time: float
    reversed_at: float | None = None
    tau_commanded: np.ndarray | None = None
    slip: np.ndarray | None = None
    extra: np.ndarray | None = None

    # ---- recorded coordinates -------------------------------------------------------------
    @property
    def ended_early(self) -> bool:
        """Whether the run stopped before its duration (a reversed run did not)."""
        return self.status in ENDED_EARLY_STATUSES

    @_derived
    def q(self) -> np.ndarray:
        """Generalised coordinates ``(x, y, theta, alpha, phi_f, phi_r, phi_l)``, shape (N, 7)."""
        return np.take(self.state, _Q_COLUMNS, axis=1)

    @_derived
    def nu(self) -> np.ndarray:
        """Minimal velocities ``(u, alpha_dot)``, shape (N, 2)."""
        return self.state[:, 4:6]

    @property
    def tau_f(self) -> np.ndarray:
        return self.tau[:, 0]

    @property
    def tau_alpha(self) -> np.ndarray:
        return self.tau[:, 1]

    @property
    def commanded_tau(self) -> np.ndarray:
        """``tau_f, tau_alpha`` the controller commanded, shape (N, 2) (``tau`` is the applied torque)."""
        return self.tau if self.tau_commanded is None else self.tau_commanded

    @property
    def slip_speed(self) -> np.ndarray:
        """Lateral slip speeds ``(front, rear)`` [m/s], shape (N, 2) (both rear contacts slip alike
        across the axle, ``v − l_r ω``); zeros for the rigid plant."""
        return np.zeros((self.t.size, 2)) if self.slip is None else self.slip

    @_derived
    def sliding(self) -> np.ndarray:
        """Whether each wheel (front, right rear, left rear) slides at each sample, shape (N, 3) bool.

        A wheel slides when its slip speed (along and across the wheel together: its circle's) exceeds
        ``SLIDE_FACTOR v_ε`` (its friction force is then 99.5 % of μN, docs/physics.md §11); never for a
        plant without a slip speed ``v_eps``.
        """
        v_eps = getattr(self.scenario.plant, "v_eps", None)
        if v_eps is None or not self.slides:
            return np.zeros((self.t.size, 3), dtype=bool)
        lateral = self.slip_speed
        along = self.slip_long
        return np.hypot(along, np.column_stack((lateral[:, 0], lateral[:, 1], lateral[:, 1]))) > SLIDE_FACTOR * v_eps

    @property
    def front_slip_long(self) -> np.ndarray:
        """The front contact point's slip speed along the wheel, ``v_w − r_f φ̇_f`` [m/s] (< 0: the wheel
        spins, > 0: it locks or brakes; docs/physics.md §11); zeros for the rigid plant."""
        if not self.slides:
            return np.zeros(self.t.size)
        assert self.extra is not None
        return self.extra[:, 9]

    @property
    def slip_long(self) -> np.ndarray:
        """Each wheel's contact point's slip speed along the wheel [m/s], shape (N, 3) (front, right rear,
        left rear: ``v_w − r_f φ̇_f``, ``u ± d ω − r_w φ̇_{r,l}``; < 0: the wheel spins, > 0: it locks or
        brakes; docs/physics.md §11); zeros for the rigid plant."""
        if not self.slides:
            return np.zeros((self.t.size, 3))
        assert self.extra is not None
        return np.take(self.extra, _SLIP_LONG_COLUMNS, axis=1)

    @property
    def plant_loads(self) -> np.ndarray | None:
        """The friction plant's own normal loads ``(N_f, N_r, N_l)`` [N], shape (N, 3), under its own
        friction forces (docs/physics.md §11; zero for a lifted wheel); None for the rigid plant (its
        loads are the contact report's, :attr:`contact_at_samples`)."""
        if not self.slides:
            return None
        assert self.extra is not None
        return self.extra[:, 10:13]

    @_derived
    def friction_forces(self) -> np.ndarray | None:
        """The friction plant's ground forces per wheel in the wheel's plane [N], shape (N, 3, 2):
        ``[sample, wheel, (along, across)]``, each wheel's friction circle ``−μN tanh(|s|/v_ε) s/|s|``
        on its own slip vector with the plant's own load (docs/physics.md §11); None for the rigid plant."""
        if not self.slides:
            return None
        v = self.scenario.plant_vehicle()
        loads = self.plant_loads
        assert loads is not None and self.extra is not None
        plant = self.scenario.plant
        assert isinstance(plant, FrictionPlant)
        inv_ve = 1.0 / plant.v_eps
        along = self.slip_long
        across = self.slip_speed[:, [0, 1, 1]]  # both rear contacts slip alike across the axle
        mag = np.hypot(along, across)
        x = mag * inv_ve
        gain = np.where(x < 1e-4, inv_ve * (1.0 - x * x / 3.0), np.tanh(x) / np.where(mag > 0.0, mag, 1.0))
        grip = np.asarray(v.wheel_mu)[None, :] * loads * gain
        return np.stack((-grip * along, -grip * across), axis=-1)

    @_derived
    def friction_used(self) -> np.ndarray | None:
        """The share of its grip each wheel used, ``|F|/(μN)`` with the plant's own forces and loads, shape
        (N, 3): at most 1 at every wheel (its friction circle, docs/physics.md §11); a lifted wheel uses
        none (0). None for the rigid plant, whose contact report gives the demand only."""
        forces, loads = self.friction_forces, self.plant_loads
        if forces is None or loads is None:
            return None
        mu = np.asarray(self.scenario.plant_vehicle().wheel_mu)
        grip = mu[None, :] * loads
        magnitude = np.hypot(forces[:, :, 0], forces[:, :, 1])
        return np.divide(magnitude, grip, out=np.zeros_like(magnitude), where=grip > 0.0)

    @_derived
    def saturated(self) -> np.ndarray:
        """Whether the applied ``tau_f, tau_alpha`` differ from the commanded ones, shape (N, 2) bool
        (never where no torque was computed: the NaN first sample of a run that stopped there)."""
        return (self.commanded_tau != self.tau) & np.isfinite(self.tau)

    @property
    def r_d(self) -> np.ndarray:
        """Desired position of c, shape (N, 2)."""
        return self.reference[0]

    # ---- derived series (cached) ----------------------------------------------------------
    @property
    def slides(self) -> bool:
        """Whether the plant lets the wheels slide (its own velocities ``v``, ``ω`` are recorded)."""
        return isinstance(self.scenario.plant, FrictionPlant) and self.extra is not None

    @_derived
    def q_dot(self) -> np.ndarray:
        """The plant's own ``q_dot``, shape (N, 7): ``S(q) nu`` of the rolling plant (docs/physics.md §1),
        or the friction plant's map from ``(u, v, ω, α̇)`` (§11), whose heading turns at ``ω``."""
        v = self.scenario.plant_vehicle()
        if not self.slides:
            return kinematics.q_dot_from_nu(v, self.q, self.nu)
        assert self.extra is not None
        theta, u, alpha_dot = self.state[:, 2], self.state[:, 4], self.state[:, 5]
        lat, omega = self.extra[:, 3], self.extra[:, 4]
        ct, st = np.cos(theta), np.sin(theta)
        return np.column_stack(
            (
                u * ct - lat * st,
                u * st + lat * ct,
                omega,
                alpha_dot,
                self.extra[:, 7],  # every wheel spins freely (docs/physics.md §11)
                self.extra[:, 13],
                self.extra[:, 14],
            )
        )

    @_derived
    def q_ddot(self) -> np.ndarray:
        """The plant's own ``q_ddot``, shape (N, 7): ``S nu_dot + S_dot nu`` (docs/physics.md §4), or the
        friction plant's from ``(u̇, v̇, ω̇, α̈)`` (§11)."""
        v = self.scenario.plant_vehicle()
        if not self.slides:
            return kinematics.q_ddot_from_nu(v, self.q, self.nu, self.nu_dot)
        assert self.extra is not None
        theta, u = self.state[:, 2], self.state[:, 4]
        lat, omega, lat_dot, omega_dot = self.extra[:, 3], self.extra[:, 4], self.extra[:, 5], self.extra[:, 6]
        u_dot, alpha_ddot = self.nu_dot[:, 0], self.nu_dot[:, 1]
        ct, st = np.cos(theta), np.sin(theta)
        a_t, a_n = u_dot - lat * omega, lat_dot + u * omega  # c̈ along e_t, e_n
        return np.column_stack(
            (
                a_t * ct - a_n * st,
                a_t * st + a_n * ct,
                omega_dot,
                alpha_ddot,
                self.extra[:, 8],
                self.extra[:, 15],
                self.extra[:, 16],
            )
        )

    @_derived
    def error(self) -> np.ndarray:
        """Tracking error ``e = r - r_d``, shape (N, 2)."""
        return self.state[:, :2] - self.r_d

    @_derived
    def error_norm(self) -> np.ndarray:
        """``|e|`` [m]: the components a column at a time, the same floats as :attr:`error`'s (an
        (N, 2) subtraction loops over rows of two), which the run's summary then need not make."""
        r, r_d = self.state, self.r_d
        return np.hypot(r[:, 0] - r_d[:, 0], r[:, 1] - r_d[:, 1])

    @_derived
    def ideal_error_norm(self) -> np.ndarray:
        """``|e(t)|`` of the paper's closed-loop reference (19): ``e0(1+λt)e^(-λt)`` when ė0 = 0.

        NaN for a controller that designs no such error curve (its ``ideal_lambda()`` is None).
        """
        lam = self.scenario.controller.ideal_lambda()
        if lam is None:
            return np.full(self.t.shape, np.nan)
        return ideal_error_norm(self.t, lam, self.e0, self.e0_dot)

    @_derived
    def multipliers(self) -> np.ndarray:
        """``lambda_1..lambda_5`` of constraints (2), (3), (4), (5), (1) [N], shape (N, 5).

        From the closed forms of the plant's reported model (docs/physics.md §2; §3 shifts for ``"exact"``),
        compiled on the reduced state (:func:`~wmr_core.contact.multipliers_from_state`: the same values
        as :func:`~wmr_core.dynamics.multipliers` of ``q``, ``q_dot``, ``q_ddot``, without making them).
        """
        return multipliers_from_state(
            self.scenario.plant_vehicle(), self.state, self.nu_dot, self.scenario.plant.reported_model
        )

    @_derived
    def kinetic_energy(self) -> np.ndarray:
        """The plant's own kinetic energy [J]: the full exact ``T_ex`` of docs/physics.md §3 with
        ``q_dot = S nu``, or for the friction plant ``½ q̇ᵀ M_p q̇`` of its own mass matrix (the paper's
        (12), §11) with its own ``q_dot``."""
        v = self.scenario.plant_vehicle()
        if self.slides:
            return dynamics.kinetic_energy_of_paper_mass(v, self.q_dot)
        return dynamics.kinetic_energy_exact(v, self.q, self.q_dot)

    @_derived
    def power(self) -> np.ndarray:
        """Input power ``tau_f phi_f_dot + tau_alpha alpha_dot`` [W] (docs/physics.md §4 energy balance),
        with the plant's own ``phi_f_dot``."""
        return self.tau[:, 0] * self.q_dot[:, 4] + self.tau[:, 1] * self.nu[:, 1]

    def _work(self, column: int) -> np.ndarray:
        if self.extra is None:
            return np.zeros(self.t.size)
        return self.extra[:, column]

    @property
    def torque_work(self) -> np.ndarray:
        """Work of the applied torques from t0 to each sample, ``Σ τ_f Δφ_f + τ_α Δα`` over the held
        control periods [J] (docs/physics.md §4 energy balance)."""
        return self._work(2)

    @property
    def friction_work(self) -> np.ndarray:
        """Work of the ground's friction forces from t0 to each sample [J], never increasing (zero for the
        rigid plant, docs/physics.md §11)."""
        return self._work(0)

    @property
    def rate_limit_work(self) -> np.ndarray:
        """The kinetic energy the steering-rate limit changed from t0 to each sample [J]: the clamp of
        ``|α̇|`` after each plant step (docs/physics.md §11) is an impulse, not a force doing work
        over time. It mostly removes energy; with the yaw rate against the steering rate it can add
        some. With the two works above, ``kinetic_energy − kinetic_energy[0] = torque_work +
        friction_work + rate_limit_work``."""
        return self._work(1)

    @property
    def energy_residual(self) -> np.ndarray:
        """``T − T0 − (torque_work + friction_work + rate_limit_work)`` [J]: the integration error."""
        ke = self.kinetic_energy
        return ke - ke[0] - (self.torque_work + self.friction_work + self.rate_limit_work)

    @_derived
    def _reference_pose(self):
        return reference_pose(self.scenario.trajectory, self.scenario.vehicle, self.t)

    @property
    def ref_theta(self) -> np.ndarray:
        """Reference heading θ_d (the ghost vehicle, docs/physics.md §9)."""
        return self._reference_pose.theta

    @property
    def ref_alpha(self) -> np.ndarray:
        """Reference steering angle α_d (the ghost vehicle, docs/physics.md §9)."""
        return self._reference_pose.alpha

    @_derived
    def contact_at_samples(self) -> ContactSamples:
        """Wheel loads and friction demand at every sample (docs/physics.md §10), computed once for
        all the charts that draw them (:func:`~wmr_core.contact.contact_samples`)."""
        return contact_samples(self)

    @_derived
    def contact(self) -> ContactReport:
        """Wheel loads, friction demand and tipping of the run (docs/physics.md §10), from the exact
        model's contact forces whatever model the controller or the plant uses."""
        return contact_report(self)

    # ---- views ----------------------------------------------------------------------------
    def subsample(self, indices: np.ndarray) -> SimulationResult:
        """The same run at the given samples only (sorted indices, the first one 0).

        Every derived series is pointwise in time, so a display that shows a few thousand samples
        can subsample first and derive only those (the ghost pose integrates from ``t[0]``).
        """
        idx = np.asarray(indices, dtype=np.intp)
        if idx.ndim != 1 or idx.size == 0 or idx[0] != 0 or np.any(np.diff(idx) <= 0) or idx[-1] >= self.t.size:
            raise ValueError("indices must be strictly increasing sample indices starting at 0")
        # np.take, not a[idx]: the same copy, faster for these row gathers (docs/performance-history.md)
        return dataclasses.replace(
            self,
            t=np.take(self.t, idx),
            state=np.take(self.state, idx, axis=0),
            tau=np.take(self.tau, idx, axis=0),
            nu_dot=np.take(self.nu_dot, idx, axis=0),
            reference=np.take(self.reference, idx, axis=1),
            tau_commanded=None if self.tau_commanded is None else np.take(self.tau_commanded, idx, axis=0),
            slip=None if self.slip is None else np.take(self.slip, idx, axis=0),
            extra=None if self.extra is None else np.take(self.extra, idx, axis=0),
        )

    def lean(self) -> SimulationResult:
        """The same run without its cached derived series (recomputed on demand, e.g. for an export).

        A holder that keeps a run for long (a session of the lab) keeps only the recorded arrays.
        """
        return dataclasses.replace(self)  # a fresh instance: the cache lives in the old one's __dict__

    # ---- summary ----------------------------------------------------------------------------
    def summary(self) -> RunSummary:
        """Final and peak tracking error, peak torques, and how the run ended (:class:`~wmr_core.summary.RunSummary`;
        its ``as_dict()`` is the JSON of ``wmr-lab simulate --json``).

        ``status`` is one of :data:`STATUSES`; ``ended_early`` says whether the run stopped before
        its duration; ``reason`` is the words for any status but ``"completed"``; ``reversed_at``
        is the time the robot started driving backwards [s], or None. ``contact`` holds the
        friction and tipping figures (:class:`~wmr_core.contact.ContactReport`): ``feasible`` is
        False when a wheel needs more friction than it has or lifts, and ``summary_lines()`` says so.
        """
        e = self.error_norm
        return RunSummary(
            status=self.status,
            ended_early=self.ended_early,
            reason=self.reason,
            reversed_at=self.reversed_at,
            t_end=float(self.t[-1]),
            samples=int(self.t.size),
            final_error=float(e[-1]),
            peak_error=float(e.max()),
            peak_tau_f=float(np.abs(self.tau[:, 0]).max()),
            peak_tau_alpha=float(np.abs(self.tau[:, 1]).max()),
            peak_alpha=float(np.abs(self.state[:, 3]).max()),
            wall_time=float(self.wall_time),
            contact=self.contact,
            robustness=self._robustness_summary(),
        )

    def _robustness_summary(self) -> RobustnessSummary:
        """Where the wheels slid and how often the actuators saturated (docs/physics.md §11), with words."""
        dt = float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0
        wheels = {}
        lines = []
        # one pass over all the (N, 3) and (N, 2) flags, then a column at a time only where something
        # happened (a rolling run, the lab's usual one, has nothing to find in any column)
        sliding = self.sliding
        slid = bool(sliding.any())
        for j, name in enumerate(("front", "right", "left")):
            slides = sliding[:, j]
            if not (slid and slides.any()):
                wheels[name] = WheelSliding(False, 0.0, None)
                continue
            first = float(self.t[np.argmax(slides)])
            wheels[name] = WheelSliding(True, float(slides.sum() * dt), first)
            who = "front wheel" if name == "front" else f"{name} rear wheel"
            line = f"{who} slides for {slides.sum() * dt * 1e3:.0f} ms from t = {first:.2f} s"
            used = self.friction_used
            if used is not None:
                line += f" (friction used up to {np.nanmax(used[:, j]):.2f} of μN)"
            lines.append(line)
        sat = self.saturated
        saturated = bool(sat.any())
        torques = {}
        for j, name in enumerate(("tau_f", "tau_alpha")):
            count = sat[:, j].sum() if saturated else 0
            torques[name] = float(count * dt)
            if count > 0:
                lines.append(f"{name} saturated for {count * dt:.2f} s")
        # the rigid plant's slip speeds are zeros (slip_speed): not made to find their largest
        peak_slip = float(np.abs(self.slip).max()) if self.t.size and self.slip is not None else 0.0
        return RobustnessSummary(wheels, torques, peak_slip, tuple(lines))
