"""The Export folder through a real Session (tests/app_fakes.FakeClient, the real simulate): every
button hands over a file that opens or decodes, the heavy ones off the GUI thread on the one
low-priority export queue, one at a time; a missing extra is a button that says what to install
and a notification, never a crash; two tabs running the same scenario get different file names."""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import cast

import numpy as np
import pytest
import viser
from PIL import Image

import app.exports as exports
from app.exports.queue import export_queue
from app.panels.export import DOWNLOADS, ExportPanel
from app.tab.session import PublishedRun, Session
from tests.app_fakes import FakeClient
from tests.helpers import wait_for
from wmr_core import Scenario
from wmr_core import io as wio

#: Seconds an export of a short run may take on a busy machine before a test fails.
EXPORT_DEADLINE_S = 120.0


@pytest.fixture()
def tab(session, short_scenario) -> tuple[Session, FakeClient]:
    """One tab: a real Session on the short default scenario, its first run on screen."""
    return session(short_scenario)


def on_screen(session: Session) -> PublishedRun:
    """The run on screen (every test waits for the first one)."""
    assert session.current is not None
    return session.current


def press(session: Session, what: str) -> None:
    """What a click on the export button ``what`` does: its callbacks, on the calling (GUI) thread."""
    button = session.panel(ExportPanel).buttons[what]
    for cb in list(button._impl.update_cb):
        cb(cast(viser.GuiEvent, None))  # the export callbacks do not read the event


def _downloaded(client: FakeClient, n: int, what: str) -> tuple[str, bytes]:
    wait_for(lambda: len(client.downloads) >= n, EXPORT_DEADLINE_S, f"the {what} download")
    return client.downloads[n - 1]


def hold_until(started: str, release: str, timeout: float) -> None:
    """A job for the export worker: say it started (the file ``started``), then wait until the file
    ``release`` exists (files, because the worker is another process) or ``timeout`` s pass."""
    Path(started).touch()
    wait_for(Path(release).exists, timeout, "the test to release the queue", 0.01, fail=False)


@contextlib.contextmanager
def blocked_queue(tmp_path: Path) -> Iterator[None]:
    """The export queue busy with a holding job for the body of the ``with``; released after it."""
    started, release = tmp_path / "hold-started", tmp_path / "hold-release"
    future = export_queue().submit(hold_until, str(started), str(release), EXPORT_DEADLINE_S)
    try:
        wait_for(started.exists, EXPORT_DEADLINE_S, "the export worker to take the holding job")
        yield
    finally:
        release.touch()
    future.result(EXPORT_DEADLINE_S)


# -- what each file holds -----------------------------------------------------------------------
def _check_html(data: bytes, session: Session) -> None:
    page = data.decode()
    embed = re.search(r'window\.__VISER_EMBED_DATA__="([A-Za-z0-9+/=]+)"', page)
    assert embed is not None, "no viser recording embedded in the replay"
    assert len(base64.b64decode(embed.group(1))) > 1000  # a recorded scene, not an empty one
    # the charts: the vendored uPlot inlined, one chart per plot (tests/test_export_replay.py reads them)
    assert "new uPlot(" in page and 'id="wmr-charts-body"' in page, "no uPlot charts in the replay"
    assert "window.__wmrCharts" in page


def _gif_frames(data: bytes) -> list[np.ndarray]:
    im = Image.open(io.BytesIO(data))
    frames = []
    for k in range(getattr(im, "n_frames", 1)):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")))
    return frames


def _mp4_frames(data: bytes) -> list[np.ndarray]:
    import imageio_ffmpeg  # type: ignore[import-untyped]  # no type information shipped

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.mp4")
        with open(path, "wb") as f:
            f.write(data)
        reader = imageio_ffmpeg.read_frames(path)
        width, height = next(reader)["size"]
        return [np.frombuffer(b, dtype=np.uint8).reshape(height, width, 3) for b in reader]


def _check_video(frames: list[np.ndarray]) -> None:
    assert len(frames) > 1
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).sum() > 0  # the robot moved


def _check_file(what: str, name: str, data: bytes, session: Session) -> None:
    """``data`` opens as the format of export ``what`` and shows the run on screen."""
    result = on_screen(session).result
    if what == "html":
        assert name.endswith(".html")
        _check_html(data, session)
    elif what == "gif":
        assert name.endswith(".gif")
        _check_video(_gif_frames(data))
    elif what == "mp4":
        assert name.endswith(".mp4")
        _check_video(_mp4_frames(data))
    elif what == "png":
        assert name.endswith("-plots.png")
        im = Image.open(io.BytesIO(data))
        im.verify()
        assert im.size[0] > 600 and im.size[1] > 400
    elif what == "svg":
        assert name.endswith("-plots.svg")
        assert ET.fromstring(data).tag.endswith("svg")
    elif what == "csv":
        rows = [line for line in data.decode().splitlines() if not line.startswith("#")]
        assert rows[0].split(",") == list(wio.RESULT_COLUMNS) and len(rows) == len(result.t) + 1
    elif what == "json":
        doc = json.loads(data)
        assert Scenario.model_validate(doc["scenario"]) == result.scenario
        assert doc["summary"]["status"] == result.status and len(doc["series"]["t"]) == len(result.t)
    elif what == "plots":
        assert data.decode().splitlines()[0].startswith("t [s],")
    elif what == "scenario":
        assert wio.scenario_from_json(data) == session.form.scenario()
    else:
        raise AssertionError(f"no check for export {what!r}")


# -- every button ---------------------------------------------------------------------------------
@pytest.mark.parametrize("what", [what for _label, what, _icon in DOWNLOADS])
def test_each_export_button_hands_over_a_file_that_decodes(tab, what):
    session, client = tab
    if exports.missing_extra(what):
        pytest.skip(f"needs the media extra for {what}")
    press(session, what)
    name, data = _downloaded(client, 1, what)
    assert name.startswith(exports.run_stem(on_screen(session).scenario)) or what == "scenario"
    _check_file(what, name, data, session)
    assert session.notifications == []


@pytest.mark.parametrize("what", sorted(exports.HEAVY))
def test_a_heavy_export_runs_off_the_gui_thread(tab, what, tmp_path):
    """The click returns while the export queue is still busy; the file arrives after, made by the
    export worker (a process of its own), not by the thread that pressed the button."""
    session, client = tab
    if exports.missing_extra(what):
        pytest.skip(f"needs the media extra for {what}")
    with blocked_queue(tmp_path):
        press(session, what)  # returns at once: the export waits its turn behind the holding job
        assert client.downloads == []
    name, data = _downloaded(client, 1, what)
    assert export_queue().spans[-1].pid != os.getpid()
    _check_file(what, name, data, session)


def test_the_pinned_runs_reach_the_exports(tab, monkeypatch):
    """Pin run, then Export: the session hands its pins (label, slot, run) to the exporter, and the
    replay names them (the GIF and the charts take the same records, tests/test_export_files.py)."""
    session, client = tab
    session.pin_run()
    [pinned] = session.pinned()
    handed: list[tuple[exports.ExportPin, ...]] = []
    deliver = exports.deliver

    def spy(*args, **kwargs):
        handed.append(tuple(kwargs.get("pins", ())))
        return deliver(*args, **kwargs)

    monkeypatch.setattr(exports, "deliver", spy)
    press(session, "html")
    [pins] = handed
    assert [(p.label, p.slot) for p in pins] == [(pinned.label, pinned.slot)]
    assert pins[0].result is pinned.view.result
    name, data = _downloaded(client, 1, "html")
    page = data.decode()
    assert f"pinned: {pinned.label}" in page and f"pinned {pinned.label}" in page.split("</title>")[0]


# -- a missing extra ------------------------------------------------------------------------------
def test_a_missing_extra_is_a_button_that_says_what_to_install_and_a_notification(session, short_scenario, monkeypatch):
    hint = f"MP4 needs imageio-ffmpeg: {exports.MEDIA_HINT}"
    monkeypatch.setattr(exports, "missing_extra", lambda what: hint if what == "mp4" else None)
    tab, client = session(short_scenario)
    panel = tab.panel(ExportPanel)
    button = panel.buttons["mp4"]
    assert "needs the media extra" in button.label and button.disabled and button.hint == hint
    assert not panel.buttons["gif"].disabled and "install" not in panel.buttons["gif"].label
    press(tab, "mp4")  # a click that still gets through (an old page) is one notification
    title, body = tab.notifications[-1]
    assert exports.MEDIA_HINT in body and "imageio-ffmpeg" in body
    assert client.downloads == []
    press(tab, "gif")  # the others still work
    _check_file("gif", *_downloaded(client, 1, "gif"), tab)


# -- the export queue -----------------------------------------------------------------------------
def test_the_export_queue_runs_one_export_at_a_time_at_a_lower_priority(tab, tmp_path):
    session, client = tab
    queue = export_queue()
    with blocked_queue(tmp_path):  # both requests are queued before either starts
        press(session, "gif")
        press(session, "html")
        assert queue.pending == 2  # the holding job runs, the two exports wait
    names = [name for name, _ in (_downloaded(client, 1, "gif"), _downloaded(client, 2, "html"))]
    assert names[0].endswith(".gif") and names[1].endswith(".html")  # in the order asked
    first, second = list(queue.spans)[-2:]
    assert second.start >= first.end  # the second starts after the first ends
    gui_nice = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert first.nice is not None and second.nice is not None
    assert first.nice > gui_nice and second.nice > gui_nice  # below the GUI's and the simulations' priority
    assert first.pid == second.pid != os.getpid()  # one worker, outside the server's process


def test_the_export_worker_comes_back_after_it_died():
    """A worker that dies fails the job it ran (the session notifies "Export failed"); the next
    job gets a new worker."""
    from concurrent.futures.process import BrokenProcessPool

    from app.exports.queue import ExportQueue

    queue = ExportQueue()
    try:
        with pytest.raises(BrokenProcessPool):
            queue.submit(os._exit, 3).result(EXPORT_DEADLINE_S)
        assert queue.submit(os.getpid).result(EXPORT_DEADLINE_S) != os.getpid()
    finally:
        queue.stop()


def test_a_worker_process_that_cannot_start_leaves_exports_on_a_thread():
    """``spawn`` re-imports the main module; a server run from a script on stdin has none, so the
    worker cannot start: the queue says so once and runs the exports on its thread instead."""
    script = (
        "import os\n"
        "from app.exports import export_run\n"
        "from app.exports.queue import ExportQueue\n"
        "from wmr_core import Scenario, simulate\n"
        "q = ExportQueue()\n"
        "f = q.submit(export_run, 'gif', simulate(Scenario(duration=0.5)), 1)\n"
        "print(f.result(120).name, q.processes, q.spans[-1].pid == os.getpid())\n"
    )
    proc = subprocess.run(
        [sys.executable, "-"], input=script, capture_output=True, text=True, timeout=EXPORT_DEADLINE_S
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["circle-R2-lam2-run1.gif", "False", "True"]
    assert "exports run on a thread" in proc.stderr


# -- file names -----------------------------------------------------------------------------------
def test_two_tabs_running_the_same_scenario_get_different_file_names(other_viser_server, session, short_scenario):
    # The second tab's fake client sits on a server of its own: a fake client shares its server's
    # scene, and two tabs in one browser each have their own (the client ids differ either way).
    a, client_a = session(short_scenario)
    b, client_b = session(short_scenario, server=other_viser_server)
    assert on_screen(a).scenario == on_screen(b).scenario and on_screen(a).n == on_screen(b).n
    for tab in (a, b):
        for what in ("csv", "scenario"):
            press(tab, what)
    (csv_a, data_a), (scen_a, _) = client_a.downloads
    (csv_b, data_b), (scen_b, _) = client_b.downloads
    assert data_a == data_b  # the same run ...
    assert csv_a != csv_b and scen_a != scen_b  # ... under two names
    for tab, name in ((a, csv_a), (b, csv_b)):  # readable: what the run is, its tab, its number
        assert name == f"{exports.run_stem(on_screen(tab).scenario)}-tab{tab.id}-run{on_screen(tab).n}.csv"
    assert re.fullmatch(r"circle-R[0-9p]+-lam[0-9p]+-tab\d+-run\d+\.csv", csv_a)


def test_an_exported_scenario_uploaded_in_another_tab_reproduces_the_run_bit_for_bit(other_viser_server, session):
    """The round trip through the GUI: export the scenario from one tab, upload it into a fresh
    tab (which starts from another scenario), and the recorded series are identical."""
    from wmr_core import SplineTrajectory, TrackingController

    scenario = Scenario(duration=2.0, trajectory=SplineTrajectory(), controller=TrackingController(lam=3.5))
    first, _ = session(scenario)
    second, _ = session(Scenario(duration=1.0), server=other_viser_server)
    data = exports.export_run("scenario", on_screen(first).result, 1).data
    runs_before = second.run_count
    second.upload("exported.json", data)
    assert wait_for(lambda: second.run_count > runs_before and second.wait_idle(0.1), 60, "the uploaded run")
    mine, theirs = on_screen(first).result, on_screen(second).result
    assert on_screen(second).scenario == on_screen(first).scenario
    assert np.array_equal(theirs.t, mine.t)
    assert np.array_equal(theirs.state, mine.state) and np.array_equal(theirs.tau, mine.tau)
