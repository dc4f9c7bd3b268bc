"""Run the real lab (``app.server.lab.LabServer``, exactly what ``wmr-lab`` serves)
and, next to it, write server-side counts to a JSON file every 0.25 s, so the
load and soak tools can check that sessions, threads, scene nodes and viser's
message buffers return to their baseline when clients leave.  Nothing in the
lab is changed; the lab's counts come from ``LabServer.stats()`` (what
``wmr-lab --stats-file PATH`` writes too); only the sizes of viser's message
buffers are read from viser's internals.

    python -m labharness.lab_process --port 8080 --stats-file /tmp/lab-stats.json
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.server.lab import LabServer


def snapshot(lab: LabServer) -> dict[str, Any]:
    """The lab's own counts (``LabServer.stats()``, the supported hook) plus the sizes of
    viser's message buffers, which only viser's internals can tell."""
    out = lab.stats()
    out["t"] = time.perf_counter()
    try:
        ws = lab.server._websock_server
        out["broadcast_buffer_msgs"] = len(ws._broadcast_buffer.message_from_id)
        states = list(ws._client_state_from_id.values())
        out["ws_connections"] = len(states)
        out["client_buffer_msgs_max"] = max((len(s.message_buffer.message_from_id) for s in states), default=0)
        out["client_buffer_msgs_sum"] = sum(len(s.message_buffer.message_from_id) for s in states)
    except Exception as exc:  # noqa: BLE001 - viser internals may move
        out["buffer_error"] = repr(exc)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--stats-file", required=True)
    ap.add_argument("--interval", type=float, default=0.25)
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args(argv)

    from app.server.lab import LabServer

    lab = LabServer(a.host, a.port, verbose=False, workers=a.workers)
    print(f"lab harness: {lab.url} stats -> {a.stats_file}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    tmp = a.stats_file + ".tmp"
    try:
        while not stop.wait(a.interval):
            try:
                snap = snapshot(lab)
            except Exception as exc:  # noqa: BLE001 - the counts file says what failed; the lab keeps serving
                snap = {"t": time.perf_counter(), "error": repr(exc)}
            with open(tmp, "w") as f:
                json.dump(snap, f)
            os.replace(tmp, a.stats_file)
    finally:
        lab.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
