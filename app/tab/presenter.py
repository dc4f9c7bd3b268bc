"""Presenter mode: one lecturer's tab drawn once into the broadcast scene, mirrored by followers.

A tab that gives the passcode (``--presenter-code`` or ``WMR_PRESENTER_CODE``) becomes the
presenter. Its runs and playback frames are drawn a second time, once, into ``server.scene``
under :data:`ROOT` by one :class:`~app.scene.view.SceneView`; the root frame is created with
``visible=False``, so nobody sees it. A follower adds its own visible ``client.scene`` frame of
that name: viser's browser shows a client's own node over a broadcast node of the same name,
with the whole broadcast subtree under it (``client/src/SceneTreeState.ts``), so the presenter's
60 fps playback costs one encode for the whole class instead of one per follower. The follower
hides its own nodes meanwhile and shows them again when it stops following.

The broadcast buffer is persistent: a tab that connects later gets the presenter's current scene
replayed. What cannot be broadcast (the charts, the ``Presenter run`` field: ``server.gui`` is
shared and writable by every client, so it is no read-only mirror) is sent to each follower's own
GUI by one pump thread, at most :data:`PLOTS_HZ` times a second.

Beyond its run, status and playback a follower mirrors (:data:`ITEMS`): the pinned runs (their
paths drawn once into the broadcast scene, the follower's charts and legend by the pump), the
sweep (its fan broadcast, its charts by the pump), the controller comparison (its paths broadcast,
its legend, and its charts and table while the presenter has them in the charts column, by the pump), the camera (Plan view, Follow robot and each framing, Frame path
included, aimed by a :class:`~app.scene.camera.CameraDirector` of the follower's own for its
canvas), the charts' view (``Time window``, the log error axis, the charts a preset brings to the top), the teaching text and the presenter's toasts (titled
"Presenter: ..."). The pins, sweep and comparison are reported by the presenter's session; the
camera, window and teaching text are read from the presenter's GUI by the pump. Each item has a
version, and a follower is sent an item again only when its version moved. A line under
``Presenter run`` says whose run is on screen; ``Run`` stays the tab's own run (tools read it).

One presenter at a time: a tab that gives the right code takes over from the previous presenter
(the lecturer reloaded, or moved to another laptop; the old tab is told). Locks: the hub's own
lock only guards its fields and is never held while a session's lock is taken; a session calls
into the hub while holding its own lock (publishing, frames), the pump takes one follower's lock
at a time with the hub's lock released.
"""

from __future__ import annotations

import hmac
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from ..panels.base import Panel
from ..panels.compare import CompareControllersPanel
from ..panels.numbers import NumbersPanel
from ..panels.plots import ChartView, PlotsPanel
from ..panels.presenter import PresenterPanel, whose_run_text
from ..panels.sweep import SweepPanel, fan_paths
from ..panels.teaching import TeachingPanel
from ..scene.camera import Box, CameraDirector
from ..scene.overlay import OverlayPath, PathLayer, PinnedRun
from ..scene.view import SceneView
from .run_marker import marker_lam, run_marker

if TYPE_CHECKING:
    from wmr_core import Scenario

    from ..views.compare import CompareView
    from ..views.sweep import SweepView
    from .session import Color, PublishedRun, Session

__all__ = ["ROOT", "PLOTS_HZ", "ENV_CODE", "PresenterHub", "presenter_code_from", "wrong_code_delay"]

log = logging.getLogger(__name__)

ROOT = "/presenter"  # the broadcast subtree the presenter draws into
PLOTS_HZ = 2.0  # the followers' charts and Presenter run field: at most this often
ENV_CODE = "WMR_PRESENTER_CODE"
#: The panels a follower shows the presenter's run in (its charts, its status line and numbers);
#: the tab's own runs skip them meanwhile and are shown again when it stops following.
MIRRORED: tuple[type[Panel], ...] = (PlotsPanel, NumbersPanel, TeachingPanel)
#: What else a follower mirrors, each with a version the pump compares with what it sent.
ITEMS = ("pins", "sweep", "compare", "camera", "window", "teaching")
#: The presenter's newest toasts kept for the pump (older ones a follower missed are dropped).
MAX_TOASTS = 8
TOAST_PREFIX = "Presenter: "

#: Wrong passcodes slow a tab down: after its n-th wrong code in a row it waits
#: ``wrong_code_delay(n)`` seconds before a code counts again (a class cannot guess it in a minute).
WRONG_CODE_DELAY_S = 1.0
WRONG_CODE_MAX_DELAY_S = 30.0


def wrong_code_delay(wrong: int) -> float:
    """Seconds a tab waits after its ``wrong``-th wrong passcode in a row: nothing after the first
    (a lecturer's typo), then 1, 2, 4, ... s, at most :data:`WRONG_CODE_MAX_DELAY_S`."""
    if wrong <= 1:
        return 0.0
    return min(WRONG_CODE_MAX_DELAY_S, WRONG_CODE_DELAY_S * 2.0 ** (wrong - 2))


def presenter_code_from(option: str | None, environ: dict[str, str] | Any) -> str | None:
    """The passcode: the command-line option if given, else the environment; None (feature off)
    for neither or an empty one."""
    code = option if option is not None else environ.get(ENV_CODE)
    code = (code or "").strip()
    return code or None


@dataclass(frozen=True)
class _Shown:
    """What the presenter has on screen: its run and its playback time."""

    n: int
    lam: float
    run: PublishedRun
    t: float
    tab: int | None = None  # the presenting tab

    @property
    def marker(self) -> str:
        return run_marker(self.n, self.lam)


class _Follower:
    """One following tab: what it was last sent, and what to give back when it stops."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.frame: viser.FrameHandle | None = None
        self.sent_n: int | None = None
        self.sent_t: float | None = None
        self.hidden: list[Any] = []  # own nodes this follower hid
        self.camera: tuple[tuple[float, float, float], ...] | None = None
        # The presenter's camera on this tab's canvas (its aspect): the tab's own director keeps its own run.
        self.director = CameraDirector(session.client.camera, visible_top=session.camera.visible_top)
        self.sent: dict[str, int] = {}  # item -> the version last sent
        self.toast_seq = 0  # the presenter's toasts up to this one were shown (or predate following)
        self.own_window: ChartView | None = None  # the tab's own chart view (window, log axis, top), given back
        self.own_teaching: str | None = None
        self.whose = ""


def _show_run(s: Session, run: PublishedRun) -> None:
    """Show ``run`` in ``s``'s mirrored panels (inside its atomic group, under its lock)."""
    numbers = s.panel(NumbersPanel)
    if run.report is not None:
        numbers.show_report(run.report)
    numbers.show(run.view)
    s.panel(PlotsPanel).show(run.view)


def _camera_words(camera: tuple[bool, bool, int, Box | None] | None) -> str:
    """The presenter's camera mode in words, for the follower's line."""
    plan, follow = (camera[0], camera[1]) if camera is not None else (False, False)
    view = "Plan view" if plan else "oblique view"
    return f"{view}, Follow robot" if follow else view


def _newest_per_title(toasts: list[tuple[int, str, str, Color]]) -> list[tuple[int, str, str, Color]]:
    """One toast per title, its newest text (a follower that missed a few sees where they ended)."""
    newest: dict[str, tuple[int, str, str, Color]] = {}
    for toast in toasts:
        newest[toast[1]] = toast
    return sorted(newest.values())


def _own_top_level(s: Session) -> list[Any]:
    """Every top-level node of ``s``'s own scene (hiding these hides all it draws).

    viser keeps each scope's nodes by name, the implicit parents it creates ("/aids", "/pins",
    "/waypoints") included; without that registry: the SceneView's nodes whose parent it lacks."""
    registry = getattr(s.client.scene, "_handle_from_node_name", None)
    if isinstance(registry, dict):
        return [h for name, h in list(registry.items()) if name.count("/") == 1 and name != ROOT]
    nodes = s.scene.nodes
    return [h for name, h in nodes.items() if name.rsplit("/", 1)[0] not in nodes] + list(s.scene.waypoint_handles)


class PresenterHub:
    """The server-wide presenter state (one per :class:`~app.server.lab.LabServer`).

    Parameters
    ----------
    server : viser.ViserServer
        Its ``scene`` receives the broadcast drawing.
    code : str or None
        The passcode; None switches presenter mode off (the panel says so).
    plots_hz : float
        How often at most a follower's charts and ``Presenter run`` field are updated.
    """

    def __init__(self, server: viser.ViserServer, code: str | None, *, plots_hz: float = PLOTS_HZ) -> None:
        self.server = server
        self._code = code
        self._period = 1.0 / plots_hz
        self._lock = threading.Lock()
        self._claim_lock = threading.Lock()
        self._draw_lock = threading.Lock()  # the broadcast SceneView is drawn by one thread at a time
        self._sessions: dict[int, Session] = {}
        self._wrong: dict[int, tuple[int, float]] = {}  # tab -> (wrong codes in a row, next try at)
        self.clock = time.monotonic
        self._followers: dict[int, _Follower] = {}
        self.presenter: Session | None = None
        self._shown: _Shown | None = None
        self._stop = threading.Event()
        self._pump: threading.Thread | None = None
        self.frames_broadcast = 0
        self.broadcast: SceneView | None = None
        # What the presenter shows besides its run, each with a version (ITEMS): the pump sends a
        # follower an item again only when its version moved.
        self._version: dict[str, int] = dict.fromkeys(ITEMS, 0)
        self._pins: tuple[PinnedRun, ...] = ()
        self._current = ""  # the presenter's run named beside its pins (app/views/run_names.py)
        self._sweep: SweepView | None = None
        self._compare: CompareView | None = None
        self._compare_shown: tuple[dict[str, bool], bool] = ({}, True)  # ticked, and in the charts column
        self._camera: tuple[bool, bool, int, Box | None] | None = None  # plan, follow, framings, box
        self._window: ChartView | None = None  # its Time window, log error axis, charts on top
        self._teaching: str | None = None
        self._toasts: list[tuple[int, str, str, Color]] = []
        self._toast_seq = 0
        self._fan: PathLayer | None = None
        self._compared: PathLayer | None = None
        if code is not None:  # the root and its hiding leave in one group: nobody ever sees it
            with server.atomic():
                self.broadcast = SceneView(server.scene, root=ROOT)
                self.broadcast.root_visible = False
                self._fan = PathLayer(server.scene, f"{ROOT}/sweep")
                self._compared = PathLayer(server.scene, f"{ROOT}/compare")

    @property
    def enabled(self) -> bool:
        return self._code is not None

    # -- tabs -----------------------------------------------------------------------------
    def join(self, session: Session) -> None:
        """A new tab: tell it who presents."""
        with self._lock:
            self._sessions[session.id] = session
        self._tell_status(session)

    def leave(self, session: Session) -> None:
        """A tab closed: stop following; a presenter that leaves leaves its last scene on show."""
        with self._lock:
            self._sessions.pop(session.id, None)
            self._followers.pop(session.id, None)
            self._wrong.pop(session.id, None)
            was_presenter = self.presenter is session
            if was_presenter:
                self.presenter = None
        if was_presenter:
            self._tell_everyone()

    def is_following(self, session: Session) -> bool:
        return session.id in self._followers

    def viewport_changed(self, session: Session) -> None:
        """A follower's canvas changed size (or its camera moved): the mirror's camera frames the
        presenter's view again for it, unless the student moved the view."""
        f = self._followers.get(session.id)
        if f is not None and self._connected(session):
            f.director.viewport_changed()

    @property
    def follower_count(self) -> int:
        return len(self._followers)

    def status(self, session: Session) -> str:
        """One line for ``session``'s Presenter folder."""
        if not self.enabled:
            return "Presenter mode is off: start the lab with --presenter-code CODE (or WMR_PRESENTER_CODE)."
        presenter = self.presenter
        if presenter is session:
            return f"You are presenting (tab {session.id}): followers see this tab's scene and charts."
        if presenter is not None:
            return f"The lecturer is presenting (tab {presenter.id}): switch on Follow presenter to watch."
        if self._shown is not None:
            return "The presenter has left; followers see the last presented run."
        return "Nobody is presenting."

    # -- presenting -----------------------------------------------------------------------
    def claim(self, session: Session, code: str) -> None:
        """Make ``session`` the presenter if ``code`` is right (a previous presenter is replaced
        and told). Raises ValueError, one line, when presenter mode is off or the code is wrong;
        then nothing changes."""
        if self._code is None:
            raise ValueError("Passcode: presenter mode is off (start the lab with --presenter-code)")
        now = self.clock()
        with self._lock:
            wrong, next_try = self._wrong.get(session.id, (0, 0.0))
        if now < next_try:  # the code is not even compared
            raise ValueError(
                f"Passcode: too many wrong codes from this tab; try again in {math.ceil(next_try - now)} s"
            )
        if not hmac.compare_digest(code.strip().encode(), self._code.encode()):
            delay = wrong_code_delay(wrong + 1)
            with self._lock:
                self._wrong[session.id] = (wrong + 1, now + delay)
            after = f"; the next try counts in {delay:g} s" if delay else ""
            raise ValueError(f"Passcode: wrong passcode; nothing changed{after}")
        with self._lock:
            self._wrong.pop(session.id, None)
        with self._claim_lock:  # two tabs claiming at once: one after the other, each told in order
            if self.is_following(session):
                self.follow(session, False)
            with self._lock:
                old = self.presenter
                self.presenter = session
            if old is session:
                return
            # One toast per title (app/tab/notices.py): each event its own title.
            session.notify(
                "You are presenting", "Followers see this tab's scene and charts.", color="green", mirror=False
            )
            if old is not None:
                old.notify("Presenter changed", f"Tab {session.id} took over as presenter.", color="yellow")
            run = session.current
            if run is not None:
                self.published(session, run, session.play_time)
            self._take_extras(session)
            self._tell_everyone()

    def _take_extras(self, session: Session) -> None:
        """A new presenter: what it shows besides its run (pins, sweep, comparison) replaces the
        previous presenter's."""
        self.pins(session, session.pinned(), session.current_name())
        sweep = session.panels.get(SweepPanel)
        self.sweep(session, sweep.view if isinstance(sweep, SweepPanel) else None)
        compare = session.panels.get(CompareControllersPanel)
        if isinstance(compare, CompareControllersPanel):
            self.compare(session, compare.view, dict(compare.shown))

    def release(self, session: Session) -> None:
        """``session`` stops presenting (followers keep its last scene)."""
        with self._lock:
            if self.presenter is not session:
                return
            self.presenter = None
        self._tell_everyone()

    def published(self, session: Session, run: PublishedRun, t: float) -> None:
        """The presenter published ``run``: draw it once into the broadcast scene."""
        if self.presenter is not session or self.broadcast is None:
            return
        with self._draw_lock:
            with self.server.atomic():
                self.broadcast.ensure_vehicle(run.scenario.vehicle, run.scenario.payload)
                self.broadcast.show_paths(run.view.paths)
                self.broadcast.show_track(run.view.track)
                self._pose(run, t, slow=True)
            self.server.flush()
        with self._lock:
            self._shown = _Shown(run.n, marker_lam(run.scenario), run, t, session.id)
        self._ensure_pump()

    # -- what the presenter shows besides its run (the sessions' hooks) ---------------------
    def _bump(self, item: str) -> None:
        self._version[item] += 1

    def pins(self, session: Session, pins: list[PinnedRun], current: str = "") -> None:
        """The presenter's pinned runs changed (or were labelled again, or its run on screen is named
        anew, ``current``): drawn once into the broadcast scene; the followers' charts and legends
        get them from the pump."""
        if self.presenter is not session or self.broadcast is None:
            return
        new = tuple(pins)
        old = self._pins
        if (
            current == self._current
            and len(new) == len(old)
            and all(
                a.view is b.view and (a.label, a.slot, a.color) == (b.label, b.slot, b.color)
                for a, b in zip(new, old, strict=True)
            )
        ):
            return
        with self._draw_lock:
            with self.server.atomic():
                self.broadcast.show_pins(new)
            self.server.flush()
        with self._lock:
            self._pins = new
            self._current = current
            self._bump("pins")
        self._ensure_pump()

    def sweep(self, session: Session, view: SweepView | None) -> None:
        """The presenter drew a sweep: its fan once into the broadcast scene, its charts by the pump."""
        if self.presenter is not session or self._fan is None:
            return
        with self._draw_lock:
            with self.server.atomic():
                self._fan.show(fan_paths(view) if view is not None else ())
            self.server.flush()
        with self._lock:
            self._sweep = view
            self._bump("sweep")
        self._ensure_pump()

    def compare(self, session: Session, view: CompareView | None, shown: dict[str, bool]) -> None:
        """The presenter's controller comparison (None: cleared; ``shown``: each controller ticked):
        its paths once into the broadcast scene, its legend by the pump."""
        if self.presenter is not session or self._compared is None:
            return
        paths = () if view is None else view.paths
        with self._draw_lock:
            with self.server.atomic():
                self._compared.show(
                    OverlayPath(p.kind, p.segments, p.color, 3.0) for p in paths if shown.get(p.kind, True)
                )
            self.server.flush()
        panel = session.panels.get(CompareControllersPanel)
        in_column = panel.in_column if isinstance(panel, CompareControllersPanel) else True
        with self._lock:
            self._compare = view
            self._compare_shown = (dict(shown), in_column)
            self._bump("compare")
        self._ensure_pump()

    def notice(self, session: Session, title: str, body: str, color: Color) -> None:
        """The presenter was shown a toast: its followers are shown it too (by the pump)."""
        if self.presenter is not session:
            return
        with self._lock:
            self._toast_seq += 1
            self._toasts.append((self._toast_seq, title, body, color))
            del self._toasts[:-MAX_TOASTS]
        self._ensure_pump()

    def _sample(self) -> None:
        """Read what the presenter's GUI shows that no hook reports (its camera mode and framings,
        the Time window, the teaching text); a change moves the item's version."""
        p = self.presenter
        if p is None or p.closed:
            return
        cam = p.camera
        camera = (bool(cam.plan), bool(cam.follow), int(cam.frames), cam.box)
        window = p.panel(PlotsPanel).chart_view()
        teaching = p.panel(TeachingPanel).text
        with self._lock:
            if camera[:3] != (self._camera or (None, None, None))[:3]:
                self._camera = camera
                self._bump("camera")
            if window != self._window:
                self._window = window
                self._bump("window")
            if teaching != self._teaching:
                self._teaching = teaching
                self._bump("teaching")

    def frame(self, session: Session, t: float, slow: bool = True) -> None:
        """The presenter's playback time moved to ``t``: one pose update for the whole class."""
        shown = self._shown
        if self.presenter is not session or shown is None or self.broadcast is None:
            return
        with self._draw_lock:
            with self.server.atomic():
                self._pose(shown.run, t, slow=slow)
            self.server.flush()
        self.frames_broadcast += 1
        with self._lock:
            if self._shown is shown:
                self._shown = _Shown(shown.n, shown.lam, shown.run, t, shown.tab)
            followers = list(self._followers.values()) if slow and session.camera.follow else []
        if followers:  # Follow robot: each follower's camera too (at the slow frames' 15 Hz at most)
            q = shown.run.view.track.q[shown.run.view.track.index(t)]
            connected = self.server.get_clients()
            for f in followers:
                if f.director.follow and f.session.id in connected and not f.session.closed:
                    f.director.robot_at(float(q[0]), float(q[1]))

    def _pose(self, run: PublishedRun, t: float, *, slow: bool) -> None:
        """The pose at ``t`` (the tricycle, the ghost, the path markers); on the presenter's slow
        frames (15 Hz) also the playback aids: the error segment, its |e| and α labels, the trail.

        Every follower's connection encodes each broadcast message itself (viser's
        ``_message_producer``), so a message less per frame is 30 encodes less for a class: the
        error segment (an array) follows at 15 Hz, a few cm behind at most."""
        assert self.broadcast is not None
        tr = run.view.track
        i = tr.index(t)
        self.broadcast.show_pose(
            tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]), t if slow else None, slow=slow
        )
        self.broadcast.show_lift(tr.lifted_at(i))  # sends only a change

    def scenario(self) -> Scenario:
        """The scenario of the presenter's run on show (ValueError when there is none)."""
        shown = self._shown
        if shown is None:
            raise ValueError("Copy presenter's scenario: nobody has presented a run yet")
        return shown.run.scenario

    @property
    def shown_marker(self) -> str | None:
        shown = self._shown
        return shown.marker if shown is not None else None

    # -- following ------------------------------------------------------------------------
    def follow(self, session: Session, on: bool) -> None:
        """Start (or stop) mirroring the presenter into ``session``'s view."""
        if on:
            if not self.enabled:
                raise ValueError("Follow presenter: presenter mode is off (start the lab with --presenter-code)")
            if self.presenter is session:
                raise ValueError("Follow presenter: this tab is the presenter")
            with self._lock:
                if session.id in self._followers:
                    return
                f = _Follower(session)
                self._followers[session.id] = f
            self._start_following(f)
            self._ensure_pump()
            self._deliver(f, self._shown)
        else:
            with self._lock:
                found = self._followers.pop(session.id, None)
            if found is not None:
                self._stop_following(found)

    def _start_following(self, f: _Follower) -> None:
        s = f.session
        with s.exclusive():
            cam = s.client.camera
            try:
                f.camera = (tuple(cam.position), tuple(cam.look_at), tuple(cam.up_direction))
            except Exception:  # noqa: BLE001 - a camera not yet known: nothing to give back
                f.camera = None
            f.own_window = s.panel(PlotsPanel).chart_view()
            f.own_teaching = s.panel(TeachingPanel).text
            with self._lock:
                f.toast_seq = self._toast_seq  # toasts shown before it followed are not replayed
            s.set_mirrored(MIRRORED, True)
            with s.client.atomic():
                f.frame = s.client.scene.add_frame(ROOT, show_axes=False, visible=True)
                self.hide_own(s)
            s.panel(PresenterPanel).set_following(True, self.shown_marker)
            s.client.flush()

    def hide_own(self, s: Session) -> None:
        """Hide ``s``'s own scene while it follows (again after its own run re-created nodes)."""
        f = self._followers.get(s.id)
        if f is None:
            return
        for h in _own_top_level(s):
            if h.visible:
                h.visible = False
                f.hidden.append(h)

    def _stop_following(self, f: _Follower) -> None:
        s = f.session
        with s.exclusive():
            s.set_mirrored(MIRRORED, False)
            if not self._connected(s):
                return
            with s.client.atomic():
                if f.frame is not None:
                    f.frame.remove()
                live = {id(h) for h in _own_top_level(s)}
                for h in f.hidden:
                    if id(h) in live:
                        h.visible = True
                if s.current is not None:  # nodes that hide themselves for some runs decide again
                    s.scene.show_slips(s.current.view.paths.slips)
                # The tab's own charts and numbers, as they were: its run and its playback time,
                # its pins, sweep, comparison legend, Time window and teaching text.
                plots, teaching = s.panel(PlotsPanel), s.panel(TeachingPanel)
                if f.own_window is not None:
                    plots.set_chart_view(f.own_window)
                s.show_own_pins()
                if s.current is not None:
                    _show_run(s, s.current)
                    plots.set_time(s.play_time)
                own_text = s.current.view.comparison if s.current is not None else None
                teaching.set_text(own_text if own_text is not None else (f.own_teaching or ""))
                sweep = s.panels.get(SweepPanel)
                if isinstance(sweep, SweepPanel):
                    sweep.end_mirror()
                compare = s.panels.get(CompareControllersPanel)
                if isinstance(compare, CompareControllersPanel):
                    compare.end_mirror()
                if f.camera is not None:
                    pos, look, up = f.camera
                    s.client.camera.up_direction = up
                    s.client.camera.position = pos
                    s.client.camera.look_at = look
            s.panel(PresenterPanel).set_following(False, None)
            s.client.flush()

    def _deliver(self, f: _Follower, shown: _Shown | None) -> None:
        """Bring one follower up to ``shown`` and the presenter's other items (its lock only): its
        charts and numbers, the Presenter run field and the line under it, the pins in its charts
        and legend, the sweep's charts, the comparison's legend, the camera, the Time window, the
        teaching text and the toasts. Each is sent only when it changed since it was last sent."""
        if shown is None:
            return
        s = f.session
        with self._lock:
            version = dict(self._version)
            items = (self._pins, self._sweep, self._compare, self._camera, self._window, self._teaching)
            compare_shown, compare_in_column = self._compare_shown
            current = self._current
            toasts = [t for t in self._toasts if t[0] > f.toast_seq]
        pins, sweep, compare, camera, window, teaching = items
        changed = {k for k, v in version.items() if f.sent.get(k) != v}
        new_run = f.sent_n != shown.n
        whose = whose_run_text(shown.marker, shown.tab, str(s.run_text.value), _camera_words(camera))
        moved = f.sent_t is None or not math.isclose(f.sent_t, shown.t, abs_tol=1e-9)
        if not (new_run or moved or changed or toasts or whose != f.whose):
            return
        with s.exclusive():
            if not self._connected(s) or f.session.id not in self._followers:
                return
            plots = s.panel(PlotsPanel)
            with s.client.atomic():
                if "window" in changed and window is not None:
                    plots.set_chart_view(window)
                if "pins" in changed:
                    plots.show_pins(pins, current)
                    s.legend.show(pins, current)
                if new_run:
                    _show_run(s, shown.run)
                if "teaching" in changed and teaching is not None:
                    s.panel(TeachingPanel).set_text(teaching)
                if "sweep" in changed:
                    panel = s.panels.get(SweepPanel)
                    if isinstance(panel, SweepPanel):
                        panel.mirror(sweep)
                if "compare" in changed:
                    cpanel = s.panels.get(CompareControllersPanel)
                    if isinstance(cpanel, CompareControllersPanel):
                        cpanel.mirror(compare, compare_shown, compare_in_column)
                if new_run or "camera" in changed:
                    self._aim_camera(f, shown, camera)
                if moved or new_run:
                    plots.set_time(shown.t)
            presenter_panel = s.panel(PresenterPanel)
            if new_run:
                presenter_panel.set_presenter_run(shown.marker)  # last: the run is on screen
            presenter_panel.set_whose(whose)
            s.client.flush()
        for _seq, title, body, color in _newest_per_title(toasts):
            s.notify(TOAST_PREFIX + title, body, color=color, mirror=False)
        f.sent_n, f.sent_t, f.whose = shown.n, shown.t, whose
        f.sent.update(version)
        if toasts:
            f.toast_seq = toasts[-1][0]

    @staticmethod
    def _aim_camera(f: _Follower, shown: _Shown, camera: tuple[bool, bool, int, Box | None] | None) -> None:
        """Point the follower's camera as the presenter's: Plan view or oblique, Follow robot or the
        presenter's framing (a new run, Frame path), for this tab's own canvas.

        Set through the follower's own :class:`CameraDirector` of the mirror, not the tab's, which
        keeps the tab's own run; the pose saved when following began is given back when it ends."""
        plan, follow, _framings, box = camera if camera is not None else (False, False, 0, None)
        d = f.director
        d.plan = plan
        d.follow = follow
        tr = shown.run.view.track
        if follow:
            q = tr.q[tr.index(shown.t)]
            d.robot_at(float(q[0]), float(q[1]), force=True)
            return
        if box is None:
            paths = shown.run.view.paths
            box = Box.around(np.concatenate([paths.desired.reshape(-1, 3), paths.actual.reshape(-1, 3)]))
        d.frame(box)

    def _ensure_pump(self) -> None:
        with self._lock:
            if self._pump is not None or self._stop.is_set():
                return
            self._pump = threading.Thread(target=self._pump_loop, name="wmr-presenter", daemon=True)
            self._pump.start()

    def _pump_loop(self) -> None:
        while not self._stop.wait(self._period):
            self._pump_once()

    def _pump_once(self) -> None:
        """One tick (its own frame: no follower outlives it in a local of the loop)."""
        self._sample()
        with self._lock:
            shown = self._shown
            followers = list(self._followers.values())
        for f in followers:
            try:
                # The layout docks its panels after a canvas change (a phone's bottom sheet covers
                # the canvas's lower part): frame again for what is left, unless the student moved the view.
                if self._connected(f.session):
                    f.director.viewport_changed()
                self._deliver(f, shown)
            except Exception:  # one broken tab must not stop the others' mirror
                log.debug("presenter mirror to %s failed", f.session.id, exc_info=True)

    # -- status ---------------------------------------------------------------------------
    def _connected(self, s: Session) -> bool:
        """Whether ``s``'s browser is still connected. A tab's session is closed by the server's
        disconnect callback, on a worker thread, after viser has closed its connection: until then
        its handles still exist, but what they queue is never delivered (viser warns "Queued a
        GuiUpdateMessage on a closed connection"). viser drops a client from ``get_clients()`` at
        once, so a tab that left is never updated."""
        return not s.closed and s.id in self.server.get_clients()

    def _tell_status(self, s: Session) -> None:
        if not self._connected(s):
            return
        try:
            s.panel(PresenterPanel).set_status(self.status(s), presenting=self.presenter is s)
        except Exception:  # the tab may be gone
            log.debug("presenter status to %s failed", s.id, exc_info=True)

    def _tell_everyone(self) -> None:
        with self._lock:
            sessions = list(self._sessions.values())
        for s in sessions:
            self._tell_status(s)

    def stop(self) -> None:
        self._stop.set()
        if self._pump is not None:
            self._pump.join(timeout=2.0)
