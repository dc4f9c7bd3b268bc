"""What one run looks like on screen, prepared off the GUI thread: pure functions of the result.

``prepare_view(result)`` turns a :class:`~wmr_core.SimulationResult` into a :class:`RunView`: the
simplified chart data and the charts' time windows (the chart table, :mod:`app.views.charts`), the
path segments of the 3D view, the numbers' markdown (:mod:`app.views.numbers`), the playback track
(poses at a subsample), the notice a run that ended early or drove backwards gets, and the paper
comparison of a preset run. Nothing here touches viser (tests/test_code_rules.py checks what
importing it loads): the session publishes a RunView to the panels and the scene in one atomic group.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np

from wmr_core import Scenario, SimulationResult, VehicleParams
from wmr_core.presets import Preset

from . import colors
from .charts import PlotData
from .columns import column_bounds, finite_rows
from .numbers import comparison_markdown, numbers_markdown, numbers_report
from .run_table import RunRow, run_row
from .simplify import PATH_TOLERANCE_M, ChartPixels, simplified_plot_data, simplify_path
from .status import RunReport

__all__ = [
    "PATH_BUDGET",
    "PLAYBACK_TRACK_HZ",
    "PathData",
    "StopMark",
    "full_desired_xy",
    "stop_mark",
    "PlaybackTrack",
    "Notice",
    "SlipMarkers",
    "MAX_SLIP_MARKERS",
    "slip_markers",
    "wheel_contact_points",
    "RunView",
    "LazyRun",
    "ArrowSamples",
    "ARROW_SAMPLES",
    "arrow_samples",
    "path_data_from_result",
    "playback_track",
    "run_notice",
    "prepare_view",
    "prepare_run",
    "error_ends",
]

PATH_BUDGET = 1500  # points per path sent to the browser
PLAYBACK_TRACK_HZ = 240.0  # track samples per simulated second: 4 per frame at 0.25x


# -- the 3D view's paths ----------------------------------------------------------------------
@dataclass(frozen=True)
class PathData:
    """The desired and actual paths as line segments, the box the camera frames, and where the wheels slide."""

    desired: np.ndarray  # (K, 2, 3) segments
    actual: np.ndarray
    center: tuple[float, float]
    extent: float
    slips: SlipMarkers | None = None  # where the wheels slide, along the actual path (None: nowhere)
    stop: StopMark | None = None  # where and why a run that ended early stopped (None: it did not)


@dataclass(frozen=True)
class StopMark:
    """Where a run that ended early stopped: the position of c [m], the time [s], the status
    (``"steering_limit"``) and the reason in words."""

    x: float
    y: float
    t: float
    status: str
    reason: str

    @property
    def text(self) -> str:
        """The scene label: ``"stopped at 0.9 s: steering limit"``."""
        return f"stopped at {self.t:.1f} s: {self.status.replace('_', ' ')}"


def full_desired_xy(result: SimulationResult, samples_per_s: float = 100.0) -> np.ndarray:
    """r_d(t) over the scenario's whole duration ``(N, 2)`` [m]: a run that ended early still shows
    the whole path it was asked to follow (the recorded r_d stops where the run stopped)."""
    recorded = np.asarray(result.r_d)[:, :2]
    if not result.ended_early:
        return recorded
    duration = float(result.scenario.duration)
    n = int(min(max(duration * samples_per_s, 2), 20_000))
    try:
        full = np.asarray(result.scenario.trajectory.evaluate(np.linspace(0.0, duration, n))[0])
    except Exception:  # noqa: BLE001 - a kind that cannot evaluate past the stop: keep what was recorded
        return recorded
    return full if full.ndim == 2 and full.shape[1] == 2 else recorded


def stop_mark(result: SimulationResult) -> StopMark | None:
    """The :class:`StopMark` of a run that ended early (its last finite position of c), else None."""
    if not result.ended_early:
        return None
    xy = np.asarray(result.state)[:, :2]
    ok = np.flatnonzero(finite_rows(xy))
    if ok.size == 0:
        return None
    i = int(ok[-1])
    reason = str(result.reason or result.status)
    return StopMark(float(xy[i, 0]), float(xy[i, 1]), float(np.asarray(result.t)[i]), str(result.status), reason)


def _path_points(xy: np.ndarray, z: float, budget: int = PATH_BUDGET) -> np.ndarray:
    """(N-1, 2, 3) segments of a decimated polyline, non-finite samples dropped."""
    # Within PATH_TOLERANCE_M (1 mm) of the full-resolution path (app/views/simplify.py); a path that
    # needs more than ``budget`` points to do so gets a coarser tolerance instead.
    xy = simplify_path(xy, PATH_TOLERANCE_M, max_points=budget)
    if len(xy) < 2:
        xy = np.zeros((2, 2))
    p = np.column_stack([xy, np.full(len(xy), z)]).astype(np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def path_data_from_result(result: SimulationResult, previous: RunView | None = None) -> PathData:
    """Segments of r_d(t) and of the driven path of c, with their common centre and extent [m].

    ``previous``: the view on screen before this run; its r_d(t) segments are reused when this
    run asks for the same path (a λ change: no second simplification, and the scene sends nothing)."""
    # The desired path is drawn wide and low, the actual one thin on top: both stay visible
    # where they coincide.
    desired_xy = full_desired_xy(result)
    kept = None if previous is None else previous.kept  # a worker's view has no run to compare with
    if previous is not None and kept is not None and np.array_equal(full_desired_xy(kept), desired_xy):
        desired = previous.paths.desired
    else:
        desired = _path_points(desired_xy, 0.004)
    actual = _path_points(result.state[:, :2], 0.012)
    allp = np.concatenate([desired.reshape(-1, 3), actual.reshape(-1, 3)])
    lo, hi = column_bounds(allp[:, :2])
    center = (float((lo[0] + hi[0]) / 2), float((lo[1] + hi[1]) / 2))
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
    return PathData(desired, actual, center, extent, slip_markers(result), stop_mark(result))


# -- where the wheels slide (the friction plant, docs/physics.md §11) --------------------------
#: At most this many slide markers per run (the scene's one point cloud stays small).
MAX_SLIP_MARKERS = 900
#: Marker colour per wheel (front, right rear, left rear): app/views/colors.py's slide marks.
SLIP_RGB = colors.SLIP


@dataclass(frozen=True)
class SlipMarkers:
    """Ground points where a wheel slides (along the driven path), one colour per wheel."""

    points: np.ndarray  # (K, 3) float32
    colors: np.ndarray  # (K, 3) uint8

    @property
    def empty(self) -> bool:
        return len(self.points) == 0


def wheel_contact_points(vehicle: VehicleParams, q: np.ndarray) -> np.ndarray:
    """Ground points of the (front, right rear, left rear) wheels, shape (3, N, 2), for poses ``q`` (N, ≥3)."""
    x, y, theta = q[:, 0], q[:, 1], q[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    body = ((vehicle.l_f, 0.0), (-vehicle.l_r, -vehicle.d), (-vehicle.l_r, vehicle.d))  # (along e_t, along e_n)
    return np.stack([np.column_stack((x + a * c - b * s, y + a * s + b * c)) for a, b in body])


def slip_markers(result: SimulationResult, budget: int = MAX_SLIP_MARKERS) -> SlipMarkers:
    """Where each wheel slides (:attr:`~wmr_core.SimulationResult.sliding`), at most ``budget`` markers
    spread evenly over each wheel's sliding samples; none for a plant that cannot slide."""
    sliding = np.asarray(result.sliding, dtype=bool)
    if not sliding.any():  # a bool array's any(), not its per-wheel sums: a rigid run's are all False
        return SlipMarkers(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8))
    per_wheel = max(budget // 3, 1)
    points, colors = [], []
    for wheel in range(3):
        idx = np.flatnonzero(sliding[:, wheel])
        if idx.size > per_wheel:
            idx = idx[np.linspace(0, idx.size - 1, per_wheel).astype(np.intp)]
        if idx.size == 0:
            continue
        xy = wheel_contact_points(result.scenario.vehicle, np.asarray(result.q)[idx])[wheel]
        points.append(np.column_stack((xy, np.full(len(xy), 0.02))))
        colors.append(np.tile(np.array(SLIP_RGB[wheel], np.uint8), (len(xy), 1)))
    return SlipMarkers(np.concatenate(points).astype(np.float32), np.concatenate(colors))


# -- playback ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlaybackTrack:
    """What playback and scrubbing draw: the poses at (a subsample of) the run's samples."""

    t: np.ndarray
    q: np.ndarray
    r_d: np.ndarray
    ref_theta: np.ndarray
    ref_alpha: np.ndarray
    #: Which wheels (front, right rear, left rear) are off the ground at each sample, shape (N, 3):
    #: their load is negative (docs/physics.md §10). None: no wheel lifts in the run.
    lifted: np.ndarray | None = None

    def lifted_at(self, i: int) -> tuple[bool, bool, bool]:
        """Which wheels are lifted at sample ``i``."""
        if self.lifted is None:
            return (False, False, False)
        row = self.lifted[i]
        return (bool(row[0]), bool(row[1]), bool(row[2]))

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def index(self, t: float) -> int:
        """The sample shown at time ``t`` (the first at or after it, clamped to the track)."""
        return int(np.clip(np.searchsorted(self.t, t), 0, len(self.t) - 1))


def playback_track(
    result: SimulationResult, hz: float = PLAYBACK_TRACK_HZ, previous: RunView | None = None
) -> PlaybackTrack:
    """Every k-th sample (and the last) so that the track has about ``hz`` samples per second;
    the ghost pose is derived on those samples only.

    ``previous``: the view on screen before this run; its ghost pose is reused when this run follows
    the same path with the same vehicle at the same times (a λ change: the reference does not move)."""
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
    lifted = None
    if result.contact.tips_at is not None:  # the loads at the track's samples only
        lifted = np.ascontiguousarray(np.asarray(sub.contact_at_samples.loads).T < 0.0)
    t_sub = np.asarray(sub.t)
    ref_theta, ref_alpha = _ghost_pose(sub, t_sub, previous)
    return PlaybackTrack(
        t_sub, np.ascontiguousarray(sub.q), np.ascontiguousarray(sub.r_d), ref_theta, ref_alpha, lifted
    )


def _ghost_pose(sub: SimulationResult, t: np.ndarray, previous: RunView | None) -> tuple[np.ndarray, np.ndarray]:
    """θ_d and α_d at the track's samples: a function of the path, the vehicle and the times only
    (:func:`wmr_core.reference.reference_pose`), so the previous track's when those are the same."""
    if previous is not None:
        before, now = previous.scenario, sub.scenario
        track = previous.track
        if before.trajectory == now.trajectory and before.vehicle == now.vehicle and np.array_equal(track.t, t):
            return track.ref_theta, track.ref_alpha
    return np.asarray(sub.ref_theta), np.asarray(sub.ref_alpha)


# -- the whole run ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Notice:
    """A notification a run earns: why it ended early, or that it drove backwards."""

    title: str
    body: str
    color: Literal["yellow"] = "yellow"


def run_notice(result: SimulationResult) -> Notice | None:
    """An early end wins over a motion the ground cannot carry, which wins over a reversal.

    A run the rolling model completes while a wheel would slide or lift (docs/physics.md §10) is
    never shown as a plain success: "Robot would tip" (tipping first), else "Wheel would slide",
    with the contact figures in words. A reversal is outside the tracking law (docs/physics.md §6.2).
    """
    reason = str(result.reason or result.status)
    contact = result.contact
    findings = "; ".join(contact.summary_lines())
    if result.ended_early:
        return Notice("Run ended early", reason if contact.feasible else f"{reason}; {findings}")
    if not contact.feasible:
        title = "Robot would tip" if contact.tips_at is not None else "Wheel would slide"
        return Notice(title, findings)
    if result.status == "reversed":  # it ran to the end, but outside the tracking law's validity
        return Notice("Run drove backwards", reason)
    return None


#: At most this many samples of the torques (and contact forces) for the scene's force arrows.
ARROW_SAMPLES = 1600


@dataclass(frozen=True)
class ArrowSamples:
    """What the scene's force arrows draw: the applied torques at (at most :data:`ARROW_SAMPLES`)
    samples ``idx`` of the run, and the contact multipliers λ1..λ5 [N] at those samples (None: the
    scene derives them from the run it keeps, once the arrows are on)."""

    t: np.ndarray  # (K,) [s]
    tau: np.ndarray  # (K, 2): τ_f, τ_α [N m]
    idx: np.ndarray  # (K,) the run's sample indices
    forces: np.ndarray | None = None  # (K, 5) SimulationResult.multipliers at idx


def arrow_samples(result: SimulationResult, with_forces: bool = False) -> ArrowSamples:
    """The :class:`ArrowSamples` of ``result``, evenly spread, first and last included; with the
    contact forces derived at those samples when ``with_forces`` (a view without its run)."""
    t = np.asarray(result.t, dtype=np.float64)
    tau = np.asarray(result.tau, dtype=np.float64).reshape(len(t), -1)[:, :2]
    idx = np.arange(len(t))
    if len(t) > ARROW_SAMPLES:
        idx = np.linspace(0, len(t) - 1, ARROW_SAMPLES).astype(np.intp)
        t, tau = t[idx], tau[idx]
    forces = None
    if with_forces:
        try:
            forces = np.ascontiguousarray(result.subsample(idx).multipliers, dtype=np.float64)
        except Exception:  # noqa: BLE001 - no arrows rather than a lost run (the scene draws none)
            forces = np.zeros((len(t), 5))
    return ArrowSamples(np.ascontiguousarray(t), np.ascontiguousarray(tau), idx, forces)


class LazyRun:
    """The run of a view made in the run worker (app/server/run_process.py), which does not carry
    it back: simulated again from its scenario the first time something asks (an export, a pin, a
    share link), once, thread-safe. ``simulate`` is deterministic (seeded noise), so the arrays are
    bit-identical to the worker's run; ``wall_time``: the worker's run's, which the run simulated
    again reports (its exports are the same files). Crosses a pickle as these two only."""

    def __init__(self, scenario: Scenario, wall_time: float = math.nan) -> None:
        self.scenario = scenario
        self.wall_time = float(wall_time)
        self._lock = threading.Lock()
        self._result: SimulationResult | None = None

    def __reduce__(self) -> tuple[type[LazyRun], tuple[Scenario, float]]:
        return (LazyRun, (self.scenario, self.wall_time))

    def peek(self) -> SimulationResult | None:
        """The run if it was simulated again already, else None (never simulates)."""
        return self._result

    def get(self) -> SimulationResult:
        """The lean run (simulated on the first call)."""
        result = self._result
        if result is None:
            with self._lock:
                result = self._result
                if result is None:
                    import wmr_core  # looked up at call time: the module's simulate, as the server's

                    again = wmr_core.simulate(self.scenario)
                    wall = again.wall_time if math.isnan(self.wall_time) else self.wall_time
                    result = self._result = dataclasses.replace(again, wall_time=wall)  # lean: a fresh instance
        return result


@dataclass(frozen=True)
class RunView:
    """Everything one run puts on screen, and the lean run kept for exports (:attr:`result`)."""

    #: The recorded run, derived caches dropped; or, for a view made in the run worker, the
    #: :class:`LazyRun` that simulates it again when asked. Read it as :attr:`result`.
    run: SimulationResult | LazyRun
    scenario: Scenario  # the run's (the trajectory and sweep panels, the ghost pose's reuse)
    plots: PlotData
    paths: PathData
    numbers: str
    track: PlaybackTrack
    arrows: ArrowSamples  # the force arrows' samples
    slid: tuple[bool, bool, bool] = (False, False, False)  # which wheels slide (the legend's marks)
    notice: Notice | None = None
    comparison: str | None = None  # a preset's paper-vs-simulation table
    row: RunRow | None = None  # its row of the pinned runs' table (app/views/run_table.py)
    #: The final and peak |e| [m] (the share fingerprint's, app/tab/share.py); None: not made.
    error_ends: tuple[float, float] | None = None
    #: The share fingerprint (app/tab/share.py), made where the run was (the worker's); None: the
    #: share panel makes it from :attr:`result`.
    fingerprint: str | None = None

    @property
    def result(self) -> SimulationResult:
        """The lean run (for exports, pins and share links): never read per run, since for a
        worker's view the first read simulates it again (:class:`LazyRun`)."""
        run = self.run
        return run if isinstance(run, SimulationResult) else run.get()

    @property
    def kept(self) -> SimulationResult | None:
        """The run when this view holds it already (None: a worker's view not yet asked for it)."""
        run = self.run
        return run if isinstance(run, SimulationResult) else run.peek()


def prepare_view(
    result: SimulationResult,
    preset: Preset | None = None,
    chart_pixels: ChartPixels | None = None,
    previous: RunView | None = None,
    numbers: str | None = None,
    keep: bool = True,
) -> RunView:
    """The :class:`RunView` of one run (everything derived here, off the GUI thread); ``preset``:
    the preset this run was loaded from (its comparison is shown with the run); ``chart_pixels``:
    the plot area of each chart (``key -> (width, height)`` px, the tab's layout), to which the
    charts are simplified (app/views/simplify.py; default: a 1920x1080 window's); ``previous``: the view
    on screen, whose unchanged parts are reused (:func:`path_data_from_result`); ``numbers``: the
    Numbers markdown when the caller has it already (the session's
    :func:`~app.views.numbers.numbers_report`), so the run's summary is not made twice; ``keep``:
    False in the run worker, whose view carries a :class:`LazyRun` instead of the run (what crosses
    back to the server is what it publishes) and the force arrows' contact forces already derived."""
    sliding = np.asarray(result.sliding, dtype=bool).reshape(-1, 3)
    slid = (bool(sliding[:, 0].any()), bool(sliding[:, 1].any()), bool(sliding[:, 2].any()))
    return RunView(
        run=result.lean() if keep else LazyRun(result.scenario, result.wall_time),
        scenario=result.scenario,
        arrows=arrow_samples(result, with_forces=not keep),
        slid=slid,
        plots=simplified_plot_data(result, chart_pixels),
        paths=path_data_from_result(result, previous),
        numbers=numbers_markdown(result.summary()) if numbers is None else numbers,
        track=playback_track(result, previous=previous),
        notice=run_notice(result),
        comparison=None if preset is None else comparison_markdown(preset, result),
        row=run_row(result),
        error_ends=error_ends(result),
    )


def error_ends(result: SimulationResult) -> tuple[float, float] | None:
    """The final and peak tracking error |e| [m] of a run (None: no samples), from the run's own
    error series (its summary's, already derived where the view is made)."""
    e = np.asarray(result.error_norm)
    return (float(e[-1]), float(np.max(e))) if len(e) else None


def prepare_run(
    result: SimulationResult,
    preset: Preset | None = None,
    chart_pixels: ChartPixels | None = None,
    previous: RunView | None = None,
    keep: bool = True,
) -> tuple[RunReport, RunView]:
    """The run's status line and numbers (:func:`~app.views.numbers.numbers_report`) and its
    :class:`RunView` (:func:`prepare_view`, the numbers made once for both): everything a session
    publishes, made in the server or in the run worker (app/server/run_process.py; ``keep``: False
    there, :func:`prepare_view`)."""
    report = numbers_report(result)
    return report, prepare_view(result, preset, chart_pixels, previous, numbers=report.numbers, keep=keep)
