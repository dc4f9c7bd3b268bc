"""The ``Run`` marker: the text a tab's ``Run`` field (and a follower's ``Presenter run`` field)
shows once every update of a run is on screen. Tools and tests parse it
(``labharness.viser_ws.parse_run_marker``), so it is written in this one place."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from wmr_core import Scenario

__all__ = ["marker_lam", "run_marker"]


def run_marker(n: int, lam: float) -> str:
    """The ``Run`` field's text once run ``n`` is on screen (tools and tests parse it)."""
    return f"#{n} λ={lam:g}"


def marker_lam(scenario: Scenario) -> float:
    """λ for the Run marker: the controller's designed pole (``ideal_lambda()``), 0 for a
    controller without one (pure pursuit, Stanley)."""
    lam = scenario.controller.ideal_lambda()
    return 0.0 if lam is None else float(lam)
