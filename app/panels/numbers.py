"""Numbers: peak and final error, peak torques, and why a run ended early or drove backwards."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..view import RunView


def _fmt(v: Any, unit: str) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    if not math.isfinite(v):
        return "not finite"
    return f"{v:.4g} {unit}"


def numbers_markdown(summary: dict[str, Any], status: str | None = None) -> str:
    """The Numbers table of a run's ``summary()`` and a line saying how it ended."""
    rows = [
        ("Final error \\|e\\|", _fmt(summary.get("final_error"), "m")),
        ("Peak error \\|e\\|", _fmt(summary.get("peak_error"), "m")),
        ("Peak drive torque τ_f", _fmt(summary.get("peak_tau_f"), "N m")),
        ("Peak steering torque τ_α", _fmt(summary.get("peak_tau_alpha"), "N m")),
    ]
    md = "| | |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    return md + "\n\n" + _status_line(summary, status)


def _status_line(summary: dict[str, Any], status: str | None) -> str:
    """How the run ended, in plain words: completed, drove backwards, or stopped early."""
    status = summary.get("status") or status
    reason = summary.get("reason") or status or "unknown reason"
    if summary.get("ended_early"):
        return f"**Ended early:** {reason}"
    if status == "reversed":
        return f"**Reversed (ran to the end, outside the law's validity):** {reason}"
    return "Run completed."


class NumbersPanel(Panel):
    """The run's numbers (:func:`numbers_markdown`, prepared with the view)."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        with ctx.gui.add_folder("Numbers"):
            self.markdown = ctx.gui.add_markdown("_no run yet_")

    def show(self, view: RunView) -> None:
        self.markdown.content = view.numbers
