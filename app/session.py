"""One browser tab: its scenario, its controls, its scene, its simulation worker, its playback.

Flow of a run: a control changes -> the form validates a Scenario (an invalid value is reported
and nothing is submitted) -> the session's latest-wins worker simulates it (a newer request
replaces a pending one, which is dropped as stale) -> the view is prepared off the GUI (decimated
plots, path segments, numbers) -> all of it is queued to this client in one atomic group -> the
``Run`` marker is set last. Only the worker thread publishes runs, so two runs never mix on
screen. A failed run (impossible scenario) notifies the user and leaves the last good run shown.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .form import ScenarioForm
from .panels import (
    ControllerPanel,
    ExportPanel,
    InitialErrorPanel,
    NumbersPanel,
    PlaybackPanel,
    TeachingPanel,
    TrajectoryPanel,
    VehiclePanel,
)
from .panels.numbers import numbers_markdown
from .panels.teaching import comparison_markdown, paper_example
from .plots import PlotData, PlotsPanel, plot_data_from_result
from .scene import PathData, SceneView, path_data_from_result
from .worker import LatestWinsWorker, SimPool

__all__ = ["Session", "PublishedRun", "describe_error", "run_marker"]

log = logging.getLogger(__name__)

PLAYBACK_FPS = 60.0
SLOW_UI_EVERY = 4  # time slider and playhead chart: every 4th frame (15 Hz)


def run_marker(n: int, lam: float) -> str:
    return f"#{n} λ={lam:g}"


def describe_error(exc: BaseException) -> str:
    """A short, user-facing description of a validation or scenario error."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            parts = []
            for e in errors()[:4]:
                loc = ".".join(str(p) for p in e.get("loc", ()))
                parts.append(f"{loc}: {e.get('msg')}" if loc else str(e.get("msg")))
            if parts:
                return "; ".join(parts)
        except Exception:  # noqa: BLE001
            pass
    text = str(exc) or type(exc).__name__
    return text if len(text) <= 600 else text[:600] + " …"


@dataclass
class Job:
    scenario: Any
    submitted: float = field(default_factory=time.perf_counter)
    precomputed: Any = None  # a SimulationResult of exactly this scenario (server warm start)


@dataclass(frozen=True)
class PlaybackTrack:
    """What playback and scrubbing draw: the poses at (a subsample of) the run's samples."""

    t: np.ndarray
    q: np.ndarray
    r_d: np.ndarray
    ref_theta: np.ndarray
    ref_alpha: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


PLAYBACK_TRACK_HZ = 240.0  # track samples per simulated second: 4 per frame at 0.25x


def playback_track(result, hz: float = PLAYBACK_TRACK_HZ) -> PlaybackTrack:
    """Every k-th sample (and the last) so that the track has about ``hz`` samples per second;
    the ghost pose is derived on those samples only."""
    t = np.asarray(result.t)
    n = len(t)
    sub = result
    if n > 2:
        dt = (float(t[-1]) - float(t[0])) / (n - 1)
        k = int(max(1, math.floor(1.0 / (hz * dt)))) if dt > 0 and math.isfinite(dt) else 1
        if k > 1:
            idx = np.arange(0, n, k)
            if idx[-1] != n - 1:
                idx = np.append(idx, n - 1)
            sub = result.subsample(idx)
    return PlaybackTrack(
        np.asarray(sub.t),
        np.ascontiguousarray(sub.q),
        np.ascontiguousarray(sub.r_d),
        np.asarray(sub.ref_theta),
        np.asarray(sub.ref_alpha),
    )


def lean_result(result):
    """The same run without its cached derived series (they are recomputed on demand, e.g. for
    an export), so a session keeps only the recorded arrays of its run."""
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        try:
            return dataclasses.replace(result)
        except Exception:  # noqa: BLE001
            return result
    return result


@dataclass(frozen=True)
class PublishedRun:
    n: int
    scenario: Any
    result: Any  # the recorded run (for export), derived caches dropped
    plots: PlotData
    paths: PathData
    track: PlaybackTrack | None = None


class Session:
    """Everything one client sees and does. Built inside ``on_client_connect``."""

    def __init__(
        self,
        client,
        scenario,
        *,
        simulate_fn: Callable | None = None,
        precomputed: tuple[Any, Any] | None = None,
        playback_fps: float = PLAYBACK_FPS,
        pool: SimPool | None = None,
    ) -> None:
        if simulate_fn is None:
            from wmr_core import simulate as simulate_fn
        self.client = client
        self.id = client.client_id
        self._simulate = simulate_fn
        self._lock = threading.RLock()  # guards publishing and playback frames
        self.closed = False
        self.run_count = 0  # runs computed by the worker
        self.failed_runs = 0
        self.invalid_inputs = 0
        self.notifications: list[tuple[str, str]] = []
        self.current: PublishedRun | None = None
        self._camera_kind: str | None = None
        self._frame_dt = 1.0 / playback_fps

        gui = client.gui
        g = self.guard
        self.form = ScenarioForm(scenario, self._request_run)
        self.run_text = gui.add_text(
            "Run", initial_value="(computing)", disabled=True, hint="the run on screen: #<n> λ=<value>"
        )
        self.numbers = NumbersPanel(gui)
        self.scene = SceneView(client.scene)
        self.trajectory = TrajectoryPanel(gui, self.form, g, on_waypoints=self._sync_waypoints)
        self.controller = ControllerPanel(gui, self.form, g)
        self.initial = InitialErrorPanel(gui, self.form, g)
        self.vehicle = VehiclePanel(gui, self.form, g)
        self.playback = PlaybackPanel(gui, g, on_play=self.toggle_play, on_scrub=self.scrub)
        with gui.add_folder("Plots"):
            self.plots = PlotsPanel(gui)
        self.teaching = TeachingPanel(gui, g, on_example=self.load_paper_example)
        self.export = ExportPanel(gui, g, on_download=self.download, on_upload=self.upload)

        # Playback state (guarded by self._lock).
        self.playing = False
        self.play_time = 0.0
        self.frames_sent = 0
        self.last_latency_s: float | None = None
        self._play_event = threading.Event()
        self._playback_thread = threading.Thread(target=self._playback_loop, name=f"wmr-play-{self.id}", daemon=True)

        if pool is not None:  # the server's shared pool
            self.worker = pool.slot(self._run_job, self._job_crashed, name=f"wmr-sim-{self.id}")
        else:  # a dedicated thread
            self.worker = LatestWinsWorker(self._run_job, self._job_crashed, name=f"wmr-sim-{self.id}")
        self._playback_thread.start()
        if precomputed is not None and precomputed[0] == scenario:
            self.worker.submit(Job(scenario, precomputed=precomputed[1]))
        else:
            self._request_run()

    # -- error handling -------------------------------------------------------------------
    def notify(self, title: str, body: str, color: str = "red") -> None:
        self.notifications.append((title, body))
        del self.notifications[:-50]
        if self.closed:
            return
        try:
            self.client.add_notification(title, body, auto_close_seconds=10.0, color=color)
        except Exception:
            log.debug("notification to client %s failed", self.id, exc_info=True)

    def guard(self, fn: Callable) -> Callable:
        """Wrap a GUI callback: a bad value is reported to this client; nothing is lost."""

        @functools.wraps(fn)
        def wrapped(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except ValueError as exc:  # includes pydantic.ValidationError and ReferenceInvalid
                self.invalid_inputs += 1
                log.info("session %s: invalid input: %s", self.id, exc)
                self.notify("Invalid input", describe_error(exc))
            except Exception as exc:
                log.exception("session %s: callback %s failed", self.id, getattr(fn, "__name__", fn))
                self.notify("Internal error", f"{type(exc).__name__}: {describe_error(exc)}")
            return None

        return wrapped

    # -- runs -----------------------------------------------------------------------------
    def _request_run(self) -> None:
        if self.closed:
            return
        try:
            scenario = self.form.scenario()
        except ValueError as exc:
            self.invalid_inputs += 1
            self.notify("Invalid scenario", describe_error(exc) + " (the last good run stays on screen)")
            return
        self.worker.submit(Job(scenario))

    def _run_job(self, job: Job) -> None:
        if self.closed:
            return
        self.run_count += 1
        n = self.run_count
        try:
            result = job.precomputed if job.precomputed is not None else self._simulate(job.scenario)
        except ValueError as exc:
            self.failed_runs += 1
            log.info("session %s: run %d rejected: %s", self.id, n, exc)
            self.notify("Scenario not possible", describe_error(exc) + " (the last good run stays on screen)")
            return
        plots = plot_data_from_result(result)
        paths = path_data_from_result(result)
        numbers = numbers_markdown(result.summary(), result.status)
        track = playback_track(result)
        ended_early, reversed_, reason = (
            bool(result.ended_early),
            result.status == "reversed",
            str(result.reason or result.status),
        )
        result = lean_result(result)
        lam = float(job.scenario.controller.lam)
        with self._lock:
            if self.closed:
                return
            with self.client.atomic():
                self.scene.ensure_vehicle(job.scenario.vehicle)
                self.scene.show_paths(paths)
                self.plots.show(plots)
                self.numbers.show(numbers)
                duration = track.duration
                self.playback.set_duration(duration)
                self.play_time = min(self.play_time, duration)
                self.current = PublishedRun(n, job.scenario, result, plots, paths, track)
                self._show_frame(self.play_time, slow_ui=True)
                self._frame_camera(job.scenario, paths)
            # Everything of run n is queued (in order); the marker goes last.
            self.run_text.value = run_marker(n, lam)
            self.client.flush()
            self.last_latency_s = time.perf_counter() - job.submitted  # request -> marker queued
        if ended_early:
            self.notify("Run ended early", reason, color="yellow")
        elif reversed_:  # it ran to the end, but outside the tracking law's validity
            self.notify("Run drove backwards", reason, color="yellow")

    def _job_crashed(self, job: Job, exc: BaseException) -> None:
        self.failed_runs += 1
        self.notify(
            "Simulation failed", f"{type(exc).__name__}: {describe_error(exc)} (the last good run stays on screen)"
        )

    def _frame_camera(self, scenario, paths: PathData) -> None:
        kind = scenario.trajectory.kind
        if kind == self._camera_kind:
            return
        self._camera_kind = kind
        cx, cy = paths.center
        r = paths.extent
        try:
            cam = self.client.camera
            cam.up_direction = (0.0, 0.0, 1.0)
            # Framed a little to the right: the control panel floats over the right edge.
            cam.position = (cx + 0.2 * r, cy - 0.75 * r, 0.6 * r)
            cam.look_at = (cx + 0.2 * r, cy, 0.0)  # after the position: viser keeps the offset otherwise
        except Exception:
            log.debug("camera not set", exc_info=True)

    def wait_idle(self, timeout: float = 10.0) -> bool:
        return self.worker.wait_idle(timeout)

    @property
    def stale_dropped(self) -> int:
        return self.worker.stats.dropped

    # -- waypoints ------------------------------------------------------------------------
    def _sync_waypoints(self) -> None:
        if self.closed:
            return
        if self.form.kind == "spline":
            self.scene.set_waypoints(self.trajectory.waypoints, self._waypoint_moved)
        else:
            self.scene.clear_waypoints()

    def _waypoint_moved(self, index: int, event) -> None:
        @self.guard
        def apply() -> None:
            pos = event.target.position
            self.trajectory.move_waypoint(index, float(pos[0]), float(pos[1]))

        apply()

    # -- playback -------------------------------------------------------------------------
    def _show_frame(self, t: float, slow_ui: bool) -> None:
        run = self.current
        if run is None or run.track is None:
            return
        tr = run.track
        i = int(np.clip(np.searchsorted(tr.t, t), 0, len(tr.t) - 1))
        self.scene.show_pose(tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]))
        if slow_ui:
            self.plots.set_time(t)
            self.playback.set_time(t)

    def toggle_play(self) -> None:
        with self._lock:
            self.playing = not self.playing
            if self.playing and self.current is not None and self.play_time >= self.current.track.duration - 1e-9:
                self.play_time = 0.0
            self.playback.set_playing(self.playing)
        if self.playing:
            self._play_event.set()
        else:
            self._play_event.clear()

    def scrub(self, t: float) -> None:
        with self._lock:
            if not math.isfinite(t):
                raise ValueError("time must be finite")
            self.play_time = max(0.0, float(t))
            with self.client.atomic():
                self._show_frame(self.play_time, slow_ui=False)
                self.plots.set_time(self.play_time)

    def _playback_loop(self) -> None:
        frame = 0
        next_t = time.perf_counter()
        while not self.closed:
            if not self._play_event.wait(0.5):
                next_t = time.perf_counter()
                continue
            if self.closed:
                return
            try:
                with self._lock:
                    run = self.current
                    if run is not None and self.playing:
                        duration = run.track.duration
                        self.play_time += self._frame_dt * self.playback.speed
                        if self.play_time > duration:
                            if self.playback.looping:
                                self.play_time = 0.0
                            else:
                                self.play_time = duration
                                self.playing = False
                                self._play_event.clear()
                                self.playback.set_playing(False)
                        frame += 1
                        with self.client.atomic():
                            self._show_frame(self.play_time, slow_ui=(frame % SLOW_UI_EVERY == 0) or not self.playing)
                        # Send the frame now: viser otherwise batches every 1/60 s, which beats
                        # against this loop's clock and drops frames.
                        self.client.flush()
                        self.frames_sent += 1
            except Exception:
                log.exception("session %s: playback frame failed", self.id)
                self.playing = False
                self._play_event.clear()
            next_t += self._frame_dt
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()

    # -- export / import ------------------------------------------------------------------
    def download(self, what: str) -> None:
        from wmr_core import io as wio

        run = self.current
        if run is None:
            raise ValueError("no run to export yet")
        if what == "csv":
            name, data = f"wmr-run-{run.n}.csv", wio.result_to_csv(run.result)
        elif what == "json":
            name, data = f"wmr-run-{run.n}.json", wio.result_to_json(run.result)
        elif what == "scenario":
            scenario = self.form.scenario()
            name, data = "wmr-scenario.json", wio.scenario_to_json(scenario)
        else:
            raise ValueError(f"unknown export {what!r}")
        if self.closed:  # the client left while the file was being prepared
            return
        self.client.send_file_download(name, data.encode("utf-8"), save_immediately=True)

    def upload(self, name: str, content: bytes) -> None:
        from wmr_core import io as wio

        # scenario_from_json checks the size limit (wmr_core.io.MAX_SCENARIO_BYTES) before
        # decoding, then UTF-8, JSON and the schema, each with a clear message.
        try:
            scenario = wio.scenario_from_json(bytes(content))
        except ValueError as exc:
            raise ValueError(
                f"{name or 'file'} is not a valid scenario: {describe_error(exc)}. Nothing changed."
            ) from None
        self.form.load(scenario)
        self.notify("Scenario loaded", f"{name or 'file'}", color="green")

    def load_paper_example(self, name: str) -> None:
        scenario = paper_example(name)
        result = self._simulate(scenario)
        self.teaching.show_comparison(comparison_markdown(name, result))
        self.form.load(scenario)

    # -- lifecycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the worker and playback threads, remove this client's scene nodes, drop the run."""
        if self.closed:
            return
        self.closed = True
        self._play_event.set()
        self.worker.stop()
        self._playback_thread.join(2.0)
        with self._lock:
            try:
                self.scene.remove_all()
            except Exception:
                log.debug("scene cleanup for %s failed", self.id, exc_info=True)
            # Handles and session refer to each other, so the session itself waits for the
            # cyclic collector (app/trimmer.py); its run need not wait with it.
            self.current = None

    @property
    def threads_alive(self) -> bool:
        return self.worker.alive or self._playback_thread.is_alive()

    def node_count(self) -> int:
        return len(self.scene.nodes) + len(self.scene.waypoint_handles)
