"""``wmr-lab``: serve the lab (default), or ``wmr-lab simulate ...`` (delegated to wmr_core.cli).

    wmr-lab                                 # http://127.0.0.1:8080/, default scenario
    wmr-lab --host 0.0.0.0 --port 8080      # all interfaces (the Docker command)
    wmr-lab --scenario my.json              # start sessions from a saved scenario
    wmr-lab simulate SCENARIO.json --out result.csv
"""

from __future__ import annotations

import argparse
import errno
import logging
import signal
import socket
import sys
import threading

__all__ = ["main", "build_parser", "port_is_free"]

EXIT_PORT_BUSY = 3
EXIT_BAD_SCENARIO = 2


def port_is_free(host: str, port: int) -> tuple[bool, str]:
    """Try to bind (host, port) like the server will; (False, reason) if that fails."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False, f"port {port} on {host} is already in use"
            return False, f"cannot bind {host}:{port}: {exc.strerror or exc}"
    return True, ""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wmr-lab", description="WMR Trajectory Lab: the tricycle robot in the browser.")
    parser.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; use 0.0.0.0 for all)")
    parser.add_argument("--port", type=int, default=8080, help="TCP port (default 8080); a busy port is an error")
    parser.add_argument("--scenario", metavar="FILE.json", help="scenario every new session starts with")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="simulation threads shared by all sessions (default: one per core; 0: one per session)")
    parser.add_argument("--stats-file", metavar="PATH",
                        help="write server-side counts (sessions, scene nodes, threads, runs) as JSON to PATH every 0.25 s")
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command")
    sim = sub.add_parser("simulate", help="simulate a scenario file without a browser (wmr_core.cli)")
    try:
        from wmr_core.cli import add_simulate_arguments

        add_simulate_arguments(sim)
    except ImportError as exc:  # the core's CLI is not installed: say so when used
        sim.add_argument("args", nargs=argparse.REMAINDER)
        sim.set_defaults(_cli_missing=str(exc))
    return parser


def _serve(args) -> int:
    if args.workers is not None and not 0 <= args.workers <= 64:
        print(f"wmr-lab: --workers must be between 0 and 64, got {args.workers}", file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"wmr-lab: invalid port {args.port}", file=sys.stderr)
        return 2
    scenario = None
    if args.scenario:
        from wmr_core.io import scenario_from_json

        try:
            with open(args.scenario, encoding="utf-8") as f:
                scenario = scenario_from_json(f.read())
        except (OSError, ValueError) as exc:
            print(f"wmr-lab: cannot use scenario {args.scenario}: {exc}", file=sys.stderr)
            return EXIT_BAD_SCENARIO
    if args.port != 0:
        free, reason = port_is_free(args.host, args.port)
        if not free:
            print(f"wmr-lab: {reason}; stop the other process or choose another --port.", file=sys.stderr)
            return EXIT_PORT_BUSY

    from .server import LabServer

    try:
        lab = LabServer(args.host, args.port, scenario, verbose=args.verbose, workers=args.workers)
    except ValueError as exc:
        print(f"wmr-lab: the start scenario is not possible: {exc}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    if args.port != 0 and lab.port != args.port:  # viser moved to another port: refuse
        got = lab.port
        lab.stop()
        print(f"wmr-lab: port {args.port} on {args.host} is already in use (viser offered {got}); "
              "stop the other process or choose another --port.", file=sys.stderr)
        return EXIT_PORT_BUSY
    if args.stats_file:
        lab.write_stats_periodically(args.stats_file)
    print(f"WMR Trajectory Lab: {lab.url}  (default run in {lab.initial_run_s * 1e3:.0f} ms; Ctrl+C to stop)", flush=True)

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        stop.wait()
    finally:
        lab.stop()
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.command == "simulate":
        if getattr(args, "_cli_missing", None):
            print(f"wmr-lab simulate: wmr_core.cli is not available ({args._cli_missing})", file=sys.stderr)
            return 2
        from wmr_core.cli import run_simulate

        return int(run_simulate(args) or 0)
    return _serve(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
