"""A client that stops reading its socket (a suspended laptop, a background tab) neither grows
the server's memory without bound nor delays anyone else's runs.

The real lab runs in its own process (``python -m labharness.lab_process``: ``app.server.lab.LabServer``
plus viser's buffer sizes in its counts file), so its RSS is the server's alone. Four real
websocket clients (:mod:`labharness.viser_ws`) connect. The *stuck* one connects through a socket
with a tiny receive buffer (``SO_RCVBUF``), presses Play (60 fps of poses for it alone), and
then stops reading: its transport's reading is paused, so its kernel buffer fills and the
server's writes to it stall. It can still send, and changes λ every 0.5 s: a new run each time
for a client that never takes it. Meanwhile the three others change λ one after another and
time each change to its ``Run`` marker.

Targets, over ``--stuck`` seconds of being stuck:

* the server's RSS grows by at most :data:`RSS_BOUND_MIB` over its value when the client
  stopped reading, and the messages viser holds for that client stay below
  :data:`BUFFER_BOUND_MSGS`, nearly flat in the second half (viser replaces a superseded message
  of the same node or element in a stalled client's buffer, so the buffer holds one state);
* the others' p95 latency stays within :func:`latency_limit_ms`: the lab's 100 ms slider target
  (bench/latency.py), or, on a machine busy enough that the same three clients measured more
  than that before it was stuck (while it already played and changed λ, and still read), 1.5x
  that baseline + 20 ms.

The suite's ``tests/test_stuck_client.py`` runs :func:`measure` and holds the memory and buffer
bounds; the latency comparison is this benchmark's, since it times a loaded machine.

    python -m bench.bench_stuck_client              # prints the figures, exit 1 on a missed target
    python -m bench.bench_stuck_client --no-check   # prints only

The figures measured are in docs/performance-history.md ("Stuck clients").
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import socket
import sys
import time
from typing import Any

from bench.common import ProcMonitor, server_under_test, values_match
from labharness.viser_ws import ViserClient, parse_run_marker, percentile

__all__ = ["STUCK_S", "BASELINE_S", "StuckClient", "latency_limit_ms", "measure", "bound_failures", "main"]

SLIDER = "λ [1/s]"
RUN = "Run"
STUCK_S = 45.0  # long enough for the growth to flatten (docs/performance-history.md, "Stuck clients")
BASELINE_S = 8.0
RCVBUF = 4096
RSS_BOUND_MIB = 64.0
BUFFER_BOUND_MSGS = 300
# Nearly flat: at most one new toast per title per 5 s (app/tab/notices.py; two titles here). The
# figures before and after app/tab/notices.py: docs/performance-history.md, "Stuck clients".
BUFFER_LATE_GROWTH_MSGS = 20
TARGET_P95_MS = 100.0


def latency_limit_ms(baseline_p95_ms: float) -> float:
    """The others' p95 limit: the lab's slider target, or on a busy machine 1.5x what the same
    clients measured before anyone was stuck, plus 20 ms."""
    return max(TARGET_P95_MS, 1.5 * baseline_p95_ms + 20.0)


class StuckClient(ViserClient):
    """A client whose socket has a tiny receive buffer and that can stop reading it."""

    async def connect(self, register: bool = True, sock: socket.socket | None = None) -> None:
        if sock is None:
            host, port = self.url.removeprefix("ws://").split("/")[0].rsplit(":", 1)
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            # Before connect, so the window the kernel advertises is small from the handshake on.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
            sock.setblocking(False)
            await asyncio.get_running_loop().sock_connect(sock, (host, int(port)))
        await super().connect(register, sock=sock)

    def stop_reading(self) -> None:
        """Stop taking data off the socket (the kernel's buffer then fills and stays full)."""
        assert self._ws is not None
        self._ws.transport.pause_reading()


async def _change_and_time(c: ViserClient, value: float, timeout: float = 30.0) -> float:
    """Send one λ change; the seconds until its Run marker arrived."""
    t0 = await c.set_value(SLIDER, value)
    ev = await c.wait_for_value(
        RUN, lambda s: (p := parse_run_marker(s)) is not None and values_match(p[1], value), timeout=timeout
    )
    return ev.t - t0


async def _others_loop(c: ViserClient, values: list[float], until: float, out: list[float]) -> None:
    i = 0
    while time.perf_counter() < until:
        out.append(await _change_and_time(c, values[i % len(values)]))
        i += 1
        await asyncio.sleep(0.2)


def _buffer_msgs(stats: dict[str, Any] | None) -> int:
    return int((stats or {}).get("client_buffer_msgs_max", -1))


def measure(stuck_s: float = STUCK_S, baseline_s: float = BASELINE_S) -> dict[str, Any]:
    """Run the scenario of the module docstring; the figures (latencies in ms, RSS in MiB)."""
    srv = argparse.Namespace(url=None, target="lab-stats", server_arg=[], start_timeout=120.0, no_check=True)
    with server_under_test(srv) as sut, ProcMonitor(sut.pid, interval=0.5) as mon:
        url = sut.url
        others_values = [[round(1.0 + 0.37 * k + 0.011 * j, 4) for k in range(12)] for j in range(3)]
        figures: dict[str, Any] = {}

        async def main() -> None:
            stuck = StuckClient(url, name="stuck", replay_timeout=60)
            others = [ViserClient(url, name=f"other{j}", replay_timeout=60) for j in range(3)]
            try:
                for c in (stuck, *others):
                    await c.connect()
                    await c.wait_for_value(RUN, lambda v: parse_run_marker(v) is not None, timeout=60)
                # Warm up every session's pool path and a first non-default run each.
                for j, c in enumerate(others):
                    await _change_and_time(c, 2.2 + 0.1 * j)
                # The baseline carries the same load as the stuck phase: the client that will stop
                # reading already plays and changes λ every 0.5 s, and still reads. So the
                # comparison is of being stuck, not of the work its runs and poses cost.
                await stuck.click("Play")
                await stuck.wait_until(lambda: stuck.type_counts["SetPositionMessage"] > 20, 30, "poses")
                stuck_sent = 0
                t_base = time.perf_counter()
                stuck_until = t_base + baseline_s + stuck_s

                async def stuck_drags() -> None:
                    nonlocal stuck_sent
                    k = 0
                    while time.perf_counter() < stuck_until:
                        with contextlib.suppress(ConnectionError, TimeoutError):
                            await stuck.set_value(SLIDER, round(3.0 + 0.0137 * k, 4))
                            stuck_sent += 1
                        k += 1
                        await asyncio.sleep(0.5)

                drags = asyncio.create_task(stuck_drags())
                base: list[float] = []
                until = t_base + baseline_s
                await asyncio.gather(*(_others_loop(c, v, until, base) for c, v in zip(others, others_values)))
                figures["baseline_p95_ms"] = percentile(base, 95) * 1e3

                stuck.stop_reading()
                t_stuck = time.perf_counter()
                figures["rss_at_stuck_mib"] = mon.rss_mb()
                figures["buffer_at_stuck"] = _buffer_msgs(sut.stats())

                lat: list[float] = []
                until = t_stuck + stuck_s

                buffers: list[tuple[float, int, float]] = []
                connections: list[int] = []

                async def sample() -> None:
                    while time.perf_counter() < until:
                        await asyncio.sleep(1.0)
                        st = sut.stats()
                        buffers.append((time.perf_counter() - t_stuck, _buffer_msgs(st), mon.rss_mb()))
                        connections.append(int((st or {}).get("ws_connections", -1)))

                await asyncio.gather(
                    sample(),
                    *(_others_loop(c, [x + 5.0 for x in v], until, lat) for c, v in zip(others, others_values)),
                )
                await drags
                figures.update(
                    lat_n=len(lat),
                    p50_ms=percentile(lat, 50) * 1e3,
                    p95_ms=percentile(lat, 95) * 1e3,
                    max_ms=max(lat) * 1e3,
                    stuck_sent=stuck_sent,
                    stuck_frames=stuck.n_frames,
                    connections=connections,
                    samples=buffers,
                )
            finally:
                await stuck.abort()
                for c in others:
                    await c.close()

        asyncio.run(asyncio.wait_for(main(), timeout=stuck_s + 150))
        stats = sut.stats() or {}
        alive = sut.alive()

    samples = figures["samples"]
    half = [s for s in samples if s[0] >= stuck_s / 2]
    figures.update(
        alive=alive,
        sessions_at_end=stats.get("sessions"),
        rss_max_mib=max(r for _, _, r in samples),
        buffer_max=max(b for _, b, _ in samples),
        buffer_late_growth=max(b for _, b, _ in half) - min(b for _, b, _ in half),
        rss_late_spread_mib=(max(r for _, _, r in half) - min(r for _, _, r in half)) if half else math.nan,
    )
    figures["rss_growth_mib"] = figures["rss_max_mib"] - figures["rss_at_stuck_mib"]
    return figures


def report(figures: dict[str, Any]) -> str:
    """The figures as two lines."""
    f = figures
    return (
        f"stuck client: RSS {f['rss_at_stuck_mib']:.1f} MiB when it stopped reading, max {f['rss_max_mib']:.1f} MiB "
        f"(+{f['rss_growth_mib']:.1f} MiB; second half spread {f['rss_late_spread_mib']:.1f} MiB); viser buffer max "
        f"{f['buffer_max']} msgs (at stop {f['buffer_at_stuck']}, second half +{f['buffer_late_growth']}); others p50 "
        f"{f['p50_ms']:.0f} p95 {f['p95_ms']:.0f} max {f['max_ms']:.0f} ms over {f['lat_n']} changes (baseline p95 "
        f"{f['baseline_p95_ms']:.0f} ms); stuck client sent {f['stuck_sent']} changes, server connections "
        f"{f['connections']}; sessions at the end {f['sessions_at_end']}\n"
        "samples (s, buffer msgs, RSS MiB): " + str([(round(t), b, round(r, 1)) for t, b, r in f["samples"]])
    )


def bound_failures(figures: dict[str, Any]) -> list[str]:
    """The memory and buffer bounds missed (the suite's checks), one line each."""
    f = figures
    out = []
    if not f["alive"]:
        out.append("the lab died")
    if f["lat_n"] < 30:
        out.append(f"the other clients could hardly change λ at all ({f['lat_n']} changes)")
    if f["rss_growth_mib"] > RSS_BOUND_MIB:
        out.append(f"RSS grew {f['rss_growth_mib']:.1f} MiB with a stuck client (bound {RSS_BOUND_MIB} MiB)")
    if f["buffer_max"] > BUFFER_BOUND_MSGS:
        out.append(f"viser held {f['buffer_max']} messages for one client (bound {BUFFER_BOUND_MSGS})")
    if f["buffer_late_growth"] > BUFFER_LATE_GROWTH_MSGS:
        out.append(
            f"viser's buffer for the stuck client still grew by {f['buffer_late_growth']} messages in the second half"
        )
    return out


def latency_failures(figures: dict[str, Any]) -> list[str]:
    """The latency target missed, if it was."""
    limit = latency_limit_ms(figures["baseline_p95_ms"])
    if figures["p95_ms"] > limit:
        return [f"others' p95 {figures['p95_ms']:.0f} ms > {limit:.0f} ms with a stuck client"]
    return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stuck", type=float, default=STUCK_S, help="seconds the client is stuck (default %(default)s)")
    ap.add_argument("--baseline", type=float, default=BASELINE_S, help="seconds of the baseline (default %(default)s)")
    ap.add_argument("--no-check", action="store_true", help="exit 0 even when a target is missed")
    args = ap.parse_args(argv)
    figures = measure(args.stuck, args.baseline)
    print(report(figures))
    failures = bound_failures(figures) + latency_failures(figures)
    for line in failures:
        print("MISSED:", line)
    return 0 if args.no_check or not failures else 1


if __name__ == "__main__":
    sys.exit(main())
