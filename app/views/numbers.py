"""The run's figures as markdown: the Numbers table and a preset's paper-vs-simulation table; pure, no viser.

The Numbers table (:func:`numbers_markdown`) reads the run's typed
:class:`~wmr_core.RunSummary`: peak and final error, peak torques, each wheel's friction demand and
tipping (docs/physics.md §10), how long a wheel slid or a torque saturated (§11), then the ground's
and the plant's findings in words. How the run went, in one sentence, is the status line's
(:func:`app.views.status.status_sentence`): the table gives the figures and the simulation's own reason
for a run that ended early or drove backwards, never a second verdict.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from wmr_core import RunSummary, SimulationResult
from wmr_core.contact import ContactReport, WheelContact
from wmr_core.presets import Preset
from wmr_core.summary import RobustnessSummary

from .status import RunReport, approx_zero, run_report, settling_row

__all__ = [
    "numbers_markdown",
    "numbers_report",
    "findings_text",
    "contact_rows",
    "robustness_rows",
    "comparison_markdown",
]


def _demand(wheel: WheelContact) -> str:
    """A wheel's peak demand and how long it was above 1: ``"2.4 (above 1 for 65 ms from t = 0.10 s)"``."""
    if not math.isfinite(wheel.min_load):
        return "not known (no loads computed)"
    if not math.isfinite(wheel.peak_demand):
        return "– (off the ground)"
    text = f"{wheel.peak_demand:.2f}"
    if wheel.first_above is not None:
        text += f" (above 1 for {_ms(wheel.time_above)} from t = {wheel.first_above:.2f} s)"
    return text


def _ms(seconds: float) -> str:
    s = float(seconds)
    return f"{s * 1e3:.0f} ms" if s < 1.0 else f"{s:.2f} s"


def contact_rows(contact: ContactReport) -> list[tuple[str, str]]:
    """The Numbers rows of the ground's report: each wheel's peak demand (and time above 1), tipping."""
    rows = [(f"Friction \\|F\\|/(μN), {w.wheel}", _demand(w)) for w in contact.wheels]
    tips_at = contact.tips_at
    if not contact.known:
        tips = "not known (no loads computed)"
    elif tips_at is None:
        tips = "no wheel lifts"
    else:
        tips = f"t = {tips_at:.2f} s ({contact.tipping_wheel} lifts)"
    return rows + [("Tips at", tips)]


def robustness_rows(robustness: RobustnessSummary) -> list[tuple[str, str]]:
    """The Numbers rows of what the plant did (docs/physics.md §11): how long each wheel slid (the
    friction plant) and each torque was saturated (actuator limits); none when nothing happened."""
    rows = []
    for name, wheel in robustness.sliding.items():
        if wheel.slides and wheel.first is not None:
            who = "front wheel" if name == "front" else f"{name} rear wheel"
            rows.append((f"Slides, {who}", f"{_ms(wheel.time_sliding)} from t = {wheel.first:.2f} s"))
    if rows:
        rows.append(("Peak lateral slip speed", approx_zero(robustness.peak_slip_speed, "m/s")))
    for name, seconds in robustness.saturated_time.items():
        if seconds:
            rows.append((f"Saturated {'τ_f' if name == 'tau_f' else 'τ_α'}", _ms(seconds)))
    return rows


def _sentence(line: str) -> str:
    return line[:1].upper() + line[1:]


def findings_text(summary: RunSummary) -> str:
    """The ground's findings (docs/physics.md §10) and the plant's (§11) in words, as sentences:
    ``"Within friction: peak demand 0.62 ...; no wheel lifts. In the plant: tau_f saturated for 2.30 s."``"""
    ground = "; ".join(summary.contact.summary_lines())
    plant = "; ".join(summary.robustness.lines)
    sentences = ([_sentence(ground)] if ground else []) + ([f"In the plant: {plant}"] if plant else [])
    return " ".join(f"{sentence}." for sentence in sentences)


def _cell(text: str) -> str:
    """Words in a table cell: a bar (the reason's ``|alpha|``) would end the cell early."""
    return text.replace("|", "\\|")


def _torque(peak: float) -> str:
    """A peak torque, or what is known of it: a run stopped at its first sample computed none."""
    return approx_zero(peak, "N m") if math.isfinite(peak) else "not known (the run took no step)"


def numbers_markdown(summary: RunSummary, extra_rows: Sequence[tuple[str, str]] = ()) -> str:
    """The Numbers table of a run's summary (``extra_rows`` after the errors: the settling time)
    and its findings in words (:func:`findings_text`). A run that ended early or drove backwards
    gets the simulation's reason as its first row."""
    rows: list[tuple[str, str]] = []
    if summary.ended_early:
        rows.append(("Ended early", _cell(summary.reason or summary.status)))
    elif summary.status == "reversed":
        rows.append(("Reversed", _cell(summary.reason or summary.status)))
    rows += [
        ("Final error \\|e\\|", approx_zero(summary.final_error, "m")),
        ("Peak error \\|e\\|", approx_zero(summary.peak_error, "m")),
        *extra_rows,
        ("Peak drive torque τ_f", _torque(summary.peak_tau_f)),
        ("Peak steering torque τ_α", _torque(summary.peak_tau_alpha)),
        *contact_rows(summary.contact),
        *robustness_rows(summary.robustness),
    ]
    md = "| | |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    findings = findings_text(summary)
    return md + ("\n\n" + findings if findings else "")


def numbers_report(result: SimulationResult) -> RunReport:
    """The status line (:func:`app.views.status.run_report`) and the Numbers markdown with the 2 % settling
    time beside 5.83/λ, of one run; computed on the session's worker, where the run's caches are warm."""
    summary = result.summary()
    report = run_report(result, summary)
    numbers = numbers_markdown(summary, extra_rows=[settling_row(report)])
    return dataclasses.replace(report, numbers=numbers)


def comparison_markdown(preset: Preset, result: SimulationResult) -> str:
    """What ``preset`` shows, the paper's torques beside the simulated ones (if it has them) and the run's status."""
    text = f"**{preset.title}**: {preset.shows}\n\n"
    if preset.paper_torques is not None:
        tau = np.asarray(result.tau, dtype=float)
        n = len(tau)
        core = tau[n // 10 :] if n > 10 else tau  # skip the first 10 % (start-up transient)
        sim_f = float(np.median(core[:, 0])) if n else float("nan")
        sim_a = float(np.max(np.abs(core[:, 1]))) if n else float("nan")
        pf, pa = preset.paper_torques
        text += (
            "| | paper | simulated |\n|---|---|---|\n"
            f"| τ_f [N m] | {pf:.3g} | {approx_zero(sim_f, '')} (median) |\n"
            f"| τ_α [N m] | {pa:.3g} | {approx_zero(sim_a, '', digits=3)} (max abs) |\n\n"
        )
    return text + f"Run status: {result.status}" + (f" ({result.reason})" if result.reason else "")
