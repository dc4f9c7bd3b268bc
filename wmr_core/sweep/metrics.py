"""The metrics of a sweep: small pure functions of one run, one declaration each.

A metric maps a :class:`~wmr_core.results.SimulationResult` to one float; the sweep table has one
column per metric. Adding one is a decorated function::

    @METRICS.metric(label="peak |F|/N", unit="")
    def peak_friction_demand(result: SimulationResult) -> float:
        ...

A metric that has no value for a run (the 2 % settling time of a run that ended early or never
settled) returns ``nan``. ``with METRICS.registered(metric):`` adds one for a ``with`` block (tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache

import numpy as np

from ..contact import UNLOADED_FRACTION, WHEELS
from ..errors import ScenarioError
from ..results import SimulationResult

__all__ = [
    "Metric",
    "MetricRegistry",
    "METRICS",
    "SETTLING_FRACTION",
    "ideal_settling_lambda_t",
    "ideal_settling_time",
]

#: The settling band: |e| within this fraction of |e0| (the "2 %" settling time).
SETTLING_FRACTION = 0.02


@dataclass(frozen=True)
class Metric:
    """One column of the sweep table.

    Attributes
    ----------
    name : str
        Column name (the function's name).
    label, unit : str
        For charts and forms: ``"2 % settling time"``, ``"s"``.
    fn : callable
        ``fn(result) -> float``; pure (no state, no side effects), so any engine can call it.
    """

    name: str
    label: str
    unit: str
    fn: Callable[[SimulationResult], float]

    def __call__(self, result: SimulationResult) -> float:
        return float(self.fn(result))


class MetricRegistry:
    """The metrics a sweep can compute, in declaration order (the table's column order)."""

    def __init__(self) -> None:
        self._metrics: dict[str, Metric] = {}

    def metric(self, *, label: str, unit: str = "") -> Callable[[Callable[[SimulationResult], float]], Metric]:
        """Decorator: declare ``fn`` as the metric named after it."""

        def declare(fn: Callable[[SimulationResult], float]) -> Metric:
            return self.add(Metric(fn.__name__, label, unit, fn))

        return declare

    def add(self, metric: Metric) -> Metric:
        """Register ``metric``; a taken name is an error."""
        if metric.name in self._metrics and self._metrics[metric.name] is not metric:
            raise ValueError(f"metric {metric.name!r} is already registered")
        self._metrics[metric.name] = metric
        return metric

    def remove(self, metric: Metric) -> None:
        """Undo :meth:`add`."""
        if self._metrics.get(metric.name) is metric:
            del self._metrics[metric.name]

    @contextmanager
    def registered(self, metric: Metric) -> Iterator[Metric]:
        """``metric`` registered for the duration of a ``with`` block."""
        self.add(metric)
        try:
            yield metric
        finally:
            self.remove(metric)

    def names(self) -> tuple[str, ...]:
        """Every registered metric's name, in declaration order."""
        return tuple(self._metrics)

    def __getitem__(self, name: str) -> Metric:
        return self._metrics[name]

    def select(self, names: Iterable[str] | None, field: str = "metrics") -> tuple[Metric, ...]:
        """The metrics named (all of them for None); an unknown name is a :class:`ScenarioError`."""
        if names is None:
            return tuple(self._metrics.values())
        chosen = []
        for name in names:
            if name not in self._metrics:
                raise ScenarioError(field, f"unknown metric {name!r}; choose from {', '.join(self._metrics)}")
            chosen.append(self._metrics[name])
        if not chosen:
            raise ScenarioError(field, f"name at least one metric of {', '.join(self._metrics)}")
        return tuple(chosen)


#: The registry every sweep reads.
METRICS = MetricRegistry()


@cache
def ideal_settling_lambda_t(fraction: float = SETTLING_FRACTION) -> float:
    """``x = λ t`` at which the ideal error curve ``(1 + x) e^(-x)`` falls to ``fraction``.

    The ideal closed loop (19) of docs/physics.md §6.2 from rest (ė0 = 0) has
    ``|e(t)| = |e0| (1 + λt) e^(-λt)``, which decreases monotonically, so its 2 % settling time is
    ``x / λ`` with x = 5.834 (the yardstick of a settling-time-against-λ chart). Newton's method on
    ``ln(1 + x) - x - ln(fraction)``, from the far side of the root, converges monotonically.
    """
    x = 10.0
    for _ in range(50):
        step = (math.log1p(x) - x - math.log(fraction)) / (1.0 / (1.0 + x) - 1.0)
        x -= step
        if abs(step) < 1e-15 * x:
            break
    return x


def ideal_settling_time(lam: float | np.ndarray, fraction: float = SETTLING_FRACTION) -> float | np.ndarray:
    """The ideal law's settling time ``5.83 / λ`` [s] (see :func:`ideal_settling_lambda_t`)."""
    return ideal_settling_lambda_t(fraction) / lam


def _peak(series: np.ndarray) -> float:
    """``max |series|`` over its finite samples; ``nan`` when it has none."""
    finite = np.abs(series[np.isfinite(series)])
    return float(finite.max()) if finite.size else math.nan


@METRICS.metric(label="peak |e|", unit="m")
def peak_error(result: SimulationResult) -> float:
    """Largest tracking error ``max |r - r_d|`` over the recorded samples."""
    return float(np.max(result.error_norm))


@METRICS.metric(label="final |e|", unit="m")
def final_error(result: SimulationResult) -> float:
    """Tracking error at the last recorded sample (the end of the run, or where it stopped)."""
    return float(result.error_norm[-1])


@METRICS.metric(label="2 % settling time", unit="s")
def settling_time(result: SimulationResult) -> float:
    """The first time after which ``|e|`` stays below 2 % of ``|e0|`` [s].

    ``nan`` when the run ended early (what came after is unknown) or was still outside the band at
    its end; 0 when ``|e0| = 0`` and the error never leaves zero. Compare with the ideal law's
    ``5.83/λ`` (:func:`ideal_settling_time`).
    """
    if result.ended_early:
        return math.nan
    e = result.error_norm
    outside = np.flatnonzero(~(e < SETTLING_FRACTION * float(np.hypot(*result.e0))))
    if outside.size == 0:
        return float(result.t[0])
    last = int(outside[-1])
    return float(result.t[last + 1]) if last + 1 < result.t.size else math.nan


@METRICS.metric(label="peak |τ_f|", unit="N m")
def peak_tau_f(result: SimulationResult) -> float:
    """Largest drive torque magnitude (``nan`` only for a run that failed at its first sample)."""
    return _peak(result.tau[:, 0])


@METRICS.metric(label="peak |τ_α|", unit="N m")
def peak_tau_alpha(result: SimulationResult) -> float:
    """Largest steering torque magnitude (``nan`` only for a run that failed at its first sample)."""
    return _peak(result.tau[:, 1])


@METRICS.metric(label="energy used", unit="J")
def energy(result: SimulationResult) -> float:
    """Actuator energy ``∫ |τ_f φ̇_f| + |τ_α α̇| dt`` [J]: the work of both motors, none recovered.

    The torques are held over each control period (zero-order hold), so a period's work at the
    drive is exactly ``τ_f,k (φ_f,k+1 - φ_f,k)`` and at the steering ``τ_α,k (α_k+1 - α_k)``; the
    metric sums their magnitudes (exact where a wheel rate keeps its sign within a period, which
    at 1 kHz is everywhere but at isolated reversals of α̇). Braking counts as energy used, since
    the motors are not assumed to regenerate.
    """
    tau = result.tau[:-1]
    d_phi_f = np.diff(result.state[:, 6])
    d_alpha = np.diff(result.state[:, 3])
    work = np.abs(tau[:, 0] * d_phi_f) + np.abs(tau[:, 1] * d_alpha)
    return float(np.sum(work[np.isfinite(work)]))


@METRICS.metric(label="peak friction demand |F|/(μN)", unit="")
def peak_friction_demand(result: SimulationResult) -> float:
    """Largest friction demand of any wheel on the ground over the run (1 is the limit μN; docs/physics.md
    §10). A wheel about to lift has ``N -> 0`` and a demand without bound: the per-wheel ``peak_demand_*`` metrics leave such samples out, and
    ``min_load_fraction`` and ``tips_at`` report the lift."""
    return float(result.contact.peak_demand)


def _loaded_demand(wheel: int) -> Callable[[SimulationResult], float]:
    """The metric of one wheel's loaded friction demand (:attr:`WheelContact.peak_loaded_demand`)."""

    def demand(result: SimulationResult) -> float:
        return float(result.contact.wheels[wheel].peak_loaded_demand)

    demand.__name__ = "peak_demand_" + WHEELS[wheel].replace(" ", "_")
    demand.__doc__ = (
        f"Largest friction demand |F|/(μN) of the {WHEELS[wheel]} wheel while it carries at least "
        f"{UNLOADED_FRACTION:.0%} of its static load (docs/physics.md §10): it stays meaningful as the "
        "wheel unloads, where peak_friction_demand grows without bound just before a lift (tipping)."
    )
    return demand


for _wheel, _name in enumerate(WHEELS):
    METRICS.metric(label=f"{_name} wheel friction demand (loaded) |F|/(μN)")(_loaded_demand(_wheel))


@METRICS.metric(label="lowest wheel load N/N_rest", unit="")
def min_load_fraction(result: SimulationResult) -> float:
    """The smallest normal load of any wheel as a share of its load at rest: 1 on a straight line at
    constant speed, 0 or less where a wheel lifts (the tricycle tips; docs/physics.md §10)."""
    return float(result.contact.min_load_fraction)


@METRICS.metric(label="first lift-off (tipping)", unit="s")
def tips_at(result: SimulationResult) -> float:
    """The first time a wheel lifts (its normal load turns negative) [s]; nan when none does."""
    when = result.contact.tips_at
    return math.nan if when is None else float(when)


@METRICS.metric(label="peak friction used |F|/(μN)", unit="")
def peak_friction_used(result: SimulationResult) -> float:
    """Largest share of its grip any wheel used in a friction run (at most 1: every wheel's friction
    circle, docs/physics.md §11); nan for a rolling run, which reports the demand only."""
    used = result.friction_used
    return float(np.nanmax(used)) if used is not None and used.size else math.nan


@METRICS.metric(label="time a wheel slid", unit="s")
def time_slid(result: SimulationResult) -> float:
    """The longest time any wheel slid in a friction run (docs/physics.md §11); 0 for a rolling run."""
    if result.t.size < 2:
        return 0.0
    dt = np.diff(result.t, append=result.t[-1])
    return float(max(dt[result.sliding[:, w]].sum() for w in range(3)))
