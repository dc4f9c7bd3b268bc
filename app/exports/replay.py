"""A standalone HTML replay of a run: viser's own player, the lab's 3D scene, and the charts.

The run is drawn with the lab's scene code (:class:`app.scene.SceneView`) into a throwaway
``ViserServer`` on port 0 that no browser ever joins, while viser's ``StateSerializer`` records the
broadcast scene: the geometry and paths once, then one pose update per frame with
``insert_sleep(1/fps)`` between frames. ``as_html()`` embeds the recording in the client page the
viser wheel ships (play/pause, scrub, speed and loop are that player's). GUI messages are not
recorded, so the charts travel as a PNG (matplotlib where installed, else a Pillow drawing) with a
small script that moves a time marker over them, following the player's time slider.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import math
import threading

import numpy as np
import viser

from wmr_core import SimulationResult

from ..panels.plots import PLOTS, plot_series
from ..scene import SceneView
from ..view import path_data_from_result, playback_track
from .charts import ChartLayout, available, chart_png_with_layout

__all__ = ["REPLAY_FPS", "ERROR_RGB", "record_replay", "replay_html", "charts_overlay"]

REPLAY_FPS = 30.0
ERROR_RGB = (220, 30, 30)  # the error segment from c to r_d(t)

# One throwaway server at a time: each binds a port and starts threads.
_RECORD_LOCK = threading.Lock()


def _camera(server: viser.ViserServer, center: tuple[float, float], extent: float) -> None:
    """Look down at the paths from the south, high enough to see all of them."""
    cx, cy = center
    dist = 0.9 * extent + 1.5
    server.initial_camera.look_at = (cx, cy, 0.0)
    server.initial_camera.position = (cx, cy - 0.6 * dist, 0.9 * dist)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def record_replay(result: SimulationResult, fps: float = REPLAY_FPS) -> viser.infra.StateSerializer:
    """Record the run's scene at ``fps`` frames per second; returns the filled serializer."""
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


def _pillow_charts(result: SimulationResult, width: int = 980, height: int = 600) -> tuple[bytes, ChartLayout]:
    """The charts drawn with Pillow alone (the base install): each plot's series in its colour, its title."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    t_end = float(result.t[-1]) if len(result.t) else 1.0
    cols, rows = 2, (len(PLOTS) + 1) // 2
    boxes = []
    for k, spec in enumerate(PLOTS):
        gx, gy = (k % cols) * width / cols, (k // cols) * height / rows
        x0, x1, y0, y1 = gx + 40, gx + width / cols - 10, gy + 24, gy + height / rows - 24
        draw.rectangle([x0, y0, x1, y1], outline=(160, 160, 160))
        draw.text((x0, gy + 6), spec.title, fill=(20, 20, 20))
        draw.text((x0, y1 + 6), f"t [s]  0 .. {t_end:g}", fill=(60, 60, 60))
        arrays = plot_series(result, spec)
        ys = np.concatenate([a[np.isfinite(a)] for a in arrays[1:]] + [np.zeros(1)])
        lo, hi = float(ys.min()), float(ys.max())
        hi = hi if hi > lo else lo + 1.0
        for s, y in zip(spec.series, arrays[1:]):
            ok = np.isfinite(y)
            px = x0 + arrays[0][ok] / max(t_end, 1e-9) * (x1 - x0)
            py = y1 - (y[ok] - lo) / (hi - lo) * (y1 - y0)
            if ok.sum() >= 2:
                draw.line(list(zip(px.tolist(), py.tolist())), fill=s.color, width=2)
        boxes.append((x0 / width, x1 / width, y0 / height, y1 / height))
    buffer = io.BytesIO()
    img.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue(), ChartLayout(tuple(boxes), t_end)


# The marker follows the player's time: viser's playback bar is a slider (role="slider") whose
# aria-valuenow is the time in seconds; polling it each animation frame needs no hook into the player.
_MARKER_SCRIPT = """
<div id="wmr-charts" style="position:fixed;right:12px;top:12px;width:min(36vw,560px);z-index:1000;
 background:#fff;border:1px solid #ccc;border-radius:6px;box-shadow:0 2px 8px rgba(0,0,0,.2)">
 <div style="font:12px sans-serif;padding:2px 6px;cursor:pointer;user-select:none"
  onclick="var b=document.getElementById('wmr-charts-body');b.style.display=b.style.display==='none'?'':'none'">
  Charts (click to hide/show)</div>
 <div id="wmr-charts-body" style="position:relative">
  <img id="wmr-charts-img" alt="charts of the run" src="data:image/png;base64,__PNG__" style="width:100%;display:block">
 </div>
</div>
<script>
(function () {
  var layout = __LAYOUT__;
  var body = document.getElementById("wmr-charts-body");
  var markers = layout.axes.map(function (box) {
    var m = document.createElement("div");
    m.className = "wmr-time-marker";
    m.style.cssText = "position:absolute;width:2px;background:#e03131;pointer-events:none;" +
      "top:" + (100 * box[2]) + "%;height:" + (100 * (box[3] - box[2])) + "%";
    body.appendChild(m);
    return m;
  });
  window.__wmrTime = 0;
  function playerTime() {
    var sliders = document.querySelectorAll('[role="slider"]');
    for (var i = 0; i < sliders.length; i++) {
      var max = parseFloat(sliders[i].getAttribute("aria-valuemax"));
      var now = parseFloat(sliders[i].getAttribute("aria-valuenow"));
      if (isFinite(max) && isFinite(now) && Math.abs(max - layout.t_end) < 0.5) return now;
    }
    return null;
  }
  function tick() {
    var t = playerTime();
    if (t !== null) window.__wmrTime = t;
    var f = Math.min(Math.max(window.__wmrTime / Math.max(layout.t_end, 1e-9), 0), 1);
    markers.forEach(function (m, k) {
      var box = layout.axes[k];
      m.style.left = (100 * (box[0] + f * (box[1] - box[0]))) + "%";
    });
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
</script>
"""


def charts_overlay(png: bytes, layout: ChartLayout) -> str:
    """The HTML (an image and the marker script) that shows the charts over the player."""
    data = json.dumps({"axes": [list(b) for b in layout.axes], "t_end": layout.t_end})
    return _MARKER_SCRIPT.replace("__PNG__", base64.b64encode(png).decode("ascii")).replace("__LAYOUT__", data)


def replay_html(result: SimulationResult, fps: float = REPLAY_FPS) -> str:
    """One self-contained HTML page that replays the run offline from disk (about 1 MB for 20 s)."""
    with _RECORD_LOCK:
        serializer = record_replay(result, fps)
    page = serializer.as_html()
    png, layout = chart_png_with_layout(result) if available() else _pillow_charts(result)
    overlay = charts_overlay(png, layout)
    head, sep, tail = page.rpartition("</body>")
    return head + overlay + sep + tail if sep else page + overlay
