"""Numbers: peak and final error, peak torques, each wheel's friction demand and tipping (docs/physics.md §10),
and how the run ended: early, backwards, or in a motion the ground cannot carry."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from wmr_core import SimulationResult

from ..status import RunReport, approx_zero, run_report, settling_row, status_markdown
from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..view import RunView

__all__ = ["NumbersPanel", "numbers_markdown", "numbers_report", "status_line", "contact_rows", "robustness_rows"]


def _fmt(v: Any, unit: str) -> str:
    """A figure with its unit; round-off prints as "≈ 0" with the exact value as its hover hint."""
    return approx_zero(v, unit)


def _demand(wheel: dict[str, Any]) -> str:
    """A wheel's peak demand and how long it was above 1: ``"2.4 (above 1 for 65 ms)"``."""
    peak = wheel.get("peak_demand")
    if peak is None:
        return "– (off the ground)"
    text = f"{float(peak):.2f}"
    if wheel.get("first_above") is not None:
        text += f" (above 1 for {_ms(wheel.get('time_above'))} from t = {float(wheel['first_above']):.2f} s)"
    return text


def _ms(seconds: Any) -> str:
    s = float(seconds or 0.0)
    return f"{s * 1e3:.0f} ms" if s < 1.0 else f"{s:.2f} s"


def contact_rows(contact: dict[str, Any]) -> list[tuple[str, str]]:
    """The Numbers rows of ``summary()["contact"]``: each wheel's peak demand (and time above 1), tipping."""
    rows = [(f"Friction \\|F\\|/(μN), {name}", _demand(wheel)) for name, wheel in contact.get("wheels", {}).items()]
    tips_at = contact.get("tips_at")
    tips = "no wheel lifts" if tips_at is None else f"t = {float(tips_at):.2f} s ({contact.get('tipping_wheel')} lifts)"
    return rows + [("Tips at", tips)]


def robustness_rows(robustness: dict[str, Any]) -> list[tuple[str, str]]:
    """The Numbers rows of ``summary()["robustness"]`` (docs/physics.md §11): how long each wheel slid
    (the friction plant) and each torque was saturated (actuator limits); none when nothing happened."""
    rows = []
    for name, wheel in robustness.get("sliding", {}).items():
        if wheel.get("slides"):
            who = "front wheel" if name == "front" else f"{name} rear wheel"
            rows.append((f"Slides, {who}", f"{_ms(wheel.get('time_sliding'))} from t = {float(wheel['first']):.2f} s"))
    if rows:
        rows.append(("Peak lateral slip speed", _fmt(robustness.get("peak_slip_speed"), "m/s")))
    for name, seconds in robustness.get("saturated_time", {}).items():
        if seconds:
            rows.append((f"Saturated {'τ_f' if name == 'tau_f' else 'τ_α'}", _ms(seconds)))
    return rows


def numbers_markdown(
    summary: dict[str, Any], status: str | None = None, extra_rows: Sequence[tuple[str, str]] = ()
) -> str:
    """The Numbers table of a run's ``summary()`` (``extra_rows`` after the errors: the settling
    time) and a line saying how it ended."""
    rows = [
        ("Final error \\|e\\|", _fmt(summary.get("final_error"), "m")),
        ("Peak error \\|e\\|", _fmt(summary.get("peak_error"), "m")),
        *extra_rows,
        ("Peak drive torque τ_f", _fmt(summary.get("peak_tau_f"), "N m")),
        ("Peak steering torque τ_α", _fmt(summary.get("peak_tau_alpha"), "N m")),
    ]
    contact = summary.get("contact")
    if contact:
        rows += contact_rows(contact)
    rows += robustness_rows(summary.get("robustness") or {})
    md = "| | |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    return md + "\n\n" + status_line(summary, status)


def _sentence(line: str) -> str:
    return line[:1].upper() + line[1:]


def status_line(summary: dict[str, Any], status: str | None = None) -> str:
    """How the run ended, in plain words: completed, drove backwards or stopped early, and whether
    the ground could carry the motion (docs/physics.md §10): a run whose wheel would slide or that
    would tip is never a plain success."""
    status = summary.get("status") or status
    reason = str(summary.get("reason") or status or "unknown reason")
    contact = summary.get("contact") or {}
    findings = "; ".join(str(line) for line in contact.get("lines", ()))
    limits = "; ".join(str(line) for line in (summary.get("robustness") or {}).get("lines", ()))
    forbidden = bool(contact) and not contact.get("feasible", True)
    if summary.get("ended_early"):
        head = f"**Ended early:** {reason}"
    elif status == "reversed":
        head = f"**Reversed (ran to the end, outside the law's validity):** {reason}"
    elif forbidden:
        head = "**Ran to the end, but the ground cannot carry this motion.**"
    else:
        head = "Run completed."
    if forbidden:
        kind = "robot would tip" if contact.get("tips_at") is not None else "wheel would slide"
        findings = f"The {kind}: {findings}"
    # one sentence after another ("**...:** reason" gets its full stop; a bold sentence has its own)
    text = head
    for sentence in (findings, f"In the plant: {limits}" if limits else ""):
        if sentence:
            text = f"{text if text.endswith('**') else text.rstrip('.') + '.'} {_sentence(sentence)}"
    return text if text == head else text + "."


def numbers_report(result: SimulationResult) -> RunReport:
    """The status line (:func:`app.status.run_report`) and the Numbers markdown with the 2 % settling
    time beside 5.83/λ, of one run; computed on the session's worker, where the run's caches are warm."""
    summary = result.summary()
    report = run_report(result, summary)
    numbers = numbers_markdown(summary, result.status, extra_rows=[settling_row(report)])
    return dataclasses.replace(report, numbers=numbers)


class NumbersPanel(Panel):
    """The status line (top of the controls, kept in the lecture layout) and the run's numbers.

    The session hands each published run's :class:`~app.status.RunReport` to :meth:`show_report`;
    a view without one (:meth:`show`) shows the numbers prepared with the view."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        self.status = ctx.gui.add_markdown("**Status:** computing…")
        self.headline = ""
        self.report: RunReport | None = None
        self._fresh_report = False  # show_report() ran for the run show() is about to get
        self._lecture = False
        with ctx.gui.add_folder("Numbers") as self.folder:
            self.markdown = ctx.gui.add_markdown("_no run yet_")

    def show(self, view: RunView) -> None:
        """The numbers prepared with the view, for a run that came without a report (the session
        shows each run's report just before, so its table, with the settling time, is not resent)."""
        if self._fresh_report:
            self._fresh_report = False
            return
        self.markdown.content = view.numbers

    def show_report(self, report: RunReport) -> None:
        """Show a run's status line and numbers (inside the run's atomic group, before :meth:`show`)."""
        self.headline = report.headline
        self.report = report
        self._fresh_report = True
        self.status.content = status_markdown(report, large=self._lecture)
        if report.numbers:
            self.markdown.content = report.numbers

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps the status line, larger, and hides the numbers table (a debugging view)."""
        self._lecture = on
        self.folder.visible = not on
        if self.report is not None:
            self.status.content = status_markdown(self.report, large=on)
