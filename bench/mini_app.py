"""A stand-in for the lab server with the same contract the benchmarks rely on.

Used to develop and self-test the benchmark tools (``--target mini``), never as
the default target.  Per client (built in ``on_client_connect``): a slider
``λ``, a read-only text ``Run`` set to ``#<n> λ=<value>`` after the run's scene
update, a ``Play`` checkbox streaming a pose at 60 Hz, and a per-client scene
node.  A shared read-only text ``Sessions`` shows the number of live sessions.
Each change is simulated by ``--work-ms`` of CPU work on a per-client
latest-wins worker thread.

    python -m bench.mini_app --port 8099 --work-ms 20
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
import viser

from app.session import run_marker


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    x = 0.0
    while time.perf_counter() < end:
        for i in range(200):
            x += i * 1e-9


class _Session:
    def __init__(self, server: viser.ViserServer, client: viser.ClientHandle, work_s: float):
        self.client = client
        self.work_s = work_s
        self.n = 0
        self.cond = threading.Condition()
        self.pending = None
        self.stopped = False
        self.playing = False
        gui = client.gui
        self.slider = gui.add_slider("λ", min=0.0, max=100.0, step=0.0001, initial_value=1.0)
        self.run = gui.add_text("Run", initial_value="", disabled=True)
        self.play = gui.add_checkbox("Play", initial_value=False)
        self.path = client.scene.add_line_segments("/path", points=np.zeros((50, 2, 3), np.float32), colors=(255, 0, 0))
        self.body = client.scene.add_box("/tricycle", dimensions=(0.4, 0.3, 0.2))
        self.slider.on_update(lambda _: self.submit(self.slider.value))
        self.play.on_update(lambda _: self._set_play(self.play.value))
        self.worker = threading.Thread(target=self._loop, daemon=True)
        self.worker.start()
        self.player = threading.Thread(target=self._play_loop, daemon=True)
        self.player.start()
        self.submit(self.slider.value)  # the lab computes the default run at connect

    def _set_play(self, v: bool) -> None:
        self.playing = bool(v)

    def submit(self, v: float) -> None:
        with self.cond:
            self.pending = v
            self.cond.notify_all()

    def stop(self) -> None:
        with self.cond:
            self.stopped = True
            self.cond.notify_all()

    def _loop(self) -> None:
        while True:
            with self.cond:
                self.cond.wait_for(lambda: self.stopped or self.pending is not None)
                if self.stopped:
                    return
                v, self.pending = self.pending, None
            _spin(self.work_s)
            t = np.linspace(0, 1, 51, dtype=np.float32)
            pts = np.stack([np.cos(v * t), np.sin(v * t), 0 * t], axis=1)
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            self.n += 1
            try:
                self.path.points = segs
                self.run.value = run_marker(self.n, v)
            except Exception:
                return

    def _play_loop(self) -> None:
        k = 0
        next_t = time.perf_counter()
        while not self.stopped:
            next_t += 1 / 60
            if self.playing:
                k += 1
                a = k / 60.0
                try:
                    with self.client.atomic():
                        self.body.position = (np.cos(a), np.sin(a), 0.1)
                        self.body.wxyz = (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2))
                    self.client.flush()
                except Exception:
                    return
            time.sleep(max(0.0, next_t - time.perf_counter()))


def build(server: viser.ViserServer, work_s: float = 0.02) -> dict:
    sessions: dict[int, _Session] = {}
    lock = threading.Lock()
    count = server.gui.add_text("Sessions", initial_value="0", disabled=True)
    server.scene.add_grid("/grid")

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        s = _Session(server, client, work_s)
        with lock:
            sessions[client.client_id] = s
            count.value = str(len(sessions))

    @server.on_client_disconnect
    def _(client: viser.ClientHandle) -> None:
        with lock:
            s = sessions.pop(client.client_id, None)
            count.value = str(len(sessions))
        if s is not None:
            s.stop()

    return sessions


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8099)
    ap.add_argument("--work-ms", type=float, default=20.0)
    ap.add_argument("--stats-file", default=None)
    a = ap.parse_args()
    server = viser.ViserServer(host=a.host, port=a.port, verbose=False)
    sessions = build(server, a.work_ms / 1000.0)
    print(f"mini app on port {server.get_port()}", flush=True)
    try:
        while True:
            time.sleep(0.25)
            if a.stats_file:
                import json
                import os

                snap = {
                    "t": time.perf_counter(),
                    "sessions": len(sessions),
                    "viser_clients": len(server.get_clients()),
                    "threads": threading.active_count(),
                    "session_nodes": 2 * len(sessions),
                }
                with open(a.stats_file + ".tmp", "w") as f:
                    json.dump(snap, f)
                os.replace(a.stats_file + ".tmp", a.stats_file)
    except KeyboardInterrupt:
        server.stop()


if __name__ == "__main__":
    main()
