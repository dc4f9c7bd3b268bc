"""Exports that stand on their own: CSV with its header block and decimation, JSON, file names,
the round trip of an exported scenario, GIF/MP4 decoded, PNG/SVG charts, the CLI's --out formats."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.exports import ExportPin, export_run, missing_extra, run_file_name
from app.exports.charts import pin_series_label
from app.exports.names import run_stem
from app.exports.replay import UPLOT_VERSION, charts_overlay, replay_charts
from app.exports.video import VideoSpec, frame_times, legend_entries, render_frames, render_video
from app.views.charts import PIN_SERIES, PLOTS, TIME_LABEL
from app.views.colors import DESIRED, ERROR, RUN_HUES, series_hex
from wmr_core import Scenario, simulate
from wmr_core import io as wio
from wmr_core.trajectories import CircleTrajectory, LineTrajectory

#: The lab's console script, beside this interpreter in the venv (what ``make`` installs).
WMR_LAB = str(Path(sys.executable).parent / "wmr-lab")


@pytest.fixture(scope="module")
def run():
    return simulate(Scenario(duration=2.0))


@pytest.fixture(scope="module")
def pin(run):
    """The short run at λ = 0.5, pinned beside it (slot 1) as the session hands it to the exports."""
    slow = run.scenario.model_copy(update={"controller": run.scenario.controller.model_copy(update={"lam": 0.5})})
    return ExportPin("λ = 0.5", 1, simulate(slow).lean())


def _rows(text: str) -> tuple[list[str], list[list[str]]]:
    comments = [line for line in text.splitlines() if line.startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(line for line in text.splitlines() if not line.startswith("#")))))
    return comments, rows


# -- CSV and JSON ---------------------------------------------------------------------------------
def test_csv_header_block_gives_version_scenario_and_units(run):
    comments, rows = _rows(wio.result_to_csv(run))
    assert tuple(rows[0]) == wio.RESULT_COLUMNS  # the column names are unchanged
    assert comments[0].startswith("# wmr-lab ")
    scenario_line = next(c for c in comments if c.startswith("# scenario: "))
    assert Scenario.model_validate_json(scenario_line.removeprefix("# scenario: ")) == run.scenario
    units = next(c for c in comments if c.startswith("# units: ")).removeprefix("# units: ").split(",")
    assert [u.split(" [")[0] for u in units] == list(wio.RESULT_COLUMNS)
    assert dict(u.split(" [") for u in units)["tau_f"] == "N m]" and "t [s]" in units


def test_csv_decimation_every_k_and_by_rate(run):
    n = len(run.t)
    _, rows = _rows(wio.result_to_csv(run, step=10))
    table = np.array(rows[1:], dtype=float)
    assert len(table) == len(range(0, n, 10)) + (0 if (n - 1) % 10 == 0 else 1)
    assert table[:, 0] == pytest.approx(np.r_[run.t[::10], [] if (n - 1) % 10 == 0 else [run.t[-1]]])
    assert table[-1, 0] == pytest.approx(run.t[-1])  # the end of the run is kept
    dt = float(run.t[1] - run.t[0])
    assert wio.decimation_step(run, rate_hz=100.0) == round(1 / (100.0 * dt))
    assert wio.decimation_step(run, every=3) == 3 and wio.decimation_step(run) == 1
    for kwargs, field in (({"every": 0}, "--every"), ({"rate_hz": -1.0}, "--rate-out")):
        with pytest.raises(ValueError, match=field):
            wio.decimation_step(run, **kwargs)


def test_json_has_scenario_summary_and_series(run):
    doc = json.loads(export_run("json", run, 1).data)
    assert Scenario.model_validate(doc["scenario"]) == run.scenario
    assert doc["summary"]["status"] == run.status
    assert set(doc["series"]) == set(wio.RESULT_COLUMNS)


# -- names ----------------------------------------------------------------------------------------
def test_file_names_say_what_the_run_is():
    sc = Scenario(trajectory=CircleTrajectory(radius=2.0))
    assert run_file_name(sc, 3, ".csv") == "circle-R2-lam2-run3.csv"
    assert run_stem(Scenario(trajectory=LineTrajectory())).startswith("line-lam2")
    assert run_stem(sc.model_copy(update={"controller": sc.controller.model_copy(update={"lam": 0.5})}), 1).endswith(
        "lam0p5-run1"
    )
    names = {export_run(w, simulate(Scenario(duration=0.2)), n).name for w in ("csv", "json") for n in (1, 2)}
    assert len(names) == 4  # unique per run and format


# -- round trip -----------------------------------------------------------------------------------
def test_exported_scenario_reproduces_the_run_bit_for_bit(run, tmp_path):
    comments, _ = _rows(wio.result_to_csv(run))
    from_csv = wio.scenario_from_json(next(c for c in comments if c.startswith("# scenario: ")).split(": ", 1)[1])
    from_json = wio.scenario_from_json(json.dumps(json.loads(export_run("json", run, 1).data)["scenario"]))
    saved = wio.scenario_from_json(export_run("scenario", run, 1).data)  # what the GUI saves and uploads
    for scenario in (from_csv, from_json, saved):
        again = simulate(scenario)
        assert np.array_equal(again.t, run.t) and np.array_equal(again.state, run.state)
        assert np.array_equal(again.tau, run.tau)
    # the CLI: --scenario file in, JSON out
    path = tmp_path / "s.json"
    path.write_bytes(export_run("scenario", run, 1).data)
    out = tmp_path / "again.json"
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "simulate", str(path), "--out", str(out)], capture_output=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    series = json.loads(out.read_text())["series"]
    assert np.array_equal(np.array(series["x"]), run.state[:, 0])
    assert np.array_equal(np.array(series["tau_f"]), run.tau[:, 0])


# -- video ----------------------------------------------------------------------------------------
def _gif_frames(data: bytes) -> list[np.ndarray]:
    im = Image.open(io.BytesIO(data))
    frames = []
    for k in range(im.n_frames):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")))
    return frames


def test_gif_decodes_with_its_frames_size_and_motion(run):
    fps = 10.0
    data = render_video(run, "gif", VideoSpec(320, 240, fps))
    frames = _gif_frames(data)
    assert len(frames) == len(frame_times(float(run.t[-1]), fps))
    assert frames[0].shape == (240, 320, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).sum() > 0  # the robot moved
    # the tricycle's dark body is drawn in every frame, in another place at the end
    body = np.array((90, 95, 110))
    where = [np.argwhere(np.all(f == body, axis=2)).mean(axis=0) for f in (frames[0], frames[-1])]
    assert np.hypot(*(where[0] - where[1])) > 5


@pytest.mark.skipif(missing_extra("mp4") is not None, reason="needs the media extra (imageio-ffmpeg)")
def test_mp4_decodes_with_its_frames_size_and_motion(run):
    import imageio_ffmpeg

    fps = 30.0
    data = render_video(run, "mp4", VideoSpec(320, 240, fps))
    path = __import__("tempfile").mktemp(suffix=".mp4")
    with open(path, "wb") as f:
        f.write(data)
    reader = imageio_ffmpeg.read_frames(path)
    meta = next(reader)
    frames = [np.frombuffer(b, dtype=np.uint8).reshape(240, 320, 3) for b in reader]
    assert tuple(meta["size"]) == (320, 240)
    assert len(frames) == len(frame_times(float(run.t[-1]), fps))
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1


def test_gif_frames_show_a_legend_and_the_pinned_run(run, pin):
    """A legend band at the bottom of every frame names each colour (the pinned run by what differs),
    each swatch in its colour; the pinned run's path and its moving dot are drawn in its hue."""
    entries = legend_entries(run, (pin,))
    assert [e.text for e in entries] == [
        "desired path r_d(t)",
        "path of c(t): this run, λ = 2",
        "error e = r_d − c",
        "pinned: λ = 0.5",
    ]
    assert [e.color for e in entries] == [DESIRED, RUN_HUES[0], ERROR, RUN_HUES[1]]
    spec = VideoSpec(640, 480)
    frames = [np.asarray(f.convert("RGB")).astype(int) for f in render_frames(run, spec, 5.0, (pin,))]
    bare = np.asarray(next(iter(render_frames(run, spec, 5.0))).convert("RGB")).astype(int)
    for frame in frames:
        # the band's top: the one row of the frame's width in the band's border grey
        top = int(np.nonzero(np.all(frame == np.array((200, 200, 200)), axis=(1, 2)))[0][-1])
        assert top > spec.height * 0.7
        band, scene = frame[top:], frame[:top]
        for e in entries:
            assert np.all(band == np.array(e.color), axis=2).sum() > 40, f"no legend swatch for {e.text!r}"
        dark = np.all(band < 80, axis=2).sum()
        assert dark > 400, "no legend text"  # four entries of 15 px text
        assert np.all(scene == np.array(RUN_HUES[1]), axis=2).sum() > 200, "the pinned run's path is missing"
    assert not np.all(bare == np.array(RUN_HUES[1]), axis=2).any()  # without the pin: none of its hue
    gif = Image.open(io.BytesIO(render_video(run, "gif", VideoSpec(320, 240, 5.0), pins=(pin,))))
    assert gif.n_frames == len(frame_times(float(run.t[-1]), 5.0))


def test_replay_charts_are_uplot_with_the_lab_series_and_the_pins(run, pin, monkeypatch):
    """The replay draws the lab's charts with the vendored uPlot, inlined (no request leaves the
    file): every plot's title and y label, the run's series, each pinned run's series of the lab's
    PIN_SERIES named by what differs in its hue family (the browser test reads them as drawn)."""
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # the base install: no media extra
    charts = replay_charts(run, (pin,))
    by_title = {c["title"]: c for c in charts}
    assert set(by_title) == {spec.title for spec in PLOTS}
    for spec in PLOTS:
        chart = by_title[spec.title]
        assert chart["y_label"] == spec.y_label
        series = chart["series"]
        assert isinstance(series, list)
        labels = [s["label"] for s in series]
        assert labels[0] == spec.series[0].label
        theirs = [pin_series_label(spec.series[i], pin.label) for i in PIN_SERIES.get(spec.key, ())]
        assert [s for s in labels if "λ = 0.5" in s] == theirs
        for i, name in zip(PIN_SERIES.get(spec.key, ()), theirs):
            assert series[labels.index(name)]["stroke"] == series_hex(1, spec.series[i].style or 0)
        data = chart["data"]
        assert isinstance(data, tuple) and len(data) == len(series) + 1
    html = charts_overlay(charts, float(run.t[-1]))
    assert f"uPlot (v{UPLOT_VERSION})" in html and "new uPlot(" in html
    assert "<script src" not in html and "http://" not in html.replace("http://www.w3.org", "")
    assert "λ = 0.5" in html


def test_video_rejects_a_bad_size_in_one_line(run):
    with pytest.raises(ValueError, match=r"video.width: .*64..4096"):
        render_video(run, "gif", VideoSpec(10, 240))


# -- charts ---------------------------------------------------------------------------------------
@pytest.mark.skipif(missing_extra("png") is not None, reason="needs the media extra (matplotlib)")
def test_svg_charts_carry_the_titles_labels_and_colours_of_the_screen(run, pin):
    svg = export_run("svg", run, 1, pins=(pin,)).data.decode()
    for spec in PLOTS:  # the pinned run's series, named by what differs
        for i in PIN_SERIES.get(spec.key, ()):
            assert pin_series_label(spec.series[i], pin.label) in svg
            assert series_hex(1, spec.series[i].style or 0) in svg.lower()
    for spec in PLOTS:
        assert spec.title.replace("&", "&amp;") in svg
        assert spec.y_label in svg
        for s in spec.series:
            assert s.color.lower() in svg.lower()
    assert TIME_LABEL in svg


@pytest.mark.skipif(missing_extra("png") is not None, reason="needs the media extra (matplotlib)")
def test_png_charts_decode_and_show_the_series_colours(run):
    im = np.asarray(Image.open(io.BytesIO(export_run("png", run, 1).data)).convert("RGB"))
    assert im.shape[0] > 400 and im.shape[1] > 600
    for hexcolor in {s.color for spec in PLOTS for s in spec.series}:
        rgb = np.array([int(hexcolor[i : i + 2], 16) for i in (1, 3, 5)])
        assert np.any(np.all(np.abs(im.astype(int) - rgb) <= 8, axis=2)), hexcolor


# -- command line ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["run.gif", "run.html", "run.mp4", "plots.png", "plots.svg"])
def test_cli_out_writes_each_media_format(tmp_path, name):
    fmt = name.rsplit(".", 1)[1]
    proc = subprocess.run(
        [WMR_LAB, "simulate", "--duration", "1", "--out", name],  # the app registers the media writer
        capture_output=True,
        text=True,
        timeout=180,
        cwd=tmp_path,
    )
    missing = missing_extra(fmt)
    if missing:
        assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0 and "media" in proc.stderr
        return
    assert proc.returncode == 0, proc.stderr
    data = (tmp_path / name).read_bytes()
    magic = {"gif": b"GIF8", "png": b"\x89PNG", "html": b"<!", "svg": b"<?xml"}
    if fmt == "mp4":
        assert data[4:8] == b"ftyp"
    else:
        assert data.lstrip()[:4].upper().startswith(magic[fmt].upper()[:2])
    assert "Websocket" not in proc.stdout  # the throwaway server's banner stays out of the summary


def test_cli_missing_extra_is_one_clear_line(monkeypatch, capsys):
    import app.exports as exports
    import app.server.cli as cli
    import wmr_core.cli as core_cli

    monkeypatch.setattr(exports, "missing_extra", lambda what: f"MP4 needs imageio-ffmpeg: {exports.MEDIA_HINT}")
    monkeypatch.setattr(core_cli, "_media_writer", None)  # what app.server.cli registers is undone after the test
    assert cli.main(["simulate", "--duration", "0.2", "--out", "x.mp4"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("wmr-lab: invalid value: --out:") and exports.MEDIA_HINT in err


@pytest.mark.parametrize("name", ["run.html", "run.gif", "plots.png"])
def test_the_library_alone_refuses_media_outputs_in_one_line_naming_the_app(tmp_path, name):
    """``python -m wmr_core`` never imports the app, so the formats it makes are the app's to write."""
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "simulate", "--duration", "0.2", "--out", name],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert "wmr-lab simulate" in proc.stderr and not (tmp_path / name).exists()
    assert "app" not in {m.split(".")[0] for m in _modules_after("import wmr_core.cli")}


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after ``code``."""
    out = subprocess.run(
        [sys.executable, "-c", f"{code}; import sys; print(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return set(out.stdout.split())


def test_cli_csv_decimation_flags(tmp_path):
    out = tmp_path / "r.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "simulate", "--duration", "2", "--rate-out", "100", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    _, rows = _rows(out.read_text())
    assert 200 <= len(rows) - 1 <= 202
