"""Presenter mode: one presenter's 60 fps playback mirrored to N followers, and the server's CPU.

Starts the real lab with a passcode (``WMR_PRESENTER_CODE``), connects a presenter over
websocket (labharness/viser_ws.py: real protocol, no browser), which gives the passcode, then runs
these phases and measures the server process's CPU (psutil, % of one core) in each:

A. the presenter alone, playing (its own 60 fps and the broadcast, sent to nobody else);
B. N followers connected, each with "Follow presenter" on, the presenter paused (idle);
C. the same N followers while the presenter plays.

Each follower counts the pose updates of the broadcast tricycle (``/presenter/tricycle``) it
receives: its fps. A late joiner connects during C, follows, and must show the presenter's run
in its ``Presenter run`` field and receive the live poses.

    python -m bench.bench_presenter                 # 30 followers, 10 s of playback
    python -m bench.bench_presenter --followers 10 --seconds 5 --no-check

Before presenting, the same tab plays alone (A0: its own 60 fps, no broadcast), so the broadcast's
share is C - B - A0: what the followers' mirror adds to a tab that plays anyway.

Targets: followers' median fps >= 54 (90 % of 60); the broadcast costs the server
at most a third of a core: C - B - A0 <= 33 %; the late joiner sees the current run. C - B (the
class's playback with the presenter's own frames) is printed beside it.
The figures depend on the load of the machine (the bench's own clients share it).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from typing import Any

import psutil

from bench.common import ProcMonitor, add_server_args, finish, server_under_test
from labharness.viser_ws import FrameInfo, ViserClient, parse_run_marker
from labharness.wait import wait_for_async

CODE = "bench-presenter"
ROOT_NODE = "/presenter/tricycle"
TARGET_FPS = 54.0
TARGET_CPU = 33.0  # % of one core
FOLLOW = "Follow presenter"
PRESENTER_RUN = "Presenter run"


class PoseCounter:
    """Arrival times of the broadcast tricycle's position updates at one client."""

    def __init__(self, client: ViserClient) -> None:
        self.times: list[float] = []
        self.bytes = 0
        client.add_frame_listener(self._on_frame)

    def _on_frame(self, info: FrameInfo, messages: list[dict]) -> None:
        self.bytes += info.nbytes
        for m in messages:
            if m.get("type") == "SetPositionMessage" and m.get("name") == ROOT_NODE and not m.get("owner"):
                self.times.append(info.t_arrival)
                break

    def fps(self, t0: float, t1: float) -> float:
        n = sum(1 for t in self.times if t0 <= t <= t1)
        return n / max(t1 - t0, 1e-9)


async def wait(pred: Any, what: str, timeout: float = 120.0) -> Any:
    return await wait_for_async(pred, timeout, what, 0.05)


async def open_client(url: str, name: str) -> tuple[ViserClient, PoseCounter]:
    c = ViserClient(url, name=name, replay_timeout=120.0)
    counter = PoseCounter(c)
    await c.connect()
    await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=120)
    return c, counter


def frames_sent(sut: Any) -> float:
    """The lab's count of broadcast presenter frames (LabServer.stats(), via --stats-file)."""
    st = sut.stats() or {}
    return float(st.get("presenter_frames", float("nan")))


async def measure(url: str, sut: Any, mon: ProcMonitor, n: int, seconds: float) -> dict[str, Any]:
    out: dict[str, Any] = {"followers": n, "seconds": seconds}
    me = psutil.Process()
    p, p_count = await open_client(url, "presenter")
    followers: list[tuple[ViserClient, PoseCounter]] = []
    late: ViserClient | None = None
    try:
        play = p.element("Play", type="GuiButtonMessage").uuid
        # A0: the same tab playing before it presents: its own 60 fps only, no broadcast.
        await p.click(play)
        await asyncio.sleep(1.0)
        t0 = time.perf_counter()
        await asyncio.sleep(seconds / 2)
        t1 = time.perf_counter()
        out["cpu_own_playing"] = mon.summary(t0, t1).get("cpu_mean", float("nan"))
        await p.click(play)

        await p.set_value("Passcode", CODE)
        await p.click("Present")
        await wait(lambda: p.find("Stop presenting"), "the presenter")

        # A: the presenter alone, playing.
        await p.click(play)
        await asyncio.sleep(1.0)
        t0 = time.perf_counter()
        await asyncio.sleep(seconds / 2)
        t1 = time.perf_counter()
        out["cpu_alone_playing"] = mon.summary(t0, t1).get("cpu_mean", float("nan"))
        out["presenter_own_fps"] = p_count.fps(t0, t1)  # the broadcast reaches the presenter too
        await p.click(play)

        # B: N followers, idle.
        t_conn = time.perf_counter()
        followers = list(await asyncio.gather(*(open_client(url, f"f{i}") for i in range(n))))
        out["connect_s"] = time.perf_counter() - t_conn
        b_follow = [cnt.bytes for _, cnt in followers]
        await asyncio.gather(*(c.set_value(FOLLOW, True) for c, _ in followers))
        marker = p.value("Run")
        await wait(lambda: all(c.value(PRESENTER_RUN) == marker for c, _ in followers), "every follower's marker")
        await asyncio.sleep(1.0)
        # What switching on Follow costs a follower (the presenter's charts, numbers, pins, camera ...
        # sent to its own GUI once), then what it receives each second while the presenter is paused.
        out["kib_follow_per_follower"] = (
            statistics.median(cnt.bytes - b for (_, cnt), b in zip(followers, b_follow)) / 1024
        )
        b_idle = [cnt.bytes for _, cnt in followers]
        t0 = time.perf_counter()
        await asyncio.sleep(seconds / 2)
        t1 = time.perf_counter()
        out["cpu_followers_idle"] = mon.summary(t0, t1).get("cpu_mean", float("nan"))
        out["kib_per_s_per_follower_idle"] = (
            statistics.median(cnt.bytes - b for (_, cnt), b in zip(followers, b_idle)) / (t1 - t0) / 1024
        )

        # C: N followers, playing; a late joiner half-way.
        await p.click(play)
        await asyncio.sleep(1.0)
        b0 = [cnt.bytes for _, cnt in followers]
        cpu0, sent0 = sum(me.cpu_times()[:2]), frames_sent(sut)
        t0 = time.perf_counter()
        await asyncio.sleep(seconds / 2)
        late, late_count = await open_client(url, "late")
        await late.set_value(FOLLOW, True)
        await wait(lambda: late.value(PRESENTER_RUN) == marker, "the late joiner's marker", 30)
        tl = time.perf_counter()
        await asyncio.sleep(seconds / 2)
        t1 = time.perf_counter()
        out["server_fps"] = (frames_sent(sut) - sent0) / (t1 - t0)  # stats lag by <= 0.25 s
        out["bench_cpu"] = 100 * (sum(me.cpu_times()[:2]) - cpu0) / (t1 - t0)
        out["loadavg_1min"] = os.getloadavg()[0]  # the machine is shared: say how busy it was
        summary = mon.summary(t0, t1)
        out["cpu_followers_playing"] = summary.get("cpu_mean", float("nan"))
        out["cpu_followers_playing_max"] = summary.get("cpu_max", float("nan"))
        fps = sorted(cnt.fps(t0, t1) for _, cnt in followers)
        out["fps_min"], out["fps_median"], out["fps_max"] = fps[0], statistics.median(fps), fps[-1]
        out["kib_per_s_per_follower"] = (
            statistics.median(cnt.bytes - b for (_, cnt), b in zip(followers, b0)) / (t1 - t0) / 1024
        )
        out["late_marker"] = late.value(PRESENTER_RUN)
        out["late_fps"] = late_count.fps(tl, t1)
        await p.click(play)
        out["marker"] = marker
    finally:
        for c in [p, late] + [c for c, _ in followers]:
            if c is not None:
                await c.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.add_argument("--followers", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=10.0, help="playback window with followers (default 10 s)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    os.environ["WMR_PRESENTER_CODE"] = CODE  # the started lab reads it (wmr-lab --presenter-code's fallback)

    with server_under_test(a) as sut, ProcMonitor(sut.pid, interval=0.5) as mon:
        r = asyncio.run(asyncio.wait_for(measure(sut.url, sut, mon, a.followers, a.seconds), timeout=600))
        alive = sut.alive()
    playback = r["cpu_followers_playing"] - r["cpu_followers_idle"]
    broadcast = playback - r["cpu_own_playing"]  # less the presenter's own 60 fps (A0)
    r["cpu_playback_share"], r["cpu_broadcast_share"] = playback, broadcast
    ok_fps = r["fps_median"] >= TARGET_FPS
    ok_cpu = broadcast <= TARGET_CPU
    ok_late = r["late_marker"] == r["marker"] and r["late_fps"] > 0
    rows = [
        ("server", f"{a.url or a.target} ({sut.url})"),
        ("followers", f"{r['followers']} (connected in {r['connect_s']:.1f} s)"),
        ("A0 the tab playing, not presenting", f"server CPU {r['cpu_own_playing']:.0f}%"),
        ("A presenter alone, playing", f"server CPU {r['cpu_alone_playing']:.0f}%"),
        ("B followers, paused", f"server CPU {r['cpu_followers_idle']:.0f}%"),
        (
            "C followers, playing",
            f"server CPU {r['cpu_followers_playing']:.0f}% (max {r['cpu_followers_playing_max']:.0f}%)",
        ),
        ("C - B: playback with the class", f"{playback:.0f}% of one core"),
        ("C - B - A0: the broadcast", f"{broadcast:.0f}% of one core"),
        (
            "followers' fps",
            f"min {r['fps_min']:.1f}  median {r['fps_median']:.1f}  max {r['fps_max']:.1f}",
        ),
        ("server's broadcast frames/s", f"{r['server_fps']:.1f}"),
        ("per follower, playing", f"{r['kib_per_s_per_follower']:.1f} KiB/s"),
        ("per follower, paused", f"{r['kib_per_s_per_follower_idle']:.2f} KiB/s"),
        ("per follower, switching on Follow", f"{r['kib_follow_per_follower']:.0f} KiB once"),
        ("machine load (1 min)", f"{r['loadavg_1min']:.1f} on {os.cpu_count()} cores"),
        ("this bench's own CPU", f"{r['bench_cpu']:.0f}% (its {r['followers'] + 2} clients decode every frame)"),
        ("late joiner", f"{r['late_marker']} (presenter {r['marker']}), {r['late_fps']:.1f} fps"),
        (f"target median fps >= {TARGET_FPS:.0f}", "PASS" if ok_fps else "FAIL"),
        (f"target broadcast <= {TARGET_CPU:.0f}%", "PASS" if ok_cpu else "FAIL"),
        ("target late joiner sees the run", "PASS" if ok_late else "FAIL"),
    ]
    ok = ok_fps and ok_cpu and ok_late and alive
    return finish(a, f"presenter mode, {a.followers} followers", rows, r, ok=ok, alive=alive, log_tail=sut.log_tail())


if __name__ == "__main__":
    sys.exit(main())
