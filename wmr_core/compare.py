"""Controllers side by side (docs/physics.md §12): the compared controllers on one scenario, and fair metrics.

:func:`compare` runs the registered controllers that declare themselves compared (:data:`COMPARED`:
the tracking law, the paper's open-loop route, pure pursuit and Stanley, and any kind registered
later) on the same scenario (same vehicle, reference, start, plant and control rate; each
controller's own gains at their defaults) and measures each at the point it regulates (its class's
``regulated`` and ``regulated_offset()``) and at the mass centre c:

* ``xte_reg``: the signed distance of the regulated point from the path (> 0 left of the direction of travel);
* ``xte_c``: the same for the mass centre c (the paper's point);
* ``timing``: the arc length of c's nearest path point minus that of r_d(t), s(c) − s_d(t) [m] (> 0 ahead);
* the peak torques and the peak friction demand (``result.contact.peak_demand``).

The distances come from the trajectory's own path table and the kernel's own search
(:func:`wmr_core.controllers.geometric.trace_points`); s_d(t) from the trajectory's arc length.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .controllers import CONTROLLERS
from .controllers.geometric import path_table_for, trace_points
from .errors import ScenarioError, describe_error
from .results import SimulationResult
from .scenario import Scenario
from .simulation import simulate

__all__ = [
    "COMPARED",
    "REGULATED",
    "Trace",
    "Comparison",
    "scenario_for",
    "trace",
    "metrics",
    "compare",
    "table_csv",
    "format_table",
    "add_compare_arguments",
    "run_compare",
]

#: The controllers compared, in the table's order: the registered kinds whose class says
#: ``compared`` (read from :data:`~wmr_core.controllers.CONTROLLERS` on every access).
COMPARED = CONTROLLERS.selection(lambda cls: cls.compared)

#: The point each controller regulates, in words (each class's ``regulated``, read live).
REGULATED = CONTROLLERS.view(lambda cls: cls.regulated)

#: The metrics table's columns (name, unit).
COLUMNS = (
    ("controller", ""),
    ("status", ""),
    ("regulated point", ""),
    ("xte_reg rms", "mm"),
    ("xte_reg final", "mm"),
    ("xte_c final", "mm"),
    ("xte_c max", "mm"),
    ("timing final", "m"),
    ("timing max", "m"),
    ("peak |tau_f|", "N m"),
    ("peak |tau_alpha|", "N m"),
    ("peak friction demand", ""),
)


@dataclass(frozen=True)
class Trace:
    """What a run did relative to the path, at every recorded instant.

    Attributes
    ----------
    regulated : ndarray, shape (N, 2)
        The regulated point.
    xte_reg, xte_c : ndarray, shape (N,)
        Signed distance from the path of the regulated point and of c [m] (> 0 left).
    timing : ndarray, shape (N,)
        s(c) − s_d(t) [m].
    lookahead : ndarray, shape (N, 2)
        Pure pursuit's look-ahead point (NaN for the other controllers).
    """

    regulated: np.ndarray
    xte_reg: np.ndarray
    xte_c: np.ndarray
    timing: np.ndarray
    lookahead: np.ndarray


@dataclass(frozen=True)
class Comparison:
    """One controller's run, its trace and its metrics row."""

    kind: str
    result: SimulationResult
    trace: Trace
    metrics: dict[str, float | str]


def scenario_for(scenario: Scenario, kind: str) -> Scenario:
    """``scenario`` with the controller ``kind`` at its default gains (the same rate and model);
    the scenario's own controller is kept when it is of that kind."""
    if scenario.controller.kind == kind:
        return scenario
    ctrl = scenario.controller
    config = CONTROLLERS.create(kind, rate_hz=ctrl.rate_hz, model=ctrl.model)
    return scenario.model_copy(update={"controller": config})


def trace(result: SimulationResult) -> Trace:
    """The run's :class:`Trace` (docs/physics.md §12 "Metrics"): the controller says where its
    regulated point is and whether it has a look-ahead point."""
    scenario = result.scenario
    ctrl = scenario.controller
    table = path_table_for(scenario)
    states = np.ascontiguousarray(result.state)
    offset = float(ctrl.regulated_offset(scenario.vehicle))
    look = ctrl.look_ahead()
    look0, look_v = (0.0, 0.0) if look is None else (float(look[0]), float(look[1]))
    reg = np.empty((states.shape[0], 6))
    trace_points(table, offset, look is not None, look0, look_v, states, reg)
    at_c = np.empty((states.shape[0], 6))
    trace_points(table, 0.0, False, 0.0, 0.0, states, at_c)
    s_d = scenario.trajectory.arc_length(result.t)
    return Trace(reg[:, :2].copy(), reg[:, 3].copy(), at_c[:, 3].copy(), at_c[:, 2] - s_d, reg[:, 4:6].copy())


def _peak(a: np.ndarray) -> float:
    finite = a[np.isfinite(a)]
    return float(np.max(np.abs(finite))) if finite.size else float("nan")


def metrics(result: SimulationResult, tr: Trace) -> dict[str, float | str]:
    """The metrics row of one run (columns of :data:`COLUMNS`; distances in mm, timing in m)."""
    kind = result.scenario.controller.kind
    return {
        "controller": kind,
        "status": result.status,
        "regulated point": REGULATED.get(kind, "?"),
        "xte_reg rms": 1e3 * float(np.sqrt(np.nanmean(tr.xte_reg**2))),
        "xte_reg final": 1e3 * float(tr.xte_reg[-1]),
        "xte_c final": 1e3 * float(tr.xte_c[-1]),
        "xte_c max": 1e3 * _peak(tr.xte_c),
        "timing final": float(tr.timing[-1]),
        "timing max": _peak(tr.timing),
        "peak |tau_f|": _peak(result.tau[:, 0]),
        "peak |tau_alpha|": _peak(result.tau[:, 1]),
        "peak friction demand": float(result.contact.peak_demand),
    }


def compare(scenario: Scenario, kinds: Sequence[str] = COMPARED) -> list[Comparison]:
    """Run each controller of ``kinds`` on ``scenario``; one :class:`Comparison` each, in order."""
    out = []
    for kind in kinds:
        result = simulate(scenario_for(scenario, kind))
        tr = trace(result)
        out.append(Comparison(kind, result, tr, metrics(result, tr)))
    return out


def _header() -> list[str]:
    return [f"{name} [{unit}]" if unit else name for name, unit in COLUMNS]


def _cell(value: float | str) -> str:
    return value if isinstance(value, str) else f"{value:.4g}"


def table_csv(rows: list[dict[str, float | str]]) -> str:
    """The metrics table as CSV (one header line with units)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_header())
    for row in rows:
        writer.writerow([_cell(row[name]) for name, _ in COLUMNS])
    return buf.getvalue()


def format_table(rows: list[dict[str, float | str]]) -> str:
    """The metrics table as aligned text: one row per metric, one column per controller."""
    names = _header()
    cols = [[_cell(row[name]) for name, _ in COLUMNS] for row in rows]
    width = max(len(n) for n in names)
    col_w = [max(len(v) for v in col) for col in cols]
    lines = []
    for i, name in enumerate(names):
        lines.append("  ".join([name.ljust(width)] + [col[i].rjust(w) for col, w in zip(cols, col_w)]))
    return "\n".join(lines)


#: ``compare --help``'s epilog.
COMPARE_STATUSES = (
    "exit status: 0 the table was printed (and written); 2 invalid input or an output that cannot be "
    "written (one line on stderr names the field or path); 130 interrupted; 141 standard output closed early"
)


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``compare`` subcommand's arguments: the scenario as ``simulate`` takes it (a file, a preset or the default)."""
    from .presets import PRESETS

    parser.add_argument(
        "scenario",
        nargs="?",
        type=Path,
        help="scenario JSON file (default: the lab's default scenario); its controller is replaced by each compared one",
    )
    parser.add_argument("--preset", choices=PRESETS.names(), help=PRESETS.help_text())
    parser.add_argument("--out", "-o", metavar="FILE.csv", help="also write the metrics table as CSV to this file")


def run_compare(args: argparse.Namespace) -> int:
    """``compare [SCENARIO.json | --preset NAME] [--out table.csv]``: print the table; 0, or 2 for bad input."""
    from .cli_common import base_scenario, check_output, write_stdout

    try:
        if args.out:
            if Path(args.out).suffix.lower() != ".csv":
                raise ScenarioError("--out", f"extension must be .csv, got '{Path(args.out).suffix or 'none'}'")
            check_output(args.out)
        scenario = base_scenario(args)
        comparisons = compare(scenario)
    except (ScenarioError, ValidationError, ValueError) as exc:  # ScenarioFileError is a ValueError
        print(f"wmr-lab: cannot compare: {describe_error(exc)}", file=sys.stderr)
        return 2
    rows = [c.metrics for c in comparisons]
    write_stdout(format_table(rows) + "\n")
    if args.out:
        try:
            Path(args.out).write_text(table_csv(rows), encoding="utf-8")
        except OSError as exc:
            print(f"wmr-lab: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
