"""The status line: how a run went, in plain words, measured against the ideal law's own yardstick.

The paper's tracking law makes the error critically damped, ``e'' + 2λe' + λ²e = 0``; from rest its
error ``e0(1+λt)e^(−λt)`` falls to 2 % of ``e0`` at ``t ≈ 5.83/λ`` (docs/physics.md §6.2,
:func:`wmr_core.sweep.metrics.ideal_settling_time`). A lecturer reads one line at the top of the
controls:

* ``tracking: |e| < 1 mm after 3.9 s (ideal law: 2 % of e0 at 5.83/λ = 2.9 s)``
* ``tracking: |e| hovers at a floor of 0.65 mm (median of the last 5 s, peaks 1.4 mm), not zero:
  sensor noise`` -- a run with something the controller cannot see (sensor noise, a payload it does
  not know, docs/physics.md §6.3, §11) is measured by its floor, not by a 1 mm threshold it crosses
  by chance (:func:`error_floor`)
* ``open loop drifted: |e| = 8.2 m at 20 s``
* ``stopped at 0.9 s: steering limit``
* ``reversed at 3.1 s: drove backwards, where the tracking law does not hold``
* ``wheel would slide: ...`` / ``robot would tip at 2.3 s: ...`` (docs/physics.md §10): a motion the
  ground cannot carry is never reported as a success, whatever the error did.

Everything here is a pure function of a :class:`~wmr_core.SimulationResult` (or of the plain
:class:`RunFacts` drawn from it), computed on the session's worker, off the GUI. The numbers print
round-off as ``≈ 0`` with the exact value in a hover hint (:func:`approx_zero`): the paper's
examples have errors of about 1e-13 m that otherwise read like a number that matters.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmr_core import RunSummary, Scenario, SimulationResult
from wmr_core.sweep.metrics import SETTLING_FRACTION, ideal_settling_time, settling_time

__all__ = [
    "TRACKED_BELOW",
    "ZERO_BELOW",
    "FLOOR_SHARE",
    "ErrorFloor",
    "error_floor",
    "floor_cause",
    "RunFacts",
    "RunReport",
    "approx_zero",
    "format_length",
    "facts_from_result",
    "settled_after",
    "status_sentence",
    "run_report",
    "settling_row",
    "status_markdown",
]

#: |e| below this counts as "on the path" in the status line [m] (a lecture hall cannot see less).
TRACKED_BELOW = 1e-3
#: Magnitudes below this print as "≈ 0" in the numbers (round-off of an exact result), per unit.
ZERO_BELOW = {"m": 1e-9, "N m": 1e-9, "m/s": 1e-9, "s": 1e-9, "": 1e-9}

#: The floor of a disturbed run is measured over this last share of it (its steady state).
FLOOR_SHARE = 0.25

#: Plain words for the statuses of a run that stopped early (:data:`wmr_core.results.STATUSES`).
STOP_CAUSES = {"steering_limit": "steering limit", "not_finite": "the simulation diverged (not finite)"}


@dataclass(frozen=True)
class ErrorFloor:
    """Where the error of a disturbed run hovers: over the last :data:`FLOOR_SHARE` of the run."""

    median: float  # median |e| [m]
    peak: float  # largest |e| [m]
    seconds: float  # the span measured [s]
    cause: str  # what the controller cannot see, in words ("sensor noise", "a 20 kg payload it does not know")


@dataclass(frozen=True)
class RunFacts:
    """What the status line is made of (plain data, so it can be tested without a simulation)."""

    status: str  # one of wmr_core.results.STATUSES
    t_end: float  # last recorded time [s]
    final_error: float  # |e| at t_end [m]
    settled_at: float | None  # the time after which |e| < TRACKED_BELOW for good, None if never [s]
    open_loop: bool  # the controller never corrects a measured error
    lam: float | None  # λ the controller designs the error dynamics with (None: no such design)
    e0: float  # |e(0)| [m]
    reversed_at: float | None = None
    feasible: bool = True  # the ground can carry the motion (docs/physics.md §10)
    tips_at: float | None = None
    contact_lines: tuple[str, ...] = ()
    plant_slides: bool = False  # a friction plant: the wheels slide in the plant (docs/physics.md §11)
    plant_lines: tuple[str, ...] = ()  # what the plant did that the paper's controller is not told (§11)
    floor: ErrorFloor | None = None  # a disturbed run's steady error (None: nothing disturbs it)


@dataclass(frozen=True)
class RunReport:
    """A run's status line and its settling figures (the numbers show both)."""

    headline: str
    settling: float  # measured 2 % settling time [s] (nan: never settled, or ended early)
    ideal_settling: float | None  # 5.83/λ [s] (None: the controller designs no λ)
    e0: float = 1.0  # |e(0)| [m]: with none, there is nothing to settle
    numbers: str = ""  # the Numbers markdown (app.views.numbers.numbers_report fills it in)
    ok: bool = True  # ran to its end, forwards, on ground that carries it (else the line is a warning)


def format_length(v: float) -> str:
    """A length for a lecture hall: ``8.2 m``, ``12 mm``, ``0.65 mm``, ``42 µm``, ``0.5 nm``, ``≈ 0 m``."""
    a = abs(v)
    if not math.isfinite(v):
        return "not finite"
    if a < ZERO_BELOW["m"]:
        return "≈ 0 m"
    if a >= 1.0:
        return f"{v:.2g} m" if a < 10 else f"{v:.0f} m"
    if a >= 1e-4:  # 0.65 mm, not 6.5e+02 µm
        return f"{v * 1e3:.2g} mm" if a < 1e-2 else f"{v * 1e3:.0f} mm"
    if a >= 1e-6:
        return f"{v * 1e6:.2g} µm" if a < 1e-5 else f"{v * 1e6:.0f} µm"
    return f"{v * 1e9:.2g} nm" if a < 1e-8 else f"{v * 1e9:.0f} nm"


def approx_zero(value: Any, unit: str, digits: int = 4) -> str:
    """``value`` with its unit for the numbers table; below :data:`ZERO_BELOW` it prints ``≈ 0`` and the
    exact value is the hover hint (raw HTML in viser's markdown: a ``title`` attribute)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "–"
    if not math.isfinite(v):
        return "not finite"
    suffix = f" {unit}" if unit else ""
    if abs(v) < ZERO_BELOW.get(unit, ZERO_BELOW[""]):
        exact = html.escape(f"exactly {v:.3g}{suffix} (round-off)", quote=True)
        return f'<span title="{exact}">≈ 0{suffix}</span>'
    return f"{v:.{digits}g}{suffix}"


def settled_after(t: np.ndarray, e: np.ndarray, below: float = TRACKED_BELOW) -> float | None:
    """The first time after which ``e`` stays below ``below`` to the end; None if it ends above it."""
    outside = np.flatnonzero(~(np.asarray(e) < below))  # a NaN counts as outside
    if outside.size == 0:
        return float(t[0]) if len(t) else None
    last = int(outside[-1])
    return float(t[last + 1]) if last + 1 < len(t) else None


def floor_cause(scenario: Scenario) -> str | None:
    """What in ``scenario`` the controller cannot see and so cannot drive the error to zero against:
    sensor noise, a payload it does not know (the payload is in the plant only); None when nothing."""
    causes = []
    if scenario.robustness.noisy:
        causes.append("sensor noise")
    if scenario.payload > 0.0:
        causes.append(f"a {scenario.payload:.3g} kg payload the controller does not know")
    return " and ".join(causes) or None


def error_floor(result: SimulationResult) -> ErrorFloor | None:
    """The error floor of a run disturbed by what its controller cannot see (:func:`floor_cause`):
    the median and the peak of |e| over the last :data:`FLOOR_SHARE` of the run; None when nothing
    disturbs it, or for the open loop (which never corrects an error at all)."""
    cause = floor_cause(result.scenario)
    t = np.asarray(result.t)
    if cause is None or result.scenario.controller.kind == "open_loop" or len(t) < 2:
        return None
    start = float(t[-1]) - FLOOR_SHARE * (float(t[-1]) - float(t[0]))
    late = np.asarray(result.error_norm)[t >= start]
    return ErrorFloor(float(np.median(late)), float(late.max()), float(t[-1]) - start, cause)


def facts_from_result(result: SimulationResult, summary: RunSummary | None = None) -> RunFacts:
    """The :class:`RunFacts` of one run (its error series and ``summary()``)."""
    if summary is None:
        summary = result.summary()
    e = np.asarray(result.error_norm)
    contact = summary.contact
    return RunFacts(
        status=str(result.status),
        t_end=float(result.t[-1]),
        final_error=float(e[-1]),
        settled_at=settled_after(np.asarray(result.t), e),
        open_loop=result.scenario.controller.kind == "open_loop",
        lam=result.scenario.controller.ideal_lambda(),
        e0=float(np.hypot(*result.e0)),
        reversed_at=result.reversed_at,
        feasible=bool(contact.feasible),
        tips_at=contact.tips_at,
        contact_lines=tuple(str(line) for line in contact.summary_lines()),
        plant_slides=bool(result.slides),
        plant_lines=summary.robustness.lines,
        floor=error_floor(result),
    )


def _seconds(t: float) -> str:
    return f"{t:.0f} s" if abs(t - round(t)) < 1e-9 else f"{t:.1f} s"


def _tracking(f: RunFacts) -> str:
    """How the error went: tracked below 1 mm (and when), drifted (open loop), or still off."""
    if f.open_loop:
        if f.final_error >= TRACKED_BELOW:
            return f"open loop drifted: |e| = {format_length(f.final_error)} at {_seconds(f.t_end)}"
        return f"open loop: |e| < 1 mm at {_seconds(f.t_end)}"
    if f.floor is not None:
        floor = f.floor
        return (
            f"tracking: |e| hovers at a floor of {format_length(floor.median)} (median of the last "
            f"{_seconds(floor.seconds)}, peaks {format_length(floor.peak)}), not zero: {floor.cause}"
        )
    if f.settled_at is None:
        return f"tracking: |e| = {format_length(f.final_error)} at {_seconds(f.t_end)}, not below 1 mm"
    when = "throughout" if f.settled_at <= 0.0 else f"after {f.settled_at:.1f} s"
    text = f"tracking: |e| < 1 mm {when}"
    if f.lam is not None and f.lam > 0 and f.e0 >= TRACKED_BELOW:
        text += f" (ideal law: 2 % of e0 at 5.83/λ = {float(ideal_settling_time(f.lam)):.1f} s)"
    return text


def _contact(f: RunFacts) -> str:
    """A motion the ground cannot carry, with its first finding (docs/physics.md §10)."""
    first = f.contact_lines[0] if f.contact_lines else ""
    if f.tips_at is not None:
        # the report's line starts "tips at t = ...: "; the time is said once, here
        detail = first.split(": ", 1)[1] if first.startswith("tips at") and ": " in first else first
        head = f"robot would tip at {f.tips_at:.1f} s"
    else:
        # a friction run slid where it had to: its report's demand is what rolling would have needed
        detail, head = first, "rolling would need more grip" if f.plant_slides else "wheel would slide"
    return f"{head}: {detail}" if detail else head


def status_sentence(f: RunFacts) -> str:
    """The status line of a run (see the module docstring); the worst finding comes first."""
    parts: list[str] = []
    if f.status in STOP_CAUSES:
        parts.append(f"stopped at {f.t_end:.1f} s: {STOP_CAUSES[f.status]}")
    elif f.status == "reversed":
        at = f" at {f.reversed_at:.1f} s" if f.reversed_at is not None else ""
        parts.append(f"reversed{at}: drove backwards, where the tracking law does not hold")
    plant = ""
    if f.plant_lines:
        plant = "in the plant: " + ", ".join(f.plant_lines).replace("tau_f", "τ_f").replace("tau_alpha", "τ_α")
    if f.plant_slides and plant:  # what the wheels did comes before what rolling would have needed
        parts.append(plant)
    if not f.feasible:
        parts.append(_contact(f))
    if f.status not in STOP_CAUSES:
        parts.append(_tracking(f))
    if plant and not f.plant_slides:
        parts.append(plant)
    return "; ".join(parts)


def run_report(result: SimulationResult, summary: RunSummary | None = None) -> RunReport:
    """The status line and the settling figures of ``result`` (on the worker: the run's caches are
    warm); ``summary``: its ``summary()`` when the caller has it already."""
    facts = facts_from_result(result, summary)
    lam = facts.lam
    return RunReport(
        headline=status_sentence(facts),
        settling=float(settling_time(result)),
        ideal_settling=float(ideal_settling_time(lam)) if lam is not None and lam > 0 else None,
        e0=facts.e0,
        ok=facts.status == "completed" and facts.feasible,
    )


def status_markdown(report: RunReport, *, large: bool = False) -> str:
    """The status line as the page shows it: "Status:" and the sentence, a warning sign when the run
    stopped, reversed or asked more of the ground than it has; ``large`` for the lecture layout."""
    sign = "" if report.ok else "⚠ "
    text = html.escape(sign + report.headline, quote=False)
    size = "1.35em" if large else "1em"
    return f'<p style="font-size:{size};margin:0"><b>Status:</b> {text}</p>'


def settling_row(report: RunReport) -> tuple[str, str]:
    """The numbers' row: the measured 2 % settling time beside the ideal law's 5.83/λ."""
    pct = f"{SETTLING_FRACTION * 100:g} %"
    if report.e0 < ZERO_BELOW["m"]:
        measured = "no initial error"
    else:
        measured = "not settled" if math.isnan(report.settling) else f"{report.settling:.2f} s"
    if report.ideal_settling is None:
        return (f"{pct} settling time", measured)
    return (f"{pct} settling time", f"{measured} (ideal 5.83/λ = {report.ideal_settling:.2f} s)")
