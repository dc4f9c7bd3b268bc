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
from ..panels.numbers import NumbersPanel
from ..panels.plots import PlotsPanel
from ..panels.presenter import PresenterPanel
from ..scene.camera import Box, frame_box
from ..scene.view import SceneView
from .run_marker import marker_lam, run_marker

if TYPE_CHECKING:
    from wmr_core import Scenario

    from .session import PublishedRun, Session

__all__ = ["ROOT", "PLOTS_HZ", "ENV_CODE", "PresenterHub", "presenter_code_from", "wrong_code_delay"]

log = logging.getLogger(__name__)

ROOT = "/presenter"  # the broadcast subtree the presenter draws into
PLOTS_HZ = 2.0  # the followers' charts and Presenter run field: at most this often
ENV_CODE = "WMR_PRESENTER_CODE"
#: The panels a follower shows the presenter's run in (its charts, its status line and numbers);
#: the tab's own runs skip them meanwhile and are shown again when it stops following.
MIRRORED: tuple[type[Panel], ...] = (PlotsPanel, NumbersPanel)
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
        self.kind: str | None = None  # the trajectory kind its camera was framed for


def _show_run(s: Session, run: PublishedRun) -> None:
    """Show ``run`` in ``s``'s mirrored panels (inside its atomic group, under its lock)."""
    numbers = s.panel(NumbersPanel)
    if run.report is not None:
        numbers.show_report(run.report)
    numbers.show(run.view)
    s.panel(PlotsPanel).show(run.view)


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
        if code is not None:  # the root and its hiding leave in one group: nobody ever sees it
            with server.atomic():
                self.broadcast = SceneView(server.scene, root=ROOT)
                self.broadcast.root_visible = False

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
            session.notify("You are presenting", "Followers see this tab's scene and charts.", color="green")
            if old is not None:
                old.notify("Presenter changed", f"Tab {session.id} took over as presenter.", color="yellow")
            run = session.current
            if run is not None:
                self.published(session, run, session.play_time)
            self._tell_everyone()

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
            self._shown = _Shown(run.n, marker_lam(run.scenario), run, t)
        self._ensure_pump()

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
                self._shown = _Shown(shown.n, shown.lam, shown.run, t)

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
            if s.closed:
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
                # The tab's own charts and numbers, as they were: its run and its playback time.
                if s.current is not None:
                    _show_run(s, s.current)
                    s.panel(PlotsPanel).set_time(s.play_time)
                if f.camera is not None:
                    pos, look, up = f.camera
                    s.client.camera.up_direction = up
                    s.client.camera.position = pos
                    s.client.camera.look_at = look
            s.panel(PresenterPanel).set_following(False, None)
            s.client.flush()

    def _deliver(self, f: _Follower, shown: _Shown | None) -> None:
        """Bring one follower's charts and Presenter run field up to ``shown`` (its lock only)."""
        if shown is None:
            return
        s = f.session
        new_run = f.sent_n != shown.n
        if not new_run and f.sent_t is not None and math.isclose(f.sent_t, shown.t, abs_tol=1e-9):
            return
        with s.exclusive():
            if s.closed or f.session.id not in self._followers:
                return
            plots = s.panel(PlotsPanel)
            with s.client.atomic():
                if new_run:
                    _show_run(s, shown.run)
                    self._frame_camera(s, shown.run)
                plots.set_time(shown.t)
            if new_run:
                s.panel(PresenterPanel).set_presenter_run(shown.marker)  # last: the run is on screen
            s.client.flush()
        f.sent_n, f.sent_t = shown.n, shown.t

    def _frame_camera(self, s: Session, run: PublishedRun) -> None:
        """Frame the presenter's paths when they are first shown to a follower or change kind.

        Set on the client's camera directly, not through the tab's CameraDirector, which keeps
        the tab's own run: it then takes the view as moved by the user and leaves it alone, and
        the pose saved when following began is given back when it ends."""
        f = self._followers.get(s.id)
        kind = run.scenario.trajectory.kind
        if f is None or f.kind == kind:
            return
        f.kind = kind
        paths = run.view.paths
        box = Box.around(np.concatenate([paths.desired.reshape(-1, 3), paths.actual.reshape(-1, 3)]))
        cam = s.client.camera
        try:
            w, h, fov = int(cam.image_width), int(cam.image_height), float(cam.fov)
        except (AssertionError, AttributeError, TypeError, ValueError):  # no camera message yet
            w, h, fov = 1600, 900, math.radians(50.0)
        pose = frame_box(box, w / h if w > 0 and h > 0 else 16 / 9, fov)
        cam.up_direction = np.asarray(pose.up)
        cam.position = np.asarray(pose.position)
        cam.look_at = np.asarray(pose.look_at)  # after the position: viser keeps the offset otherwise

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
        with self._lock:
            shown = self._shown
            followers = list(self._followers.values())
        for f in followers:
            try:
                self._deliver(f, shown)
            except Exception:  # one broken tab must not stop the others' mirror
                log.debug("presenter mirror to %s failed", f.session.id, exc_info=True)

    # -- status ---------------------------------------------------------------------------
    def _tell_status(self, s: Session) -> None:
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
