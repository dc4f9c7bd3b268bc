"""``wmr-lab``: serve the lab (default), or ``wmr-lab simulate ...`` (delegated to wmr_core.cli).

    wmr-lab                                 # http://127.0.0.1:8080/, default scenario
    wmr-lab --host 0.0.0.0 --port 8080      # all interfaces (the Docker command)
    wmr-lab --scenario my.json              # start sessions from a saved scenario
    wmr-lab --preset lambda-fast            # ... or from a preset (wmr_core.presets)
    wmr-lab simulate SCENARIO.json --out result.csv

Every start-up problem is found before the server runs and printed as one line on stderr, with
advice that fits it.

Exit statuses of the server
---------------------------
0
    Stopped with Ctrl+C or SIGTERM after it had started.
2
    Invalid input: a bad ``--scenario`` file (at most 1 MB of it is read), an option value out
    of range, an empty ``--host`` (an unset ``$HOST`` would otherwise serve every interface).
4
    The server cannot start: the port is in use, the host cannot be bound (unknown name, not an
    address of this machine, a port below 1024 without the right), or ``--stats-file`` cannot
    be written.
130
    Interrupted (Ctrl+C or SIGTERM) during start-up, before the lab was serving. The handler is
    set as :func:`main` starts, before the imports of the core; a SIGTERM before that (while
    Python itself starts, well under a second) ends the process with the signal's own 143.

``wmr-lab simulate``, ``compare`` and ``sweep`` have their own statuses (0 completed, 2 invalid
input, 3 the run did not complete as a valid run, ...): see :mod:`wmr_core.cli`.
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["main", "build_parser", "port_is_free", "bind_advice", "check_stats_file"]

EXIT_OK = 0
EXIT_BAD_SCENARIO = 2
EXIT_CANNOT_START = 4
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for Ctrl+C
#: How often the serving main thread looks for Ctrl+C or SIGTERM [s] (see _serve).
STOP_POLL_S = 0.25

EXIT_STATUSES = (
    "exit status: 0 stopped after start; 2 invalid input (scenario file, option value, empty --host); "
    "4 the server cannot start (port in use, host cannot be bound, --stats-file not writable); "
    "130 interrupted (Ctrl+C or SIGTERM) during start-up. 'wmr-lab simulate --help' lists the simulate statuses."
)

# getaddrinfo's "this name does not resolve" codes; socket.gaierror carries them as errno.
_UNKNOWN_NAME = {
    getattr(socket, n) for n in ("EAI_NONAME", "EAI_AGAIN", "EAI_FAIL", "EAI_NODATA") if hasattr(socket, n)
}


def bind_advice(exc: OSError, port: int) -> str:
    """What to do about ``exc``, raised by binding ``port``: advice that fits the error.

    A busy port calls for another port; an unknown or foreign host for another ``--host``; a
    refused low port for a port >= 1024. Anything else gets the general advice of both.
    """
    if exc.errno == errno.EADDRINUSE:
        return "stop the other process or choose another --port"
    if isinstance(exc, socket.gaierror) or exc.errno in _UNKNOWN_NAME or exc.errno == errno.EADDRNOTAVAIL:
        return "check the --host value, e.g. 127.0.0.1 or 0.0.0.0"
    if exc.errno == errno.EACCES and 0 < port < 1024:
        return "choose a --port >= 1024 (lower ports need administrator rights)"
    return "check the --host and --port values"


def port_is_free(host: str, port: int) -> tuple[bool, str]:
    """Try to bind (host, port) like the server will; ``(False, "reason; advice")`` if that fails."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                reason = f"port {port} on {host} is already in use"
            else:
                reason = f"cannot bind {host}:{port}: {exc.strerror or exc}"
            return False, f"{reason}; {bind_advice(exc, port)}"
    return True, ""


def check_stats_file(path: str) -> str | None:
    """Why the server could not write its counts to ``path``, or ``None`` if it can.

    Checked once at start-up, the same way the writer works (a temporary file beside ``path``,
    then a rename), so a typo is one line at start and not a failure four times a second.
    """
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f"--stats-file: {path} is a directory; give a file name"
    if not os.path.isdir(directory):
        return f"--stats-file: the directory {directory} does not exist"
    probe = f"{path}.tmp"
    try:
        with open(probe, "w", encoding="utf-8"):
            pass
        os.remove(probe)
    except OSError as exc:
        return f"--stats-file: cannot write {path}: {exc.strerror or exc}"
    return None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wmr-lab", description="WMR Trajectory Lab: the tricycle robot in the browser.", epilog=EXIT_STATUSES
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; use 0.0.0.0 for all)"
    )
    parser.add_argument("--port", type=int, default=8080, help="TCP port (default 8080); a busy port is an error")
    parser.add_argument("--scenario", metavar="FILE.json", help="scenario every new session starts with")
    from wmr_core.presets import PRESETS

    parser.add_argument("--preset", choices=PRESETS.names(), help=PRESETS.help_text())
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="simulation threads shared by all sessions (default: one per core; 0: one per session)",
    )
    parser.add_argument(
        "--run-process",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="prepare the runs in a worker process beside the server, on a core of its own "
        "(default: on with two cores or more)",
    )
    parser.add_argument(
        "--run-workers",
        type=int,
        default=1,
        metavar="N",
        help="worker processes for --run-process (default: 1)",
    )
    parser.add_argument(
        "--stats-file",
        metavar="PATH",
        help="write server-side counts (sessions, scene nodes, threads, runs) as JSON to PATH every 0.25 s",
    )
    parser.add_argument(
        "--presenter-code",
        metavar="CODE",
        default=None,
        help="passcode that makes a tab the presenter, whom other tabs can follow "
        "(default: the WMR_PRESENTER_CODE environment variable; neither: presenter mode is off)",
    )
    parser.add_argument(
        "--lecture",
        action="store_true",
        help="every new tab starts in the lecture layout (big chart text, the controls a demo needs)",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command")
    from wmr_core.cli import EXIT_STATUSES as SIMULATE_STATUSES
    from wmr_core.cli import add_simulate_arguments

    sim = sub.add_parser(
        "simulate", help="simulate a scenario file without a browser (wmr_core.cli)", epilog=SIMULATE_STATUSES
    )
    add_simulate_arguments(sim)
    from wmr_core.sweep.cli import SWEEP_STATUSES, add_sweep_arguments

    add_sweep_arguments(
        sub.add_parser("sweep", help="run a sweep file: a grid or Monte Carlo of runs", epilog=SWEEP_STATUSES)
    )
    from wmr_core.compare import COMPARE_STATUSES, add_compare_arguments

    add_compare_arguments(
        sub.add_parser(
            "compare", help="run the four controllers on a scenario, print the metrics table", epilog=COMPARE_STATUSES
        )
    )
    return parser


def _fail(message: str, status: int) -> int:
    """Print one line on stderr and return ``status``."""
    print(f"wmr-lab: {message}", file=sys.stderr)
    return status


def _serve(args: argparse.Namespace) -> int:
    from wmr_core.errors import ScenarioError, describe_error

    def invalid(field: str, reason: str) -> int:
        return _fail(f"invalid value: {describe_error(ScenarioError(field, reason))}", EXIT_BAD_SCENARIO)

    # Until the server is up, SIGTERM ends start-up like Ctrl+C (quietly, through main's guard);
    # the server may already answer HTTP before the handlers below are installed.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if args.workers is not None and not 0 <= args.workers <= 64:
        return invalid("--workers", f"must be between 0 and 64, got {args.workers}")
    if not 1 <= args.run_workers <= 64:
        return invalid("--run-workers", f"must be between 1 and 64, got {args.run_workers}")
    if not args.host.strip():  # an unset $HOST: the socket would serve every interface
        return invalid("--host", "must not be empty; give 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    if not 0 <= args.port <= 65535:
        return invalid("--port", f"must be between 0 and 65535, got {args.port}")
    scenario = None
    if args.scenario and args.preset:
        return invalid("--preset", "give --scenario or --preset, not both")
    if args.preset:
        from wmr_core.presets import PRESETS

        scenario = PRESETS.get(args.preset).scenario
    if args.scenario:
        from wmr_core.io import MAX_SCENARIO_BYTES, read_limited, scenario_from_json

        try:  # at most the limit is read: a device such as /dev/zero never ends
            scenario = scenario_from_json(read_limited(args.scenario, MAX_SCENARIO_BYTES))
        except OSError as exc:
            return _fail(f"cannot use scenario {args.scenario}: {exc.strerror or exc}", EXIT_BAD_SCENARIO)
        except ValueError as exc:
            return _fail(f"cannot use scenario {args.scenario}: {describe_error(exc)}", EXIT_BAD_SCENARIO)
    if args.stats_file:  # before the seconds of warm-up, so a typo shows at once
        problem = check_stats_file(args.stats_file)
        if problem:
            return _fail(problem, EXIT_CANNOT_START)
    free, reason = port_is_free(args.host, args.port)  # port 0 too: the host must be bindable
    if not free:
        return _fail(f"{reason}.", EXIT_CANNOT_START)

    from ..tab.presenter import presenter_code_from
    from .lab import LabServer

    if args.presenter_code is not None and not args.presenter_code.strip():
        return invalid("--presenter-code", "must not be empty")
    presenter_code = presenter_code_from(args.presenter_code, os.environ)
    try:
        lab = LabServer(
            args.host,
            args.port,
            scenario,
            verbose=args.verbose,
            workers=args.workers,
            presenter_code=presenter_code,
            lecture=args.lecture,
            run_process=args.run_process if args.run_process is not None else (os.cpu_count() or 1) >= 2,
            run_workers=args.run_workers,
        )
    except ValueError as exc:
        return _fail(f"the start scenario is not possible: {describe_error(exc)}", EXIT_BAD_SCENARIO)
    except OSError as exc:  # the bind failed after all (a race with another process)
        return _fail(
            f"cannot start the server on {args.host}:{args.port}: {exc.strerror or exc}; "
            f"{bind_advice(exc, args.port)}.",
            EXIT_CANNOT_START,
        )
    try:
        if args.port != 0 and lab.port != args.port:  # viser moved to another port: refuse
            return _fail(
                f"port {args.port} on {args.host} is already in use (viser offered {lab.port}); "
                "stop the other process or choose another --port.",
                EXIT_CANNOT_START,
            )
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        if _INTERRUPTED_IN_START_UP.is_set():  # its KeyboardInterrupt was lost on the way
            return EXIT_INTERRUPTED
        if args.stats_file:
            lab.write_stats_periodically(args.stats_file)
        print(
            f"WMR Trajectory Lab: {lab.url}  (default run in {lab.initial_run_s * 1e3:.0f} ms; Ctrl+C to stop)",
            flush=True,
        )
        # With a timeout, not stop.wait(): the kernel may deliver the signal to any of the lab's
        # threads, and then only a main thread that runs bytecode again calls the handler (a
        # main thread blocked in a lock without a timeout slept through `docker stop`).
        while not stop.wait(STOP_POLL_S):
            pass
    finally:  # also on a Ctrl+C that came before the handlers above were installed
        lab.stop()
    return EXIT_OK


#: Set by a Ctrl+C or SIGTERM during start-up. Its KeyboardInterrupt can be lost (raised inside a
#: finalizer, which Python ignores, and would report but for _quiet_lost_interrupts), and start-up
#: would then go on to serve: _serve looks at this flag once its own handlers are set.
_INTERRUPTED_IN_START_UP = threading.Event()


def _interrupt_start_up(signum: int, frame: object) -> None:
    _INTERRUPTED_IN_START_UP.set()
    raise KeyboardInterrupt


def _quiet_lost_interrupts(previous: Callable[[Any], object]) -> Callable[[Any], object]:
    """``sys.unraisablehook`` for start-up: the KeyboardInterrupt of :func:`_interrupt_start_up`
    lost in a finalizer (an import's module-lock callback, say) is not printed as a traceback, since
    the flag above has noted it and start-up ends with 130; anything else goes to ``previous``."""

    def hook(unraisable: Any) -> None:
        if unraisable.exc_type is KeyboardInterrupt and _INTERRUPTED_IN_START_UP.is_set():
            return
        previous(unraisable)

    hook.quiets_lost_interrupts = True  # type: ignore[attr-defined]  # installed once per process
    return hook


def main(argv: list[str] | None = None) -> int:
    """``wmr-lab``: returns the exit status (see the module docstring)."""
    if threading.current_thread() is threading.main_thread():
        # Ctrl+C ends start-up even when the lab was started with SIGINT ignored (a background job
        # of a non-interactive shell, as a CI script may start it): Python then sets no handler.
        # SIGTERM ends start-up the same way (130), from here on: before the parser imports the
        # core (numba, seconds), not only once the options are checked.
        _INTERRUPTED_IN_START_UP.clear()  # a call before this one (in-process tests) left it set
        signal.signal(signal.SIGINT, _interrupt_start_up)
        signal.signal(signal.SIGTERM, _interrupt_start_up)
        if not getattr(sys.unraisablehook, "quiets_lost_interrupts", False):
            sys.unraisablehook = _quiet_lost_interrupts(sys.unraisablehook)
    try:  # the parser already imports the core (numba): all of start-up is under this guard
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl+C during start-up (imports, kernel warm-up): no traceback
        return EXIT_INTERRUPTED
    except Exception:
        # The interrupt can surface as another error: raised inside an extension module's import,
        # numpy's turns it into an ImportError ("PyCapsule_Import could not import module
        # 'datetime'"). Once a start-up signal is noted, that is the interrupt, and it ends with 130.
        if _INTERRUPTED_IN_START_UP.is_set():
            return EXIT_INTERRUPTED
        raise


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if args.command == "simulate":
        from wmr_core.cli import register_media_writer, run_quietly, run_simulate

        from ..exports import MediaExports

        register_media_writer(MediaExports())  # --out run.html, .gif, .mp4, .png, .svg
        return run_quietly(lambda: int(run_simulate(args) or 0))
    if args.command == "compare":
        from wmr_core.cli import run_quietly
        from wmr_core.compare import run_compare

        return run_quietly(lambda: run_compare(args))
    if args.command == "sweep":
        from wmr_core.cli import run_quietly
        from wmr_core.sweep.cli import run_sweep_command

        return run_quietly(lambda: run_sweep_command(args))
    return _serve(args)


if __name__ == "__main__":  # pragma: no cover
    _status = main()
    if _status == EXIT_INTERRUPTED:
        # Start-up was interrupted, so nothing needs a clean shutdown: leave now with 130. Under
        # `python -m app.server.cli` CPython otherwise sometimes reported death by SIGINT (-2) although
        # main() had returned 130 (a Ctrl+C 0.4-0.6 s into the imports, 10 times in 18), and a
        # server thread started before the interrupt could keep the process alive.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_status)
    sys.exit(_status)
