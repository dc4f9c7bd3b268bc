"""The shared-link harness (labharness/netns.py, bench/bench_shared_link.py), checked for real: a
namespace whose loopback really runs at the rate asked for, that is always removed (also on
Ctrl+C), a short end-to-end benchmark inside one, and the one line it prints where it cannot
run. The 30-client figures themselves are the benchmark's (docs/performance-history.md, "Shared link").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from labharness import netns
from labharness.netns import NetNamespace, netns_exec_prefix, parse_qdisc_sent, unavailable
from tests.helpers import wait_for

ROOT = Path(__file__).resolve().parents[1]

# A sender and a receiver on 127.0.0.1 inside the namespace: the receiver's Mbit/s.
THROUGHPUT = """
import socket, threading, time
MB = int(__import__("sys").argv[1])
srv = socket.socket(); srv.bind(("127.0.0.1", 0)); srv.listen()
out = {}
def recv():
    c, _ = srv.accept(); n = 0; t0 = None
    while True:
        d = c.recv(1 << 20)
        if not d:
            break
        if t0 is None:
            t0 = time.perf_counter()
        n += len(d)
    out["mbit"] = n * 8 / (time.perf_counter() - t0) / 1e6
t = threading.Thread(target=recv); t.start()
s = socket.create_connection(srv.getsockname()); s.sendall(b"x" * (MB << 20)); s.close(); t.join()
print(f"{out['mbit']:.2f}")
"""


def _namespaces() -> set[str]:
    proc = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=False)
    return {line.split()[0] for line in proc.stdout.splitlines() if line.strip()}


def _needs_namespaces() -> None:
    why = unavailable()
    if why is not None:
        pytest.skip(why)
    probe = NetNamespace(f"wmr-shl-probe-{os.getpid()}")
    try:
        probe.create()
    except RuntimeError as e:
        pytest.skip(f"network namespaces refused here: {e}")
    finally:
        probe.remove()


def _bench_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    return env


def test_where_it_cannot_run_it_says_so_in_one_line():
    # No ip and no tc on PATH: one line on stderr, status 3, and 0 with --no-check.
    env = dict(_bench_env(), PATH="/nonexistent")
    cmd = [sys.executable, "-m", "bench.bench_shared_link", "--sessions", "2"]
    for extra, status in (([], 3), (["--no-check"], 0)):
        proc = subprocess.run(cmd + extra, cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
        assert proc.returncode == status, proc.stderr
        lines = proc.stderr.strip().splitlines()
        if os.geteuid() == 0:
            assert lines == [
                "bench_shared_link: cannot run here: needs iproute2's 'ip' on PATH (Debian: apt-get install iproute2)"
            ], proc.stderr
        else:
            assert len(lines) == 1 and "needs root" in lines[0], proc.stderr
        assert proc.stdout == ""


def test_unavailable_names_root(monkeypatch):
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert "needs root" in (unavailable() or "")


def test_bad_rates_are_one_clear_line():
    proc = subprocess.run(
        [sys.executable, "-m", "bench.bench_shared_link", "--rates", "50,fast"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    assert "--rates: 'fast' is not a rate" in proc.stderr


def test_qdisc_counters_parse():
    text = "qdisc tbf 8001: root refcnt 2 rate 50Mbit burst 256Kb lat 1s\n Sent 123456 bytes 789 pkt (dropped 4, overlimits 9)"
    assert parse_qdisc_sent(text) == (123456, 789)
    assert netns.parse_qdisc_drops(text) == 4


def test_the_loopback_runs_at_the_rate_asked_for_and_the_namespace_goes():
    _needs_namespaces()
    with NetNamespace(f"wmr-shl-test-{os.getpid()}") as ns:
        name = ns.name
        assert name in _namespaces()

        def mbit(size_mb: int) -> float:
            cmd = [*netns_exec_prefix(name), sys.executable, "-c", THROUGHPUT, str(size_mb)]
            return float(subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=120).stdout)

        ns.set_rate(20)
        assert "rate 20Mbit" in ns.tc("qdisc", "show", "dev", "lo")
        capped = mbit(6)  # about 2.5 s at 20 Mbit/s
        ns.set_rate(None)
        # The payload's share of 20 Mbit/s (headers and ACKs cross the same bucket), never above it.
        assert 10.0 < capped <= 20.5, capped
        # Uncapped is loopback's default again: no token bucket (how fast it then runs is the
        # machine's, a figure for bench/bench_shared_link.py, not a check here).
        assert "tbf" not in ns.tc("qdisc", "show", "dev", "lo")
        # The MTU stays 1500 (a 64 KiB loopback MTU stalls a tbf bucket for ever).
        link = subprocess.run([*netns_exec_prefix(name), "ip", "link", "show", "lo"], capture_output=True, text=True)
        assert "mtu 1500" in link.stdout
    assert name not in _namespaces()


@pytest.mark.slow
def test_a_short_benchmark_in_a_namespace_of_its_own(tmp_path):
    _needs_namespaces()
    before = _namespaces()
    out = tmp_path / "shl.json"
    cmd = [sys.executable, "-m", "bench.bench_shared_link", "--sessions", "3", "--seconds", "3"]
    cmd += ["--rates", "none,20", "--crowd", "4", "--no-check", "--json", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=_bench_env(), capture_output=True, text=True, timeout=300)
    print(proc.stdout[-3000:])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "=== shared link: 3 clients ===" in proc.stdout
    results = json.loads(out.read_text())["results"]
    assert [r["rate"] for r in results] == ["uncapped", "20 Mbit/s", "uncapped, 4 clients"]
    assert "ms per run delivered" in proc.stdout and "target at uncapped, 4 clients" in proc.stdout
    for r in results:
        assert r["connected"] == r["clients"] == (4 if r is results[-1] else 3), r
        assert r["disconnected_clients"] == 0, r
        assert r["answered"] >= 1 and r["markers"] >= 1 and r["cross"] == 0 and r["unknown"] == 0, r
        assert r["wire_kib_per_run"] > 1.0, r
    assert results[0]["quiet"]["ws_bytes_median"] > 1000
    # The 20 Mbit/s link carried at most its rate.
    assert results[1]["lo_mbit_s"] <= 20.5, results[1]
    assert _namespaces() == before, "the benchmark left a namespace behind"


@pytest.mark.slow
def test_ctrl_c_removes_the_namespace_and_every_process_in_it():
    _needs_namespaces()
    before = _namespaces()
    cmd = [sys.executable, "-m", "bench.bench_shared_link", "--sessions", "2", "--seconds", "60", "--rates", "20"]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=_bench_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        name = f"wmr-shl-{proc.pid}"
        wait_for(lambda: name in _namespaces(), 60, "the benchmark's namespace")
        ns = NetNamespace(name)
        ns.created = True  # only to list what runs inside it
        wait_for(lambda: len(ns.pids()) >= 2, 90, "the lab and the clients inside the namespace")
        inside = ns.pids()
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl+C in a terminal sends: the whole group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 130, err[-2000:]
    assert "namespace removed" in err
    assert _namespaces() == before
    for pid in inside:
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text().lower(), pid
