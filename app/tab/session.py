"""One browser tab: a slim coordinator of its form, worker, view, panels, scene and player.

Data flows one way: a control changes -> the session's latest-wins worker takes the form's
:class:`~wmr_core.Scenario` (a newer request replaces a pending one, which is dropped as stale;
an invalid value is reported and nothing runs) and simulates it -> :func:`app.views.run.prepare_run`
turns the :class:`~wmr_core.SimulationResult` into a :class:`~app.views.run.RunView` and its report,
off the GUI (in the server's run worker process when it has one, app/server/run_process.py) ->
the view is queued to this client in one atomic group (scene, every panel of
:data:`app.panels.PANELS`) -> the ``Run`` marker is set last. Only the worker publishes runs, so
two runs never mix on screen; presets go through the worker like every other run. A failed run
(impossible scenario) notifies the user and leaves the last good run shown.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar, cast

import numpy as np
import viser

from wmr_core import Scenario, SimulationResult, simulate
from wmr_core import io as wio
from wmr_core.errors import describe_error
from wmr_core.presets import PRESETS, Preset

from .. import exports, panels
from ..panels import Panel, PanelContext, TrajectoryPanel
from ..panels.form import ScenarioForm, set_value
from ..panels.numbers import NumbersPanel
from ..panels.playback import PlaybackPanel
from ..panels.plots import PlotsPanel
from ..panels.share import SharePanel
from ..panels.view_controls import ViewPanel
from ..scene.camera import PHONE_VISIBLE_TOP, Box, CameraDirector
from ..scene.legend import Legend, run_marks
from ..scene.overlay import PinnedRun, Pins
from ..scene.view import SceneView
from ..server.worker import LatestWinsWorker, SessionSlot, SimPool
from ..views import charts
from ..views.charts import PlotData
from ..views.run import PathData, RunView, prepare_run
from ..views.simplify import simplified_plot_data
from ..views.status import RunReport
from . import share
from .layout import ScreenLayout
from .notices import Notices
from .player import PLAYBACK_FPS, Player
from .run_marker import marker_lam, run_marker
from .store import MemoryStorage, ScenarioStore, Storage

if TYPE_CHECKING:
    from ..server.run_process import RunProcess
    from ..views.compare import CompareView
    from ..views.sweep import SweepView
    from .presenter import PresenterHub

__all__ = ["Session", "PublishedRun", "Job", "run_marker", "marker_lam"]

log = logging.getLogger(__name__)

P = TypeVar("P", bound=Panel)
F = TypeVar("F", bound=Callable[..., Any])
Simulate = Callable[[Scenario], SimulationResult]
Color = Literal["red", "yellow", "green"]  # error, warning, done


#: Appended to the notification of a refused value (the controls snap back: :meth:`Session._snap_back`).
SNAPPED_BACK = " (the last good run stays on screen, and the controls are back at its values)"


@dataclass
class Job:
    """One request to the worker. ``scenario`` None: the form's scenario when the job starts, so
    the values a drag passes over while the job waits are never validated (a run's worth of
    work saved per superseded change)."""

    scenario: Scenario | None
    submitted: float = field(default_factory=time.perf_counter)
    precomputed: SimulationResult | None = None  # a run of exactly this scenario (server warm start)
    preset: Preset | None = None  # the preset this scenario was loaded from


@dataclass(frozen=True)
class PublishedRun:
    """The run on screen: its number, scenario and view (``result`` is the lean run, for exports)."""

    n: int
    scenario: Scenario
    view: RunView
    report: RunReport | None = None  # the status line and numbers (app/views/status.py)

    @property
    def result(self) -> SimulationResult:
        return self.view.result

    @property
    def paths(self) -> PathData:
        return self.view.paths

    @property
    def plots(self) -> PlotData:
        return self.view.plots


class Session:
    """Everything one client sees and does. Built inside ``on_client_connect``."""

    def __init__(
        self,
        client: viser.ClientHandle,
        scenario: Scenario,
        *,
        simulate_fn: Simulate | None = None,
        precomputed: tuple[Scenario, SimulationResult] | None = None,
        playback_fps: float = PLAYBACK_FPS,
        pool: SimPool | None = None,
        sweep_executor: Executor | None = None,
        presenter: PresenterHub | None = None,
        lecture: bool = False,
        run_process: RunProcess | None = None,
    ) -> None:
        self.client = client
        self.id = client.client_id
        # A tab can change a control before its session is built (the controls appear one by one):
        # that change is run once the session is, not lost (_request_run).
        self._built = False
        self._changed_while_building = False
        self._simulate: Simulate = simulate_fn if simulate_fn is not None else simulate
        # The server's run worker (app/server/run_process.py): only for the library's own simulate.
        self._run_process = run_process if simulate_fn in (None, simulate) else None
        self._lock = threading.RLock()  # guards publishing and playback frames
        self.closed = False
        self.run_count = 0  # runs computed by the worker
        self.failed_runs = 0
        self.invalid_inputs = 0
        self.notifications: list[tuple[str, str]] = []
        self._notices = Notices(client)  # one toast per title, updated (app/tab/notices.py)
        self.current: PublishedRun | None = None
        self.last_latency_s: float | None = None
        self._camera_kind: str | None = None
        # Sweeps run here, never on the interactive pool (app/panels/sweep.py): None gives each
        # sweep one low-priority thread of its own.
        self.sweep_executor = sweep_executor
        # The scenario survives a reload and a reconnect (app/tab/store.py): saved in the browser after
        # each good run, read back once below; "Reset all" returns to the start scenario.
        self.start_scenario = scenario
        storage: Storage = getattr(client, "local_storage", None) or MemoryStorage()
        self.store = ScenarioStore(storage, name=f"wmr-store-{self.id}")
        # Presenter mode (app/tab/presenter.py): the server's hub, and the panels that show the
        # presenter's run instead of this tab's own while it follows (publishing skips them).
        self.hub = presenter
        self.mirrored: set[type[Panel]] = set()

        gui = client.gui
        self.form = ScenarioForm(scenario, self._request_run)
        self.run_text = gui.add_text(
            "Run", initial_value="(computing)", disabled=True, hint="the run on screen: #<n> λ=<value>"
        )
        self.scene = SceneView(client.scene)
        # This tab's camera (app/scene/camera.py), legend (app/scene/legend.py) and pinned runs (app/scene/overlay.py).
        self.camera = CameraDirector(client.camera)
        self.legend = Legend(gui)
        self.pins = Pins()
        on_camera = getattr(client.camera, "on_update", None)
        if on_camera is not None:  # the canvas changed size: frame again unless the user moved the view
            on_camera(self.guard(self._camera_moved))
        ctx = PanelContext(gui=gui, form=self.form, guard=self.guard, actions=self)
        self.panels: dict[type[Panel], Panel] = {cls: cls(ctx) for cls in panels.PANELS}
        self.trajectory = self.panel(TrajectoryPanel)
        self.playback = self.panel(PlaybackPanel)
        # The screen (app/tab/layout.py): plots column left, controls right, the "Lecture layout" switch.
        self.layout = ScreenLayout.for_session(self, lecture=lecture)
        # On a phone the controls' bottom sheet covers the canvas's lower part: frame above it.
        self.camera.visible_top = lambda: PHONE_VISIBLE_TOP if self.layout.geometry.phone else 1.0
        self.player = Player(
            self._draw_frame,
            self._lock,
            speed=lambda: self.playback.speed,
            looping=lambda: self.playback.looping,
            on_playing=self.playback.set_playing,
            fps=playback_fps,
            name=f"wmr-play-{self.id}",
        )
        self._pool = pool  # also serves the tab's other one-job tasks (job_slot)
        self._refit: SessionSlot | None = None  # charts_resized's, made at its first use
        self.worker: SessionSlot
        if pool is not None:  # the server's shared pool
            self.worker = pool.slot(self._run_job, self._job_crashed, name=f"wmr-sim-{self.id}")
        else:  # a dedicated thread
            self.worker = LatestWinsWorker(self._run_job, self._job_crashed, name=f"wmr-sim-{self.id}")
        self.sync_waypoints()
        if self.hub is not None:
            self.hub.join(self)
        with self._lock:
            self._built = True
            changed = self._changed_while_building
        if precomputed is not None and precomputed[0] == scenario and not changed:
            self.worker.submit(Job(scenario, precomputed=precomputed[1]))
        else:
            self._request_run()
        # on a thread of its own: never blocks the connect callback; a share link first (app/tab/share.py)
        self.store.restore(self._restore, on_link=self._open_link)

    def _restore(self, scenario: Scenario) -> None:
        """Load the scenario this browser saved last (app/tab/store.py), unless this tab was edited
        since it connected or shows it already; the load runs it like any other change."""
        if self.closed or scenario == self.start_scenario or self.form.scenario_or_none() != self.start_scenario:
            return
        self.form.load(scenario)

    def _open_link(self, page: str | None, link: str | None) -> bool:
        """The page's address and a share link's ``lab=`` value (app/tab/store.py reads both when the
        tab connects): open the link's run, preset and pins; a bad link opens the start scenario
        with one line and leaves the browser's saved scenario as it was. True when a link was there."""
        if self.closed:  # the tab left while its browser answered
            return link is not None
        panel = self.panels.get(SharePanel)
        if isinstance(panel, SharePanel):
            panel.set_page(page)
        if link is None:
            return False
        try:
            shared = share.decode(link)
        except share.ShareLinkError as exc:
            self.store.hold(self.start_scenario)
            self.notify("Share link not opened", f"{exc}; the lab opened its default scenario.", color="yellow")
            return True
        if isinstance(panel, SharePanel):
            panel.expect(shared)
        preset = next((p for p in PRESETS if p.name == shared.preset), None)  # another lab's: none
        if self.form.scenario_or_none() == self.start_scenario:  # not edited since it connected
            if preset is not None and preset.scenario == shared.scenario:
                self.form.load(preset.scenario, rerun=False)
                # the preset's view, as choosing it gives; its comparison is among the link's pins
                self._apply_preset_view(preset, comparison=False)
                self._request_run(preset)
            elif shared.scenario != self.start_scenario:
                self.form.load(shared.scenario)
        self._pin_shared(shared.pins)
        return True

    def _pin_shared(self, scenarios: tuple[Scenario, ...]) -> None:
        """Run and pin a link's pinned scenarios (oldest first), here on the restoring thread."""
        for scenario in scenarios:
            try:
                _report, view = self._prepare(scenario, Job(scenario))
            except ValueError as exc:
                log.info("session %s: a linked pin was not run: %s", self.id, exc)
                continue
            with self._lock:
                if self.closed:
                    return
                self.run_count += 1
                self.pins.pin(self.run_count, scenario, view)
        if scenarios:
            with self._lock, self.client.atomic():
                if not self.closed:
                    self._show_pins(self.current.scenario if self.current is not None else None)

    def reset_all(self) -> None:
        """Back to the server's start scenario ("Reset all"); the browser forgets the saved one."""
        self.store.clear()
        self.form.load(self.start_scenario)

    def panel(self, cls: type[P]) -> P:
        """This session's panel of class ``cls`` (one of :data:`app.panels.PANELS`)."""
        found = self.panels[cls]
        assert isinstance(found, cls)
        return found

    # -- error handling -------------------------------------------------------------------
    def notify(self, title: str, body: str, color: Color = "red", *, mirror: bool = True) -> None:
        """Show a toast (one per title, app/tab/notices.py); a presenter's are mirrored to its
        followers unless ``mirror`` is False (a toast about presenting itself)."""
        self.notifications.append((title, body))
        del self.notifications[:-50]
        if self.closed:
            return
        if mirror and self.hub is not None:
            self.hub.notice(self, title, body, color)
        try:
            self._notices.show(title, body, color=color)
        except Exception:
            log.debug("notification to client %s failed", self.id, exc_info=True)

    def guard(self, fn: F) -> F:
        """Wrap a GUI callback: a bad value is reported to this client (the callback returns None); nothing is lost."""

        @functools.wraps(fn)
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            try:
                return fn(*args, **kwargs)
            except ValueError as exc:  # includes pydantic.ValidationError and ScenarioError
                self.invalid_inputs += 1
                log.info("session %s: invalid input: %s", self.id, exc)
                self.notify("Invalid input", describe_error(exc))
            except Exception as exc:
                log.exception("session %s: callback %s failed", self.id, getattr(fn, "__name__", fn))
                self.notify("Internal error", f"{type(exc).__name__}: {describe_error(exc)}")
            return None

        return cast(F, wrapped)

    # -- runs -----------------------------------------------------------------------------
    def _request_run(self, preset: Preset | None = None) -> None:
        if self.closed:
            return
        if not self._built:
            with self._lock:  # a change while the session is being built: run at its end
                if not self._built:
                    self._changed_while_building = True
                    return
        self.worker.submit(Job(None, preset=preset))

    def _form_scenario(self) -> Scenario | None:
        """The form's scenario, or None after telling the user why the form's values are refused
        (the controls snap back to the run on screen)."""
        try:
            return self.form.scenario()
        except ValueError as exc:
            self.invalid_inputs += 1
            self.notify("Invalid scenario", describe_error(exc) + SNAPPED_BACK)
            self._snap_back(None)
            return None

    def _run_job(self, job: Job) -> None:
        """The worker's step: simulate, prepare the view, publish."""
        if self.closed:
            return
        scenario = job.scenario if job.scenario is not None else self._form_scenario()
        if scenario is None:
            return
        with self._lock:  # a share link's pins take numbers too, on the restoring thread
            self.run_count += 1
            n = self.run_count
        try:
            report, view = self._prepare(scenario, job)
        except ValueError as exc:
            self.failed_runs += 1
            log.info("session %s: run %d rejected: %s", self.id, n, exc)
            self.notify("Scenario not possible", describe_error(exc) + SNAPPED_BACK)
            self._snap_back(scenario)
            return
        self._publish(PublishedRun(n, scenario, view, report), job.submitted)

    def _prepare(self, scenario: Scenario, job: Job) -> tuple[RunReport, RunView]:
        """Simulate ``scenario`` and prepare its report and view: in the run worker when the
        server has one that can take it (app/server/run_process.py), else here. Raises ``ValueError``
        for a scenario the simulation refuses."""
        layout = getattr(self, "layout", None)  # the tab's screen: each chart is simplified to its pixels
        pixels = None if layout is None else layout.chart_pixels
        if job.precomputed is None and self._run_process is not None:
            sizes = None if pixels is None else {spec.key: pixels(spec.key) for spec in charts.PLOTS}
            done = self._run_process.prepare(scenario, job.preset, sizes)
            if done is not None:
                return done
        result = job.precomputed if job.precomputed is not None else self._simulate(scenario)
        shown = self.current
        return prepare_run(result, job.preset, pixels, None if shown is None else shown.view)

    def _publish(self, run: PublishedRun, submitted: float) -> None:
        """Queue everything of ``run`` to the client in one group; the Run marker goes last."""
        view = run.view
        with self._lock:
            if self.closed:
                return
            with self.client.atomic():
                self.scene.ensure_vehicle(run.scenario.vehicle, run.scenario.payload)
                self.scene.show_paths(view.paths)
                self.scene.show_track(view.track)
                arrows = view.arrows  # never view.result here: a worker's view would simulate it again
                self.scene.show_torques(arrows.t, arrows.tau, view.kept, idx=arrows.idx, forces=arrows.forces)
                self.legend.set_marks(run_marks(view))
                self._show_pins(run.scenario)
                if run.report is not None and NumbersPanel not in self.mirrored:  # first: its show() then skips
                    self.panel(NumbersPanel).show_report(run.report)
                for panel in self.panels.values():
                    if type(panel) not in self.mirrored:
                        panel.show(view)
                if self.hub is not None and self.mirrored:
                    self.hub.hide_own(self)  # a follower's own scene stays hidden
                self.current = run
                self.player.set_duration(view.track.duration)
                self._show_frame(self.player.time, slow_ui=True)
                if not self.mirrored:  # a follower's camera shows the presenter's run
                    self._frame_camera(run.scenario.trajectory.kind, view.paths)
            set_value(self.run_text, run_marker(run.n, marker_lam(run.scenario)))
            self.client.flush()
            if PlotsPanel not in self.mirrored and self._stale(run.view):  # made before a resize
                self.charts_resized()
            self.last_latency_s = time.perf_counter() - submitted  # request -> marker queued
            self.store.save_later(run.scenario)  # debounced; nothing before this tab's restore finished
            if self.hub is not None:  # the presenter's run, drawn once into the broadcast scene
                self.hub.published(self, run, self.player.time)
        if view.notice is not None:
            self.notify(view.notice.title, view.notice.body, color=view.notice.color)

    def _snap_back(self, rejected: Scenario | None) -> None:
        """An invalid or impossible value: the controls go back to the run on screen, unless the form
        has moved on since ``rejected`` was submitted (a newer request then decides)."""
        run = self.current
        if run is None or self.closed:
            return
        if rejected is not None and self.form.scenario_or_none() != rejected:
            return
        self.form.revert(run.scenario)

    def _job_crashed(self, job: Job, exc: BaseException) -> None:
        self.failed_runs += 1
        self.notify(
            "Simulation failed", f"{type(exc).__name__}: {describe_error(exc)} (the last good run stays on screen)"
        )

    def _frame_camera(self, kind: str, paths: PathData) -> None:
        """Frame the run when its extent changes markedly or the trajectory kind changes
        (app/scene/camera.py; a small change keeps the view the user may have moved)."""
        box = Box.around(np.concatenate([paths.desired.reshape(-1, 3), paths.actual.reshape(-1, 3)]))
        if kind != self._camera_kind:
            self._camera_kind = kind
            if not self.camera.follow:
                self.camera.frame(box)
                return
        self.camera.show_run(box)

    def reframe_next_run(self) -> None:
        """Frame the camera on the next run, as for a new trajectory kind (scripts/screenshot.py)."""
        self._camera_kind = None

    def _camera_moved(self, _camera: object) -> None:
        # The layout first (it has no camera handler of its own): the camera frames above a phone's
        # bottom sheet only once the layout knows the canvas is a phone's again.
        layout = getattr(self, "layout", None)
        if layout is not None:
            layout.follow_canvas()
        if self.hub is not None and self.hub.is_following(self):  # the presenter's view, for the new canvas
            self.hub.viewport_changed(self)
            return
        self.camera.viewport_changed()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        return self.worker.wait_idle(timeout)

    def job_slot(
        self, handler: Callable[[Any], None], on_error: Callable[[Any, BaseException], None], name: str
    ) -> SessionSlot:
        """A latest-wins slot for another kind of one-job task of this tab (a controller comparison):
        on the server's pool when there is one (so it waits its turn like every run), else on a thread
        of its own. Its owner stops it (``slot.stop()``) when the tab closes."""
        if self._pool is not None:
            return self._pool.slot(handler, on_error, name=f"{name}-{self.id}")
        return LatestWinsWorker(handler, on_error, name=f"{name}-{self.id}")

    @property
    def stale_dropped(self) -> int:
        return self.worker.stats.dropped

    # -- actions the panels ask for (app.panels.base.Actions) ----------------------------
    def frame_path(self) -> None:
        """Frame path: frame the run on screen in this tab (Follow robot is switched off)."""
        if self.camera.follow:
            set_value(self.panel(ViewPanel).follow, False)
            self.camera.follow = False
        self.camera.frame()

    def set_plan_view(self, on: bool) -> None:
        """Plan view: look straight down (or back to the oblique view), framed again."""
        with self._lock:
            self.camera.plan = bool(on)
            if self.camera.follow:
                self._follow_now()
            else:
                self.camera.frame()

    def set_follow_robot(self, on: bool) -> None:
        """Follow robot: keep the tricycle in the middle of the view during playback."""
        with self._lock:
            self.camera.set_follow(on)
            if on:
                self._follow_now()

    def _follow_now(self) -> None:
        run = self.current
        if run is not None:
            q = run.view.track.q[run.view.track.index(self.player.time)]
            self.camera.robot_at(float(q[0]), float(q[1]), force=True)

    def set_force_arrows(self, on: bool) -> None:
        """Force arrows: draw τ_f and τ_α at the front wheel and the ground's contact forces on the
        wheels (or stop drawing them); the legend lists them while they show."""
        with self._lock, self.client.atomic():
            self.scene.set_force_arrows(on)
            self.legend.set_forces(on)
            self._show_frame(self.player.time, slow_ui=False)

    def pin_run(self) -> None:
        """Pin run: keep the run on screen as an overlay (at most MAX_PINS; the oldest goes)."""
        with self._lock:
            run = self.current
            if run is None:
                raise ValueError("Pin run: no run on screen yet")
            if not self.pins.pin(run.n, run.scenario, run.view):
                self.notify("Pin run", f"run #{run.n} is pinned already", color="yellow")
                return
            with self.client.atomic():
                self._show_pins(run.scenario)

    def clear_pins(self) -> None:
        """Clear pins: drop every pinned run from the 3D view, the charts and the legend."""
        with self._lock:
            self.pins.clear()
            with self.client.atomic():
                self._show_pins(self.current.scenario if self.current is not None else None)

    def pinned(self) -> list[PinnedRun]:
        """The pinned runs, labelled against the run on screen."""
        return self.pins.pinned(self.current.scenario if self.current is not None else None)

    def current_name(self) -> str:
        """The run on screen's name beside the pins ("λ = 2"; "" without pins)."""
        return self.pins.current_label(self.current.scenario if self.current is not None else None)

    def _show_pins(self, scenario: Scenario | None) -> None:
        """Draw the pins (labelled against ``scenario``) in the 3D view, the legend and the charts."""
        pins = self.pins.pinned(scenario)
        current = self.pins.current_label(scenario)  # the run on screen named beside them: "λ = 2"
        self.scene.show_pins(pins)
        self.panel(ViewPanel).set_pin_count(len(pins))
        if PlotsPanel not in self.mirrored:  # a follower's charts and legend show the presenter's pins
            self.legend.show(pins, current)
            self.panel(PlotsPanel).show_pins(pins, current)
        if SharePanel in self.panels:  # the pins travel with the share link
            self.panel(SharePanel).show_pins(pins)
        if self.hub is not None:  # a presenter's pins, drawn once for its followers
            self.hub.pins(self, pins, current)

    def show_own_pins(self) -> None:
        """Draw this tab's own pins again (a follower that stops following)."""
        with self._lock:
            self._show_pins(self.current.scenario if self.current is not None else None)

    def sweep_shown(self, view: SweepView) -> None:
        """The Sweep panel drew a sweep: a presenter's followers see it too."""
        if self.hub is not None:
            self.hub.sweep(self, view)
            if self.mirrored:  # a follower's own fan stays hidden under the presenter's
                self.hub.hide_own(self)

    def compare_shown(self, view: CompareView | None, shown: dict[str, bool]) -> None:
        """The comparison on screen changed: a presenter's followers see it too."""
        if self.hub is not None:
            self.hub.compare(self, view, shown)
            if self.mirrored:  # a follower's own comparison paths stay hidden
                self.hub.hide_own(self)

    def charts_resized(self) -> None:
        """The charts' plot areas changed (a chart enlarged or brought to the top, the window, the
        lecture layout): the run on screen is simplified again for them (app/views/simplify.py), off
        the GUI thread, newest first. A follower's charts are the presenter's. A run published
        after this but made for the old sizes (it was being prepared) is refitted too (``_publish``)."""
        if self.current is None or self.closed or PlotsPanel in self.mirrored:
            return
        with self._lock:  # close() reads the slot under it, after it set closed
            if self.closed:
                return
            if self._refit is None:
                self._refit = self.job_slot(self._refit_charts, self._refit_failed, "wmr-charts")
            slot = self._refit
        slot.submit(None)  # the job refits the run on screen when it runs, whichever that is then

    def _stale(self, view: RunView) -> bool:
        """Whether ``view``'s charts were simplified for plot areas other than the layout's now."""
        layout = getattr(self, "layout", None)
        if layout is None:
            return False
        return any(layout.chart_pixels(key) != size for key, size in view.plots.sizes.items())

    def _refit_charts(self, _job: None) -> None:
        """The run on screen and the pins, simplified again for the plot areas of now where theirs
        are others (made before a resize); off the GUI thread, then shown under the lock if still
        on screen (a newer run, a pin dropped meanwhile: nothing of theirs is touched)."""
        layout = getattr(self, "layout", None)
        if layout is None or self.closed:
            return
        with self._lock:
            run, pins = self.current, self.pins.views()
        stale_run = run is not None and self._stale(run.view)
        stale_pins = [(n, view) for n, view in pins if self._stale(view)]
        if run is None or not (stale_run or stale_pins):
            return  # made for the charts' sizes now (a newer run, or refitted already)
        plots = simplified_plot_data(run.view.result, layout.chart_pixels) if stale_run else None
        refits = [
            (
                n,
                view,
                plots
                if view is run.view and plots is not None
                else simplified_plot_data(view.result, layout.chart_pixels),
            )
            for n, view in stale_pins  # the run on screen pinned: its charts once
        ]
        with self._lock:
            if self.closed or PlotsPanel in self.mirrored:
                return
            with self.client.atomic():
                if plots is not None and self.current is run:  # else a newer run is on screen
                    view = dataclasses.replace(run.view, plots=plots)
                    self.current = dataclasses.replace(run, view=view)
                    self.panel(PlotsPanel).show(view)
                replaced = [self.pins.replace(n, old, dataclasses.replace(old, plots=new)) for n, old, new in refits]
                if any(replaced) and self.current is not None:
                    self._show_pins(self.current.scenario)
            self.client.flush()

    def _refit_failed(self, _job: None, exc: BaseException) -> None:
        # the charts keep the samples they had: drawn a little coarser, never wrong in kind
        log.warning("session %s: the charts could not be simplified again: %s", self.id, exc)

    def sync_waypoints(self) -> None:
        """Show the spline's waypoints as gizmos (none for another kind).

        Under the session's lock: viser runs GUI callbacks on a thread pool, so two quick clicks
        (Add and Remove waypoint) would otherwise rebuild the gizmos at once, one removing the
        handles the other is still making."""
        with self._lock:
            if self.closed:
                return
            if self.form.kind == "spline":
                self.scene.set_waypoints(self.trajectory.waypoints, self._waypoint_moved)
            else:
                self.scene.clear_waypoints()

    def _waypoint_moved(self, index: int, x: float, y: float) -> None:
        """A waypoint gizmo was dragged to ``(x, y)``."""
        self.guard(self.trajectory.move_waypoint)(index, x, y)

    def toggle_play(self) -> None:
        self.player.toggle()

    def scrub(self, t: float) -> None:
        with self._lock:
            t = self.player.scrub(t)
            with self.client.atomic():
                self._show_frame(t, slow_ui=False)
                for panel in self.panels.values():
                    if type(panel) not in self.mirrored:
                        panel.set_time(t, scrubbed=True)

    def download(self, what: str) -> None:
        """Send export ``what`` of the run on screen, with its pinned runs (app.exports; the heavy
        ones on the export queue).

        The file's name carries this tab's id and the run's number (``circle-R2-lam2-tab3-run1.csv``),
        so two tabs running the same scenario never hand out the same name."""
        run = self.current
        if run is None:
            raise ValueError("no run to export yet")
        scenario = self.form.scenario() if what == "scenario" else None
        pins = exports.export_pins(self.pinned())  # the replay, the videos and the charts draw them too
        exports.deliver(
            what, run.result, run.n, scenario, self._send_export, self._export_failed, tab=self.id, pins=pins
        )

    def _send_export(self, file: exports.ExportFile) -> None:
        if self.closed:  # the client left while the file was being prepared
            return
        self.client.send_file_download(file.name, file.data, save_immediately=True)

    def _export_failed(self, exc: BaseException) -> None:
        log.warning("export failed", exc_info=exc)
        if not self.closed:
            self.notify("Export failed", describe_error(exc))

    def upload(self, name: str, content: bytes) -> None:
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

    def load_preset(self, name: str) -> None:
        """Load the preset ``name`` into the form; its run goes through the worker like any other."""
        preset = PRESETS.get(name, field="preset")
        self.form.load(preset.scenario, rerun=False)
        self._apply_preset_view(preset)
        self._request_run(preset)

    def _apply_preset_view(self, preset: Preset, *, comparison: bool = True) -> None:
        """A preset's own view and comparison (data on :class:`~wmr_core.presets.Preset`), all in this
        one place: the charts' time window, error axis and the charts on top, Plan view, and the runs it pins beside
        its own (a preset that brings a comparison replaces the pins; one that does not keeps them,
        so λ runs pinned from other presets stay). ``comparison`` False: the view only (a share
        link brings the pins the student had)."""
        self.panel(PlotsPanel).set_view(
            charts.PRESET_WINDOWS[preset.time_window], preset.log_error, top=preset.top_charts
        )
        set_value(self.panel(ViewPanel).plan, preset.plan_view)  # its callback turns the camera
        pinned = preset.comparison() if comparison else ()
        if pinned:
            with self._lock:
                self.pins.clear()
            self._pin_shared(pinned)

    # -- presenter mode (app/tab/presenter.py) ----------------------------------------------
    def exclusive(self) -> threading.RLock:
        """The session's lock, as a context manager: hold it while changing what the tab shows
        from another thread (publishing and playback frames hold it too; re-entrant)."""
        return self._lock

    def set_mirrored(self, panels: tuple[type[Panel], ...], on: bool) -> None:
        """Start (``on``) or stop showing another run in ``panels``: the tab's own runs skip
        mirrored panels meanwhile (a follower shows the presenter's charts there)."""
        with self._lock:
            if on:
                self.mirrored.update(panels)
            else:
                self.mirrored.difference_update(panels)

    def presenter_enabled(self) -> bool:
        return self.hub is not None and self.hub.enabled

    def _presenter_hub(self, what: str) -> PresenterHub:
        if self.hub is None or not self.hub.enabled:
            raise ValueError(f"{what}: presenter mode is off (start the lab with --presenter-code)")
        return self.hub

    def present(self, code: str) -> None:
        """Become the presenter with the passcode ``code`` (wrong code: one line, nothing changes)."""
        self._presenter_hub("Passcode").claim(self, code)

    def stop_presenting(self) -> None:
        self._presenter_hub("Stop presenting").release(self)

    def follow_presenter(self, on: bool) -> None:
        """Mirror the presenter's scene and charts (read-only), or return to this tab's own run."""
        if self.hub is None:
            if on:
                raise ValueError("Follow presenter: presenter mode is off (start the lab with --presenter-code)")
            return
        self.hub.follow(self, on)

    def copy_presenter_scenario(self) -> None:
        """Fork the presenter's scenario into this tab: the form loads it and runs it. A follower
        stops following, so that it sees its own copy."""
        hub = self._presenter_hub("Copy presenter's scenario")
        scenario = hub.scenario()
        marker = hub.shown_marker
        if hub.is_following(self):
            hub.follow(self, False)
        self.form.load(scenario)
        self.notify("Scenario copied", f"The presenter's run {marker} is now this tab's own scenario.", color="green")

    # -- playback -------------------------------------------------------------------------
    def _show_frame(self, t: float, slow_ui: bool) -> None:
        run = self.current
        if run is None:
            return
        tr = run.view.track
        i = tr.index(t)
        self.scene.show_pose(tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]), t, slow=slow_ui)
        self.scene.show_lift(tr.lifted_at(i))
        self.camera.robot_at(float(tr.q[i, 0]), float(tr.q[i, 1]), force=slow_ui or not self.player.playing)
        if slow_ui:
            for panel in self.panels.values():
                if type(panel) not in self.mirrored:
                    panel.set_time(t)
        if self.hub is not None:
            self.hub.frame(self, t, slow_ui)  # the presenter's frame, once for every follower

    def _draw_frame(self, t: float, slow_ui: bool) -> None:
        """One playback frame, sent now: viser otherwise batches every 1/60 s, which beats against
        the player's clock and drops frames."""
        with self.client.atomic():
            self._show_frame(t, slow_ui)
        self.client.flush()

    @property
    def playing(self) -> bool:
        return self.player.playing

    @property
    def play_time(self) -> float:
        return self.player.time

    @property
    def frames_sent(self) -> int:
        return self.player.frames_sent

    # -- lifecycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the worker and playback threads, remove this client's scene nodes, drop the run."""
        if self.closed:
            return
        self.closed = True
        self.store.close()
        if self.hub is not None:
            self.hub.leave(self)
        self.worker.stop()
        with self._lock:
            refit = self._refit
        if refit is not None:
            refit.stop()
        self.player.close()
        for panel in self.panels.values():  # panels with threads of their own (a sweep) stop them
            close = getattr(panel, "close", None)
            if close is not None:
                close()
        with self._lock:
            try:
                self.scene.remove_all()
            except Exception:
                log.debug("scene cleanup for %s failed", self.id, exc_info=True)
            # Handles and session refer to each other, so the session itself waits for the
            # cyclic collector (app/server/trimmer.py); its run need not wait with it.
            self.current = None
            self.pins.clear()

    @property
    def threads_alive(self) -> bool:
        return self.worker.alive or self.player.alive

    def node_count(self) -> int:
        return len(self.scene.nodes) + len(self.scene.waypoint_handles)
