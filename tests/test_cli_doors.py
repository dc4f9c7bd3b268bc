"""The command line as a newcomer meets it (issue 21): every controller kind through ``--controller``,
``compare`` without a file, the command lines of the README, docs/cli.md and docs/user-guide.md as
written, install hints that work, and one line with a documented status, never a traceback, for
every path and file kind.

The commands run in-process (``main(argv)``) where the behaviour allows it; a subprocess only
where a pipe, a redirected standard output or a signal is the point. The only host used is
loopback, on a port that nothing listens on.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import re
import resource
import select
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import app.server.cli as app_cli
import wmr_core.cli as core_cli
from app.exports import hints
from tests.helpers import own_make_env, wait_for
from wmr_core.controllers import CONTROLLERS
from wmr_core.errors import ScenarioError
from wmr_core.io import MAX_SCENARIO_BYTES
from wmr_core.sweep.cli import MAX_SWEEP_BYTES
from wmr_core.sweep.metrics import METRICS

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
CLI_DOC = (REPO / "docs" / "cli.md").read_text(encoding="utf-8")
MAKEFILE = (REPO / "Makefile").read_text(encoding="utf-8")
#: The documents whose ``bash`` blocks hold command lines, and the part of each that holds them.
CLI_DOCS = {
    "README.md": "## The headless command line",
    "docs/cli.md": None,
    "docs/user-guide.md": None,
}
#: First words of lines in those blocks that are not the lab's command line: make is
#: tests/test_make.py's, docker tests/test_docker_commands.py's.
NOT_CLI = {"make", "docker"}


@pytest.fixture(autouse=True)
def _signal_handlers():
    """The CLIs' main() sets SIGINT/SIGTERM handlers: give the test process its own back."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


def run(capsys, main, *argv: str) -> tuple[int, str, str]:
    """``main(argv)``'s status (a ``SystemExit`` from argparse counts), stdout and stderr."""
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return status, out, err


def one_line(err: str) -> str:
    """The one line on stderr (no traceback, no second line)."""
    lines = [line for line in err.splitlines() if not line.startswith("progress:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("wmr-lab:"), err
    return lines[0]


def summary_json(out: str) -> dict:
    return json.loads(out)


# -- 1. every controller kind through --controller, every option against every kind -------------
def _kind_has(kind: str, field: str) -> bool:
    return field in CONTROLLERS.get(kind).model_fields


@pytest.mark.parametrize("kind", CONTROLLERS.kinds())
def test_every_registered_controller_kind_runs_through_controller(capsys, tmp_path, kind):
    saved = tmp_path / "ran.json"
    status, out, err = run(
        capsys, core_cli.main, "simulate", "--controller", kind, "--duration", "1", "--json", "--save-scenario", saved
    )
    assert status in (0, 3), err
    assert summary_json(out)["samples"] > 0
    assert json.loads(saved.read_text())["controller"]["kind"] == kind


@pytest.mark.parametrize("kind", CONTROLLERS.kinds())
@pytest.mark.parametrize("start", CONTROLLERS.kinds())
def test_another_kind_starts_from_its_defaults_keeping_the_shared_fields(tmp_path, start, kind):
    """A file of kind ``start`` with λ, the rate and the model changed, run as ``kind``: the GUI's rule."""
    controller = {"kind": start, "rate_hz": 500.0, "model": "exact"}
    if _kind_has(start, "lam"):
        controller["lam"] = 3.5
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"controller": controller}))
    args = core_cli.build_parser().parse_args(["simulate", str(path), "--controller", kind])
    got = core_cli._scenario_from_args(args).controller
    defaults = CONTROLLERS.create(kind)
    assert got.kind == kind and got.rate_hz == 500.0 and got.model == "exact"
    for name in type(got).model_fields:
        if name == "lam":
            assert got.lam == (3.5 if _kind_has(start, "lam") else defaults.lam)
        elif name not in ("kind", "rate_hz", "model"):
            same_kind = start == kind
            assert same_kind or getattr(got, name) == getattr(defaults, name), name


#: A valid value of every simulate option that changes the scenario.
OPTION_VALUES = {
    "--trajectory": "line",
    "--lam": "3",
    "--duration": "0.5",
    "--rate": "500",
    "--payload": "1",
    "--steering-rate": "consistent",
    "--plant": "friction",
    "--mu": "0.8",
    "--h": "0.25",
    "--tau-f-max": "5",
    "--tau-alpha-max": "5",
    "--steering-rate-max": "5",
    "--noise-position": "0.001",
    "--noise-heading": "0.001",
    "--noise-steering": "0.001",
    "--noise-speed": "0.001",
    "--noise-steering-rate": "0.001",
    "--seed": "1",
}
#: The options that do not change the scenario (outputs, the base scenario, the controller itself).
NOT_SCENARIO = {"--help", "--out", "--every", "--rate-out", "--preset", "--controller", "--save-scenario", "--json"}
#: Options that apply to some controller kinds only: option -> the field the kind must have.
KIND_SPECIFIC = {"--lam": "lam"}


def _simulate_options() -> set[str]:
    parser = argparse.ArgumentParser()
    core_cli.add_simulate_arguments(parser)
    return {next(o for o in a.option_strings if o.startswith("--")) for a in parser._actions if a.option_strings}


def test_the_option_table_covers_every_simulate_option():
    assert _simulate_options() == set(OPTION_VALUES) | NOT_SCENARIO


@pytest.mark.parametrize("kind", CONTROLLERS.kinds())
def test_every_option_against_every_kind_runs_or_is_refused_in_one_line(capsys, kind):
    for option, value in OPTION_VALUES.items():
        argv = ["simulate", "--controller", kind, "--duration", "0.5", option, value, "--json"]
        status, out, err = run(capsys, core_cli.main, *argv)
        field = KIND_SPECIFIC.get(option)
        if field is not None and not _kind_has(kind, field):
            line = one_line(err)
            assert status == 2 and f"{option}: does not apply to controller kind '{kind}'" in line, line
        else:
            assert status in (0, 3), (argv, err)
            assert summary_json(out)["t_end"] > 0


def test_steering_rate_bogus_is_one_clean_line(capsys):
    status, _, err = run(capsys, core_cli.main, "simulate", "--steering-rate", "bogus")
    line = one_line(err)
    assert status == 2 and "--steering-rate" in line and "'bogus'" in line
    assert "literal[" not in line and "float:" not in line  # no pydantic union internals


def test_controller_help_describes_every_choice(capsys):
    status, out, _ = run(capsys, core_cli.main, "simulate", "--help")
    text = " ".join(out.split())
    assert status == 0
    for kind in CONTROLLERS.kinds():
        assert f"{kind}: " in text, kind


# -- 2. compare has simulate's defaults and --preset; the README's command lines run ----------------
def test_compare_runs_the_default_scenario_and_a_preset(capsys):
    status, out, err = run(capsys, core_cli.main, "compare")
    assert status == 0, err
    assert all(kind in out for kind in ("tracking", "open_loop", "pure_pursuit", "stanley"))
    status, out_preset, err = run(capsys, core_cli.main, "compare", "--preset", "lambda-fast")
    assert status == 0, err
    assert out_preset != out  # another scenario, another table


def test_compare_refuses_a_file_and_a_preset_together_and_a_txt_out(capsys, tmp_path):
    status, _, err = run(
        capsys, core_cli.main, "compare", REPO / "examples" / "scenario.json", "--preset", "lambda-fast"
    )
    assert status == 2 and "--preset" in one_line(err)
    status, _, err = run(capsys, core_cli.main, "compare", "--out", tmp_path / "t.txt")
    assert status == 2 and "--out" in one_line(err) and ".csv" in err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("main", [core_cli.main, app_cli.main], ids=["python -m wmr_core", "wmr-lab"])
@pytest.mark.parametrize("command", ["simulate", "compare", "sweep"])
def test_every_subcommand_help_ends_with_its_exit_statuses(capsys, main, command):
    status, out, _ = run(capsys, main, command, "--help")
    text = " ".join(out.split())  # as argparse wraps it
    assert status == 0
    assert "exit status: 0 " in text and " 2 " in text and " 130 " in text, out


def doc_cli_lines(name: str) -> list[str]:
    """The command lines of the ``bash`` blocks of document ``name`` (of its section, for the
    README), comments cut; a line that is neither the lab's nor one of :data:`NOT_CLI` fails."""
    text = (REPO / name).read_text(encoding="utf-8")
    section = CLI_DOCS[name]
    if section is not None:
        text = text.split(section, 1)[1].split("\n## ", 1)[0]
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            command = line.split("  #", 1)[0].strip()
            if not command or command.split()[0] in NOT_CLI:
                continue
            assert command.split()[0] in ("wmr-lab", "python", "."), f"{name}: not a command line: {command}"
            lines.append(command)
    return lines


def _run_readme_line(line: str, capsys) -> tuple[int, str]:
    """Run one documented line in-process: ``wmr-lab ...``, ``python -m wmr_core ... [> FILE]``."""
    words = shlex.split(line)
    redirect = None
    if ">" in words:
        at = words.index(">")
        words, redirect = words[:at], words[at + 1]
    if words[0] == "wmr-lab":
        main, argv = app_cli.main, words[1:]
    else:
        assert words[:3] == ["python", "-m", "wmr_core"], line
        main, argv = core_cli.main, words[3:]
    status, out, err = run(capsys, main, *argv)
    if redirect:
        Path(redirect).write_text(out)
    return status, err


def _is_a_server_line(words: list[str]) -> bool:
    return words[0] == "wmr-lab" and (len(words) == 1 or words[1].startswith("-")) and words[1:] != ["--help"]


#: Per document: how many lines at least run (not only parse), and the files they write.
DOC_RUNS = {
    "README.md": (3, {"run.csv", "sweep.csv"}),
    "docs/cli.md": (
        14,
        {"run.csv", "run.html", "run-every10.csv", "my.json", "table.csv", "sweep.csv", "scenario.schema.json"},
    ),
    "docs/user-guide.md": (0, set()),
}


@pytest.mark.parametrize("name", list(CLI_DOCS))
def test_the_documented_command_lines_run_as_written(capsys, tmp_path, monkeypatch, name):
    """From a directory laid out like the repository root (its ``examples/``): every line that needs
    no server, no extra and no cluster runs with status 0; a server line's options parse, and the
    scenario file it names exists."""
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    lines = doc_cli_lines(name)
    assert lines[0] == ". .venv/bin/activate"  # make's venv (VENV ?= .venv), holding the console script
    assert re.search(r"^VENV \?= \.venv$", MAKEFILE, re.M)
    assert (Path(sys.executable).parent / "wmr-lab").exists(), "wmr-lab sits beside the venv's python"
    ran, parsed = [], []
    for line in lines[1:]:
        words = shlex.split(line)
        if _is_a_server_line(words):  # a server: only its options are checked
            args = app_cli.build_parser().parse_args(words[1:])
            assert args.command is None
            assert args.scenario is None or Path(args.scenario).is_file(), line
            parsed.append(line)
            continue
        status, err = _run_readme_line(line, capsys)
        assert status == 0, (line, err)
        ran.append(line)
    at_least, files = DOC_RUNS[name]
    assert len(ran) >= at_least and ran + parsed, (ran, parsed)
    written = {p.name for p in tmp_path.iterdir()}
    assert files <= written, written
    if "scenario.schema.json" in files:
        assert json.loads((tmp_path / "scenario.schema.json").read_text())["title"] == "Scenario"
    if "run-every10.csv" in files:  # 5 s at 1 kHz is 5001 samples: every 10th and the last, 501 rows
        rows = [r for r in (tmp_path / "run-every10.csv").read_text().splitlines() if not r.startswith("#")]
        assert len(rows) == 1 + 501


def test_the_cli_doc_lists_every_option_of_every_subcommand():
    """docs/cli.md names each option of the server and of simulate, compare, sweep and schema."""
    parsers = {"wmr-lab": app_cli.build_parser(), "python -m wmr_core": core_cli.build_parser()}
    missing = []
    for parser in parsers.values():
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        for sub in [parser, *(p for action in subs for p in action.choices.values())]:
            for action in sub._actions:
                for option in action.option_strings:
                    if option.startswith("--") and option != "--help" and f"`{option}" not in CLI_DOC:
                        missing.append(f"{sub.prog} {option}")
    assert not missing, "docs/cli.md does not name: " + ", ".join(sorted(set(missing)))


#: The section of docs/cli.md that documents each command's exit statuses.
CLI_DOC_SECTIONS = {
    (): "## `wmr-lab`: the server",
    ("simulate",): "## `wmr-lab simulate`",
    ("compare",): "## `wmr-lab compare`",
    ("sweep",): "## `wmr-lab sweep`",
}


@pytest.mark.parametrize("command", list(CLI_DOC_SECTIONS), ids=lambda c: " ".join(("wmr-lab", *c)))
def test_the_cli_doc_gives_every_exit_status_of_the_help(capsys, command):
    status, out, _ = run(capsys, app_cli.main, *command, "--help")
    epilog = " ".join(out.split()).split("exit status: ", 1)[1]
    statuses = re.findall(r"(?:^|; )(\d+) ", epilog)
    section = CLI_DOC.split(CLI_DOC_SECTIONS[command], 1)[1].split("\n## ", 1)[0]
    assert status == 0 and statuses, epilog
    missing = [s for s in statuses if not re.search(rf"(?<![\d.]){s}(?![\d.])", section)]
    assert not missing, f"docs/cli.md's {CLI_DOC_SECTIONS[command]!r} does not give statuses {missing}"


# -- 3. the missing-extra hint says what works for this install -----------------------------------
def test_the_media_hint_is_a_command_that_works_here(monkeypatch):
    in_clone = hints.media_hint()
    assert in_clone.startswith(f"cd {REPO} && ") and in_clone.endswith('install -e ".[media]"'), in_clone
    monkeypatch.setattr(hints, "_source_tree", lambda: None)  # an installed wheel (the Docker image)
    wheel = hints.media_hint()
    assert wheel.startswith("pip install 'matplotlib") and "'imageio-ffmpeg" in wheel, wheel
    for hint in (in_clone, wheel):
        assert "wmr-lab[media]" not in hint


def test_no_message_names_the_package_that_is_on_no_index():
    for path in [
        *REPO.glob("app/**/*.py"),
        *REPO.glob("wmr_core/**/*.py"),
        REPO / "README.md",
        *REPO.glob("docs/*.md"),
    ]:
        assert "wmr-lab[media]" not in path.read_text(encoding="utf-8"), path


# -- 4. where the CLI first appears, each document says how to reach it ------------------------------
@pytest.mark.parametrize("name", list(CLI_DOCS))
def test_each_doc_says_how_to_reach_wmr_lab_where_it_first_appears(name):
    text = (REPO / name).read_text(encoding="utf-8")
    first = text.index("`wmr-lab`")
    around = text[max(first - 400, 0) : first + 200]
    assert ". .venv/bin/activate" in around and ".venv/bin/wmr-lab" in around


# -- 6. an empty --host is refused ------------------------------------------------------------------
def _never_bind(*_):
    raise AssertionError("this start must be refused before the server binds")


@pytest.mark.parametrize("host", ["", " "])
def test_an_empty_host_is_refused(capsys, monkeypatch, host):
    monkeypatch.setattr(app_cli, "port_is_free", _never_bind)
    status, _, err = run(capsys, app_cli.main, "--host", host, "--port", "0")
    assert status == 2 and "--host" in one_line(err)


# -- 7. one line and a documented status for every path and file kind ------------------------------
def _free_loopback_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def files(tmp_path) -> dict[str, Path]:
    """Inputs of every kind: devices, a directory, missing paths, bad contents."""
    big_int = tmp_path / "bigint.json"
    big_int.write_text('{"controller": {"lam": ' + "9" * 5000 + "}}")
    huge = tmp_path / "huge.json"
    huge.write_text(" " * (MAX_SCENARIO_BYTES + 10) + "{}")
    boolean = tmp_path / "bool.json"
    boolean.write_text('{"controller": {"lam": true}}')
    text = tmp_path / "text.json"
    text.write_text('{"controller": {"lam": "2"}}')
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "endless.json")
    return {
        "endless (a FIFO)": tmp_path / "endless.json",
        "/dev/null": Path("/dev/null"),
        "directory": tmp_path / "dir",
        "missing": tmp_path / "missing.json",
        "missing directory": tmp_path / "nope" / "s.json",
        "5000-digit integer": big_int,
        "over 1 MB": huge,
        "bool for a number": boolean,
        "string for a number": text,
    }


INPUT_KINDS = [
    "endless (a FIFO)",
    "/dev/null",
    "directory",
    "missing",
    "missing directory",
    "5000-digit integer",
    "over 1 MB",
    "bool for a number",
    "string for a number",
]


@contextlib.contextmanager
def endless_writer(fifo: Path, cap: int):
    """Feed ``fifo`` with zeros, like ``/dev/zero`` but ending (EOF) after ``cap`` bytes; yields a
    list whose one entry is the count written so far. The writer holds the FIFO open for reading
    too (O_RDWR), so it never blocks on open, and waits for room with select(), never a fixed
    sleep. A reader that reads it whole gets ``cap`` bytes, far above any limit, and then EOF."""
    fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
    written, stop, closed = [0], threading.Event(), threading.Event()
    chunk = b"0" * 65536

    def feed() -> None:
        while not stop.is_set() and written[0] < cap:
            select.select([], [fd], [], 0.05)
            try:
                written[0] += os.write(fd, chunk[: cap - written[0]])
            except BlockingIOError:
                continue
        if written[0] >= cap:  # the whole stream was taken: the reader's EOF
            os.close(fd)
            closed.set()

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        yield written
    finally:
        stop.set()
        feeder.join(timeout=10)
        if not closed.is_set():
            os.close(fd)


#: The pipe's own buffer (Linux: 64 KiB) and the writer's one chunk in flight may hold bytes never read.
PIPE_SLACK = 2 * 65536


@pytest.mark.parametrize("kind", INPUT_KINDS)
@pytest.mark.parametrize("command", ["simulate", "compare", "sweep", "serve"])
def test_every_input_path_kind_is_one_line_and_status_2(capsys, monkeypatch, files, tmp_path, command, kind):
    path = files[kind]
    monkeypatch.setattr(app_cli, "port_is_free", _never_bind)  # a file that slipped through fails, never serves
    limit = MAX_SWEEP_BYTES if command == "sweep" else MAX_SCENARIO_BYTES
    if command == "serve":  # the server refuses before it binds anything
        argv = ["--scenario", path, "--port", "0"]
    elif command == "sweep":
        argv = ["sweep", path, "--out", tmp_path / "t.csv", "--no-progress"]
    else:
        argv = [command, path]
    for main in (app_cli.main, core_cli.main) if command != "serve" else (app_cli.main,):
        endless = kind.startswith("endless")
        with endless_writer(path, 3 * limit) if endless else contextlib.nullcontext([0]) as written:
            status, _, err = run(capsys, main, *argv)
        if endless:  # read at most the limit: never the whole stream, and never until memory runs out
            assert written[0] <= limit + 1 + PIPE_SLACK, written[0]
        line = one_line(err)
        assert status == 2, line
        assert str(path) in line or kind in ("5000-digit integer", "bool for a number", "string for a number"), line
    if kind in ("5000-digit integer", "bool for a number", "string for a number") and command != "sweep":
        assert "controller.tracking.lam" in line and str(path) in line, line


@pytest.mark.parametrize(
    "argv, line",
    [
        (["-m", "wmr_core", "simulate", "/dev/zero"], "/dev/zero: more than the limit"),
        (
            ["-m", "app.server.cli", "--scenario", "/dev/full", "--port", "0"],
            "cannot use scenario /dev/full: more than the limit",
        ),
    ],
    ids=["simulate /dev/zero", "--scenario /dev/full"],
)
def test_devices_as_input_read_at_most_the_limit(argv, line):
    """The real devices, in a process whose heap is capped at 1 GiB: reading one whole would be a
    MemoryError there (and no harm to the machine), reading at most the limit is one line."""

    def cap_heap() -> None:
        resource.setrlimit(resource.RLIMIT_DATA, (1 << 30, 1 << 30))

    proc = subprocess.run(
        [sys.executable, *argv], cwd=REPO, preexec_fn=cap_heap, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == f"wmr-lab: {line} of {MAX_SCENARIO_BYTES} bytes", proc.stderr


@pytest.fixture()
def outputs(tmp_path) -> dict[str, Path]:
    (tmp_path / "dir.csv").mkdir()
    (tmp_path / "full.csv").symlink_to("/dev/full")
    (tmp_path / "full.json").symlink_to("/dev/full")
    return {
        "directory": tmp_path / "dir.csv",
        "missing directory": tmp_path / "nope" / "t.csv",
        "full disk": tmp_path / "full.csv",
    }


@pytest.mark.parametrize("kind", ["directory", "missing directory", "full disk"])
@pytest.mark.parametrize(
    "command", ["simulate --out", "simulate --save-scenario", "compare --out", "sweep --out", "schema --out"]
)
def test_every_output_path_kind_is_one_line_naming_it(capsys, outputs, tmp_path, command, kind):
    path = outputs[kind]
    if command == "simulate --save-scenario":
        path = path.with_suffix(".json") if kind != "directory" else path
        argv = ["simulate", "--duration", "0.2", "--save-scenario", path]
    elif command == "sweep --out":
        sweep = tmp_path / "sweep.json"
        sweep.write_text(json.dumps({"base": {"duration": 0.2}, "grid": {"controller.lam": [1, 2]}}))
        argv = ["sweep", sweep, "--out", path, "--no-progress"]
    else:
        name, flag = command.split()
        argv = [name, flag, path] + (["--duration", "0.2"] if name == "simulate" else [])
    status, _, err = run(capsys, core_cli.main, *argv)
    line = one_line(err)
    assert status == 2 and str(path) in line, line


def test_an_unreachable_scheduler_is_one_line(capsys, tmp_path):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"base": {"duration": 0.2}, "grid": {"controller.lam": [1, 2]}}))
    address = f"tcp://127.0.0.1:{_free_loopback_port()}"  # loopback, nothing listening
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        argv = ["sweep", sweep, "--out", tmp_path / "t.csv", "--engine", "dask", "--scheduler", address]
        status, _, err = run(capsys, core_cli.main, *argv, "--no-progress")
    line = one_line(err)
    assert status == 2 and "--scheduler" in line and address in line, line
    assert not (tmp_path / "t.csv").exists()


FULL_STDOUT = "wmr-lab: cannot write standard output: No space left on device"


def test_a_full_standard_output_is_one_line_and_status_2():
    """``simulate --out - > /dev/full`` as a shell runs it: the interpreter's own exit flush included."""
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "wmr_core", "simulate", "--duration", "0.2", "--out", "-"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == FULL_STDOUT and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "argv", [["schema"], ["simulate", "--duration", "0.2"], ["compare", "--preset", "lambda-fast"]]
)
def test_a_full_standard_output_in_process(capsys, monkeypatch, argv):
    with open("/dev/full", "w") as full:
        monkeypatch.setattr(sys, "stdout", full)
        status = core_cli.main(argv)
        monkeypatch.undo()
    err = capsys.readouterr().err
    assert status == 2 and err.strip().splitlines()[-1] == FULL_STDOUT, err


def test_numbers_in_files_are_strict(capsys, tmp_path):
    path = tmp_path / "s.json"
    for value, ok in (("true", False), ('"2"', False), ("2", True), ("2.5", True)):
        path.write_text(f'{{"duration": 0.2, "controller": {{"lam": {value}}}}}')
        status, _, err = run(capsys, core_cli.main, "simulate", path)
        assert (status == 0) == ok, (value, err)
        if not ok:
            assert "controller.tracking.lam" in one_line(err)


# -- 8. every output is checked before the work starts ----------------------------------------------
def test_outputs_are_checked_before_any_run(capsys, monkeypatch, tmp_path):
    def no_work(*_, **__):
        raise AssertionError("the work started before the output was checked")

    compare_module = importlib.import_module("wmr_core.compare")
    sweep_cli = importlib.import_module("wmr_core.sweep.cli")  # wmr_core.sweep is also a function's name

    monkeypatch.setattr(core_cli, "simulate", no_work)
    monkeypatch.setattr(compare_module, "compare", no_work)
    monkeypatch.setattr(sweep_cli, "run_definition", no_work)
    missing = tmp_path / "nonexistent" / "table.csv"
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"base": {}, "grid": {"controller.lam": [1, 2, 3]}}))
    for argv in (
        ["sweep", sweep, "--out", missing],
        ["compare", "--out", missing],
        ["simulate", "--out", missing],
        ["simulate", "--save-scenario", missing.with_suffix(".json")],
    ):
        status, _, err = run(capsys, core_cli.main, *argv)
        line = one_line(err)
        assert status == 2 and str(missing.parent) in line and "does not exist" in line, line


def test_check_output_keeps_an_existing_file_and_leaves_no_new_one(tmp_path):
    existing = tmp_path / "old.csv"
    existing.write_text("keep")
    core_cli.check_output(existing)
    assert existing.read_text() == "keep"
    core_cli.check_output(tmp_path / "new.csv")
    assert not (tmp_path / "new.csv").exists()
    with pytest.raises(ScenarioError, match="is a directory"):
        core_cli.check_output(tmp_path)


# -- 9. the smaller ones -----------------------------------------------------------------------------
@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "PYTHONUNBUFFERED=1"])
def test_a_reader_that_leaves_early_gives_141(unbuffered):
    """``... | head -1``: the reader takes a line and goes while the CSV (about 600 kB) is being written."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    proc = subprocess.Popen(
        [sys.executable, "-m", "wmr_core", "simulate", "--duration", "2", "--out", "-"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    assert proc.stdout.readline().startswith(b"#")
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err


def _catches_sigterm(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status").read_text()
    caught = int(re.search(r"^SigCgt:\s*([0-9a-f]+)$", status, re.M).group(1), 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


@pytest.mark.parametrize("main", [app_cli.main, core_cli.main], ids=["wmr-lab", "python -m wmr_core"])
def test_sigterm_is_handled_before_the_parser_imports_the_core(monkeypatch, main):
    seen = []

    def parser_probe(*_, **__):
        seen.append(signal.getsignal(signal.SIGTERM))
        raise SystemExit(0)

    module = app_cli if main is app_cli.main else core_cli
    monkeypatch.setattr(module, "build_parser", parser_probe)
    with contextlib.suppress(SystemExit):
        main([])
    # The lab's own start-up handler also notes the signal, in case its KeyboardInterrupt is lost.
    expected = app_cli._interrupt_start_up if main is app_cli.main else signal.default_int_handler
    assert seen == [expected]


def test_a_start_up_interrupt_lost_in_a_finalizer_prints_no_traceback(monkeypatch):
    """A SIGTERM during start-up raises KeyboardInterrupt wherever the main thread is; inside a
    finalizer (an import's module-lock callback) Python reports it as "Exception ignored in ...
    Traceback" and goes on, the flag noting it (CI saw that traceback once). Only that one is kept
    quiet; any other unraisable still reaches the hook before it."""
    seen: list[type] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))
    hook = app_cli._quiet_lost_interrupts(sys.unraisablehook)
    monkeypatch.setattr(sys, "unraisablehook", hook)

    class Raises:
        def __init__(self, exc: type[BaseException]) -> None:
            self.exc = exc

        def __del__(self) -> None:
            raise self.exc

    monkeypatch.setattr(app_cli, "_INTERRUPTED_IN_START_UP", threading.Event())
    app_cli._INTERRUPTED_IN_START_UP.set()
    Raises(KeyboardInterrupt)  # dropped at once: its __del__ raises inside a finalizer
    Raises(ValueError)
    app_cli._INTERRUPTED_IN_START_UP.clear()
    Raises(KeyboardInterrupt)  # not ours: a start-up signal would have set the flag
    assert seen == [ValueError, KeyboardInterrupt]


def test_an_interrupt_that_surfaces_as_another_error_still_gives_130(monkeypatch):
    """A start-up signal raised inside an extension's import can come out as that import's own
    error (numpy's ImportError): once the signal is noted, start-up ends with 130, no traceback;
    the same error without a signal is raised as it is."""

    def interrupted_import(_argv: object) -> int:
        app_cli._INTERRUPTED_IN_START_UP.set()  # what the handler does first
        raise ImportError('PyCapsule_Import could not import module "datetime"')

    def broken_import(_argv: object) -> int:
        raise ImportError("no module named numpy")

    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(app_cli, "_INTERRUPTED_IN_START_UP", threading.Event())
    try:
        monkeypatch.setattr(app_cli, "_main", interrupted_import)
        assert app_cli.main([]) == app_cli.EXIT_INTERRUPTED
        monkeypatch.setattr(app_cli, "_main", broken_import)
        with pytest.raises(ImportError, match="numpy"):
            app_cli.main([])
    finally:  # main() set start-up's handlers
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_sigterm_during_start_up_gives_130():
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.server.cli", "--port", "0"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        wait_for(lambda: _catches_sigterm(proc.pid), timeout=60, what="the SIGTERM handler")
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode in (130, 0), err  # 0: it had started serving already (a very fast machine)
    if proc.returncode == 130:
        assert b"WMR Trajectory Lab:" not in out
    assert b"Traceback" not in err


def test_scheduler_and_batch_size_need_the_dask_engine(capsys, tmp_path):
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"base": {}, "grid": {"controller.lam": [1, 2]}}))
    for option, value in (("--scheduler", "tcp://127.0.0.1:8786"), ("--batch-size", "5")):
        status, _, err = run(capsys, core_cli.main, "sweep", sweep, "--out", tmp_path / "t.csv", option, value)
        line = one_line(err)
        assert status == 2 and f"{option}: applies only with --engine dask" in line, line


def test_sweep_help_lists_the_metric_names(capsys):
    status, out, _ = run(capsys, core_cli.main, "sweep", "--help")
    text = " ".join(out.split())
    assert status == 0 and all(name in text for name in METRICS.names())


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")
def test_make_run_reports_the_lab_s_status_as_the_readme_says(tmp_path):
    """GNU make exits 2 for any failed recipe; its "Error N" line carries the lab's status."""
    (tmp_path / "Makefile").write_text(MAKEFILE)
    (tmp_path / "pyproject.toml").write_text("")
    venv = tmp_path / ".venv"
    (venv / "bin").mkdir(parents=True)
    for name in ("bin/python", ".build-backend", ".installed"):
        (venv / name).touch()
    lab = venv / "bin" / "wmr-lab"
    lab.write_text("#!/bin/sh\nexit 4\n")
    lab.chmod(0o755)
    proc = subprocess.run(
        ["make", "--no-print-directory", "run"], cwd=tmp_path, env=own_make_env(), capture_output=True, text=True
    )
    assert proc.returncode == 2 and re.search(r"\[Makefile:\d+: run\] Error 4", proc.stderr), proc.stderr
    assert "make exits 2" in MAKEFILE or "make exit 2" in MAKEFILE
    assert "`make run` ends with make's" in " ".join(CLI_DOC.split())


def test_the_makefile_header_and_the_readme_name_the_extras_make_test_installs():
    extras = re.search(r'-e "\.\[([a-z,]+)\]"', MAKEFILE.split("$(VENV)/.installed-test:", 1)[1]).group(1).split(",")
    header = next(line for line in MAKEFILE.splitlines() if line.startswith("#   make test"))
    start_here = " ".join(README.split("## Start here", 1)[1].split("\n## ", 1)[0].split())
    for extra in extras:
        assert extra in header, (extra, header)
        assert extra in start_here, extra
    assert re.search(r"about \d+ minutes", start_here)


def test_the_noise_seed_in_a_file_is_a_whole_number_strictly(capsys, tmp_path):
    path = tmp_path / "s.json"
    for value, ok in (("true", False), ('"1"', False), ("1.5", False), ("3", True), ("2.0", True)):
        path.write_text(f'{{"duration": 0.2, "robustness": {{"seed": {value}}}}}')
        status, _, err = run(capsys, core_cli.main, "simulate", path)
        assert (status == 0) == ok, (value, err)
        if not ok:
            assert "robustness.seed" in one_line(err)
