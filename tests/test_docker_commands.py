"""The Docker image's install and start commands, run as plain processes (no Docker engine here).

From a ``git clone`` of the repository (what the image's build context holds): build the wheel
that ``pip install .`` installs, check it carries the app, the core and the static files,
install it into a scratch directory, start ``wmr-lab`` from there on a free port, probe it like
the HEALTHCHECK, and check that a busy port makes it exit with a clear message. Then the image's
build step, ENTRYPOINT and CMD as under ``docker run --read-only --tmpfs /tmp --user 10002``
(read-only mounts in private mount and PID namespaces): a start that loads the build-time kernels
instead of compiling, SIGTERM to PID 1 while starting and while serving, and every export format.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

from tests.helpers import wait_for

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
    # tini as PID 1 (docker stop), from Debian's package; /tmp for matplotlib under --read-only
    assert _json_line("ENTRYPOINT") == ["/usr/bin/tini", "--"]
    assert re.search(r"apt-get install -y --no-install-recommends tini\b", DOCKERFILE)
    assert _dockerfile_env()["MPLCONFIGDIR"].startswith("/tmp/")
    assert "warm-up.html" in _build_step(), "the build step compiles the app's kernel too (an HTML export)"
    readme = (REPO / "README.md").read_text()
    docker = readme[readme.index("## Docker") :].split("\n## ", 1)[0]
    assert "docker run --rm --read-only --tmpfs /tmp -p 8080:8080 wmr-lab" in docker
    assert '".[media]"' in docker and "tini" in docker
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
        "app/server/cli.py",
        "app/server/lab.py",
        "app/tab/session.py",
        "app/server/_static/teaching.md",
        "app/server/page_assets/lab.js",  # the lab's page (app/server/page.py)
        "app/server/page_assets/lab.css",
        "wmr_core/__init__.py",
        "wmr_core/simulation.py",
    ):
        assert required in names, required
    entry = [n for n in names if n.endswith("entry_points.txt")]
    text = zipfile.ZipFile(installed["wheel"]).read(entry[0]).decode()
    assert "wmr-lab = app.server.cli:main" in text


def _start(installed, port: int, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(installed["site"]), NUMBA_CACHE_DIR=str(installed["base"] / "numba"))
    env.pop("WMR_LAB_STATIC", None)
    script = installed["site"] / "bin" / "wmr-lab"
    cmd = [sys.executable, str(script)] if script.exists() else [sys.executable, "-m", "app.server.cli"]
    return subprocess.Popen(
        cmd + ["--host", "127.0.0.1", "--port", str(port), *extra],
        cwd=installed["base"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


#: How long a fresh install may take to serve: it compiles every kernel into an empty numba cache,
#: which takes tens of seconds on a quiet 2-core machine and several times that with both cores
#: busy (a CI run beside other work failed a 90 s deadline). The wait ends as soon as it serves.
START_TIMEOUT_S = 300.0


def _healthy(port: int) -> bool:
    """The image's HEALTHCHECK command passes against 127.0.0.1:``port``."""
    return subprocess.run(_healthcheck_command(port), capture_output=True, timeout=10).returncode == 0


def test_start_command_serves_and_passes_healthcheck(installed, image_build):
    # image_build: the image's build step compiles beside this start (see the fixture)
    port = free_port()
    proc = _start(installed, port)
    try:
        ok = wait_for(
            lambda: proc.poll() is not None or _healthy(port),
            START_TIMEOUT_S,
            "the healthcheck",
            0.25,
        )
        assert ok and proc.poll() is None, (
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


# -- docker run --read-only --tmpfs /tmp --user 10002 -------------------------------------------
#
# Each command runs in a private mount namespace laid out like the container: the install (site/),
# the build-time numba cache (numba/) and the working directory under one read-only mount, HOME
# and /var/tmp read-only, a fresh empty /tmp over the original one as docker mounts --tmpfs (mode
# 1777, nosuid, nodev, noexec; here a bind mount of a test directory, so the test can look into it
# afterwards), and out/ writable as a -v volume would be. The command is the Dockerfile's
# own ENTRYPOINT + CMD (or its build step), run as a UID with no passwd entry and HOME=/ as
# `--user 10002` does, when that UID may run this interpreter (root otherwise: the read-only mounts
# bind root too). Tests run as root, so permission bits alone would restrict nothing.

ROOT = "/media"  # where the namespaces mount the scratch install: outside /tmp, which gets replaced
IMAGE_CACHE = f"{ROOT}/image-cache"  # the image's NUMBA_CACHE_DIR (not the one the tests above use)
OTHER_UID = 10002
CACHE_FILES = (".nbi", ".nbc")


def _json_line(instruction: str) -> list[str]:
    """The exec form of the Dockerfile's (last) ``instruction`` line, e.g. ``ENTRYPOINT``."""
    import json

    lines = re.findall(rf"^{instruction} (\[.*\])$", DOCKERFILE, re.M)
    assert lines, f"the Dockerfile has no {instruction} in exec form"
    return json.loads(lines[-1])


def _dockerfile_env() -> dict[str, str]:
    """The variables the Dockerfile's ENV instructions set."""
    env: dict[str, str] = {}
    for block in re.findall(r"^ENV ((?:.*\\\n)*.*)$", DOCKERFILE, re.M):
        for item in shlex.split(block.replace("\\\n", " ")):
            name, _, value = item.partition("=")
            env[name] = value
    return env


def _build_step() -> str:
    """The shell command of the Dockerfile's RUN after ``USER lab``: the build-time compilation."""
    after_user = DOCKERFILE.split("\nUSER lab\n", 1)[1]
    run = re.search(r"^RUN ((?:.*\\\n)*.*)$", after_user, re.M)
    assert run, "no RUN after USER lab"
    return run.group(1).replace("\\\n", " ")


def _unshare_ok() -> str | None:
    if shutil.which("unshare") is None:
        return "util-linux's unshare is not installed"
    probe = subprocess.run(["unshare", "-m", "mount", "--bind", "/tmp", "/tmp"], capture_output=True, timeout=30)
    if probe.returncode:
        return "unshare -m with bind mounts is not permitted here"
    if not os.path.isdir(ROOT):
        return f"{ROOT} (the namespaces' mount point) does not exist"
    return None


@pytest.fixture(scope="module")
def image_build(installed):
    """The scratch install laid out as the image, its build step (the Dockerfile's, compiling every
    kernel) started and not waited for: ``test_start_command_serves_and_passes_healthcheck`` asks
    for it first, so the build compiles on one core while that start compiles on the other. The
    reason instead when namespaces cannot be made here."""
    why_not = _unshare_ok()
    if why_not:
        return {"skip": why_not}
    base = installed["base"]
    os.chmod(base, 0o755)  # mktemp's 0700 would keep the other user out of the whole install
    bin_dir = base / "bin"
    bin_dir.mkdir(exist_ok=True)
    # `python` and `wmr-lab` as the image's PATH has them: this interpreter, the installed script
    for name, target in (("python", ""), ("wmr-lab", f" {ROOT}/site/bin/wmr-lab")):
        wrapper = bin_dir / name
        wrapper.write_text(f'#!/bin/sh\nexec {shlex.quote(sys.executable)}{target} "$@"\n')
        wrapper.chmod(0o755)
    (base / "out").mkdir(mode=0o777, exist_ok=True)
    (base / "out").chmod(0o777)
    image_env = _dockerfile_env()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "MPL")) and k != "TMPDIR"}
    env.pop("WMR_LAB_STATIC", None)
    env.update(image_env)
    env.update(NUMBA_CACHE_DIR=IMAGE_CACHE, PYTHONPATH=f"{ROOT}/site", PATH=f"{ROOT}/bin:{env['PATH']}")
    assert image_env["NUMBA_CACHE_DIR"] and image_env["MPLCONFIGDIR"].startswith("/tmp/")
    needed = {sys.prefix, sys.base_prefix, os.path.dirname(os.path.realpath(sys.executable))}
    keep = _kept_under_tmp(needed)
    for n in range(len(keep)):
        (base / f"keep-{n}").mkdir(exist_ok=True)
    lab = {"base": base, "env": env, "user": [], "reveal": [], "hidden": set(), "home": str(Path.home()), "uid": 0}
    lab["keep"] = keep
    reveal = _reveal_steps(base, {path for path in needed if not _under_tmp(path)})
    if shutil.which("setpriv") and reveal is not None:
        other = {"user": ["setpriv", f"--reuid={OTHER_UID}", f"--regid={OTHER_UID}", "--clear-groups"]}
        other.update(reveal=reveal[0], hidden=reveal[1], uid=OTHER_UID)
        probe = _namespace({**lab, **other}, "exec python -c ''", tmp=_fresh_tmp(base, "probe-tmp"))
        if subprocess.run(probe, env=env, capture_output=True, timeout=60).returncode == 0:
            lab.update(other)
    # The image's build step, as its user: the cache directory is writable then.
    build = _namespace(lab, _build_step(), tmp=_fresh_tmp(base, "build-tmp"), read_only=False, as_user=False)
    log = base / "build.log"  # a file, not a pipe: nobody reads the build while it runs
    with log.open("w") as out:
        proc = subprocess.Popen(build, env=env, stdout=out, stderr=subprocess.STDOUT, text=True)
    yield {"lab": lab, "proc": proc, "log": log}
    if proc.poll() is None:  # a run that never asked for the container
        proc.kill()
        proc.wait(timeout=30)


@pytest.fixture(scope="module")
def container(image_build):
    """The scratch install laid out as the image: built (the Dockerfile's build step) once."""
    if "skip" in image_build:
        pytest.skip(image_build["skip"])
    lab, proc = image_build["lab"], image_build["proc"]
    proc.wait(timeout=600)
    assert proc.returncode == 0, image_build["log"].read_text()
    lab["cache"] = _cache_files(lab["base"] / IMAGE_CACHE.rsplit("/", 1)[1])
    assert any(name.endswith(".nbc") for name in lab["cache"]), "the build step cached nothing"
    return lab


def _reveal_steps(base: Path, paths: set[str]) -> tuple[list[str], set[str]] | None:
    """Mount steps that let the other user reach ``paths`` (this interpreter and its libraries)
    through a directory closed to it (``/root`` holds a pyenv interpreter): in the namespace, a
    read-only tmpfs over that directory shows only the entries on the way. None when a second
    closed directory lies below the first. Also returns the directories so covered."""
    blocked: dict[str, set[str]] = {}
    for path in paths:
        parts = Path(path).parts
        for i in range(1, len(parts)):
            ancestor = str(Path(*parts[:i]))
            if not os.stat(ancestor).st_mode & 0o001:
                blocked.setdefault(ancestor, set()).add(parts[i])
    if any(inner.startswith(outer.rstrip("/") + "/") for outer in blocked for inner in blocked):
        return None
    steps = []
    for n, (ancestor, children) in enumerate(sorted(blocked.items())):
        (base / f"reveal-{n}").mkdir(exist_ok=True)
        stage, q = f"{ROOT}/reveal-{n}", shlex.quote
        steps += [f"mount --bind {q(ancestor)} {stage}", f"mount -t tmpfs -o mode=0755 tmpfs {q(ancestor)}"]
        for child in sorted(children):
            if not os.path.isdir(os.path.join(ancestor, child)):
                return None
            inner = q(os.path.join(ancestor, child))
            steps += [f"mkdir {inner}", f"mount --bind {stage}/{q(child)} {inner}"]
        steps.append(f"mount -o remount,ro {q(ancestor)}")
    return steps, set(blocked)


def _under_tmp(path: str) -> bool:
    return path == "/tmp" or path.startswith("/tmp/")


def _kept_under_tmp(paths: set[str]) -> list[str]:
    """The outermost of ``paths`` under /tmp. This interpreter stands in for the image's, which
    lives outside /tmp; a checkout under /tmp (``git clone . "$(mktemp -d)/c"``) has its virtual
    environment there, so each namespace binds these back, read-only, into its fresh /tmp."""
    under = sorted(path for path in paths if _under_tmp(path))
    return [path for path in under if not any(path.startswith(outer.rstrip("/") + "/") for outer in under)]


def _fresh_tmp(base: Path, name: str) -> Path:
    """An empty directory to mount as the container's /tmp (docker's --tmpfs is mode 1777)."""
    tmp = base / name
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    tmp.chmod(0o1777)
    return tmp


def _namespace(
    lab: dict, command: str, *, tmp: Path, read_only: bool = True, as_user: bool = True, pid1: bool = False
) -> list[str]:
    """argv that runs the shell ``command`` in the container's mount layout (see above)."""
    q = shlex.quote
    base = lab["base"]
    steps = [f"mount --bind {q(str(base))} {ROOT}"]
    kept = list(enumerate(lab["keep"]))
    steps += [f"mount --bind {q(path)} {ROOT}/keep-{n}" for n, path in kept]  # before /tmp is replaced
    if as_user:
        steps += lab["reveal"]
    else:
        lab = {**lab, "hidden": set()}
    if read_only:
        steps.append(f"mount -o remount,ro,bind {ROOT}")
    steps.append(f"mount --bind {q(str(base / 'out'))} {ROOT}/out")
    if read_only:
        for path in sorted({lab["home"], "/var/tmp"} - lab["hidden"]):  # a hidden one is read-only already
            steps.append(f"mount --bind {q(path)} {q(path)} && mount -o remount,ro,bind {q(path)}")
    # --tmpfs /tmp: over the original /tmp (where the scratch install is: mounted at ROOT above)
    steps.append(f"mount --bind {q(str(tmp))} /tmp && mount -o remount,bind,rw,nosuid,nodev,noexec /tmp")
    for n, path in kept:
        steps.append(
            f"mkdir -p {q(path)} && mount --bind {ROOT}/keep-{n} {q(path)} && mount -o remount,ro,bind {q(path)}"
        )
    steps.append(f"cd {ROOT}")
    if read_only:  # the mounts really are read-only (root ignores permission bits, not ro mounts)
        steps.append(f"! touch {IMAGE_CACHE}/probe 2>/dev/null && ! touch {ROOT}/probe 2>/dev/null")
    user = f"HOME=/ {' '.join(lab['user'])} " if as_user and lab["user"] else ""
    script = " && ".join(steps) + f" && exec env {user}sh -c {q(command)}"
    if pid1:  # a PID namespace of its own, whose PID 1 is what `command` execs (as in a container)
        return ["unshare", "--mount", "--pid", "--fork", "--mount-proc", "--kill-child", "sh", "-c", script]
    return ["unshare", "--mount", "sh", "-c", script]


def _cache_files(directory: Path) -> dict[str, bytes]:
    """numba's cache files under ``directory``: relative path -> contents."""
    return {
        str(path.relative_to(directory)): path.read_bytes()
        for path in directory.rglob("*")
        if path.is_file() and path.name.endswith(CACHE_FILES)
    }


def _assert_reused(lab: dict, tmp: Path, err: str) -> None:
    """numba's cache in the container's /tmp is the build-time one, unchanged: every kernel was
    loaded (nothing compiled, or numba would have added an object file and rewritten an index)."""
    fallback = [line for line in err.splitlines() if "numba has no writable cache directory" in line]
    assert len(fallback) == 1, err
    copy = tmp / f"wmr-lab-numba-{lab['uid']}"
    assert f"caching compiled code in /tmp/wmr-lab-numba-{lab['uid']} instead" in fallback[0], fallback[0]
    assert re.search(
        rf"starting from a copy of {IMAGE_CACHE} \({len(lab['cache'])} files copied in \d+ ms\)", fallback[0]
    )
    reused = _cache_files(copy)
    assert sorted(reused) == sorted(lab["cache"]), "numba compiled and cached something at start"
    assert all(reused[name] == data for name, data in lab["cache"].items()), "numba rewrote a cache file"


def _pid1(unshare: subprocess.Popen, timeout: float = 30) -> int:
    """The host PID of the namespace's PID 1 once it runs the Dockerfile's init with a child."""
    psutil = pytest.importorskip("psutil")
    init = _json_line("ENTRYPOINT")[0]

    def init_with_a_child() -> int | None:
        if unshare.poll() is not None:
            return -1
        return next((c.pid for c in psutil.Process(unshare.pid).children() if c.exe() == init and c.children()), None)

    pid = wait_for(init_with_a_child, timeout, f"{init} with a child under unshare", 0.01)
    if pid == -1:
        err = unshare.stderr.read() if unshare.stderr else ""
        raise AssertionError(f"no {init} with a child under unshare; rc={unshare.poll()}\n{err}")
    return pid


def _image_command(port: int) -> str:
    """The Dockerfile's ENTRYPOINT + CMD, on ``port`` of 127.0.0.1."""
    argv = _json_line("ENTRYPOINT") + _json_line("CMD")
    assert argv[-4:] == ["--host", "0.0.0.0", "--port", "8080"]
    return "exec " + shlex.join(argv[:-4] + ["--host", "127.0.0.1", "--port", str(port)])


def test_read_only_start_reuses_the_build_time_kernels_and_stops_as_pid_1(container):
    """`docker run --read-only --tmpfs /tmp --user 10002`: the lab serves and passes the health
    check without compiling (the build-time cache is copied into /tmp and used as it is), and
    `docker stop` (SIGTERM to PID 1) then stops it at once, with status 0."""
    if not os.access(_json_line("ENTRYPOINT")[0], os.X_OK):
        pytest.skip(f"{_json_line('ENTRYPOINT')[0]}, the image's init, is not installed here (apt-get install tini)")
    tmp = _fresh_tmp(container["base"], "run-tmp")
    port = free_port()
    started = time.monotonic()
    proc = subprocess.Popen(
        _namespace(container, _image_command(port), tmp=tmp, pid1=True),
        env=container["env"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[str] = []  # its stdout, read as it comes: "serving" is the line after the health check
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    err_lines: list[str] = []
    errors = threading.Thread(target=lambda: err_lines.extend(iter(proc.stderr.readline, "")), daemon=True)
    reader.start()
    errors.start()
    try:
        init = _pid1(proc)
        ok = wait_for(lambda: proc.poll() is not None or _healthy(port), START_TIMEOUT_S, "the healthcheck", 0.1)
        ok = ok and proc.poll() is None
        serving_after = time.monotonic() - started
        wait_for(
            lambda: proc.poll() is not None or any("WMR Trajectory Lab:" in line for line in lines),
            max(started + START_TIMEOUT_S - time.monotonic(), 0.0),
            "the lab's address line",
            0.05,
            fail=False,
        )
        alive = proc.poll() is None
        os.kill(init, signal.SIGTERM)  # what `docker stop` sends, to the container's PID 1
        stopped = time.monotonic()
        proc.wait(timeout=30)
        stop_s = time.monotonic() - stopped
        reader.join(timeout=10)
        errors.join(timeout=10)
        out, err = "".join(lines), "".join(err_lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert ok and alive, f"the health check never passed under read-only mounts; rc={proc.returncode}\n{err}"
    print(
        f"read-only start as uid {container['uid']}: health check passed {serving_after:.1f} s after the start; "
        f"SIGTERM to PID 1 ended it in {stop_s:.2f} s\n" + "".join(line for line in err_lines if "numba" in line)
    )
    assert "cannot cache function" not in err
    _assert_reused(container, tmp, err)
    assert f"http://127.0.0.1:{port}/" in out
    assert proc.returncode == 0, err
    assert stop_s < 5, f"SIGTERM to PID 1 took {stop_s:.1f} s (docker stop waits 10 s, then kills)"


def test_sigterm_to_pid_1_during_start_up_ends_it_at_once(container):
    """`docker stop` right after `docker run`: SIGTERM reaches PID 1 while the lab is still
    importing. Without an init the kernel drops it (PID 1 has no handler yet) and docker kills
    the container 10 s later; under the image's init it ends at once."""
    init_path = _json_line("ENTRYPOINT")[0]
    if not os.access(init_path, os.X_OK):
        pytest.skip(f"{init_path}, the image's init, is not installed here (apt-get install tini)")
    proc = subprocess.Popen(
        _namespace(container, _image_command(free_port()), tmp=_fresh_tmp(container["base"], "stop-tmp"), pid1=True),
        env=container["env"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        started = time.monotonic()
        init = _pid1(proc)
        sent_after = time.monotonic() - started
        os.kill(init, signal.SIGTERM)
        sent = time.monotonic()
        out, err = proc.communicate(timeout=30)
        stop_s = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert sent_after < 1, f"the init had no child until {sent_after:.1f} s"
    assert stop_s < 3, f"SIGTERM to PID 1 {sent_after:.2f} s after the start took {stop_s:.1f} s to end it"
    # Killed by the signal (128 + 15) or start-up interrupted (130): never served, never a traceback.
    assert proc.returncode in (130, 143), (proc.returncode, err)
    assert "Traceback" not in err and "WMR Trajectory Lab:" not in out


EXPORT_CHECKS = {  # each format's first bytes (MP4: the ftyp box after its 4-byte size)
    "html": lambda data: b"<html" in data[:2000].lower(),
    "png": lambda data: data.startswith(b"\x89PNG\r\n\x1a\n"),
    "svg": lambda data: b"<svg" in data[:2000],
    "mp4": lambda data: data[4:8] == b"ftyp",
    "gif": lambda data: data.startswith(b"GIF89a"),
}


def test_every_export_format_writes_under_read_only(container):
    """`docker run --read-only --tmpfs /tmp --user 10002 -v "$PWD:/out" wmr-lab wmr-lab simulate
    --out /out/run.EXT` for every export: HTML (charts drawn by matplotlib), PNG and SVG
    (matplotlib's config directory in /tmp), MP4 (ffmpeg writes it in /tmp first) and GIF; and
    none of them compiles a kernel."""
    tmp = _fresh_tmp(container["base"], "export-tmp")
    out = container["base"] / "out"
    for old in out.glob("run.*"):
        old.unlink()
    commands = " && ".join(f"wmr-lab simulate --duration 4 --out {ROOT}/out/run.{fmt}" for fmt in EXPORT_CHECKS)
    done = subprocess.run(
        _namespace(container, commands, tmp=tmp), env=container["env"], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    for fmt, valid in EXPORT_CHECKS.items():
        path = out / f"run.{fmt}"
        assert path.is_file() and valid(path.read_bytes()), f"{fmt}: {done.stderr}"
        assert f"wrote {ROOT}/out/run.{fmt}" in done.stderr
    assert "not a writable directory" not in done.stderr, done.stderr  # matplotlib's, without MPLCONFIGDIR
    # the first command copied the cache, the others found the copy: one line each, same copy
    lines = [line for line in done.stderr.splitlines() if "numba has no writable cache directory" in line]
    assert len(lines) == len(EXPORT_CHECKS), done.stderr
    _assert_reused(container, tmp, lines[0])
    assert all("(0 files copied in" in line for line in lines[1:]), lines
