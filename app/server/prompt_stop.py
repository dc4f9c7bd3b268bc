"""A stopping lab does not wait for browsers' idle connections.

Chromium opens a spare TCP connection to a page's server ahead of need (a preconnect) and may
never send a request on it. When the lab stops, the websocket library (``websockets``, which
viser serves with) closes the open websockets but leaves a connection that is still in its
opening handshake to run out its ``open_timeout``, 10 s after the connection was made: a Ctrl+C
or a test's teardown waited up to that long for nobody. Here the server's ``close`` first aborts
the connections still opening; any of them that did send a request would have got an HTTP 503
from the closing server anyway.
"""

from __future__ import annotations

import functools
from typing import Any

from websockets.asyncio import server as ws_server
from websockets.protocol import State

__all__ = ["install", "installed"]

_MARK = "_wmr_aborts_opening"


def installed() -> bool:
    """True once :func:`install` has wrapped the server's ``close``."""
    return getattr(ws_server.Server.close, _MARK, False)


def install() -> None:
    """Wrap ``websockets.asyncio.server.Server.close`` once (idempotent)."""
    if installed():
        return
    original = ws_server.Server.close

    @functools.wraps(original)
    def close(self: ws_server.Server, close_connections: bool = True, *args: Any, **kwargs: Any) -> None:
        if close_connections:
            for connection in list(self.handlers):
                if connection.protocol.state is State.CONNECTING:
                    connection.transport.abort()
        original(self, close_connections, *args, **kwargs)

    setattr(close, _MARK, True)
    ws_server.Server.close = close  # type: ignore[method-assign]
