"""A one-minute soak of the real lab (python -m scripts.soak --minutes 1): continuous
slider changes from 4 clients plus a client joining and leaving every 2 s
(clean close, dropped TCP connection, and leaving while the session is being
built). Same checks as the 10-minute soak, with the same RSS limit (< 10 %
growth after the 20 s warm-up). A minute is too short to show what once made
the 10-minute soak grow, closed sessions waiting about two minutes for the
cyclic collector; tests/test_app_memory.py checks that directly."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_soak_one_minute():
    cmd = [
        sys.executable,
        "-m",
        "scripts.soak",
        "--minutes",
        "1",
        "--clients",
        "4",
        "--churn-every",
        "2",
        "--settle",
        "15",
        "--quiet",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=420)
    print(proc.stdout)
    print(proc.stderr[-4000:], file=sys.stderr)
    assert "=== soak ===" in proc.stdout, proc.stderr[-2000:]
    assert proc.returncode == 0, "soak checks failed:\n" + proc.stdout
