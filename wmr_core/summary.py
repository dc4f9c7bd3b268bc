"""The summary of one run, typed: how it ended, its peak figures, the ground's and the plant's findings.

:meth:`wmr_core.SimulationResult.summary` returns a :class:`RunSummary`; its :meth:`RunSummary.as_dict`
is the JSON of ``wmr-lab simulate --json`` and of a run's JSON export (``"summary"``), key for key
in this order. The friction and tipping figures are the run's
:class:`~wmr_core.contact.ContactReport` (docs/physics.md §10); where the wheels slid in the plant
and how long the actuators saturated are a :class:`RobustnessSummary` (§11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .contact import ContactReport

__all__ = ["WheelSliding", "RobustnessSummary", "RunSummary"]


@dataclass(frozen=True)
class WheelSliding:
    """Where one wheel slid in the plant: whether it did, for how long [s] and from when [s] (None: never)."""

    slides: bool
    time_sliding: float
    first: float | None

    def as_dict(self) -> dict[str, Any]:
        return {"slides": self.slides, "time_sliding": self.time_sliding, "first": self.first}


@dataclass(frozen=True)
class RobustnessSummary:
    """What the plant did that the paper's controller is not told (docs/physics.md §11).

    ``sliding`` per wheel (``"front"``, ``"right"``, ``"left"``), ``saturated_time`` per torque
    (``"tau_f"``, ``"tau_alpha"``) [s], the peak lateral slip speed [m/s] and the findings in words
    (none when nothing happened).
    """

    sliding: dict[str, WheelSliding]
    saturated_time: dict[str, float]
    peak_slip_speed: float
    lines: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return {
            "sliding": {name: wheel.as_dict() for name, wheel in self.sliding.items()},
            "saturated_time": dict(self.saturated_time),
            "peak_slip_speed": _finite_or_none(self.peak_slip_speed),
            "lines": list(self.lines),
        }


@dataclass(frozen=True)
class RunSummary:
    """Final and peak tracking error, peak torques, and how the run ended.

    ``status`` is one of :data:`wmr_core.results.STATUSES`; ``ended_early`` says whether the run
    stopped before its duration; ``reason`` is the words for any status but ``"completed"``;
    ``reversed_at`` is the time the robot started driving backwards [s], or None. ``contact`` holds
    the friction and tipping figures: ``contact.feasible`` is False when a wheel needs more friction
    than it has or lifts, and ``contact.summary_lines()`` says so in words.
    """

    status: str
    ended_early: bool
    reason: str | None
    reversed_at: float | None
    t_end: float  # [s]
    samples: int
    final_error: float  # [m]
    peak_error: float  # [m]
    peak_tau_f: float  # [N m]
    peak_tau_alpha: float  # [N m]
    peak_alpha: float  # [rad]
    wall_time: float  # [s]
    contact: ContactReport
    robustness: RobustnessSummary

    def as_dict(self) -> dict[str, Any]:
        """The summary as JSON-safe data: a figure the run never computed (NaN, a run stopped at its
        first sample) is None, so strict JSON (``allow_nan=False``) can carry it."""
        return {
            "status": self.status,
            "ended_early": self.ended_early,
            "reason": self.reason,
            "reversed_at": self.reversed_at,
            "t_end": self.t_end,
            "samples": self.samples,
            "final_error": _finite_or_none(self.final_error),
            "peak_error": _finite_or_none(self.peak_error),
            "peak_tau_f": _finite_or_none(self.peak_tau_f),
            "peak_tau_alpha": _finite_or_none(self.peak_tau_alpha),
            "peak_alpha": _finite_or_none(self.peak_alpha),
            "wall_time": self.wall_time,
            "contact": self.contact.as_dict(),
            "robustness": self.robustness.as_dict(),
        }


def _finite_or_none(x: float) -> float | None:
    """A figure as JSON: None for one that is not known (NaN) or not finite."""
    return float(x) if math.isfinite(x) else None
