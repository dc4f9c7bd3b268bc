"""Numbers: peak and final error, peak torques, and why a run ended early or drove backwards."""

from __future__ import annotations

import math

import viser


def _fmt(v, unit: str) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    if not math.isfinite(v):
        return "not finite"
    return f"{v:.4g} {unit}"


def numbers_markdown(summary: dict, status: str | None = None) -> str:
    rows = [
        ("Final error \\|e\\|", _fmt(summary.get("final_error"), "m")),
        ("Peak error \\|e\\|", _fmt(summary.get("peak_error"), "m")),
        ("Peak drive torque τ_f", _fmt(summary.get("peak_tau_f"), "N m")),
        ("Peak steering torque τ_α", _fmt(summary.get("peak_tau_alpha"), "N m")),
    ]
    md = "| | |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    return md + "\n\n" + _status_line(summary, status)


def _status_line(summary: dict, status: str | None) -> str:
    """How the run ended, in plain words: completed, drove backwards, or stopped early."""
    status = summary.get("status") or status
    reason = summary.get("reason") or status or "unknown reason"
    if summary.get("ended_early"):
        return f"**Ended early:** {reason}"
    if status == "reversed":
        return f"**Reversed (ran to the end, outside the law's validity):** {reason}"
    return "Run completed."


class NumbersPanel:
    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Numbers"):
            self.markdown = gui.add_markdown("_no run yet_")

    def show(self, text: str) -> None:
        self.markdown.content = text
