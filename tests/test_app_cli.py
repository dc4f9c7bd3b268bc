"""wmr-lab's command line: busy port, bad scenario file, the simulate subcommand, static files."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import EXIT_BAD_SCENARIO, EXIT_PORT_BUSY, main, port_is_free

REPO = Path(__file__).resolve().parents[1]


def test_busy_port_exits_with_clear_message(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert port_is_free("127.0.0.1", port)[0] is False
        assert main(["--host", "127.0.0.1", "--port", str(port)]) == EXIT_PORT_BUSY
    err = capsys.readouterr().err
    assert "already in use" in err and str(port) in err


def test_bad_scenario_file_exits_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{ nope")
    assert main(["--port", "0", "--scenario", str(bad)]) == EXIT_BAD_SCENARIO
    assert "cannot use scenario" in capsys.readouterr().err


def test_simulate_subcommand_is_delegated_to_wmr_core(tmp_path):
    out = tmp_path / "run.csv"
    proc = subprocess.run([sys.executable, "-m", "app.cli", "simulate", "--duration", "2", "--out", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = out.read_text().strip().splitlines()
    assert len(lines) > 100 and lines[0].startswith("t")


def test_static_files_found():
    from app.static_files import read_static_text, static_dir

    assert (static_dir() / "teaching.md").is_file()
    text = read_static_text("teaching.md")
    assert "Errata" in text and "Paper examples" in text
    with pytest.raises(ValueError):
        read_static_text("../pyproject.toml")
