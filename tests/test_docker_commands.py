"""The Docker image's install and start commands, run as plain processes (no Docker engine here).

From a ``git clone`` of the repository (what the image's build context holds): build the wheel
that ``pip install .`` installs, check it carries the app, the core and the static files,
install it into a scratch directory, start ``wmr-lab`` from there on a free port, probe it like
the HEALTHCHECK, and check that a busy port makes it exit with a clear message. Then the same
start as under ``docker run --read-only``: read-only mounts of the install, HOME, the image's
numba cache and the temporary directories.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
DOCKERFILE = (REPO / "Dockerfile").read_text()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dockerfile_shape():
    assert re.search(r"^FROM python:3\.11-slim\b", DOCKERFILE, re.M)
    users = re.findall(r"^USER\s+(\S+)", DOCKERFILE, re.M)
    assert users and users[-1] not in ("root", "0")
    # The users' install (the Makefile's): pyproject's build backend, then no build isolation.
    install = re.search(
        r'^RUN pip install ((?:"[^"]+" ?)+) && pip install --no-build-isolation (\.|"\.\[media\]") ', DOCKERFILE, re.M
    )
    assert install, "the image installs like the Makefile"
    assert install.group(2) == '".[media]"', "the image includes the media extra (MP4 and chart exports)"
    tomllib = pytest.importorskip("tomllib")
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["build-system"]["requires"]
    assert sorted(re.findall(r'"([^"]+)"', install.group(1))) == sorted(declared)
    assert "NUMBA_CACHE_DIR" in DOCKERFILE and "warm_up()" in DOCKERFILE
    assert re.search(r"^EXPOSE 8080$", DOCKERFILE, re.M)
    assert re.search(r"^HEALTHCHECK ", DOCKERFILE, re.M)
    assert 'CMD ["wmr-lab", "--host", "0.0.0.0", "--port", "8080"]' in DOCKERFILE
    ignored = (REPO / ".dockerignore").read_text().split()
    assert ".git" in ignored and "tests" in ignored
    for needed in ("pyproject.toml", "wmr_core", "app", "static"):  # what the COPY lines need
        assert needed not in ignored


def _healthcheck_command(port: int) -> list[str]:
    """The HEALTHCHECK's CMD, pointed at ``port``."""
    line = re.search(r"CMD (python -c .*)$", DOCKERFILE.split("HEALTHCHECK", 1)[1], re.M).group(1)
    argv = shlex.split(line.replace("127.0.0.1:8080", f"127.0.0.1:{port}"))
    argv[0] = sys.executable
    return argv


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """git clone -> pip wheel --no-deps . -> pip install --no-deps --target site/."""
    base = tmp_path_factory.mktemp("docker")
    clone = base / "repo"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True, timeout=60)
    if not (clone / "README.md").exists():  # the image's COPY needs it; pyproject names it
        pytest.skip("README.md is not committed yet (the image's build needs it)")
    wheels = base / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), "."],
        cwd=clone,
        check=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("wmr_lab-*.whl")
    site = base / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True,
        timeout=120,
    )
    return {"clone": clone, "wheel": wheel, "site": site, "base": base}


def test_wheel_contains_app_core_and_static(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for required in (
        "app/cli.py",
        "app/server.py",
        "app/session.py",
        "app/_static/teaching.md",
        "wmr_core/__init__.py",
        "wmr_core/simulation.py",
    ):
        assert required in names, required
    entry = [n for n in names if n.endswith("entry_points.txt")]
    text = zipfile.ZipFile(installed["wheel"]).read(entry[0]).decode()
    assert "wmr-lab = app.cli:main" in text


def _start(installed, port: int, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(installed["site"]), NUMBA_CACHE_DIR=str(installed["base"] / "numba"))
    env.pop("WMR_LAB_STATIC", None)
    script = installed["site"] / "bin" / "wmr-lab"
    cmd = [sys.executable, str(script)] if script.exists() else [sys.executable, "-m", "app.cli"]
    return subprocess.Popen(
        cmd + ["--host", "127.0.0.1", "--port", str(port), *extra],
        cwd=installed["base"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_start_command_serves_and_passes_healthcheck(installed):
    port = free_port()
    proc = _start(installed, port)
    try:
        deadline = time.monotonic() + 90
        ok = False
        while time.monotonic() < deadline and proc.poll() is None:
            if subprocess.run(_healthcheck_command(port), timeout=10).returncode == 0:
                ok = True
                break
            time.sleep(0.25)
        assert ok, (
            f"healthcheck never passed; rc={proc.poll()} stderr={proc.stderr.read() if proc.poll() is not None else ''}"
        )
        # It serves the app from the installed package, not from the clone.
        html = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5).read().decode()
        assert "<html" in html.lower()

        # A second server on the same port refuses, clearly, instead of moving elsewhere.
        busy = _start(installed, port)
        out, err = busy.communicate(timeout=60)
        assert busy.returncode != 0
        assert "already in use" in err and str(port) in err
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=20)
    assert f"http://127.0.0.1:{port}/" in out
    assert proc.returncode == 0, err


def test_start_command_under_read_only(installed):
    """``docker run --read-only``: the installed package, HOME, the image's NUMBA_CACHE_DIR and every
    temporary directory are read-only (a private mount namespace; tests run as root, so permission
    bits would restrict nothing). The lab compiles without a cache, says so once, and passes the
    health check."""
    if (
        shutil.which("unshare") is None
        or subprocess.run(
            ["unshare", "-m", "mount", "--bind", "/tmp", "/tmp"], capture_output=True, timeout=30
        ).returncode
    ):
        pytest.skip("unshare -m with bind mounts is not permitted here")
    cache = installed["base"] / "numba"
    env = dict(os.environ, PYTHONPATH=str(installed["site"]), NUMBA_CACHE_DIR=str(cache))
    env.pop("WMR_LAB_STATIC", None)
    # the image's build step: compile into NUMBA_CACHE_DIR while it is writable
    subprocess.run(
        [sys.executable, "-c", "import wmr_core; wmr_core.warm_up()"],
        cwd=installed["base"],
        env=env,
        check=True,
        timeout=300,
    )
    read_only = [installed["site"], cache, Path.home(), Path("/tmp"), Path("/var/tmp")]
    mounts = " && ".join(
        f"mount --bind {shlex.quote(str(p))} {shlex.quote(str(p))} && mount -o remount,ro,bind {shlex.quote(str(p))}"
        for p in read_only
    )
    port = free_port()
    serve = f"exec {shlex.quote(sys.executable)} -m app.cli --host 127.0.0.1 --port {port}"
    proc = subprocess.Popen(
        ["unshare", "-m", "sh", "-c", f"{mounts} && {serve}"],
        cwd=installed["base"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        ok = False
        while time.monotonic() < deadline and proc.poll() is None:
            if subprocess.run(_healthcheck_command(port), capture_output=True, timeout=10).returncode == 0:
                ok = True
                break
            time.sleep(0.25)
        alive = proc.poll() is None  # still serving: it did not die after answering
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    assert ok and alive, f"healthcheck never passed under read-only mounts; rc={proc.returncode}\n{err}"
    fallback = [line for line in err.splitlines() if "numba has no writable cache directory" in line]
    assert len(fallback) == 1 and "without a cache" in fallback[0], err
