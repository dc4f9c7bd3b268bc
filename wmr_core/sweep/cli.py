"""``wmr-lab sweep SWEEP.json --out table.csv``: run a sweep file, with a progress bar.

The progress bar (on standard error) shows rows done, runs per second and the time left. Ctrl+C
stops cleanly: no new run starts, the runs in flight finish, and the rows that finished are
written; a second Ctrl+C aborts without writing.

Exit statuses
-------------
0
    Every point has its row (rows of invalid points or failed runs included: they carry reasons).
2
    Invalid input: a sweep file that cannot be read or is malformed (one line names the field),
    an ``--out`` that is not ``.csv`` or cannot be written (checked before any run starts),
    ``--scheduler`` or ``--batch-size`` without ``--engine dask``, a scheduler that cannot be
    reached (after Dask's connect timeout, ``distributed.comm.timeouts.connect``).
130
    Interrupted (Ctrl+C); the rows that finished are written.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

from pydantic import ValidationError

from ..errors import ScenarioError, describe_error
from ..io import parse_json_int
from . import SweepDefinition, SweepProgress, parse_definition, run_definition
from .engines import ENGINES

__all__ = ["add_sweep_arguments", "run_sweep_command", "load_definition", "ProgressBar", "main"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: Largest sweep file accepted [bytes].
MAX_SWEEP_BYTES = 10_000_000

SWEEP_STATUSES = (
    "exit status: 0 every point has its row (invalid points and failed runs are rows with reasons); "
    "2 invalid input, an --out that cannot be written (checked before the runs) or a --scheduler that "
    "cannot be reached (one line on stderr names the field or path); 130 interrupted (finished rows written)"
)


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``sweep`` subcommand's arguments."""
    parser.add_argument("sweep", type=Path, help='sweep file: {"base": scenario, "grid": {...}} or {"samples": {...}}')
    parser.add_argument("--out", "-o", required=True, type=Path, help="write the table here (.csv)")
    parser.add_argument("--engine", choices=ENGINES, default="threads", help="where the runs execute (default threads)")
    parser.add_argument("--workers", type=int, help="threads or local Dask processes (default: one per core)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="with --engine dask: a running scheduler, tcp://host:8786"
    )
    parser.add_argument("--batch-size", type=int, help="with --engine dask: runs per task (default >= 25)")
    parser.add_argument("--nice", type=int, default=0, help="lower the priority of the sweep's threads/workers (0-19)")
    from .metrics import METRICS

    parser.add_argument(
        "--metrics", metavar="NAMES", help=f"comma-separated metric names (default: all): {', '.join(METRICS.names())}"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def load_definition(path: Path) -> SweepDefinition:
    """Read and validate a sweep file; raises ``ScenarioError``/``ValidationError``/``OSError``.

    At most :data:`MAX_SWEEP_BYTES` are read (a device such as ``/dev/zero`` never ends)."""
    with open(path, "rb") as f:
        raw = f.read(MAX_SWEEP_BYTES + 1)
    if len(raw) > MAX_SWEEP_BYTES:
        raise ScenarioError(str(path), f"is larger than {MAX_SWEEP_BYTES} bytes")
    try:
        data = json.loads(raw.decode("utf-8"), parse_int=parse_json_int)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), f"is not valid JSON: {exc}") from None
    except RecursionError:
        raise ScenarioError(str(path), "is nested too deeply") from None
    if not isinstance(data, dict):
        raise ScenarioError(str(path), f"must hold a JSON object, got {type(data).__name__}")
    return parse_definition(data)


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}" if seconds >= 60 else f"{seconds} s"


class ProgressBar:
    """A one-line progress bar on a terminal; on a pipe, a line at most every ``every`` s."""

    def __init__(self, stream: TextIO, every: float = 0.5, width: int = 30) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.every = every if not self.tty else 0.1
        self.width = width
        self._last = -1.0

    def line(self, p: SweepProgress) -> str:
        """``[######......] 412/1000  41 %  240 runs/s  3 s left``."""
        filled = int(self.width * p.done / max(1, p.total))
        eta = "" if p.eta is None else f"  {_duration(p.eta)} left"
        pct = 100 * p.done // max(1, p.total)
        return f"[{'#' * filled}{'.' * (self.width - filled)}] {p.done}/{p.total} {pct:3d} %  {p.rate:.0f} runs/s{eta}"

    def __call__(self, p: SweepProgress) -> None:
        now = time.monotonic()
        if p.done < p.total and now - self._last < self.every:
            return
        self._last = now
        if self.tty:
            self.stream.write("\r" + self.line(p) + ("\n" if p.done == p.total else ""))
        else:
            self.stream.write("progress: " + self.line(p) + "\n")
        self.stream.flush()


def run_sweep_command(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand; returns the exit status (see the module docstring)."""
    try:
        if args.out.suffix.lower() != ".csv":
            raise ScenarioError("--out", f"extension must be .csv, got '{args.out.suffix or 'none'}'")
        if args.engine != "dask":
            for flag, value in (("--scheduler", args.scheduler), ("--batch-size", args.batch_size)):
                if value is not None:
                    raise ScenarioError(flag, f"applies only with --engine dask (got --engine {args.engine})")
        from ..cli_common import check_output

        check_output(args.out)  # before the runs: a sweep may take an hour
    except ScenarioError as exc:
        print(f"wmr-lab: invalid value: {describe_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        definition = load_definition(args.sweep)
        if args.metrics:
            definition = parse_definition(
                {**definition.model_dump(), "metrics": [m.strip() for m in args.metrics.split(",") if m.strip()]}
            )
    except OSError as exc:
        print(f"wmr-lab: cannot read {args.sweep}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ScenarioError, ValidationError) as exc:
        where = "" if isinstance(exc, ScenarioError) and exc.field == str(args.sweep) else f" {args.sweep}"
        print(f"wmr-lab: invalid sweep{where}: {describe_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT

    cancel = threading.Event()
    previous = None

    def on_sigint(signum: int, frame: Any) -> None:
        cancel.set()
        print("\nwmr-lab: stopping: finishing the runs in flight (Ctrl+C again to abort)", file=sys.stderr, flush=True)
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second Ctrl+C aborts

    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, on_sigint)
    options: dict[str, Any] = {"workers": args.workers, "nice": args.nice}
    if args.engine == "dask":
        options.update(scheduler=args.scheduler, batch_size=args.batch_size)
    try:
        table = run_definition(
            definition,
            args.engine,
            progress=None if args.no_progress else ProgressBar(sys.stderr),
            cancel=cancel,
            **options,
        )
    except (ScenarioError, ValidationError) as exc:
        option = isinstance(exc, ScenarioError) and exc.field.startswith("--")  # --scheduler unreachable, ...
        print(f"wmr-lab: {'' if option else 'invalid sweep: '}{describe_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    try:
        table.to_csv(args.out)
    except OSError as exc:
        print(f"wmr-lab: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    counts = ", ".join(f"{n} {status}" for status, n in sorted(table.counts().items()))
    rate = len(table) / table.elapsed if table.elapsed > 0 else 0.0
    print(
        f"{len(table)} of {table.total} runs in {table.elapsed:.1f} s ({rate:.0f} runs/s): {counts or 'none'}; "
        f"wrote {args.out}",
        file=sys.stderr,
    )
    return EXIT_OK if table.complete and not cancel.is_set() else EXIT_INTERRUPTED


def main(argv: list[str] | None = None) -> int:
    """``python -m wmr_core.sweep.cli SWEEP.json --out table.csv`` (the same as ``wmr-lab sweep``)."""
    parser = argparse.ArgumentParser(prog="wmr-lab sweep", description="Run a sweep file.", epilog=SWEEP_STATUSES)
    add_sweep_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_sweep_command(args)
    except KeyboardInterrupt:  # the second Ctrl+C
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
