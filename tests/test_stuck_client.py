"""A client that stops reading its socket (a suspended laptop, a background tab) neither grows
the server's memory without bound nor stalls anyone else's runs: the scenario and its bounds are
``bench/bench_stuck_client.py``'s, which also times the others against a baseline. Here also the
cap on each client socket's unsent bytes (app/server/sockets.py) and one toast per title (app/tab/notices.py).
"""

from __future__ import annotations

import asyncio
import socket
from typing import Any

import pytest

from bench.bench_stuck_client import bound_failures, measure, report
from labharness.viser_ws import ViserClient, parse_run_marker

RUN = "Run"


def test_every_client_socket_holds_at_most_the_unsent_limit(make_lab):
    # The server-side half of the fix (app/server/sockets.py): every client's socket gets the cap as
    # its session starts, so superseded runs are replaced in viser's buffer, not queued in TCP.
    from app.server.sockets import UNSENT_LIMIT_BYTES, unsent_limit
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
    from app.server.sockets import limit_unsent, unsent_limit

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
    # app/tab/notices.py: the fix for the one message per run a stuck client's buffer kept.
    from app.tab.notices import REUSE_S, Notices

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
def test_a_client_that_stops_reading_grows_no_memory_and_stalls_no_one():
    """The memory and buffer bounds of ``bench/bench_stuck_client.py``, and the others' runs all
    answered; its latency target against a baseline is the benchmark's (it times the machine)."""
    figures = measure()
    print(report(figures))
    assert bound_failures(figures) == []
