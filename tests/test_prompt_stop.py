"""A stopping lab aborts connections still in their opening handshake (app/server/prompt_stop.py)."""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable
from typing import Any

import pytest
from websockets.asyncio import server as ws_server

from app.server import prompt_stop
from labharness.viser_ws import ViserClient, parse_run_marker


def test_an_idle_preconnection_does_not_hold_the_stop(make_lab: Callable[..., Any]) -> None:
    lab = make_lab()
    assert prompt_stop.installed()
    port = lab.server.get_port()
    idle = socket.create_connection(("127.0.0.1", port))  # as Chromium's preconnect: no request
    try:
        time.sleep(0.2)  # the server accepts it: the handshake now waits (10 s) for a request
        t0 = time.monotonic()
        lab.stop()
        took = time.monotonic() - t0
    finally:
        idle.close()
    assert took < 3.0, f"the stop waited {took:.1f} s for an idle connection"


def test_an_open_websocket_is_still_closed_by_the_stop(make_lab: Callable[..., Any]) -> None:
    lab = make_lab()

    async def visit() -> str:
        client = ViserClient(f"ws://127.0.0.1:{lab.port}", name="open")
        await client.connect()
        # the tab built and its first run shown: a stop now races no GUI being made
        await client.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=30)
        await asyncio.to_thread(lab.stop)
        with pytest.raises(ConnectionError):  # the server's close reaches the client
            await client.wait_until(lambda: False, timeout=10, what="the close")
        await client.close()
        return str(client.close_reason)

    assert "1001" in asyncio.run(visit())  # "going away", as before the wrap


def test_installing_twice_wraps_once() -> None:
    prompt_stop.install()
    first = ws_server.Server.close
    prompt_stop.install()
    assert ws_server.Server.close is first
