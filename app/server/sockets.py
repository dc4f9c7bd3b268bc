"""Keep a slow client's stale runs out of the kernel: a cap on each socket's unsent bytes.

Why: every λ change makes a new run, and a run replaces the last one on screen. viser keeps a
per-client buffer in which a newer message for the same scene node or GUI element replaces a
superseded one that has not been sent yet, so a client whose link is slower than the runs come
gets the newest run, not a queue of old ones -- as long as the messages wait *in that buffer*.
But Linux lets a socket's send buffer grow to ``net.ipv4.tcp_wmem``'s maximum (megabytes), and
asyncio hands every frame to the kernel as soon as the socket accepts it. On a shared link each
of 30 clients gets a thirtieth of it, so that buffer holds many seconds of stale runs queued in
front of the one the student is waiting for (docs/performance-history.md, "Shared link", has the
figures before and after this cap).

``TCP_NOTSENT_LOWAT`` bounds the bytes a socket holds that TCP has not sent yet: above it the
socket does not accept more, so asyncio's transport and then the websocket library's
``drain()`` make viser's sender wait, and superseded messages are replaced in viser's buffer
instead. Bytes already in flight (the congestion window) are not affected, so a fast link
keeps its throughput. The same cap bounds what a client that stopped reading can pin in the
kernel.
"""

from __future__ import annotations

import logging
import socket
from typing import Any

__all__ = ["UNSENT_LIMIT_BYTES", "limit_unsent"]

log = logging.getLogger(__name__)

#: The unsent bytes a client's socket may hold (two or three of today's run updates; the value
#: the shared-link benchmark was run with, docs/performance-history.md "Shared link").
UNSENT_LIMIT_BYTES = 64 * 1024

_TCP_NOTSENT_LOWAT = getattr(socket, "TCP_NOTSENT_LOWAT", 25)  # Linux's value where Python lacks the name


def _client_socket(server: Any, client_id: int) -> socket.socket | None:
    """The TCP socket of one viser client (viser 1.1.1 keeps the websocket connections in its
    websocket server's ``_live_connections``; None if that ever moves)."""
    ws_server = getattr(server, "_websock_server", None)
    conns = getattr(ws_server, "_live_connections", None)
    conn = conns.get(client_id) if isinstance(conns, dict) else None
    transport = getattr(conn, "transport", None)
    sock = transport.get_extra_info("socket") if transport is not None else None
    return sock if sock is not None and hasattr(sock, "setsockopt") else None


def limit_unsent(server: Any, client_id: int, nbytes: int = UNSENT_LIMIT_BYTES) -> bool:
    """Cap client ``client_id``'s socket at ``nbytes`` unsent bytes; True if it was set.

    Never raises: a platform without the option, or a viser whose internals moved, leaves the
    socket as it was (one debug line) and the lab works as before, only with deeper queues.
    """
    sock = _client_socket(server, client_id)
    if sock is None or sock.family not in (socket.AF_INET, socket.AF_INET6):
        log.debug("no TCP socket found for client %s; unsent bytes not capped", client_id)
        return False
    try:
        sock.setsockopt(socket.IPPROTO_TCP, _TCP_NOTSENT_LOWAT, int(nbytes))
    except OSError as exc:
        log.debug("TCP_NOTSENT_LOWAT refused for client %s: %s", client_id, exc)
        return False
    return True


def unsent_limit(server: Any, client_id: int) -> int | None:
    """The cap set on a client's socket (tests), None when there is no socket to ask."""
    sock = _client_socket(server, client_id)
    if sock is None:
        return None
    return int(sock.getsockopt(socket.IPPROTO_TCP, _TCP_NOTSENT_LOWAT))
