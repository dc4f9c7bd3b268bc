"""A standalone HTML replay of a run: viser's own player, the lab's 3D scene, and the charts.

The run is drawn with the lab's scene code (:class:`app.scene.view.SceneView`) into a throwaway
``ViserServer`` on port 0 that no browser ever joins, while viser's ``StateSerializer`` records the
broadcast scene: the geometry and paths (the pinned runs' too) once, then one pose update per frame
with ``insert_sleep(1/fps)`` between frames. ``as_html()`` embeds the recording in the client page
the viser wheel ships (play/pause, scrub, speed and loop are that player's).

GUI messages are not recorded, so the charts are drawn by the replay itself with uPlot, the chart
library the lab draws with (through viser's ``add_uplot``): its files are vendored in
``app/exports/vendor/uplot`` (MIT) and inlined, so the page needs no network and no ``media`` extra.
The charts are the lab's (:data:`~app.views.charts.PLOTS`, in the lab's order, simplified to the
lab's chart pixels): titles, y ticks and axis labels with units, legends naming every series (a
pinned run's by what differs, "τ_f λ = 0.5"; a click on an entry hides or shows it), and a time
marker that follows the player's time slider. The page is titled after the run (``<title>`` and
a heading, with the 3D view's colours and the pinned runs listed under it).
"""

from __future__ import annotations

import contextlib
import html
import io
import json
import math
import re
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import viser

from wmr_core import Scenario, SimulationResult

from ..scene.overlay import OverlayPath, PathLayer
from ..scene.view import SceneView
from ..views import charts as chart_table
from ..views.charts import DISPLAY_ORDER, PIN_SERIES, TIME_LABEL, Y_INCRS, merge_on_union, y_range
from ..views.colors import DESIRED_HEX, ERROR_HEX, RUN_HUES_HEX, hex_of, run_hue
from ..views.run import path_data_from_result, playback_track
from ..views.simplify import simplified_plot_data
from .charts import pin_series_label
from .pins import ExportPin

__all__ = [
    "REPLAY_FPS",
    "ERROR_RGB",
    "UPLOT_VERSION",
    "record_replay",
    "replay_title",
    "replay_charts",
    "replay_html",
    "charts_overlay",
]

REPLAY_FPS = 30.0
ERROR_RGB = (220, 30, 30)  # the error segment from c to r_d(t)
#: The vendored uPlot (app/exports/vendor/uplot/README.md says where it came from).
UPLOT_VERSION = "1.6.32"
UPLOT_DIR = Path(__file__).with_name("vendor") / "uplot"
#: Chart text in the replay [CSS px]: ticks and legends, axis labels, titles (all 12 px or more).
TICK_PX, LABEL_PX, TITLE_PX = 14, 14, 16

#: How far right of the paths' centre the camera aims, in units of its distance (see _camera).
CHARTS_SHIFT = 0.3

# One throwaway server at a time: each binds a port and starts threads.
_RECORD_LOCK = threading.Lock()


def _camera(server: viser.ViserServer, center: tuple[float, float], extent: float) -> None:
    """Look down at the paths from the south, high enough to see all of them, aimed a little right
    of their centre: the charts panel covers the page's right (up to 42 %), so the paths sit in the
    part of the view left of it."""
    cx, cy = center
    dist = 0.9 * extent + 1.5
    cx += CHARTS_SHIFT * dist
    server.initial_camera.look_at = (cx, cy, 0.0)
    server.initial_camera.position = (cx, cy - 0.6 * dist, 0.9 * dist)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def _pin_paths(pins: Sequence[ExportPin], z: float = 0.008) -> list[OverlayPath]:
    """The pinned runs' actual paths c(t), each in its hue (the lab's :func:`app.scene.overlay.pin_paths`)."""
    out = []
    for pin in pins:
        segs = np.array(path_data_from_result(pin.result).actual, dtype=np.float32, copy=True)
        segs[..., 2] = z
        out.append(OverlayPath(f"pin{pin.slot}", segs, run_hue(pin.slot), 2.5))
    return out


def record_replay(
    result: SimulationResult, fps: float = REPLAY_FPS, pins: Sequence[ExportPin] = ()
) -> viser.infra.StateSerializer:
    """Record the run's scene at ``fps`` frames per second, the pinned runs' paths drawn as the lab
    draws them (:func:`app.scene.overlay.pin_paths`); returns the filled serializer."""
    track = playback_track(result)
    paths = path_data_from_result(result)
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints its banner to stdout regardless of verbose
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        _camera(server, paths.center, paths.extent)
        serializer = server.get_scene_serializer()
        scene = SceneView(server.scene)
        scene.ensure_vehicle(result.scenario.vehicle)
        scene.show_paths(paths)
        layer = PathLayer(server.scene, "/pins")
        layer.show(_pin_paths(pins))
        seg = np.zeros((1, 2, 3), dtype=np.float32)
        error = server.scene.add_line_segments(
            "/markers/error", seg, ERROR_RGB, thickness=4.0, thickness_units="screen"
        )
        t_end = track.duration
        n = max(int(math.floor(t_end * fps)) + 1, 2)
        for k in range(n):
            i = track.index(min(k / fps, t_end))
            q, r_d = track.q[i], track.r_d[i]
            scene.show_pose(q, r_d, float(track.ref_theta[i]), float(track.ref_alpha[i]))
            if np.all(np.isfinite(r_d)) and np.all(np.isfinite(q[:2])):
                seg = np.array([[[q[0], q[1], 0.07], [r_d[0], r_d[1], 0.07]]], dtype=np.float32)
                error.points = seg
            if k < n - 1:
                serializer.insert_sleep(1.0 / fps)
        return serializer
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def replay_title(scenario: Scenario, run: int | None = None) -> str:
    """What the replay is of, in words: ``"circle R = 2 m, computed torque λ = 2 1/s, run 1"``."""
    traj = scenario.trajectory
    words = [str(traj.kind).replace("_", " ")]
    radius = getattr(traj, "radius", None)
    waypoints = getattr(traj, "waypoints", None)
    if radius is not None:
        words[0] += f" R = {float(radius):g} m"
    elif waypoints is not None:
        words[0] += f" ({len(waypoints)} waypoints)"
    controller = str(getattr(scenario.controller, "kind", "") or "").replace("_", " ")
    lam = scenario.controller.ideal_lambda()
    words.append(" ".join(w for w in (controller, f"λ = {float(lam):g} 1/s" if lam is not None else "") if w))
    if run is not None:
        words.append(f"run {int(run)}")
    return ", ".join(w for w in words if w)


def _json_numbers(a: np.ndarray) -> str:
    """A JSON array of ``a`` (6 significant digits; NaN and infinities as null: a gap)."""
    return "[" + ",".join(f"{v:.6g}" if math.isfinite(v) else "null" for v in np.asarray(a, np.float64).tolist()) + "]"


def replay_charts(result: SimulationResult, pins: Sequence[ExportPin] = ()) -> list[dict[str, object]]:
    """The replay's charts, in the lab's order: each one's title, y label, x and y ranges, series
    (label, colour, width, dash) and data (``(t, y_1, ...)`` on one time axis), as the lab's
    charts draw them (:class:`app.panels.plots.PlotsPanel`): the run's series that are not one gap,
    then each pinned run's series of :data:`~app.views.charts.PIN_SERIES` in its hue family."""
    specs = {spec.key: spec for spec in chart_table.PLOTS}
    order = [k for k in DISPLAY_ORDER if k in specs] + [k for k in specs if k not in DISPLAY_ORDER]
    data = simplified_plot_data(result)
    theirs = [(pin, simplified_plot_data(pin.result)) for pin in pins]
    duration = max([data.duration] + [d.duration for _, d in theirs])
    charts: list[dict[str, object]] = []
    for key in order:
        spec = specs[key]
        arrays = data.series[key]
        drawn = [i for i, y in enumerate(arrays[1:]) if np.isfinite(y).any()] or [0]
        series = [spec.series[i] for i in drawn]
        labels = [s.label for s in series]
        runs = [(arrays[0],) + tuple(arrays[1 + i] for i in drawn)]
        for pin, pdata in theirs:
            wanted = PIN_SERIES.get(key, ())
            other = pdata.series.get(key)
            if not wanted or other is None:
                continue
            runs.append((other[0],) + tuple(other[1 + i] for i in wanted))
            for i in wanted:
                s = spec.series[i].styled(pin.slot)
                series.append(s)
                labels.append(pin_series_label(s, pin.label))
        merged = merge_on_union(runs)
        charts.append(
            {
                "key": key,
                "title": spec.title,
                "y_label": spec.y_label,
                "x": [0.0, max(duration, 1e-9)],
                "y": list(y_range(merged[1:], spec.min_span, spec.nonneg)),
                "series": [
                    {"label": label, "stroke": s.color, "width": s.width, "dash": list(s.pattern) if s.dash else None}
                    for s, label in zip(series, labels)
                ],
                "data": merged,
            }
        )
    return charts


def _charts_json(charts: list[dict[str, object]]) -> str:
    """The charts as one JavaScript literal (the data arrays written compactly)."""
    parts = []
    for chart in charts:
        meta = {k: v for k, v in chart.items() if k != "data"}
        arrays = chart["data"]
        assert isinstance(arrays, tuple)
        data = "[" + ",".join(_json_numbers(a) for a in arrays) + "]"
        parts.append(json.dumps(meta, ensure_ascii=False)[:-1] + ',"data":' + data + "}")
    return "[" + ",".join(parts) + "]"


def _swatch(color: str, style: str = "solid", width: int = 4) -> str:
    return (
        f'<span style="display:inline-block;width:28px;height:0;border-top:{width}px {style} {color};'
        f'vertical-align:middle;margin-right:8px"></span>'
    )


def _heading(title: str, status: str, pins: Sequence[ExportPin]) -> str:
    """The page's heading: the run, its status, and what the 3D view's colours mean."""
    rows = [
        (_swatch(DESIRED_HEX, "dashed"), "desired path r<sub>d</sub>(t)"),
        (_swatch(RUN_HUES_HEX[0]), "actual path of the mass centre c(t): this run"),
        (_swatch(ERROR_HEX, width=3), "error e = r<sub>d</sub> − c"),
    ] + [(_swatch(hex_of(run_hue(p.slot)), width=3), f"pinned: {html.escape(p.label)}") for p in pins]
    legend = "".join(f'<div class="wmr-legend-row">{sw}{text}</div>' for sw, text in rows)
    return (
        '<header id="wmr-title"><h1>Replay: ' + html.escape(title) + "</h1>"
        f'<div class="wmr-status">{html.escape(status)}</div>'
        f'<div class="wmr-legend">{legend}</div></header>'
    )


# The marker follows the player's time: viser's playback bar is a slider (role="slider") whose
# aria-valuenow is the time in seconds; polling it each animation frame needs no hook into the player.
_OVERLAY = """
<style>__UPLOT_CSS__</style>
<style>
#wmr-title{position:fixed;left:12px;top:12px;z-index:1000;max-width:calc(100vw - min(42vw,640px) - 48px);
 width:fit-content;box-sizing:border-box;background:rgba(255,255,255,.96);border:1px solid #ccc;border-radius:6px;padding:6px 10px;
 font:14px system-ui,sans-serif;color:#1a1a1a;box-shadow:0 2px 8px rgba(0,0,0,.15)}
#wmr-title h1{font-size:20px;margin:0 0 2px;font-weight:600}
#wmr-title .wmr-status{font-size:14px;margin-bottom:4px}
#wmr-title .wmr-legend-row{white-space:nowrap;line-height:1.5}
#wmr-charts{position:fixed;right:12px;top:12px;width:min(42vw,640px);z-index:1000;background:#fff;
 border:1px solid #ccc;border-radius:6px;box-shadow:0 2px 8px rgba(0,0,0,.2);
 max-height:calc(100vh - 110px);display:flex;flex-direction:column;font-family:system-ui,sans-serif}
#wmr-charts-head{font:14px system-ui,sans-serif;padding:4px 8px;cursor:pointer;user-select:none;
 border-bottom:1px solid #eee}
#wmr-charts-body{overflow-y:auto;padding:4px 4px 8px}
#wmr-charts .wmr-chart{position:relative;margin:6px 0 10px}
#wmr-charts .u-title{font-size:__TITLE_PX__px;font-weight:600}
#wmr-charts .u-legend{font-size:__TICK_PX__px}
#wmr-charts .u-legend .u-marker{width:1.4em}
@media (max-width:700px){
 #wmr-title{max-width:calc(100vw - 24px);padding:4px 8px}
 #wmr-title h1{font-size:16px}
 #wmr-title .wmr-legend{display:none}
 #wmr-charts{left:8px;right:8px;width:auto;top:auto;bottom:72px;max-height:48vh}
}
</style>
<div id="wmr-charts" role="region" aria-label="charts of the run">
 <div id="wmr-charts-head" role="button" tabindex="0"
  onclick="var b=document.getElementById('wmr-charts-body');b.style.display=b.style.display==='none'?'':'none'">
  Charts (click to hide/show; drag across a chart to zoom in time, double-click to zoom out)</div>
 <div id="wmr-charts-body"></div>
</div>
<script>__UPLOT_JS__</script>
<script>
(function () {
  var charts = __CHARTS__;
  var tEnd = __T_END__;
  var TICK = "__TICK_PX__px system-ui, sans-serif", LABEL = "bold __LABEL_PX__px system-ui, sans-serif";
  var body = document.getElementById("wmr-charts-body");
  // the y axis as wide as its longest tick label (never clipped), as uPlot's axis-autosize demo
  function axisSize(u, values, axisIdx, cycleNum) {
    var axis = u.axes[axisIdx];
    if (cycleNum > 1) return axis._size;
    var size = axis.ticks.size + axis.gap, longest = "";
    (values || []).forEach(function (v) { if (String(v).length > longest.length) longest = String(v); });
    if (longest) { u.ctx.font = axis.font[0]; size += u.ctx.measureText(longest).width / (window.devicePixelRatio || 1); }
    return Math.ceil(size) + 4;
  }
  function width() { return Math.max(body.clientWidth - 12, 240); }
  var plots = [], markers = [];
  charts.forEach(function (c) {
    var el = document.createElement("div");
    el.className = "wmr-chart";
    el.dataset.key = c.key;
    body.appendChild(el);
    var series = [{label: "__TIME_LABEL__"}].concat(c.series.map(function (s) {
      var out = {label: s.label, stroke: s.stroke, width: s.width, points: {show: false}};
      if (s.dash) out.dash = s.dash;
      return out;
    }));
    var opts = {
      title: c.title, width: width(), height: 230, series: series,
      scales: {x: {time: false, range: c.x}, y: {range: c.y}},
      axes: [
        {label: "__TIME_LABEL__", font: TICK, labelFont: LABEL, labelSize: 22, size: 34},
        {label: c.y_label, font: TICK, labelFont: LABEL, labelSize: 22, size: axisSize, incrs: __Y_INCRS__}
      ],
      legend: {show: true, live: false},
      padding: [12, 16, 0, 0]
    };
    var u = new uPlot(opts, c.data, el);
    var m = document.createElement("div");
    m.className = "wmr-time-marker";
    m.style.cssText = "position:absolute;top:0;bottom:0;width:2px;margin-left:-1px;background:#e03131;pointer-events:none;left:0px";
    u.over.appendChild(m);
    plots.push(u); markers.push(m);
  });
  window.__wmrCharts = plots;
  window.addEventListener("resize", function () { plots.forEach(function (u) { u.setSize({width: width(), height: 230}); }); });
  window.__wmrTime = 0;
  function playerTime() {
    var sliders = document.querySelectorAll('[role="slider"]');
    for (var i = 0; i < sliders.length; i++) {
      var max = parseFloat(sliders[i].getAttribute("aria-valuemax"));
      var now = parseFloat(sliders[i].getAttribute("aria-valuenow"));
      if (isFinite(max) && isFinite(now) && Math.abs(max - tEnd) < 0.5) return now;
    }
    return null;
  }
  function tick() {
    var t = playerTime();
    if (t !== null) window.__wmrTime = t;
    plots.forEach(function (u, k) {
      var x = u.valToPos(Math.min(Math.max(window.__wmrTime, 0), tEnd), "x");
      var m = markers[k];
      m.style.left = x + "px";
      m.style.display = (x >= 0 && x <= u.over.clientWidth) ? "" : "none";
    });
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
</script>
"""


def _vendored(name: str) -> str:
    """A vendored uPlot file's text (``</`` escaped, so that it cannot end its ``<script>``)."""
    return (UPLOT_DIR / name).read_text(encoding="utf-8").replace("</", "<\\/")


def charts_overlay(charts: list[dict[str, object]], t_end: float) -> str:
    """The HTML (uPlot, its stylesheet and the charts' script) that shows ``charts`` over the player;
    ``t_end``: the player's duration [s] (which slider is the player's, where the marker stops)."""
    subs = {
        "__UPLOT_CSS__": _vendored("uPlot.min.css"),
        "__TITLE_PX__": str(TITLE_PX),
        "__TICK_PX__": str(TICK_PX),
        "__LABEL_PX__": str(LABEL_PX),
        "__TIME_LABEL__": TIME_LABEL,
        "__Y_INCRS__": json.dumps(list(Y_INCRS)),
        "__T_END__": repr(float(t_end)),
    }
    out = _OVERLAY
    for k, v in subs.items():
        out = out.replace(k, v)
    # the big ones last, so that nothing inside them is taken for a placeholder
    out = out.replace("__CHARTS__", _charts_json(charts).replace("</", "<\\/"))
    return out.replace("__UPLOT_JS__", _vendored("uPlot.iife.min.js"))


def replay_html(
    result: SimulationResult,
    fps: float = REPLAY_FPS,
    *,
    pins: Sequence[ExportPin] = (),
    run: int | None = None,
) -> str:
    """One self-contained HTML page that replays the run offline from disk, the pinned runs
    ``pins`` beside it, titled after the run (number ``run``)."""
    with _RECORD_LOCK:
        serializer = record_replay(result, fps, pins)
    page = serializer.as_html()
    title = replay_title(result.scenario, run)
    full = title + (" with " + "; ".join(f"pinned {p.label}" for p in pins) if pins else "")
    tag = f"<title>Replay: {html.escape(full)}</title>"
    page, n = re.subn(r"<title>.*?</title>", tag, page, count=1, flags=re.S)
    if not n:
        page = page.replace("<head>", "<head>" + tag, 1)
    from ..views.status import run_report

    overlay = _heading(title, "Status: " + run_report(result).headline, pins) + charts_overlay(
        replay_charts(result, pins), playback_track(result).duration
    )
    head, sep, tail = page.rpartition("</body>")
    return head + overlay + sep + tail if sep else page + overlay
