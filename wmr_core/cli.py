"""Headless command line: ``wmr-lab simulate [SCENARIO.json | --preset NAME] --out result.csv``.

Runs one closed-loop simulation and prints a short summary (final and peak error, peak torques).
The run starts from a scenario file, a preset (:data:`wmr_core.presets.PRESETS`) or the default
scenario; the flags then change single fields. ``--trajectory`` and ``--preset`` offer the
registered kinds and presets (:data:`wmr_core.trajectories.TRAJECTORIES`), read when the parser
is built.
``--plant`` picks the plant model (rigid or friction, :data:`wmr_core.plants.PLANTS`); ``--mu`` and ``--h``
set the contact parameters, ``--tau-f-max``, ``--tau-alpha-max``, ``--steering-rate-max``, the
``--noise-*`` flags and ``--seed`` the actuator limits and sensor noise (docs/physics.md §10, §11). The
summary then also says where a wheel slid and how long an actuator saturated.

The browser lab's entry point (:mod:`app.server.lab.cli`) adds this as its ``simulate`` subcommand;
``python -m wmr_core simulate ...`` runs it without the app.

``--out`` takes a ``.csv`` or ``.json`` file, or ``-`` for CSV on standard output (the summary then
goes to standard error, so the CSV can be piped); ``run.html`` (a standalone replay), ``run.gif``,
``run.mp4`` and ``plots.png`` / ``plots.svg`` (the charts) are made by a :class:`MediaWriter` that
the lab's app registers (:func:`register_media_writer`, done by ``wmr-lab``): the library never
imports the app, so ``python -m wmr_core`` refuses them in one line naming ``wmr-lab simulate``.
mp4, png and svg need the ``media`` extra: without it the command exits with status 2 and one
line saying what to install. ``--every K`` or ``--rate-out HZ`` decimate the CSV.

Exit statuses
-------------
0
    The run completed (or the schema was printed).
2
    Invalid input: a file that cannot be read (at most 1 MB of it is read), a value out of range,
    an option that does not apply to the chosen controller kind, an unknown ``--out`` extension,
    an output that cannot be written (a file is checked before the run starts; standard output
    when it is written, ``> /dev/full``). One line on stderr names the field or the path.
3
    The run did not complete as a valid run (its status is not ``completed``: it diverged, hit
    the steering limit, drove backwards, ...). Its output is still written.
130
    Interrupted (Ctrl+C, or SIGTERM).
141
    Standard output was closed early (``... | head``): the rest is dropped quietly.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from pydantic import ValidationError

from .cli_common import base_scenario, check_output, write_stdout
from .controllers import CONTROLLERS
from .errors import ScenarioError, describe_error
from .io import (
    ScenarioFileError,
    decimation_step,
    result_to_csv,
    result_to_json,
    save_scenario,
    scenario_json_schema,
)
from .plants import PLANTS
from .presets import PRESETS
from .results import SimulationResult
from .scenario import Scenario
from .simulation import simulate
from .summary import RunSummary
from .trajectories import TRAJECTORIES

__all__ = [
    "MediaWriter",
    "register_media_writer",
    "add_simulate_arguments",
    "run_simulate",
    "add_schema_arguments",
    "run_schema",
    "build_parser",
    "main",
    "run_quietly",
    "check_output",
    "write_stdout",
    "switch_controller",
    "output_format",
    "EXIT_STATUSES",
]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NOT_COMPLETED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for Ctrl+C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a reader that left early

#: ``--out`` suffixes and what they write; ``-`` is CSV on standard output. html/gif/mp4/png/svg are
#: made by the registered :class:`MediaWriter` (the app's exports; mp4, png and svg need the ``media`` extra).
OUTPUT_FORMATS = {
    ".csv": "csv",
    ".json": "json",
    ".html": "html",
    ".gif": "gif",
    ".mp4": "mp4",
    ".png": "png",
    ".svg": "svg",
}
#: The formats written as bytes by the registered :class:`MediaWriter`.
MEDIA_FORMATS = frozenset({"html", "gif", "mp4", "png", "svg"})


class MediaWriter(Protocol):
    """What writes the media ``--out`` formats (:data:`MEDIA_FORMATS`): the lab's app registers
    its exports (``app/server/cli.py``); the library has none of its own."""

    def missing(self, fmt: str) -> str | None:
        """None when ``fmt`` can be written here, else what to install for it (one line)."""
        ...

    def write(self, fmt: str, result: SimulationResult) -> bytes:
        """The file's bytes."""
        ...


_media_writer: MediaWriter | None = None


def register_media_writer(writer: MediaWriter | None) -> None:
    """Let ``simulate --out`` write the media formats with ``writer`` (None: none again)."""
    global _media_writer
    _media_writer = writer


def _media_missing(fmt: str) -> str | None:
    """Why ``fmt`` cannot be written by this command, or None."""
    if _media_writer is None:
        return (
            f"{fmt} files are made by the lab's app: run 'wmr-lab simulate' with the same options "
            "('python -m wmr_core simulate' writes .csv and .json)"
        )
    return _media_writer.missing(fmt)


STDOUT = "-"

#: The ``--help`` epilog; the module docstring says the same at more length.
EXIT_STATUSES = (
    "exit status: 0 the run completed; 2 invalid input, or an output that cannot be written "
    "(one line on stderr names the field or path; files are checked before the run); "
    "3 the run did not complete as a valid run (status other than 'completed'; output still written); "
    "130 interrupted (Ctrl+C or SIGTERM); 141 standard output closed early"
)


#: The flags that set one number of the scenario (docs/physics.md §10, §11): flag -> (section, field, help).
#: A value out of range gets the scenario's own one-line error naming ``section.field``.
_FIELD_FLAGS: dict[str, tuple[str, str, str]] = {
    "--mu": ("vehicle", "mu", "friction coefficient of every wheel (mu_front/mu_rear still override)"),
    "--h": ("vehicle", "h", "height of the mass centre above the ground [m]"),
    "--tau-f-max": ("robustness", "tau_f_max", "drive torque limit |τ_f| applied in the plant [N m]"),
    "--tau-alpha-max": ("robustness", "tau_alpha_max", "steering torque limit |τ_α| applied in the plant [N m]"),
    "--steering-rate-max": ("robustness", "steering_rate_max", "steering rate limit |α̇| [rad/s]"),
    "--noise-position": ("robustness", "noise_position", "std. dev. of the measured x and y [m]"),
    "--noise-heading": ("robustness", "noise_heading", "std. dev. of the measured heading θ [rad]"),
    "--noise-steering": ("robustness", "noise_steering", "std. dev. of the measured steering angle α [rad]"),
    "--noise-speed": ("robustness", "noise_speed", "std. dev. of the measured speed u [m/s]"),
    "--noise-steering-rate": ("robustness", "noise_steering_rate", "std. dev. of the measured α̇ [rad/s]"),
}


def _flag_dest(flag: str) -> str:
    """argparse's attribute name of ``flag`` (``--tau-f-max`` -> ``tau_f_max``)."""
    return flag.lstrip("-").replace("-", "_")


def _apply_field_flags(args: argparse.Namespace, data: dict) -> None:
    """Set the plant kind, the contact and robustness numbers and the seed given on the command line, in place."""
    plant = getattr(args, "plant", None)
    if plant is not None and data["plant"].get("kind") != plant:
        data["plant"] = {"kind": plant}  # another kind: its defaults (the same kind keeps its parameters)
    for flag, (section, key, _) in _FIELD_FLAGS.items():
        value = getattr(args, _flag_dest(flag), None)
        if value is not None:
            data[section][key] = value
    if getattr(args, "seed", None) is not None:
        data["robustness"]["seed"] = args.seed


def _controller_help() -> str:
    """``--controller``'s help: every registered kind with the first line of its docstring."""
    kinds = "; ".join(
        f"{kind}: {(CONTROLLERS.get(kind).__doc__ or '').strip().splitlines()[0].rstrip('.')}"
        for kind in CONTROLLERS.kinds()
    )
    text = f"the controller kind ({kinds}). Another kind starts from its defaults, keeping λ, the control rate and the model"
    return text.replace("%", "%%")


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``simulate`` subcommand's arguments."""
    parser.add_argument(
        "scenario", nargs="?", type=Path, help="scenario JSON file (default: the lab's default scenario)"
    )
    parser.add_argument(
        "--out",
        "-o",
        metavar="FILE|-",
        help="write the run here: FILE.csv, FILE.json, or - for CSV on stdout (summary on stderr); "
        "run.html (standalone replay), run.gif, run.mp4 (video), plots.png, plots.svg (charts)",
    )
    parser.add_argument("--every", type=int, help="CSV: keep every k-th sample (and the last)")
    parser.add_argument("--rate-out", type=float, help="CSV: keep about this many samples per second [Hz]")
    parser.add_argument("--preset", choices=PRESETS.names(), help=PRESETS.help_text())
    parser.add_argument(
        "--trajectory", choices=TRAJECTORIES.kinds(), help="replace the trajectory by this kind with its defaults"
    )
    parser.add_argument("--lam", "--lambda", dest="lam", type=float, help="the controller's λ [1/s]")
    parser.add_argument("--duration", type=float, help="run length [s]")
    parser.add_argument("--controller", choices=CONTROLLERS.kinds(), help=_controller_help())
    parser.add_argument("--rate", type=float, help="control rate [Hz]")
    parser.add_argument("--payload", type=float, help="mass at c unknown to the controller [kg]")
    parser.add_argument("--steering-rate", help="initial steering rate: reference, consistent or a number [rad/s]")
    parser.add_argument("--plant", choices=PLANTS.kinds(), help="plant model (docs/physics.md §11) with its defaults")
    for flag, (_, _, help_text) in _FIELD_FLAGS.items():
        parser.add_argument(flag, type=float, help=help_text)
    parser.add_argument("--seed", type=int, help="seed of the sensor noise (same seed: same run)")
    parser.add_argument("--save-scenario", type=Path, help="also write the scenario that was run as JSON")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


#: The steering-rate words ``--steering-rate`` takes besides a number (docs/physics.md §9).
STEERING_RATE_WORDS = ("reference", "consistent")


def switch_controller(controller: dict, kind: str) -> dict:
    """The controller of ``kind`` that replaces ``controller`` (a dump), as the GUI switches it.

    The same kind keeps all its values. Another kind starts from its defaults and keeps the
    values both kinds have (λ, the control rate, the model inside the controller) where the
    new kind accepts them.
    """
    if controller.get("kind") == kind:
        return controller
    cls = CONTROLLERS.get(kind, field="--controller")
    new = cls.model_validate({}).model_dump()  # the kind's defaults (its literal kind included)
    shared = {key: controller[key] for key in new if key != "kind" and key in controller}
    try:
        return cls.model_validate({**new, **shared}).model_dump()
    except ValueError:  # a shared value the new kind does not accept: its defaults
        return new


def _set_controller_option(controller: dict, flag: str, key: str, value: float) -> None:
    """Set ``controller[key]`` from ``flag``; a key the kind does not have is one clear error."""
    kind = controller.get("kind", "")
    cls = CONTROLLERS.get(kind, field="controller.kind")
    if key not in cls.model_fields:
        params = ", ".join(name for name in cls.model_fields if name != "kind")
        raise ScenarioError(
            flag,
            f"does not apply to controller kind '{kind}' (its parameters: {params}; use a scenario file to set them)",
        )
    controller[key] = value


def _steering_rate(text: str) -> str | float:
    """``--steering-rate``'s value: one of :data:`STEERING_RATE_WORDS` or a number (the scenario checks its range)."""
    if text in STEERING_RATE_WORDS:
        return text
    try:
        return float(text)
    except ValueError:
        raise ScenarioError(
            "--steering-rate", f"must be {' or '.join(STEERING_RATE_WORDS)} or a number [rad/s], got {text!r}"
        ) from None


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    data = base_scenario(args).model_dump()
    if args.trajectory:
        data["trajectory"] = TRAJECTORIES.create(args.trajectory).model_dump()
    if args.controller is not None:
        data["controller"] = switch_controller(data["controller"], args.controller)
    for flag, key, value in (("--lam", "lam", args.lam), ("--rate", "rate_hz", args.rate)):
        if value is not None:
            _set_controller_option(data["controller"], flag, key, value)
    if args.duration is not None:
        data["duration"] = args.duration
    if args.payload is not None:
        data["payload"] = args.payload
    if args.steering_rate is not None:
        data["initial"]["steering_rate"] = _steering_rate(args.steering_rate)
    _apply_field_flags(args, data)
    return Scenario.model_validate(data)


def _format_summary(summary: RunSummary) -> str:
    lines = [
        f"status          {summary.status}" + (f" ({summary.reason})" if summary.reason else ""),
        f"simulated       {summary.t_end:.3f} s, {summary.samples} samples, {summary.wall_time * 1e3:.1f} ms wall",
        f"final |e|       {summary.final_error:.6g} m",
        f"peak |e|        {summary.peak_error:.6g} m",
        f"peak |tau_f|    {summary.peak_tau_f:.6g} N m",
        f"peak |tau_a|    {summary.peak_tau_alpha:.6g} N m",
        f"peak |alpha|    {summary.peak_alpha:.6g} rad",
    ]
    contact = summary.contact
    lines.append(f"friction        peak demand {contact.peak_demand:.3g} (1 is the limit μN)")
    lines += [f"  {line}" for line in contact.summary_lines()]
    robustness = summary.robustness.lines
    if robustness:  # sliding (friction plant) and saturated actuators, docs/physics.md §11
        lines.append("robustness")
        lines += [f"  {line}" for line in robustness]
    return "\n".join(lines)


def output_format(out: str) -> str:
    """The format (a value of :data:`OUTPUT_FORMATS`) of an ``--out`` value; raises :class:`ScenarioError` otherwise.

    ``-`` is CSV on standard output. A file's format follows its extension, never a guess:
    writing CSV into ``run.txt`` would hide a typo.
    """
    if out == STDOUT:
        return "csv"
    suffix = Path(out).suffix.lower()
    if suffix in OUTPUT_FORMATS:
        return OUTPUT_FORMATS[suffix]
    known = ", ".join(OUTPUT_FORMATS)
    got = f"'{suffix}'" if suffix else "none"
    raise ScenarioError("--out", f"extension must be one of {known}, or - for CSV on standard output; got {got}")


def _media_bytes(fmt: str, result: SimulationResult) -> bytes:
    """The bytes of a media ``--out``; a writer missing (or its extra) raises :class:`ScenarioError`."""
    missing = _media_missing(fmt)
    if missing or _media_writer is None:
        raise ScenarioError("--out", missing or fmt)
    return _media_writer.write(fmt, result)


def _input_error(exc: BaseException) -> int:
    """Print the one line of an input error; returns :data:`EXIT_BAD_INPUT`."""
    if isinstance(exc, ScenarioFileError):  # already says which file and why
        print(f"wmr-lab: {exc}".replace("\n", " "), file=sys.stderr)
    else:
        print(f"wmr-lab: invalid value: {describe_error(exc)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run_simulate(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; returns the exit status (see the module docstring)."""
    try:
        fmt = output_format(args.out) if args.out else None
        if fmt in MEDIA_FORMATS:
            missing = _media_missing(fmt)
            if missing:  # before the run: say what to install, write nothing
                raise ScenarioError("--out", missing)
        if args.out and args.out != STDOUT:  # before the run: a typo costs no work
            check_output(args.out)
        if args.save_scenario:
            check_output(args.save_scenario, "--save-scenario")
        scenario = _scenario_from_args(args)
        result = simulate(scenario)
        step = decimation_step(result, getattr(args, "every", None), getattr(args, "rate_out", None))
    except (ScenarioFileError, ScenarioError, ValidationError) as exc:
        return _input_error(exc)
    except ValueError as exc:  # ReferenceInvalid, PaperModelError, budgets
        print(f"wmr-lab: cannot run this scenario: {describe_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    to_stdout = args.out == STDOUT
    text = (result_to_json(result) if fmt == "json" else result_to_csv(result, step)) if fmt else None
    target = args.out
    try:
        if fmt in MEDIA_FORMATS:
            text = None
            Path(args.out).write_bytes(_media_bytes(fmt, result))
        elif text is not None and not to_stdout:
            Path(args.out).write_text(text, encoding="utf-8")
        if args.save_scenario:
            target = args.save_scenario
            save_scenario(scenario, args.save_scenario)
    except OSError as exc:
        print(f"wmr-lab: cannot write {target}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:  # a media export that failed (ffmpeg's own error, a frame size)
        print(f"wmr-lab: cannot write {args.out}: {describe_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    summary = result.summary()
    # With the CSV on stdout the summary must not mix into it: it goes to stderr.
    report = sys.stderr if to_stdout else sys.stdout
    if to_stdout and text is not None:
        write_stdout(text)
    print(json.dumps(summary.as_dict(), indent=2) if args.json else _format_summary(summary), file=report)
    if args.out and not to_stdout:
        print(f"wrote {args.out}", file=sys.stderr)
    return EXIT_OK if result.status == "completed" else EXIT_NOT_COMPLETED


def add_schema_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``schema`` subcommand's arguments."""
    parser.add_argument("--out", "-o", type=Path, help="write the schema here instead of stdout")


def run_schema(args: argparse.Namespace) -> int:
    """Print (or write) the JSON Schema of scenario files."""
    text = json.dumps(scenario_json_schema(), indent=2) + "\n"
    if not args.out:
        write_stdout(text)
        return EXIT_OK
    try:
        check_output(args.out)
        args.out.write_text(text, encoding="utf-8")
    except ScenarioError as exc:
        return _input_error(exc)
    except OSError as exc:
        print(f"wmr-lab: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def build_parser(prog: str = "python -m wmr_core") -> argparse.ArgumentParser:
    """The headless parser (``simulate`` and ``schema``)."""
    parser = argparse.ArgumentParser(prog=prog, description="WMR Trajectory Lab, headless.", epilog=EXIT_STATUSES)
    sub = parser.add_subparsers(dest="command", required=True)
    add_simulate_arguments(sub.add_parser("simulate", help="run one closed-loop simulation", epilog=EXIT_STATUSES))
    add_schema_arguments(sub.add_parser("schema", help="print the JSON Schema of scenario files"))
    from .sweep.cli import SWEEP_STATUSES, add_sweep_arguments

    add_sweep_arguments(
        sub.add_parser("sweep", help="run a sweep file: a grid or Monte Carlo of runs", epilog=SWEEP_STATUSES)
    )
    from .compare import COMPARE_STATUSES, add_compare_arguments

    add_compare_arguments(
        sub.add_parser(
            "compare", help="run the four controllers on a scenario, print the metrics table", epilog=COMPARE_STATUSES
        )
    )
    return parser


def run_quietly(command: Callable[[], int]) -> int:
    """Run a command-line ``command`` and return its status, turning the two ways a terminal
    user ends a command early into a quiet exit instead of a traceback.

    Ctrl+C gives :data:`EXIT_INTERRUPTED`. A closed standard output (``... | head``) gives
    :data:`EXIT_BROKEN_PIPE`; as the ``signal`` module's "Note on SIGPIPE" advises, stdout is
    pointed at devnull first, so the interpreter's own flush at exit cannot fail again.
    """
    try:
        status = command()
        sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at exit
        return status
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _drop_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # standard output cannot be written (> /dev/full): the files are handled inside
        where = exc.filename if exc.filename is not None else "standard output"
        print(f"wmr-lab: cannot write {where}: {exc.strerror or exc}", file=sys.stderr)
        _drop_stdout()
        return EXIT_BAD_INPUT


def _drop_stdout() -> None:
    """Point standard output at devnull, so the interpreter's own flush at exit cannot fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a stream without a descriptor (tests' capture)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def main(argv: list[str] | None = None) -> int:
    """``python -m wmr_core``: returns the exit status (see the module docstring)."""
    if threading.current_thread() is threading.main_thread():
        # SIGTERM interrupts like Ctrl+C (130, no traceback), as under ``wmr-lab``.
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    args = build_parser().parse_args(argv)
    if args.command == "compare":
        from .compare import run_compare

        return run_quietly(lambda: run_compare(args))
    if args.command == "sweep":
        from .sweep.cli import run_sweep_command

        return run_quietly(lambda: run_sweep_command(args))
    return run_quietly(lambda: run_simulate(args) if args.command == "simulate" else run_schema(args))
