"""Headless command line: ``wmr-lab simulate [SCENARIO.json] --out result.csv``.

Runs one closed-loop simulation and prints a short summary (final and peak error, peak torques).
The browser lab's entry point (:mod:`app.cli`) adds this as its ``simulate`` subcommand;
``python -m wmr_core simulate ...`` runs it without the app.

Bad files or values print one clear line on stderr and exit with status 2; a run that ends early
(diverged, steering limit) still writes its output and exits with status 3.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pydantic import ValidationError

from .io import ScenarioFileError, load_scenario, result_to_csv, result_to_json, save_scenario, scenario_json_schema
from .scenario import Scenario
from .simulation import simulate
from .trajectories import CircleTrajectory, LineTrajectory, SplineTrajectory

__all__ = ["add_simulate_arguments", "run_simulate", "add_schema_arguments", "run_schema", "build_parser", "main"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_ENDED_EARLY = 3

_TRAJECTORIES = {"line": LineTrajectory, "circle": CircleTrajectory, "spline": SplineTrajectory}


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``simulate`` subcommand's arguments."""
    parser.add_argument("scenario", nargs="?", type=Path, help="scenario JSON file (default: the lab's default scenario)")
    parser.add_argument("--out", "-o", type=Path, help="write the time series here (.csv, or .json for JSON)")
    parser.add_argument("--trajectory", choices=sorted(_TRAJECTORIES), help="replace the trajectory by this kind with its defaults")
    parser.add_argument("--lam", "--lambda", dest="lam", type=float, help="the controller's λ [1/s]")
    parser.add_argument("--duration", type=float, help="run length [s]")
    parser.add_argument("--controller", choices=["tracking", "open_loop"], help="tracking law (spec §6.2) or the paper's open-loop route")
    parser.add_argument("--rate", type=float, help="control rate [Hz]")
    parser.add_argument("--payload", type=float, help="mass at c unknown to the controller [kg]")
    parser.add_argument("--steering-rate", help="initial steering rate: reference, consistent or a number [rad/s]")
    parser.add_argument("--save-scenario", type=Path, help="also write the scenario that was run as JSON")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario) if args.scenario else Scenario()
    data = scenario.model_dump()
    if args.trajectory:
        data["trajectory"] = _TRAJECTORIES[args.trajectory]().model_dump()
    controller = data["controller"]
    for key, value in (("lam", args.lam), ("kind", args.controller), ("rate_hz", args.rate)):
        if value is not None:
            controller[key] = value
    if args.duration is not None:
        data["duration"] = args.duration
    if args.payload is not None:
        data["payload"] = args.payload
    if args.steering_rate is not None:
        rate = args.steering_rate
        try:
            rate = float(rate)
        except ValueError:
            pass
        data["initial"]["steering_rate"] = rate
    return Scenario.model_validate(data)


def _format_summary(summary: dict) -> str:
    lines = [
        f"status          {summary['status']}" + (f" ({summary['reason']})" if summary["reason"] else ""),
        f"simulated       {summary['t_end']:.3f} s, {summary['samples']} samples, {summary['wall_time'] * 1e3:.1f} ms wall",
        f"final |e|       {summary['final_error']:.6g} m",
        f"peak |e|        {summary['peak_error']:.6g} m",
        f"peak |tau_f|    {summary['peak_tau_f']:.6g} N m",
        f"peak |tau_a|    {summary['peak_tau_alpha']:.6g} N m",
        f"peak |alpha|    {summary['peak_alpha']:.6g} rad",
    ]
    return "\n".join(lines)


def run_simulate(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; returns the exit status."""
    try:
        scenario = _scenario_from_args(args)
        result = simulate(scenario)
    except ScenarioFileError as exc:
        print(f"wmr-lab: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValidationError as exc:
        errors = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()[:8])
        print(f"wmr-lab: invalid value: {errors}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:  # ReferenceInvalid, PaperModelError, budgets
        print(f"wmr-lab: cannot run this scenario: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        if args.out:
            text = result_to_json(result) if args.out.suffix.lower() == ".json" else result_to_csv(result)
            args.out.write_text(text, encoding="utf-8")
        if args.save_scenario:
            save_scenario(scenario, args.save_scenario)
    except OSError as exc:
        print(f"wmr-lab: cannot write output: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    summary = result.summary()
    print(json.dumps(summary, indent=2) if args.json else _format_summary(summary))
    if args.out:
        print(f"wrote {args.out}", file=sys.stderr)
    return EXIT_ENDED_EARLY if result.ended_early else EXIT_OK


def add_schema_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``schema`` subcommand's arguments."""
    parser.add_argument("--out", "-o", type=Path, help="write the schema here instead of stdout")


def run_schema(args: argparse.Namespace) -> int:
    """Print (or write) the JSON Schema of scenario files."""
    text = json.dumps(scenario_json_schema(), indent=2)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")
    else:
        print(text)
    return EXIT_OK


def build_parser(prog: str = "python -m wmr_core") -> argparse.ArgumentParser:
    """The headless parser (``simulate`` and ``schema``)."""
    parser = argparse.ArgumentParser(prog=prog, description="WMR Trajectory Lab, headless.")
    sub = parser.add_subparsers(dest="command", required=True)
    add_simulate_arguments(sub.add_parser("simulate", help="run one closed-loop simulation"))
    add_schema_arguments(sub.add_parser("schema", help="print the JSON Schema of scenario files"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_simulate(args) if args.command == "simulate" else run_schema(args)
