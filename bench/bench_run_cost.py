"""The CPU one run costs in the server, stage by stage: simulate, each step of ``prepare_run``,
the session's publish, and what viser's event loop spends sending it (msgpack, websocket).

Starts a :class:`~app.server.lab.LabServer` in this process (no run worker), connects one
websocket client (labharness), then runs ``--runs`` λ changes through the session's own job
step (:meth:`Session._run_job`) on this thread, waiting after each for its ``Run`` marker at
the client. Each stage is timed with ``time.thread_time`` (CPU of this thread); "send" is the
process CPU of the run minus this thread's (viser's event loop and the client's reader, which
is in this process too: its share is printed separately as "client").

    python -m bench.bench_run_cost --runs 100
    python -m bench.bench_run_cost --profile 30   # cProfile of the run steps, top functions
    python -m bench.bench_run_cost --pause 0.1    # the machine idle 0.1 s before each run, as a person's changes leave it

Then ``--changes`` λ changes sent back to back, each taken in as a dragging student's is (the
websocket frame, viser's message handling, the form's write and the latest-wins submission) but
none run: the server CPU of taking in one change, which a class pays about fifteen times per run
it is delivered under load (docs/performance.md "Capacity: the next step").
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import cProfile
import pstats
import statistics
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

from labharness.viser_ws import ViserClient, parse_run_marker

STAGES = (
    "simulate",
    "numbers_report",
    "lean",
    "simplified_plot_data",
    "path_data_from_result",
    "playback_track",
    "run_notice",
    "comparison",
    "run_row",
    "publish",
)


class Clock:
    """Per-stage thread CPU [s], summed per run."""

    def __init__(self) -> None:
        self.run: dict[str, float] = defaultdict(float)
        self.runs: list[dict[str, float]] = []

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.run[name] += time.thread_time() - t0

        return timed

    def next_run(self) -> None:
        self.runs.append(dict(self.run))
        self.run.clear()


@contextlib.contextmanager
def instrumented(clock: Clock) -> Iterator[None]:
    """Wrap the stages where the session looks them up (module globals), undo after."""
    import app.tab.session as session_mod
    import app.views.run as run_mod
    from wmr_core import SimulationResult

    patches: list[tuple[Any, str, Any]] = []

    def patch(obj: Any, name: str, stage: str) -> None:
        old = getattr(obj, name)
        patches.append((obj, name, old))
        setattr(obj, name, clock.wrap(stage, old))

    for name in STAGES[1:-1]:
        if name == "lean":
            patch(SimulationResult, "lean", "lean")
        elif name == "comparison":
            patch(run_mod, "comparison_markdown", "comparison")
        else:
            patch(run_mod, name, name)
    patch(session_mod.Session, "_publish", "publish")
    for cls, name in publish_parts():
        patch(cls, name, f"  {cls.__name__}.{name}")
    try:
        yield
    finally:
        for obj, name, old in reversed(patches):
            setattr(obj, name, old)


def publish_parts() -> list[tuple[type, str]]:
    """The parts of a publish timed on their own (printed indented under it)."""
    from app.panels.numbers import NumbersPanel
    from app.panels.plots import PlotsPanel
    from app.panels.share import SharePanel
    from app.panels.trajectory import TrajectoryPanel
    from app.scene.legend import Legend
    from app.scene.view import SceneView
    from app.tab.session import Session

    return [
        (SceneView, "show_paths"),
        (SceneView, "show_track"),
        (SceneView, "show_torques"),
        (Legend, "set_marks"),
        (Session, "_show_pins"),
        (NumbersPanel, "show_report"),
        (PlotsPanel, "show"),
        (SharePanel, "show"),
        (TrajectoryPanel, "show"),
        (Session, "_show_frame"),
        (Session, "_frame_camera"),
    ]


class ClientThread:
    """One websocket client on an event loop of its own thread."""

    def __init__(self, url: str) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.client = ViserClient(url, name="run-cost", replay_timeout=60)
        self.call(self.client.connect())
        self.call(self.client.wait_for_value("Run", lambda v: parse_run_marker(v) is not None, timeout=60))

    def call(self, coro: Any, timeout: float = 120.0) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def wait_run(self, n: int, timeout: float = 30.0) -> None:
        def seen(v: Any) -> bool:
            p = parse_run_marker(v)
            return p is not None and p[0] >= n

        self.call(self.client.wait_for_value("Run", seen, timeout=timeout))

    def thread_cpu(self) -> float:
        """This client's loop thread's CPU [s] (measured on its own thread)."""

        async def cpu() -> float:
            return time.thread_time()

        return float(self.call(cpu()))

    def close(self) -> None:
        self.call(self.client.close())
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


def change_cost(session: Any, client: ClientThread, n: int) -> float:
    """Server CPU [s] per λ change taken in (frame, message, callback, form, submission), with the
    session's submissions counted instead of run: the process CPU less the client thread's."""
    taken: list[object] = []
    session.wait_idle(30)
    slot = session.worker
    submit = slot.submit
    slot.submit = taken.append  # the session's slot, this benchmark's only: the changes queue no run
    lam = client.client.find("λ [1/s]")[0].uuid
    values = [round(1.0 + 0.01 * (i % 500), 2) for i in range(n)]  # each differs from the one before

    async def send_all() -> None:
        for v in values:
            await client.client.set_value(lam, v)

    try:
        c0, p0 = client.thread_cpu(), time.process_time()
        client.call(send_all())
        deadline = time.monotonic() + 60
        while len(taken) < n and time.monotonic() < deadline:
            time.sleep(0.005)  # the server's loop takes the changes in on its own thread
        p1, c1 = time.process_time(), client.thread_cpu()
    finally:
        slot.submit = submit
    if len(taken) < n:
        raise SystemExit(f"only {len(taken)} of {n} changes reached the session in 60 s")
    return ((p1 - p0) - (c1 - c0)) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--profile", type=int, default=0, help="cProfile this many runs instead; print the top")
    ap.add_argument("--top", type=int, default=35)
    ap.add_argument("--profile-out", default="", help="also write the profile's stats to this file")
    ap.add_argument("--changes", type=int, default=1000, help="changes taken in without a run (0: skip)")
    ap.add_argument(
        "--pause", type=float, default=0.0, help="seconds idle before each timed run (default 0: back to back)"
    )
    args = ap.parse_args()

    from app.server.lab import LabServer
    from app.tab.session import Job

    lab = LabServer("127.0.0.1", 0, warm_up=True, workers=0)
    client = ClientThread(f"ws://127.0.0.1:{lab.port}")
    try:
        session = lab.wait_for_sessions(1)[0]
        session.wait_idle(30)
        base = session.current.scenario if session.current is not None else lab.scenario
        lams = [0.5 + 0.05 * (i % 100) for i in range(args.warmup + max(args.runs, args.profile))]

        def one(i: int, lam: float) -> None:
            scenario = base.model_copy(update={"controller": base.controller.model_copy(update={"lam": lam})})
            session._run_job(Job(scenario))
            client.wait_run(session.run_count)

        for i, lam in enumerate(lams[: args.warmup]):
            one(i, lam)
        if args.profile:
            prof = cProfile.Profile()
            prof.enable()
            for i, lam in enumerate(lams[args.warmup : args.warmup + args.profile]):
                one(i, lam)
            prof.disable()
            if args.profile_out:
                prof.dump_stats(args.profile_out)
            pstats.Stats(prof).sort_stats("cumulative").print_stats(args.top)
            pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)
            return
        clock = Clock()
        process: list[float] = []
        own: list[float] = []
        client_cpu: list[float] = []
        with instrumented(clock):
            sim = lab.simulate_fn
            session._simulate = clock.wrap("simulate", sim)
            for i, lam in enumerate(lams[args.warmup : args.warmup + args.runs]):
                if args.pause > 0:
                    time.sleep(args.pause)  # idle, as between a person's changes; not timed
                c0, p0, t0 = client.thread_cpu(), time.process_time(), time.thread_time()
                one(i, lam)
                t1, p1, c1 = time.thread_time(), time.process_time(), client.thread_cpu()
                clock.next_run()
                process.append(p1 - p0)
                own.append(t1 - t0)
                client_cpu.append(c1 - c0)
        runs = clock.runs
        print(f"{len(runs)} runs, per run (median / mean, ms of CPU)")
        names = list(STAGES) + [f"  {c.__name__}.{n}" for c, n in publish_parts()]
        for name in names:
            vals = [r.get(name, 0.0) * 1e3 for r in runs]
            print(f"  {name:22s} {statistics.median(vals):7.2f} {statistics.fmean(vals):7.2f}")
        prepare = [sum(r.get(n, 0.0) for n in STAGES[1:-1]) * 1e3 for r in runs]
        print(f"  {'prepare (sum)':22s} {statistics.median(prepare):7.2f} {statistics.fmean(prepare):7.2f}")
        rest = [(p - o - c) * 1e3 for p, o, c in zip(process, own, client_cpu, strict=True)]
        print(f"  {'send (other threads)':22s} {statistics.median(rest):7.2f} {statistics.fmean(rest):7.2f}")
        print(
            f"  {'client (not server)':22s} {statistics.median(client_cpu) * 1e3:7.2f} "
            f"{statistics.fmean(client_cpu) * 1e3:7.2f}"
        )
        server = [(p - c) * 1e3 for p, c in zip(process, client_cpu, strict=True)]
        print(f"  {'server total':22s} {statistics.median(server):7.2f} {statistics.fmean(server):7.2f}")
        if args.changes:
            per_change = change_cost(session, client, args.changes)
            print(f"{args.changes} changes taken in without a run: {per_change * 1e3:.3f} ms of server CPU each")
    finally:
        client.close()
        lab.stop()


if __name__ == "__main__":
    main()
