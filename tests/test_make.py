"""The README's set-up commands (``make run``, ``make test``) and their offline promise.

The Makefile installs into a virtual environment (current distributions refuse ``pip install`` into
the system Python), reinstalls only when ``pyproject.toml`` is newer than its stamp, and installs
without build isolation, so that once installed nothing needs the network. The real check runs
``make test`` on a clone: once to install, then with pip's index disabled (``PIP_NO_INDEX=1``).
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import own_make_env

REPO = Path(__file__).resolve().parents[1]
MAKEFILE = (REPO / "Makefile").read_text()
# One quick test, without the conftest (whose session fixture would compile every kernel afresh
# for the clone's paths): the point is that `make test` runs the suite offline, not which test.
INNER_ARGS = "ARGS=-q -p no:cacheprovider --noconftest tests/test_make.py::test_build_requires_are_pyproject_s"

needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")


def _make(cwd: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "--no-print-directory", *args],
        cwd=cwd,
        env=own_make_env(**env),
        capture_output=True,
        text=True,
        timeout=900,
    )


def test_build_requires_are_pyproject_s():
    tomllib = pytest.importorskip("tomllib")
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["build-system"]["requires"]
    line = re.search(r"^BUILD_REQUIRES := (.*)$", MAKEFILE, re.M).group(1)
    assert sorted(re.findall(r'"([^"]+)"', line)) == sorted(declared)


def test_ci_runs_the_readme_test_command():
    ci = (REPO / ".ci" / "run").read_text()
    assert re.search(r"^exec make test\b", ci, re.M), ci
    start_here = (REPO / "README.md").read_text().split("## Start here", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)```", start_here, re.S)
    assert [c.strip() for c in commands] == ["make run", "make test"]


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    """A git clone with this tree's Makefile and a venv that sees the installed dependencies."""
    base = tmp_path_factory.mktemp("make")
    clone = base / "repo"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True, timeout=120)
    shutil.copy(REPO / "Makefile", clone / "Makefile")
    # --system-site-packages: the dependencies are already on this machine, so the test needs no
    # download but the build backend's; a fresh `python3 -m venv` is what the Makefile itself makes.
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", str(clone / ".venv")], check=True, timeout=120
    )
    # The dependencies this interpreter has (the project's own venv under `make test`) are on the
    # clone's path too, so its install finds them there instead of installing them again (a
    # minute on a 2-core machine); the plain path line runs none of their .pth files, so the
    # clone imports its own tree. mypy starts from this tree's cache when there is one.
    (site_dir,) = (clone / ".venv" / "lib").glob("python3*/site-packages")
    (site_dir / "wmr-test-deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    if (REPO / ".mypy_cache").is_dir():
        shutil.copytree(REPO / ".mypy_cache", clone / ".mypy_cache")
    return clone


@needs_make
@pytest.mark.slow
def test_second_run_installs_nothing_and_needs_no_network(clone):
    # The first and third steps make only the install stamp `make test` depends on: the whole
    # `make test` (lint, format, types, the suite) runs once, offline, in the second. Each full
    # run costs about a minute on a 2-core machine, mostly mypy and compiling the kernels.
    stamp_target = ".venv/.installed-test"
    first = _make(clone, stamp_target)
    assert first.returncode == 0, first.stdout + first.stderr
    assert "--no-build-isolation" in first.stdout
    stamp = clone / ".venv" / ".installed-test"
    installed_at = stamp.stat().st_mtime_ns

    second = _make(clone, "test", INNER_ARGS, PIP_NO_INDEX="1")
    assert second.returncode == 0, second.stdout + second.stderr
    assert "pip" not in second.stdout, second.stdout  # no install at all
    assert "passed" in second.stdout
    assert stamp.stat().st_mtime_ns == installed_at

    # A changed pyproject.toml reinstalls, still offline: the build backend is in the venv.
    os.utime(clone / "pyproject.toml")
    again = _make(clone, stamp_target, PIP_NO_INDEX="1")
    assert again.returncode == 0, again.stdout + again.stderr
    assert "install -q --no-build-isolation -e" in again.stdout
    assert stamp.stat().st_mtime_ns > installed_at


@needs_make
def test_run_starts_the_lab_from_the_venv_and_passes_args(tmp_path):
    (tmp_path / "Makefile").write_text(MAKEFILE)
    (tmp_path / "pyproject.toml").write_text("")
    venv = tmp_path / ".venv"
    (venv / "bin").mkdir(parents=True)
    for name in ("python", ".build-backend", ".installed"):
        (venv / ("bin" if name == "python" else "") / name).touch()
    dry = _make(tmp_path, "-n", "run", "ARGS=--port 9000")
    assert dry.returncode == 0, dry.stderr
    assert dry.stdout.split() == [".venv/bin/wmr-lab", "--port", "9000"]  # installed: no pip


def _dry_venv(tmp_path: Path) -> None:
    """This Makefile beside an installed-looking venv, so a dry run prints only the recipes asked for."""
    (tmp_path / "Makefile").write_text(MAKEFILE)
    (tmp_path / "pyproject.toml").write_text("")
    venv = tmp_path / ".venv"
    (venv / "bin").mkdir(parents=True)
    for name in ("bin/python", ".build-backend", ".installed", ".installed-test"):
        (venv / name).touch()


def _pytest_stages(lines: list[str]) -> list[str]:
    return [line for line in lines if "-m pytest" in line]


CHECKS = [
    ".venv/bin/python -m ruff check .",
    ".venv/bin/python -m ruff format --check .",
    ".venv/bin/python -m mypy",
]


@needs_make
def test_test_runs_the_checks_then_the_fast_tier_then_the_rest(tmp_path):
    tomllib = pytest.importorskip("tomllib")
    _dry_venv(tmp_path)
    # No Chromium or tini at these paths: their installs are in the dry run, after the checks.
    dry = _make(tmp_path, "-n", "test", "CHROMIUM=/nonexistent/chromium", "TINI=/nonexistent/tini", "ARGS=-q -x")
    assert dry.returncode == 0, dry.stderr
    lines = dry.stdout.splitlines()
    assert [line for line in lines if line in CHECKS] == CHECKS
    first_install = next(i for i, line in enumerate(lines) if "apt-get install" in line)
    assert lines.index(CHECKS[-1]) < first_install, "a lint error should fail before Chromium is installed"
    fast, browser, beside, alone = _pytest_stages(lines)
    assert lines.index(CHECKS[-1]) < lines.index(fast) < lines.index(browser) < lines.index(alone)
    tier = re.search(r'-m "([^"]+)"', fast).group(1)
    assert tier == "not browser and not slow"
    # The browser tests in the background beside the other slow ones; make waits for both.
    assert browser.rstrip(" \\").endswith("& browser=$!;") and "wait $browser" in lines[lines.index(beside) + 1]
    # Each stage with ARGS; selecting nothing passes.
    for stage in (fast, browser, beside, alone):
        assert " -q -x" in stage, stage
    for stage in (fast, beside, alone):
        assert "|| [ $? -eq 5 ]" in stage, stage
    # Together the stages select every test once: each combination of the markers in one stage.
    stages = [re.search(r'-m "([^"]+)"', stage).group(1) for stage in (fast, browser, beside, alone)]
    for marks in itertools.product((False, True), repeat=3):
        names = dict(zip(("browser", "slow", "alone"), marks, strict=True))
        if names["alone"] and not names["slow"]:
            continue  # conftest marks a test alone only when it is slow
        chosen = [expr for expr in stages if eval(expr, {}, names)]  # pytest -m is Python syntax
        assert len(chosen) == 1, (names, chosen)
    # The checkers are in the test extras, which make installs for `make check`.
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]["test"]
    assert {re.split(r"[<>=]", e)[0] for e in extras} >= {"ruff", "mypy"}
    # The markers the tiers select on are registered (pytest warns of an unknown one, and -m
    # would select on a typo silently).
    markers = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["markers"]
    assert {m.split(":")[0] for m in markers} >= {"browser", "slow"}


@needs_make
def test_test_fast_runs_the_checks_and_the_fast_tier_only(tmp_path):
    _dry_venv(tmp_path)
    dry = _make(tmp_path, "-n", "test-fast", "CHROMIUM=/nonexistent/chromium", "ARGS=-q")
    assert dry.returncode == 0, dry.stderr
    lines = dry.stdout.splitlines()
    assert [line for line in lines if line in CHECKS] == CHECKS
    assert not any("apt-get" in line for line in lines), "the fast tier needs no browser"
    (fast,) = _pytest_stages(lines)
    assert fast.endswith('-m "not browser and not slow" -q'), fast  # a selection of nothing fails here


def test_a_pytest_stage_that_selects_nothing_passes_and_a_failing_one_fails(tmp_path):
    """The stage's shell: status 5 (nothing selected) passes, any other failure fails."""
    line = re.search(r"^NONE_SELECTED_OK := (.*)$", MAKEFILE, re.M).group(1).replace("$$", "$")
    for status, ok in ((0, True), (5, True), (1, False), (2, False)):
        done = subprocess.run(["sh", "-c", f"sh -c 'exit {status}' {line}"], timeout=10)
        assert (done.returncode == 0) is ok, status
