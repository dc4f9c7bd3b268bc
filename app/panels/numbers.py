"""Numbers: peak and final error, peak torques, and why a run ended early."""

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
    if summary.get("ended_early"):
        md += f"\n\n**Ended early:** {summary.get('reason') or status or 'unknown reason'}"
    else:
        md += "\n\nRun completed."
    return md


class NumbersPanel:
    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Numbers"):
            self.markdown = gui.add_markdown("_no run yet_")

    def show(self, text: str) -> None:
        self.markdown.content = text
