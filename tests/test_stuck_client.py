"""A client that stops reading its socket (a suspended laptop, a background tab) neither grows
the server's memory without bound nor delays anyone else's runs (issue 13 §3).

The real lab runs in its own process (``python -m bench.lab_harness``: ``app.server.LabServer``
plus viser's buffer sizes in its counts file), so its RSS is the server's alone. Four real
websocket clients (``bench/viser_ws.py``) connect. The *stuck* one connects through a socket
with a tiny receive buffer (``SO_RCVBUF``), presses Play (60 fps of poses for it alone), and
then stops reading: its transport's reading is paused, so its kernel buffer fills and the
server's writes to it stall. It can still send, and changes λ every 0.5 s: a new run each time
for a client that never takes it. Meanwhile the three others change λ one after another and
time each change to its ``Run`` marker.

Checks, over :data:`STUCK_S` seconds of being stuck:

* the server's RSS grows by at most :data:`RSS_BOUND_MIB` over its value when the client
  stopped reading, and the messages viser holds for that client stay below
  :data:`BUFFER_BOUND_MSGS` (viser replaces a superseded message of the same node or element
  in a stalled client's buffer, so the buffer holds one state, not a history);
* the others' p95 latency stays within :func:`latency_limit_ms`: the lab's 100 ms slider target
  (bench/latency.py), or, on a machine busy enough that the same three clients measured more
  than that before it was stuck (while it already played and changed λ, and still read), 1.5x
  that baseline + 20 ms. A stuck client that blocked the server's event loop or its simulation
  threads would add seconds, not a fraction.

The figures measured are in docs/performance.md ("Stuck clients").
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import socket
import time
from typing import Any

import pytest

from bench.common import ProcMonitor, server_under_test, values_match
from bench.viser_ws import ViserClient, parse_run_marker, percentile

SLIDER = "λ [1/s]"
RUN = "Run"
STUCK_S = 45.0  # long enough for the growth to flatten (docs/performance.md, "Stuck clients")
BASELINE_S = 8.0
RCVBUF = 4096
RSS_BOUND_MIB = 64.0
BUFFER_BOUND_MSGS = 300
# Nearly flat: at most one new toast per title per 5 s (app/notices.py; two titles here, about 9
# in the second half). Before app/notices.py one notification per run added 45 there.
BUFFER_LATE_GROWTH_MSGS = 20
TARGET_P95_MS = 100.0


def latency_limit_ms(baseline_p95_ms: float) -> float:
    """The others' p95 limit: the lab's slider target, or on a busy machine 1.5x what the same
    clients measured before anyone was stuck, plus 20 ms."""
    return max(TARGET_P95_MS, 1.5 * baseline_p95_ms + 20.0)


class StuckClient(ViserClient):
    """A client whose socket has a tiny receive buffer and that can stop reading it."""

    async def connect(self, register: bool = True) -> None:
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


def test_every_client_socket_holds_at_most_the_unsent_limit(make_lab):
    # The server-side half of the fix (app/sockets.py): every client's socket gets the cap as
    # its session starts, so superseded runs are replaced in viser's buffer, not queued in TCP.
    from app.sockets import UNSENT_LIMIT_BYTES, unsent_limit
    from tests.app_fakes import TimedSimulate

    lab = make_lab(simulate_fn=TimedSimulate())

    async def main() -> list[int | None]:
        async with (
            ViserClient(f"ws://127.0.0.1:{lab.port}", name="a") as a,
            ViserClient(f"ws://127.0.0.1:{lab.port}", name="b") as b,
        ):
            for c in (a, b):
                await c.wait_for_value(RUN, lambda v: parse_run_marker(v) is not None, timeout=30)
            return [unsent_limit(lab.server, cid) for cid in lab.server.get_clients()]

    limits = asyncio.run(asyncio.wait_for(main(), 60))
    assert limits == [UNSENT_LIMIT_BYTES, UNSENT_LIMIT_BYTES]


def test_the_unsent_cap_never_raises_where_it_cannot_be_set():
    # A viser whose internals moved, or a socket that is not TCP: the lab runs on without the cap.
    from app.sockets import limit_unsent, unsent_limit

    class NoInternals:
        pass

    assert limit_unsent(NoInternals(), 0) is False
    assert unsent_limit(NoInternals(), 0) is None
    a, b = socket.socketpair()  # AF_UNIX: no TCP option to set
    try:

        class Conn:
            transport = type("T", (), {"get_extra_info": staticmethod(lambda name: a)})()

        server = type("S", (), {"_websock_server": type("W", (), {"_live_connections": {7: Conn()}})()})()
        assert limit_unsent(server, 7) is False
    finally:
        a.close()
        b.close()


class _Handle:
    def __init__(self, body: str, color: str) -> None:
        self.body, self.color = body, color


class _Client:
    def __init__(self) -> None:
        self.added: list[_Handle] = []

    def add_notification(self, title: str, body: str, **kw: Any) -> _Handle:
        h = _Handle(body, kw["color"])
        self.added.append(h)
        return h


def test_a_drag_of_notices_is_one_toast_updated_not_a_stack():
    # app/notices.py: the fix for the one message per run a stuck client's buffer kept.
    from app.notices import REUSE_S, Notices

    now = [0.0]
    client = _Client()
    notices = Notices(client, clock=lambda: now[0])
    for k in range(20):  # one second of a drag, every run earning the notice
        notices.show("Wheel would slide", f"peak {k}", color="yellow")
        now[0] += 0.05
    assert len(client.added) == 1 and client.added[0].body == "peak 19"
    notices.show("Robot would tip", "at 3 s")  # another title is its own toast
    assert len(client.added) == 2
    now[0] += REUSE_S
    notices.show("Wheel would slide", "peak 20", color="yellow")  # the first toast is closing: a new one
    assert len(client.added) == 3 and client.added[0].body == "peak 19"


@pytest.mark.slow
def test_a_client_that_stops_reading_grows_no_memory_and_delays_nobody(tmp_path):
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
                stuck_until = t_base + BASELINE_S + STUCK_S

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
                until = t_base + BASELINE_S
                await asyncio.gather(*(_others_loop(c, v, until, base) for c, v in zip(others, others_values)))
                figures["baseline_p95_ms"] = percentile(base, 95) * 1e3

                stuck.stop_reading()
                t_stuck = time.perf_counter()
                figures["rss_at_stuck_mib"] = mon.rss_mb()
                figures["buffer_at_stuck"] = _buffer_msgs(sut.stats())

                lat: list[float] = []
                until = t_stuck + STUCK_S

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

        asyncio.run(asyncio.wait_for(main(), timeout=STUCK_S + 150))
        stats = sut.stats() or {}
        alive = sut.alive()

    samples = figures["samples"]
    rss_max = max(r for _, _, r in samples)
    growth = rss_max - figures["rss_at_stuck_mib"]
    buf_max = max(b for _, b, _ in samples)
    buf_half = [b for t, b, _ in samples if t >= STUCK_S / 2]
    buf_late_growth = max(buf_half) - min(buf_half)
    half = [r for t, _, r in samples if t >= STUCK_S / 2]
    late_growth = (max(half) - min(half)) if half else math.nan
    print(
        f"stuck client: RSS {figures['rss_at_stuck_mib']:.1f} MiB when it stopped reading, max {rss_max:.1f} MiB "
        f"(+{growth:.1f} MiB; second half spread {late_growth:.1f} MiB); viser buffer max {buf_max} msgs "
        f"(at stop {figures['buffer_at_stuck']}, second half +{buf_late_growth}); others p50 {figures['p50_ms']:.0f} p95 {figures['p95_ms']:.0f} "
        f"max {figures['max_ms']:.0f} ms over {figures['lat_n']} changes (baseline p95 "
        f"{figures['baseline_p95_ms']:.0f} ms); stuck client sent {figures['stuck_sent']} changes, "
        f"server connections {figures['connections']}; sessions at the end {stats.get('sessions')}"
    )
    print("samples (s, buffer msgs, RSS MiB):", [(round(t), b, round(r, 1)) for t, b, r in samples])
    assert alive, "the lab died"
    assert figures["lat_n"] >= 30, "the other clients could hardly change λ at all"
    assert growth <= RSS_BOUND_MIB, f"RSS grew {growth:.1f} MiB with a stuck client (bound {RSS_BOUND_MIB} MiB)"
    assert buf_max <= BUFFER_BOUND_MSGS, f"viser held {buf_max} messages for one client (bound {BUFFER_BOUND_MSGS})"
    assert buf_late_growth <= BUFFER_LATE_GROWTH_MSGS, (
        f"viser's buffer for the stuck client still grew by {buf_late_growth} messages in the second half"
    )
    limit = latency_limit_ms(figures["baseline_p95_ms"])
    assert figures["p95_ms"] <= limit, f"others' p95 {figures['p95_ms']:.0f} ms > {limit:.0f} ms with a stuck client"
