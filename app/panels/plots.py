"""uPlot panels: torques, tracking error vs ideal, constraint forces, steering and speed.

Each run sends a *decimated* copy of its series (min/max per bucket, so peaks survive) within a
point budget. The playback time is shown by a separate, tiny "playhead" chart with the same
x range, so moving the marker sends 4 numbers and never resends the data of the big charts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

__all__ = ["decimate_indices", "PlotData", "plot_data_from_result", "PlotsPanel", "POINT_BUDGET", "FORCE_SIGNS"]

POINT_BUDGET = 2000  # points per series sent to the browser

# The chart shows the contact forces, not the bare multipliers: the ground's force is −Aᵀλ, so
# each force is ± its multiplier (docs/physics.md §2 "Signs of the multipliers"). Sign and label
# sit in one table so that they cannot drift apart; CSV/JSON exports keep the multipliers λ.
MULTIPLIER_SERIES = (
    (-1.0, "front traction −λ1, along e_w [N]"),
    (+1.0, "front lateral λ2, along e_wn (left +) [N]"),
    (-1.0, "right rear rolling −λ3, along e_t [N]"),
    (-1.0, "left rear rolling −λ4, along e_t [N]"),
    (-1.0, "rear lateral −λ5, along e_n (left +) [N]"),
)
MULTIPLIER_LABELS = tuple(label for _, label in MULTIPLIER_SERIES)
#: Multiply the columns of ``SimulationResult.multipliers`` by these to get the plotted forces.
FORCE_SIGNS = np.array([sign for sign, _ in MULTIPLIER_SERIES])
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd")


def decimate_indices(t: np.ndarray, ys: list[np.ndarray], budget: int = POINT_BUDGET) -> np.ndarray:
    """Sorted sample indices (at most ~``budget``) keeping each bucket's first sample and each
    series' min and max in that bucket, plus the last sample. Non-finite values are ignored."""
    n = int(len(t))
    if n <= budget:
        return np.arange(n)
    per_bucket = 1 + 2 * max(len(ys), 1)
    buckets = max(budget // per_bucket, 2)
    size = int(np.ceil(n / buckets))
    m = (n // size) * size
    idx = [np.arange(0, n, size), np.array([n - 1])]
    base = np.arange(0, m, size)
    for y in ys:
        y = np.asarray(y, dtype=np.float64)
        block = np.where(np.isfinite(y[:m]), y[:m], 0.0).reshape(-1, size)
        idx.append(base + np.argmin(block, axis=1))
        idx.append(base + np.argmax(block, axis=1))
    return np.unique(np.concatenate(idx))


def _clean(a: np.ndarray) -> np.ndarray:
    """float64, with non-finite values replaced by NaN (shown as gaps)."""
    a = np.asarray(a, dtype=np.float64).copy()
    a[~np.isfinite(a)] = np.nan
    return a


@dataclass(frozen=True)
class PlotData:
    """Decimated arrays for every chart of one run (prepared off the GUI, sent together)."""

    torques: tuple[np.ndarray, ...]
    error: tuple[np.ndarray, ...]
    multipliers: tuple[np.ndarray, ...]  # t, then the contact forces ``FORCE_SIGNS * λ`` [N]
    steering: tuple[np.ndarray, ...]
    duration: float
    n_points: int  # largest series length sent

    def all(self) -> dict[str, tuple[np.ndarray, ...]]:
        return {
            "torques": self.torques,
            "error": self.error,
            "multipliers": self.multipliers,
            "steering": self.steering,
        }


def _drivers(result):
    """Cheap recorded series whose extremes the multipliers follow: the accelerations (they jump
    where the torques jump), the steering rate and the torques."""
    nu_dot, nu = np.asarray(result.nu_dot), np.asarray(result.nu)
    return [nu_dot[:, 0], nu_dot[:, 1], result.tau[:, 0], result.tau[:, 1], nu[:, 1]]


def plot_data_from_result(result, budget: int = POINT_BUDGET) -> PlotData:
    """Decimated chart data of one run.

    The multipliers chart holds the contact forces ``FORCE_SIGNS * λ`` (front traction −λ1, front
    lateral λ2, rear rolling −λ3, −λ4, rear lateral −λ5), each labelled with its sign.
    Only recorded (or cheap) series are read at full length. The multipliers (closed forms on
    q, q_dot, q_ddot) are computed on ``result.subsample(idx)`` only, where ``idx`` keeps a uniform
    grid plus each bucket's extremes of the series the multipliers follow (see ``_drivers``).
    """
    t = np.asarray(result.t, dtype=np.float64)
    q = result.q
    nu = result.nu
    groups = {
        "torques": [result.tau[:, 0], result.tau[:, 1]],
        "steering": [q[:, 3], nu[:, 0]],
    }
    out = {}
    n_max = 0
    for key, ys in groups.items():
        idx = decimate_indices(t, ys, budget)
        out[key] = (t[idx].copy(),) + tuple(_clean(np.asarray(y)[idx]) for y in ys)
        n_max = max(n_max, len(idx))
    # Tracking error: decimated by |e| (recorded); the ideal curve (19), a smooth closed form in
    # t, only on those samples.
    idx = decimate_indices(t, [result.error_norm], budget)
    ideal = result.subsample(idx).ideal_error_norm
    out["error"] = (t[idx].copy(), _clean(result.error_norm[idx]), _clean(ideal))
    n_max = max(n_max, len(idx))
    # Multipliers: a uniform grid plus the extremes of what they follow, derived there only.
    idx = decimate_indices(t, _drivers(result), budget // 2)
    if len(t) > budget // 2:
        idx = np.union1d(idx, np.linspace(0, len(t) - 1, budget // 2).astype(np.intp))
    forces = np.asarray(result.subsample(idx).multipliers) * FORCE_SIGNS
    out["multipliers"] = (t[idx].copy(),) + tuple(_clean(forces[:, i]) for i in range(forces.shape[1]))
    n_max = max(n_max, len(idx))
    duration = float(t[-1]) if len(t) else 0.0
    return PlotData(duration=duration, n_points=n_max, **out)


def _series(labels: tuple[str, ...], colors: tuple[str, ...] = COLORS, dashed: tuple[int, ...] = ()) -> tuple:
    s = [uplot.Series(label="t [s]")]
    for i, label in enumerate(labels):
        entry = uplot.Series(label=label, stroke=colors[i % len(colors)], width=2)
        if i in dashed:
            entry["dash"] = [6, 4]
        s.append(entry)
    return tuple(s)


_EMPTY2 = (np.array([0.0, 1.0]),)


def _x_scale(duration: float) -> dict:
    """The charts' time axis: seconds, from 0 to the run's end."""
    return {"x": uplot.Scale(time=False, auto=False, range=(0.0, float(duration)))}


class PlotsPanel:
    """The uPlot charts of one client, created under the current GUI container."""

    SPECS = {
        "torques": ("Torques [N m]", ("τ_f drive", "τ_α steering")),
        "error": ("Tracking error [m]", ("|e| simulated", "ideal e(t) (19)")),
        "multipliers": ("Contact forces from the multipliers λ1..λ5 [N]", MULTIPLIER_LABELS),
        "steering": ("Steering angle α [rad] and speed u [m/s]", ("α steering [rad]", "u speed [m/s]")),
    }

    def __init__(self, gui: viser.GuiApi) -> None:
        # An explicit x range (the run's time span), not an auto one: viser's client keeps an auto
        # x range *relative* to the data, and a chart re-created after a layout change could keep
        # showing the placeholder's [0, 1] window of a 20 s run.
        x_scale = _x_scale(1.0)
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        for key, (title, labels) in self.SPECS.items():
            data = _EMPTY2 + tuple(np.zeros(2) for _ in labels)
            self.handles[key] = gui.add_uplot(
                data=data,
                series=_series(labels, dashed=(1,) if key == "error" else ()),
                title=title,
                scales=x_scale,
                legend=uplot.Legend(show=True),
                aspect=1.6,
            )
        self._duration = 1.0
        self.playhead = gui.add_uplot(
            data=(np.array([0.0, 0.0]), np.array([0.0, 1.0])),
            series=(uplot.Series(label="t [s]"), uplot.Series(label="playback time", stroke="#e03131", width=3)),
            title="Playback time",
            scales={"x": uplot.Scale(time=False, range=(0.0, 1.0)), "y": uplot.Scale(range=(0.0, 1.0))},
            legend=uplot.Legend(show=False),
            height=70,
        )

    def show(self, data: PlotData) -> None:
        new_span = data.duration != self._duration and data.duration > 0
        for key, arrays in data.all().items():
            if new_span:
                self.handles[key].scales = _x_scale(data.duration)
            self.handles[key].data = arrays
        if new_span:
            self._duration = data.duration
            self.playhead.scales = {
                "x": uplot.Scale(time=False, range=(0.0, float(data.duration))),
                "y": uplot.Scale(range=(0.0, 1.0)),
            }

    def set_time(self, t: float) -> None:
        """Move the playback marker: a 2-point vertical line (4 floats on the wire)."""
        t = float(t)
        self.playhead.data = (np.array([t, t]), np.array([0.0, 1.0]))
