"""The lab starts from a read-only install (``docker run --read-only``, another UID, a read-only
site-packages), where numba's ``cache=True`` has no writable place for its cache.

Tests run as root, so permission bits restrict nothing: each start runs in a private mount namespace
(``unshare -m``) where the package sources and ``HOME`` are read-only bind mounts, with
``NUMBA_CACHE_DIR`` unset. With a writable temporary directory the lab caches there; with none
(``/tmp`` and ``/var/tmp`` read-only too) it compiles without a cache. Either way it serves HTTP and
says so in one log line.
"""

from __future__ import annotations

import os
import shlex
import shutil
import socket
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path

import pytest

from tests.helpers import wait_for

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
FALLBACK = "numba has no writable cache directory"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _unshare_works() -> str | None:
    """``None`` when this process may make a private mount namespace, else why not."""
    if shutil.which("unshare") is None:
        return "util-linux's unshare is not installed"
    probe = subprocess.run(
        ["unshare", "-m", "mount", "--bind", "/tmp", "/tmp"], capture_output=True, text=True, timeout=30
    )
    if probe.returncode != 0:
        return f"unshare -m with bind mounts is not permitted here: {probe.stderr.strip()}"
    return None


#: What the lab prints on stdout once it serves, with its handlers for Ctrl+C and SIGTERM set.
READY = "WMR Trajectory Lab: http"
#: How long a start from the read-only install may take to serve: with no usable cache (the
#: ``no-cache`` case, and the first ``temporary-cache`` start) it compiles every kernel, tens of
#: seconds on a quiet 2-core machine and several times that with both cores busy (a CI run beside
#: other work failed a 120 s deadline). The wait ends as soon as it serves.
START_TIMEOUT_S = 300.0


def _serves(port: int, proc: subprocess.Popen, timeout: float) -> bool:
    """Whether the lab's first answer is its page (an OSError, nothing listening yet, is "not yet")."""

    def first_answer() -> tuple[bool] | None:
        if proc.poll() is not None:
            return (False,)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as reply:
            return (reply.status == 200 and b"<html" in reply.read().lower(),)

    answer = wait_for(first_answer, timeout, "the lab's page", 0.2, fail=False)
    return answer is not None and answer[0]


class _Start:
    """One lab started from the read-only install in a namespace of its own, its stdout read as it comes."""

    def __init__(self, tmp_path: Path, writable_tmp: bool) -> None:
        home = Path(os.path.expanduser("~"))
        self.tmpdir = tmp_path / "tmp"
        self.tmpdir.mkdir(parents=True)
        read_only = [REPO, home] + ([] if writable_tmp else [Path("/tmp"), Path("/var/tmp")])
        mounts = " && ".join(
            f"mount --bind {shlex.quote(str(p))} {shlex.quote(str(p))} && mount -o remount,ro,bind {shlex.quote(str(p))}"
            for p in read_only
        )
        self.port = _free_port()
        # The check that the mounts really are read-only runs inside the namespace, before the lab.
        check = f"! touch {shlex.quote(str(REPO / 'wmr_core' / '.probe'))} 2>/dev/null"
        serve = f"exec {shlex.quote(sys.executable)} -m app.server.cli --host 127.0.0.1 --port {self.port}"
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONDONTWRITEBYTECODE")}
        env["TMPDIR"] = str(self.tmpdir)
        self.proc = subprocess.Popen(
            ["unshare", "-m", "sh", "-c", f"{mounts} && {check} && {serve}"],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []  # its stdout as it comes; the lab prints its address once it is ready
        self.reader = threading.Thread(
            target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")), daemon=True
        )
        self.reader.start()

    def stop(self) -> str:
        """Stop it (if it still runs); its standard error."""
        if self.proc.poll() is None:
            self.proc.terminate()
        self.proc.wait(timeout=30)
        self.reader.join(timeout=30)
        return self.proc.stderr.read()


@pytest.fixture(scope="module")
def starts(tmp_path_factory):
    """Both starts at once, each compiling every kernel on a core of its own: the two tests
    then take the time of one. Keyed by ``writable_tmp``."""
    why_not = _unshare_works()
    if why_not:
        pytest.skip(why_not)
    base = tmp_path_factory.mktemp("readonly")
    started = {w: _Start(base / ("writable" if w else "none"), w) for w in (True, False)}
    yield started
    for start in started.values():
        start.stop()


@pytest.mark.parametrize("writable_tmp", [True, False], ids=["temporary-cache", "no-cache"])
def test_lab_starts_from_a_read_only_install(starts, writable_tmp):
    start = starts[writable_tmp]
    proc, tmpdir = start.proc, start.tmpdir
    try:
        # SIGTERM only once the lab says it is ready: viser answers HTTP a moment before the lab
        # has set its own handlers, and stopping during start-up has tests of its own (test_app_cli).
        wait_for(
            lambda: proc.poll() is not None or any(READY in line for line in start.lines),
            START_TIMEOUT_S,
            "the lab to say it is ready",
            0.05,
            fail=False,
        )
        served = _serves(start.port, proc, timeout=30)
        alive = proc.poll() is None  # still serving: it did not die after answering
    finally:
        err = start.stop()
    assert served and alive, f"the lab did not serve from a read-only install; rc={proc.returncode}\n{err}"
    assert "cannot cache function" not in err
    lines = [line for line in err.splitlines() if FALLBACK in line]
    assert len(lines) == 1, err
    if writable_tmp:
        assert str(tmpdir / f"wmr-lab-numba-{os.getuid()}") in lines[0]
        assert any((tmpdir / f"wmr-lab-numba-{os.getuid()}").rglob("*.nbi")), "nothing was cached"
    else:
        assert "without a cache" in lines[0]
