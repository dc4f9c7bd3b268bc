"""Shared pieces of the benchmark scripts: starting the server under test,
watching its CPU and memory, choosing slider values, printing figures."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import psutil

from labharness.wait import wait_for

REPO = Path(__file__).resolve().parents[1]

#: How each target is started; ``{port}`` is replaced by a free port.
TARGETS: dict[str, list[str]] = {
    # The real lab (``wmr-lab = app.server.cli:main`` in pyproject.toml).
    # ``--stats-file`` is the lab's supported counts hook (LabServer.stats()).
    "lab": [
        sys.executable,
        "-m",
        "app.server.cli",
        "--host",
        "127.0.0.1",
        "--port",
        "{port}",
        "--stats-file",
        "{stats}",
    ],
    # The real lab's LabServer plus a server-side counts file (labharness/lab_process.py).
    "lab-stats": [
        sys.executable,
        "-m",
        "labharness.lab_process",
        "--host",
        "127.0.0.1",
        "--port",
        "{port}",
        "--stats-file",
        "{stats}",
    ],
}


def add_server_args(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("server under test")
    g.add_argument(
        "--target", choices=sorted(TARGETS), default="lab", help="which server to start (default: the real lab)"
    )
    g.add_argument("--url", default=None, help="attach to an already running server instead (ws://127.0.0.1:PORT)")
    g.add_argument("--server-pid", type=int, default=None, help="with --url: the server's pid, for CPU/RSS figures")
    g.add_argument(
        "--server-arg", action="append", default=[], help="extra argument passed to the started server (repeatable)"
    )
    g.add_argument("--start-timeout", type=float, default=90.0, help="seconds to wait for the started server to listen")
    ap.add_argument("--no-check", action="store_true", help="report the figures only; always exit 0")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_ports(pid: int) -> list[int]:
    try:
        proc = psutil.Process(pid)
        procs = [proc] + proc.children(recursive=True)
    except psutil.Error:
        return []
    ports = []
    for p in procs:
        try:
            conns = p.net_connections(kind="tcp")
        except (psutil.Error, AttributeError):
            try:
                conns = p.connections(kind="tcp")  # psutil < 6
            except psutil.Error:
                continue
        for c in conns:
            if c.status == psutil.CONN_LISTEN and c.laddr and c.laddr.ip in ("127.0.0.1", "0.0.0.0", "::", "::1"):
                ports.append(c.laddr.port)
    return ports


@dataclasses.dataclass
class ServerUnderTest:
    url: str
    pid: int | None
    proc: subprocess.Popen | None = None
    log_path: str | None = None
    started_in: float = math.nan
    stats_path: str | None = None

    def stats(self) -> dict[str, Any] | None:
        """The server-side counts written by targets that have them, else None."""
        if not self.stats_path:
            return None
        import json

        try:
            return json.loads(Path(self.stats_path).read_text())
        except (OSError, ValueError):
            return None

    def wait_stats(self, pred, timeout: float) -> dict[str, Any] | None:
        """Poll stats() until pred(stats) holds or timeout; returns the last stats."""

        def held() -> dict[str, Any] | None:
            st = self.stats()
            return st if st is not None and pred(st) else None

        return wait_for(held, timeout, "the lab's counts", 0.1, fail=False) or self.stats()

    @property
    def port(self) -> int:
        return int(self.url.rsplit(":", 1)[1].strip("/"))

    def log_tail(self, n: int = 40) -> str:
        if not self.log_path:
            return ""
        try:
            lines = Path(self.log_path).read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-n:])

    def alive(self) -> bool:
        return self.proc is None or self.proc.poll() is None

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)


@contextlib.contextmanager
def server_under_test(args: argparse.Namespace) -> Iterator[ServerUnderTest]:
    """Start the target server on a free loopback port (or attach to --url)."""
    if args.url:
        if not args.url.startswith("ws://127.0.0.1:") and not args.url.startswith("ws://localhost:"):
            raise SystemExit("--url must point at 127.0.0.1 (benchmarks are loopback-only)")
        yield ServerUnderTest(args.url, args.server_pid)
        return
    port = free_port()
    fd, log_path = tempfile.mkstemp(prefix=f"bench-{args.target}-", suffix=".log")
    stats_path = log_path[:-4] + ".stats.json"
    cmd = [c.replace("{port}", str(port)).replace("{stats}", stats_path) for c in TARGETS[args.target]] + list(
        args.server_arg
    )
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    t0 = time.perf_counter()
    with os.fdopen(fd, "wb") as log:
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    sut = ServerUnderTest(
        f"ws://127.0.0.1:{port}",
        proc.pid,
        proc,
        log_path,
        stats_path=stats_path if "{stats}" in TARGETS[args.target] else None,
    )
    try:
        ports = wait_for(
            lambda: _listening_ports(proc.pid) or proc.poll() is not None, args.start_timeout, "a port", 0.1, fail=False
        )
        if proc.poll() is not None:
            raise RuntimeError(
                f"server exited with {proc.returncode} before listening: {' '.join(cmd)}\n" + sut.log_tail()
            )
        if not ports:
            raise RuntimeError(f"server did not listen within {args.start_timeout} s\n" + sut.log_tail())
        # viser silently moves to the next port when one is busy.
        sut.url = f"ws://127.0.0.1:{port if port in ports else min(ports)}"
        sut.started_in = time.perf_counter() - t0
        yield sut
    finally:
        sut.stop()
        if sut.stats_path:
            for p in (sut.stats_path, sut.stats_path + ".tmp"):
                with contextlib.suppress(OSError):
                    os.unlink(p)


class ProcMonitor:
    """Samples a process's CPU% (of one core; 200% = both cores here), RSS and
    thread count every ``interval`` s on a background thread. CPU and RSS include
    the process's children (the lab's run worker, app/server/run_process.py); ``cpu_self``
    is the process's own."""

    def __init__(self, pid: int | None, interval: float = 0.5) -> None:
        self.pid = pid
        self.interval = interval
        self.samples: list[dict[str, float]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._proc: psutil.Process | None = None
        self._children: dict[int, psutil.Process] = {}  # kept: cpu_percent measures since the last call
        if pid is not None:
            with contextlib.suppress(psutil.Error):
                self._proc = psutil.Process(pid)

    def __enter__(self) -> ProcMonitor:
        if self._proc is not None:
            with contextlib.suppress(psutil.Error):
                self._proc.cpu_percent(None)
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def sample_now(self) -> dict[str, float] | None:
        if self._proc is None:
            return None
        try:
            with self._proc.oneshot():
                s = {
                    "t": time.perf_counter(),
                    "cpu": self._proc.cpu_percent(None),
                    "rss": float(self._proc.memory_info().rss),
                    "threads": float(self._proc.num_threads()),
                }
            children = self._proc.children(recursive=True)
        except psutil.Error:
            return None
        s["cpu_self"] = s["cpu"]
        for child in children:
            known = self._children.setdefault(child.pid, child)
            with contextlib.suppress(psutil.Error):
                s["cpu"] += known.cpu_percent(None)  # 0 at a child's first sample
                s["rss"] += float(known.memory_info().rss)
        return s

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            s = self.sample_now()
            if s is not None:
                self.samples.append(s)

    def window(self, t0: float, t1: float) -> list[dict[str, float]]:
        return [s for s in self.samples if t0 <= s["t"] <= t1]

    def summary(self, t0: float = -math.inf, t1: float = math.inf) -> dict[str, float]:
        w = self.window(t0, t1)
        if not w:
            return {}
        cpu = [s["cpu"] for s in w]
        rss = [s["rss"] for s in w]
        return {
            "cpu_mean": sum(cpu) / len(cpu),
            "cpu_max": max(cpu),
            "rss_first_mb": rss[0] / 2**20,
            "rss_last_mb": rss[-1] / 2**20,
            "rss_max_mb": max(rss) / 2**20,
            "threads_max": max(s["threads"] for s in w),
        }

    def rss_mb(self) -> float:
        s = self.sample_now()
        return s["rss"] / 2**20 if s else math.nan

    def threads(self) -> int:
        s = self.sample_now()
        return int(s["threads"]) if s else -1


def count_established(pid: int | None, port: int) -> int:
    """TCP connections the server process holds on its listening port."""
    if pid is None:
        return -1
    try:
        conns = psutil.Process(pid).net_connections(kind="tcp")
    except psutil.Error:
        return -1
    return sum(1 for c in conns if c.status == psutil.CONN_ESTABLISHED and c.laddr and c.laddr.port == port)


def _slider_range(el: Any, margin: float) -> tuple:
    props = el.props
    lo = float(props.get("min", 0.0))
    hi = float(props.get("max", 1.0))
    step = float(props.get("step") or 0.0)
    span = hi - lo
    return lo + margin * span, hi - margin * span, step


def _decimals(step: float) -> int:
    return max(0, -int(math.floor(math.log10(step)))) if 0 < step < 1 else 0


def grid_values(el: Any, count: int, *, margin: float = 0.05) -> list[float]:
    """``count`` values on the slider's step grid (what a browser can send),
    spread over its range, far apart from one another in consecutive order;
    the grid is cycled when it has fewer than ``count`` points, so values
    repeat but two consecutive values always differ."""
    lo, hi, step = _slider_range(el, margin)
    if step > 0:
        n_grid = int(math.floor((hi - lo) / step + 1e-9)) + 1
        m = max(2, min(n_grid, count))
        spacing = max(1, (n_grid - 1) // max(1, m - 1))
        start = math.ceil(lo / step - 1e-9)
        d = _decimals(step)
        grid = [round((start + j * spacing) * step, d) for j in range(m)]
    else:
        m = max(2, count)
        grid = [lo + j * (hi - lo) / (m - 1) for j in range(m)]
    half = (len(grid) + 1) // 2
    order = [grid[i // 2] if i % 2 == 0 else grid[half + i // 2] for i in range(len(grid))]
    out = [order[i % len(order)] for i in range(count)]
    return out


def distinct_values(
    el: Any, n_sets: int, per_set: int, *, margin: float = 0.05, decimals: int = 4, seed: int = 1
) -> list[list[float]]:
    """``n_sets`` pairwise disjoint lists of ``per_set`` distinct values in the
    slider's range, with ``decimals`` decimals (finer than the slider's step:
    a websocket client may send any float, and the lab prints λ with ``:g``,
    six significant digits).  Used to tell sessions' results apart."""
    import random

    lo, hi, _ = _slider_range(el, margin)
    total = n_sets * per_set
    q = 10.0**-decimals
    n_avail = int(math.floor((hi - lo) / q))
    if n_avail < total:
        raise ValueError(f"range [{lo}, {hi}] holds only {n_avail} values at {decimals} decimals; need {total}")
    spacing = n_avail // total
    start = math.ceil(lo / q)
    pool = [round((start + j * spacing) * q, decimals) for j in range(total)]
    rng = random.Random(seed)
    rng.shuffle(pool)
    sets = [pool[i * per_set : (i + 1) * per_set] for i in range(n_sets)]
    assert len({v for s in sets for v in s}) == total
    return sets


def values_match(marker_value: float, sent: float) -> bool:
    """The marker prints λ with ``:g`` (6 significant digits)."""
    return abs(marker_value - sent) <= 5e-6 * max(1.0, abs(sent))


def fmt_block(title: str, rows: Sequence[tuple]) -> str:
    width = max((len(str(k)) for k, _ in rows), default=10)
    lines = [f"=== {title} ==="]
    for k, v in rows:
        if isinstance(v, float):
            v = "nan" if math.isnan(v) else f"{v:.1f}"
        lines.append(f"  {str(k).ljust(width)} : {v}")
    lines.append("=" * (len(title) + 8))
    return "\n".join(lines)


def finish(
    a: argparse.Namespace, title: str, rows: Sequence[tuple], payload: Any, *, ok: bool, alive: bool, log_tail: str
) -> int:
    """Print the figures, write ``payload`` to ``--json`` if asked, show the server's log if it
    died; the exit status is 0 when every target held (or ``--no-check``), else 1."""
    print(fmt_block(title, rows), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(payload, indent=2, default=str))
    if not alive:
        print("server died during the run:\n" + log_tail, file=sys.stderr)
    return 0 if (ok or a.no_check) else 1


def fmt_pcts(s: dict[str, float]) -> str:
    def f(x: float | None) -> str:
        return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.1f}"

    return (
        f"p50 {f(s.get('p50'))}  p95 {f(s.get('p95'))}  p99 {f(s.get('p99'))}  "
        f"max {f(s.get('max'))} ms  (n={s.get('n', 0)})"
    )
