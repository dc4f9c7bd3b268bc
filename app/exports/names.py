"""File names that say what a run is: ``circle-R2-lam2-tab3-run1.csv``.

The name carries the trajectory kind with its defining size (a circle's radius, a spline's number
of waypoints), the controller's λ where it has one, the tab (the viser client id, unique per server)
and the tab's run number, so neither two runs of one tab nor two tabs running the same scenario
share a name, and a folder of downloads reads as a list of runs. The CLI has no tab: its names
leave the tab out (``circle-R2-lam2.csv``).
"""

from __future__ import annotations

import re

from wmr_core import Scenario

__all__ = ["run_stem", "run_file_name"]


def _num(value: float) -> str:
    """``2.0 -> "2"``, ``0.5 -> "0p5"``, ``-1.5 -> "m1p5"``: a number safe in a file name."""
    text = f"{float(value):g}"
    return text.replace("-", "m").replace(".", "p").replace("+", "")


def run_stem(scenario: Scenario, run: int | None = None, tab: int | None = None) -> str:
    """The name of a run without extension, e.g. ``circle-R2-lam2-tab3-run1``.

    Parameters
    ----------
    scenario : Scenario
        The run's scenario.
    run : int, optional
        The run's number in its tab; omitted from the name when None.
    tab : int, optional
        The tab that made the run (its client id); omitted from the name when None.
    """
    traj = scenario.trajectory
    parts = [str(traj.kind)]
    radius = getattr(traj, "radius", None)
    waypoints = getattr(traj, "waypoints", None)
    if radius is not None:
        parts.append(f"R{_num(radius)}")
    elif waypoints is not None:
        parts.append(f"{len(waypoints)}wp")
    lam = scenario.controller.ideal_lambda()
    kind = str(getattr(scenario.controller, "kind", ""))
    if lam is not None:
        parts.append(f"lam{_num(lam)}")
    elif kind:
        parts.append(kind)
    if tab is not None:
        parts.append(f"tab{int(tab)}")
    if run is not None:
        parts.append(f"run{int(run)}")
    return re.sub(r"[^A-Za-z0-9_-]+", "_", "-".join(parts))


def run_file_name(scenario: Scenario, run: int | None, suffix: str, tab: int | None = None) -> str:
    """``run_stem(scenario, run, tab) + suffix`` where ``suffix`` is e.g. ``".csv"`` or ``"-plots.png"``."""
    return run_stem(scenario, run, tab) + suffix
