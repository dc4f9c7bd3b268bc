"""Playback streaming: frames per second and bytes per frame, over a websocket.

Starts the lab (or attaches to ``--url``), connects one client, waits for the
default run, presses the ``Play`` button found in the GUI model (a button or
checkbox whose label is "Play"), then records every frame for ``--seconds``:
a *pose frame* is a websocket message carrying at least one pose update
(``SetPositionMessage`` / ``SetOrientationMessage`` / ``SceneNodeUpdateMessage``
with a position or orientation).  Prints pose frames per second, the rate of
vehicle-root pose updates, inter-arrival jitter and bytes per frame, then
presses the button again (Pause).

    python -m bench.playback               # the real lab, 5 s

Targets ("pose updates streamed at 60 frames per second with a small,
constant message size"): pose frames/s >= 54 (90 % of 60), median bytes per
pose frame <= 4 KiB, and the 95th percentile <= 3x the median (constant size).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import re
import sys
import time
from typing import Any

from bench.common import ProcMonitor, add_server_args, finish, server_under_test
from labharness.viser_ws import (
    GuiElement,
    ViserClient,
    parse_run_marker,
    percentile,
)

POSE_TYPES = ("SetPositionMessage", "SetOrientationMessage")
PLAY_RE = re.compile(r"^\W*play\b", re.IGNORECASE)
TARGET_FPS = 54.0
TARGET_MEDIAN_BYTES = 4096
TARGET_P95_OVER_MEDIAN = 3.0


def find_play(c: ViserClient) -> GuiElement | None:
    cands = [
        e
        for e in c.gui.values()
        if e.label and PLAY_RE.match(e.label) and e.type in ("GuiButtonMessage", "GuiCheckboxMessage")
    ]
    cands.sort(key=lambda e: e.t_added, reverse=True)
    return cands[0] if cands else None


async def press(c: ViserClient, el: GuiElement, on: bool) -> float:
    if el.type == "GuiCheckboxMessage":
        return await c.set_value(el.uuid, on)
    return await c.click(el.uuid)


async def measure(url: str, seconds: float, settle: float, root: str) -> dict[str, Any]:
    async with ViserClient(url, name="playback", replay_timeout=60) as c:
        await c.wait_for_gui("Run", timeout=60)
        try:
            await c.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=60)
        except TimeoutError:
            pass
        play = await c.wait_until(lambda: find_play(c), timeout=30, what="a Play button/checkbox")
        records: list[dict[str, Any]] = []

        def on_frame(info, messages) -> None:
            n_pose = 0
            root_pose = False
            other: collections.Counter[str] = collections.Counter()
            for m in messages:
                t = m.get("type")
                if t in POSE_TYPES or (
                    t == "SceneNodeUpdateMessage" and set(m.get("updates", {})) & {"position", "wxyz"}
                ):
                    n_pose += 1
                    if m.get("name") == root:
                        root_pose = True
                else:
                    other[t] += 1
            records.append(
                {
                    "t": info.t_arrival,
                    "ts": info.server_ts,
                    "bytes": info.nbytes,
                    "n_pose": n_pose,
                    "root": root_pose,
                    "n": info.n_messages,
                    "other": other,
                }
            )

        c.add_frame_listener(on_frame)
        t_press = await press(c, play, True)
        first = await c.wait_until(
            lambda: next((r for r in records if r["t"] >= t_press and r["n_pose"]), None),
            timeout=10,
            what="the first pose frame after Play",
        )
        t_start = first["t"] + settle
        await asyncio.sleep(settle + seconds)
        t_end = t_start + seconds
        play_now = c.gui.get(play.uuid)
        label_while_playing = play_now.label if play_now else None
        await press(c, play, False)
        await asyncio.sleep(0.3)
        win = [r for r in records if t_start <= r["t"] < t_end]
        pose = [r for r in win if r["n_pose"]]
        gaps = [b["t"] - a["t"] for a, b in zip(pose, pose[1:])]
        sizes = [r["bytes"] for r in pose]
        other: collections.Counter[str] = collections.Counter()
        for r in pose:
            other.update(r["other"])
        after = [r for r in records if r["t"] > t_end + 0.3 and r["n_pose"]]
        return {
            "play": {"label": play.label, "type": play.type, "label_while_playing": label_while_playing},
            "first_frame_s": first["t"] - t_press,
            "seconds": seconds,
            "frames": len(win),
            "pose_frames": len(pose),
            "fps": len(pose) / seconds,
            "root_updates_per_s": sum(1 for r in pose if r["root"]) / seconds,
            "pose_msgs_per_frame": (sum(r["n_pose"] for r in pose) / len(pose)) if pose else 0.0,
            "gap_p50_ms": percentile(gaps, 50) * 1e3,
            "gap_p95_ms": percentile(gaps, 95) * 1e3,
            "gap_max_ms": (max(gaps) * 1e3) if gaps else float("nan"),
            "bytes_mean": (sum(sizes) / len(sizes)) if sizes else float("nan"),
            "bytes_p5": percentile(sizes, 5),
            "bytes_p50": percentile(sizes, 50),
            "bytes_p95": percentile(sizes, 95),
            "bytes_max": max(sizes) if sizes else float("nan"),
            "bytes_per_s": sum(r["bytes"] for r in win) / seconds,
            "other_msgs_per_s": {k: round(v / seconds, 1) for k, v in other.most_common(6)},
            "pose_frames_after_pause": len(after),
        }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_server_args(ap)
    ap.add_argument("--seconds", type=float, default=5.0, help="measurement window (default 5 s)")
    ap.add_argument("--settle", type=float, default=0.5, help="ignore this long after the first pose frame")
    ap.add_argument("--root", default="/tricycle", help="the vehicle's root scene node")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    a.seconds = max(0.5, min(a.seconds, 300.0))

    with server_under_test(a) as sut, ProcMonitor(sut.pid) as mon:
        t0 = time.perf_counter()
        r = asyncio.run(asyncio.wait_for(measure(sut.url, a.seconds, a.settle, a.root), timeout=180 + a.seconds))
        proc = mon.summary(t0 + 1.0, time.perf_counter())
        alive = sut.alive()
    ok_fps = r["fps"] >= TARGET_FPS
    ok_small = r["bytes_p50"] <= TARGET_MEDIAN_BYTES
    ok_const = r["bytes_p95"] <= TARGET_P95_OVER_MEDIAN * r["bytes_p50"]
    ok = ok_fps and ok_small and ok_const and alive and r["pose_frames_after_pause"] == 0
    rows = [
        ("server", f"{a.url or a.target} ({sut.url})"),
        (
            "play control",
            f"{r['play']['type']} {r['play']['label']!r} -> {r['play']['label_while_playing']!r} while playing",
        ),
        ("first pose frame", f"{r['first_frame_s'] * 1e3:.0f} ms after the press"),
        ("window", f"{r['seconds']:.1f} s, {r['frames']} frames, {r['pose_frames']} with poses"),
        ("pose frames per second", f"{r['fps']:.1f}"),
        ("vehicle root updates/s", f"{r['root_updates_per_s']:.1f}"),
        ("pose msgs per frame", f"{r['pose_msgs_per_frame']:.1f}"),
        ("inter-frame gap", f"p50 {r['gap_p50_ms']:.1f}  p95 {r['gap_p95_ms']:.1f}  max {r['gap_max_ms']:.1f} ms"),
        (
            "bytes per pose frame",
            f"mean {r['bytes_mean']:.0f}  p5 {r['bytes_p5']:.0f}  p50 {r['bytes_p50']:.0f}  "
            f"p95 {r['bytes_p95']:.0f}  max {r['bytes_max']:.0f}",
        ),
        ("stream", f"{r['bytes_per_s'] / 1024:.1f} KiB/s"),
        ("other msgs in pose frames/s", json.dumps(r["other_msgs_per_s"])),
        ("pose frames after Pause", r["pose_frames_after_pause"]),
        (
            "server CPU while playing",
            f"mean {proc.get('cpu_mean', float('nan')):.0f}%  max {proc.get('cpu_max', float('nan')):.0f}%",
        ),
        (f"target fps >= {TARGET_FPS:.0f}", "PASS" if ok_fps else "FAIL"),
        (f"target median <= {TARGET_MEDIAN_BYTES} B", "PASS" if ok_small else "FAIL"),
        (f"target p95 <= {TARGET_P95_OVER_MEDIAN:.0f}x median", "PASS" if ok_const else "FAIL"),
    ]
    return finish(a, "playback stream, 1 client", rows, r, ok=ok, alive=alive, log_tail=sut.log_tail())


if __name__ == "__main__":
    sys.exit(main())
