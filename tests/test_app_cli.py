"""wmr-lab's command line: start-up failures (one line, advice that fits, their own exit status),
Ctrl+C during start-up, bad scenario file, the simulate subcommand, static files.

The start-up tests run the real command in a subprocess and bind only loopback addresses; an
unknown host is a ``.invalid`` name, which never resolves (RFC 2606).
"""

from __future__ import annotations

import errno
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.server.cli import (
    EXIT_BAD_SCENARIO,
    EXIT_CANNOT_START,
    EXIT_INTERRUPTED,
    bind_advice,
    check_stats_file,
    main,
    port_is_free,
)
from tests.helpers import wait_for

REPO = Path(__file__).resolve().parents[1]
BUSY_PORT_ADVICE = "stop the other process or choose another --port"
HOST_ADVICE = "check the --host value"


def wmr_lab(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.server.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout
    )


def assert_one_clear_line(proc: subprocess.CompletedProcess, status: int) -> str:
    """The process exited with ``status`` and said why in exactly one line, without a traceback."""
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wmr-lab: "), proc.stderr
    return lines[0]


def test_busy_port_exits_with_clear_message():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert port_is_free("127.0.0.1", port)[0] is False
        line = assert_one_clear_line(wmr_lab("--host", "127.0.0.1", "--port", str(port)), EXIT_CANNOT_START)
    assert "already in use" in line and str(port) in line and BUSY_PORT_ADVICE in line


def test_unknown_host_gets_host_advice_not_port_advice():
    line = assert_one_clear_line(wmr_lab("--host", "no-such-host.invalid", "--port", "0"), EXIT_CANNOT_START)
    assert "no-such-host.invalid" in line and HOST_ADVICE in line
    assert "another --port" not in line


@pytest.mark.parametrize(
    "exc, port, advice",
    [
        (OSError(errno.EADDRINUSE, "Address already in use"), 8080, BUSY_PORT_ADVICE),
        (OSError(errno.EADDRNOTAVAIL, "Cannot assign requested address"), 8080, HOST_ADVICE),
        (socket.gaierror(socket.EAI_NONAME, "Name or service not known"), 8080, HOST_ADVICE),
        (PermissionError(errno.EACCES, "Permission denied"), 80, "choose a --port >= 1024"),
    ],
    ids=["busy", "not-this-machine", "unknown-name", "low-port"],
)
def test_bind_advice_fits_the_error(exc, port, advice):
    # Root may bind low ports and only loopback may be bound here, so these errors are built.
    assert advice in bind_advice(exc, port)
    for other in {BUSY_PORT_ADVICE, HOST_ADVICE, "choose a --port >= 1024"} - {advice}:
        assert other not in bind_advice(exc, port)


@pytest.mark.parametrize("where", ["missing-dir", "is-a-dir"])
def test_unusable_stats_file_is_one_line_at_start_up(tmp_path, where):
    path = tmp_path / "no-such-dir" / "stats.json" if where == "missing-dir" else tmp_path
    assert check_stats_file(str(path)) is not None
    line = assert_one_clear_line(wmr_lab("--port", "0", "--stats-file", str(path)), EXIT_CANNOT_START)
    assert "--stats-file" in line and str(path.parent if where == "missing-dir" else path) in line
    assert check_stats_file(str(tmp_path / "stats.json")) is None
    assert not list(tmp_path.iterdir()), "the check leaves no file behind"


def test_stats_writer_logs_a_failure_once_not_every_interval(tmp_path, caplog, short_lab):
    folder = tmp_path / "stats"
    folder.mkdir()
    path = folder / "s.json"
    lab = short_lab
    calls = []
    stats = lab.stats
    lab.stats = lambda: calls.append(1) or stats()  # counts the writer's loops
    with caplog.at_level(logging.WARNING, logger="app.server.lab"):
        lab.write_stats_periodically(str(path), interval=0.05)
        wait_for(path.exists, 20, "the first stats file")
        path.unlink()
        folder.rmdir()  # from now on every write fails
        wait_for(lambda: any("cannot write stats" in r.getMessage() for r in caplog.records), 20, "the warning")
        seen = len(calls)
        wait_for(lambda: len(calls) >= seen + 5, 20, "five more failed writes")
        folder.mkdir()
        wait_for(path.exists, 20, "the stats file written again")
    failures = [r for r in caplog.records if "cannot write stats" in r.getMessage()]
    assert len(failures) == 1 and failures[0].exc_info is None
    assert any("again" in r.getMessage() for r in caplog.records)


def _start_lab(*args: str, sigint_ignored: bool = False) -> subprocess.Popen:
    """``python -m app.server.cli --port 0 ...``; ``sigint_ignored``: started as a background job of a
    non-interactive shell starts it, with SIGINT ignored."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "app.server.cli", "--port", "0", *args],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None,
    )


def _interrupt_start_up(proc: subprocess.Popen, after_s: float = 0.0) -> tuple[str, str]:
    """Send Ctrl+C ``after_s`` seconds after numba's LLVM library is mapped (the start-up has
    begun: imports, then warm-up and the first run); the process's stdout and stderr."""
    try:
        wait_for(
            lambda: "llvmlite" in Path(f"/proc/{proc.pid}/maps").read_text(),
            60,
            "the start-up to begin",
            interval=0.005,
        )
        if after_s:
            time.sleep(after_s)  # the point in the start-up under test, not a wait for a condition
        proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=60)
    finally:
        proc.kill()


@pytest.mark.parametrize("sigint_ignored", [False, True], ids=["sigint-default", "sigint-ignored"])
def test_ctrl_c_during_start_up_exits_quietly(sigint_ignored):
    proc = _start_lab(sigint_ignored=sigint_ignored)
    out, err = _interrupt_start_up(proc)
    assert "WMR Trajectory Lab: http" not in out, "interrupted too late: the lab was already serving"
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_ctrl_c_half_a_second_into_the_imports_exits_quietly():
    """The imports' later part: a Ctrl+C there once gave -2 (death by SIGINT) from
    ``python -m app.server.cli`` although main() returned 130 (app/server/cli.py, the ``__main__`` block)."""
    proc = _start_lab()
    out, err = _interrupt_start_up(proc, after_s=0.5)
    serving = "WMR Trajectory Lab: http" in out  # a fast machine may be serving by then: status 0
    assert proc.returncode == (0 if serving else EXIT_INTERRUPTED), (proc.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_ctrl_c_after_start_up_stops_with_status_0():
    proc = _start_lab()
    try:
        wait_for(lambda: "WMR Trajectory Lab: http" in proc.stdout.readline(), 120, "the lab to serve")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err, err


def _signal_a_thread(pid: int, tid: int, sig: int) -> None:
    """Deliver ``sig`` to thread ``tid`` of process ``pid`` (Linux ``tgkill``): where the kernel
    may put a signal sent to the process."""
    import ctypes

    if ctypes.CDLL(None, use_errno=True).syscall(234, pid, tid, sig) != 0:  # SYS_tgkill on x86-64
        raise OSError(ctypes.get_errno(), "tgkill failed")


@pytest.mark.skipif(
    not (sys.platform == "linux" and os.uname().machine == "x86_64"), reason="tgkill's number is x86-64 Linux's"
)
def test_sigterm_that_lands_on_another_thread_still_stops_the_serving_lab():
    """The kernel hands a process-directed signal to any thread that does not block it; the lab
    then still stops (it once slept through it in a lock wait, and `docker stop` waited)."""
    proc = _start_lab()
    try:
        wait_for(lambda: "WMR Trajectory Lab: http" in proc.stdout.readline(), 120, "the lab to serve")
        others = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task") if int(t) != proc.pid]
        assert others, "the lab runs threads besides its main one"
        _signal_a_thread(proc.pid, others[-1], signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err, err


def test_bad_scenario_file_exits_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{ nope")
    assert main(["--port", "0", "--scenario", str(bad)]) == EXIT_BAD_SCENARIO
    assert "cannot use scenario" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, field",
    [(("--workers", "99"), "--workers"), (("--run-workers", "0"), "--run-workers"), (("--port", "70000"), "--port")],
)
def test_bad_option_is_invalid_input_naming_it(args, field):
    line = assert_one_clear_line(wmr_lab(*args), EXIT_BAD_SCENARIO)
    assert line.startswith(f"wmr-lab: invalid value: {field}: must be between")


def test_help_lists_the_exit_statuses():
    text = wmr_lab("--help").stdout
    assert all(f"{code} " in text for code in ("0", "2", "4", "130"))


def test_simulate_subcommand_is_delegated_to_wmr_core(tmp_path):
    out = tmp_path / "run.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "app.server.cli", "simulate", "--duration", "2", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in out.read_text().strip().splitlines() if not line.startswith("#")]
    assert len(lines) > 100 and lines[0].startswith("t")


def test_static_files_found():
    from app.server.static_files import read_static_text, static_dir

    assert (static_dir() / "teaching.md").is_file()
    text = read_static_text("teaching.md")
    assert "Errata" in text and "Paper examples" in text
    with pytest.raises(ValueError):
        read_static_text("../pyproject.toml")
