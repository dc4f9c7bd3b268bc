"""The pinned runs' table: λ, the 2 % settling time against the ideal 5.83/λ, the peak torques and
a ⚠ for a run the ground cannot carry, one row per run on screen; pure, no viser.

Each run's figures (:class:`RunRow`) are made once, with its view (:func:`app.views.run.prepare_view`),
from the sweep metrics the rest of the lab reports (:mod:`wmr_core.sweep.metrics`); the table
(:func:`run_table_markdown`) names each run as the legends do (:mod:`app.views.run_names`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from wmr_core import SimulationResult
from wmr_core.sweep.metrics import ideal_settling_time, peak_tau_alpha, peak_tau_f, settling_time

__all__ = ["RunRow", "run_row", "run_table_markdown"]


@dataclass(frozen=True)
class RunRow:
    """One run's figures: λ (None: the controller designs none), the measured 2 % settling time and
    the ideal law's 5.83/λ [s] (nan / None: never settled / no λ), the peak |τ_f| and |τ_α| [N m],
    and ``warning``: why the run is not one the robot can drive (``""``: it is)."""

    lam: float | None
    settling: float
    ideal_settling: float | None
    peak_tau_f: float
    peak_tau_alpha: float
    warning: str = ""

    @property
    def feasible(self) -> bool:
        return not self.warning


def _warning(result: SimulationResult) -> str:
    """``"tips"``, ``"slides"``, ``"stopped"`` (ended early) or ``""`` (docs/physics.md §10)."""
    contact = result.contact
    if contact.tips_at is not None:
        return "tips"
    if not contact.feasible:
        return "slides"
    return "stopped" if result.ended_early else ""


def run_row(result: SimulationResult) -> RunRow:
    """The :class:`RunRow` of one run, recomputed from its recorded series."""
    lam = result.scenario.controller.ideal_lambda()
    ideal = float(ideal_settling_time(lam)) if lam is not None and lam > 0 else None
    return RunRow(lam, settling_time(result), ideal, peak_tau_f(result), peak_tau_alpha(result), _warning(result))


def _num(v: float | None, unit: str = "", digits: int = 3) -> str:
    if v is None:
        return "–"
    if not math.isfinite(v):
        return "not settled"
    text = f"{v:.{digits}g}"
    if "e" in text:  # no 1.1e+04 in a lecture: a plain number
        text = f"{v:,.0f}" if abs(v) >= 1 else f"{v:.6f}".rstrip("0")
    return f"{text} {unit}".strip()


def run_table_markdown(rows: Sequence[tuple[str, RunRow]]) -> str:
    """The table of the runs on screen, ``(name, row)`` each (the run on screen first); ``""``
    when there is only one run (nothing to compare)."""
    if len(rows) < 2:
        return ""
    lines = [
        "| run | λ | 2 % settling | 5.83/λ | peak \\|τ_f\\| | peak \\|τ_α\\| | ground |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in rows:
        ground = f"⚠ {r.warning}" if r.warning else "ok"
        lines.append(
            f"| {name.replace('|', '/')} | {_num(r.lam)} | {_num(r.settling, 's')} | {_num(r.ideal_settling, 's')} "
            f"| {_num(r.peak_tau_f, 'N m')} | {_num(r.peak_tau_alpha, 'N m')} | {ground} |"
        )
    return "\n".join(lines)
