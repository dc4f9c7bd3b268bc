"""The benchmark websocket client (labharness/viser_ws.py) against a small real viser server."""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np
import pytest
import viser
import websockets.asyncio.client
import websockets.exceptions
from hypothesis import given
from hypothesis import strategies as st

from app.tab.session import run_marker
from labharness.viser_ws import ProtocolError, ViserClient, decode_frame, parse_run_marker, summarize_ms
from tests.helpers import wait_for


@pytest.fixture()
def mini_server():
    """A viser server on a free loopback port with per-client GUI: a slider
    ``x`` whose callback, after a short delay, writes ``got <x>`` into the
    read-only text ``echo``; a per-client scene node; a shared text."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    server.gui.add_text("shared", initial_value="hello", disabled=True)
    per_client: dict[int, dict] = {}
    lock = threading.Lock()

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        slider = client.gui.add_slider("x", min=0.0, max=10.0, step=0.001, initial_value=1.0)
        echo = client.gui.add_text("echo", initial_value="", disabled=True)
        node = client.scene.add_line_segments(
            "/mine", points=np.arange(12, dtype=np.float32).reshape(2, 2, 3), colors=(0, 0, 255)
        )

        @slider.on_update
        def _(ev) -> None:
            v = slider.value
            time.sleep(0.05)
            echo.value = f"got {v:g}"

        with lock:
            per_client[client.client_id] = {"slider": slider, "echo": echo, "node": node}

    @server.on_client_disconnect
    def _(client: viser.ClientHandle) -> None:
        with lock:
            per_client.pop(client.client_id, None)

    server.per_client = per_client  # type: ignore[attr-defined]
    try:
        yield server
    finally:
        server.stop()


def _url(server: viser.ViserServer) -> str:
    return f"ws://127.0.0.1:{server.get_port()}"


def run(coro, timeout=15.0):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def test_connect_sees_shared_and_per_client_gui_and_scene(mini_server):
    async def main():
        async with ViserClient(_url(mini_server), resolve_arrays=True) as c:
            assert c.replay_done
            assert c.value("shared") == "hello"
            slider = await c.wait_for_gui("x", timeout=5)
            assert slider.type == "GuiSliderMessage" and slider.value == 1.0
            await c.wait_for_gui("echo", timeout=5)
            await c.wait_until(lambda: any(k[1] == "/mine" for k in c.scene), timeout=5)
            wait_for(lambda: len(mini_server.get_clients()) == 1, 2, "the server to register the client")
            assert c.n_frames > 0 and c.n_bytes > 0
            assert all(f.nbytes > 16 for f in c.frames)
        wait_for(lambda: len(mini_server.get_clients()) == 0, 5, "the client to close cleanly")

    run(main())


def test_binary_buffers_decode_to_the_sent_arrays(mini_server):
    frames = []

    async def main():
        async with ViserClient(_url(mini_server), resolve_arrays=True) as c:
            c.add_frame_listener(lambda info, msgs: frames.extend(msgs))
            await c.wait_until(lambda: any(k[1] == "/mine" for k in c.scene), timeout=5)
            pts = np.linspace(0, 1, 24, dtype=np.float32).reshape(4, 2, 3)
            entry = mini_server.per_client[next(iter(mini_server.per_client))]
            entry["node"].points = pts
            got = await c.wait_until(
                lambda: next(
                    (m for m in frames if m.get("type") == "SceneNodeUpdateMessage" and m.get("name") == "/mine"),
                    None,
                ),
                timeout=5,
            )
            arr = got["updates"]["points"]
            assert isinstance(arr, np.ndarray) and arr.dtype == np.float32
            np.testing.assert_array_equal(arr.reshape(4, 2, 3), pts)

    run(main())


def test_set_value_and_observe_the_echo(mini_server):
    async def main():
        async with ViserClient(_url(mini_server), watch_labels=["echo"]) as c:
            await c.wait_for_gui("x", timeout=5)
            lat = []
            for v in (2.5, 3.25, 7.125):
                t0 = await c.set_value("x", v)
                assert c.value("x") == v
                ev = await c.wait_for_value("echo", lambda s, v=v: s == f"got {v:g}", timeout=5)
                lat.append(ev.t - t0)
            # The callback sleeps 50 ms; the echo cannot arrive sooner.
            assert min(lat) >= 0.045, lat
            assert max(lat) < 2.0, lat
            assert [e.value for e in c.history["echo"]][-3:] == ["got 2.5", "got 3.25", "got 7.125"]
            s = summarize_ms(lat)
            assert s["n"] == 3 and s["p50"] >= 45
            # The server's handle saw the value too.
            entry = next(iter(mini_server.per_client.values()))
            assert entry["slider"].value == 7.125

    run(main())


def test_two_clients_have_separate_per_client_gui(mini_server):
    async def main():
        async with ViserClient(_url(mini_server), name="a") as a, ViserClient(_url(mini_server), name="b") as b:
            ea = await a.wait_for_gui("x", timeout=5)
            eb = await b.wait_for_gui("x", timeout=5)
            assert ea.uuid != eb.uuid
            # Each sees only its own per-client elements (plus the shared one).
            assert eb.uuid not in a.gui and ea.uuid not in b.gui
            assert a.element("shared").uuid == b.element("shared").uuid
            await a.set_value("x", 4.0)
            await a.wait_for_value("echo", lambda s: s == "got 4", timeout=5)
            await b.set_value("x", 6.0)
            await b.wait_for_value("echo", lambda s: s == "got 6", timeout=5)
            await asyncio.sleep(0.2)  # a window for cross-talk to show up (an absence has no event to wait on)
            assert a.value("echo") == "got 4" and b.value("echo") == "got 6"
            # Each client holds its own /mine node, under its own owner scope.
            owners_a = {k[0] for k in a.scene if k[1] == "/mine"}
            owners_b = {k[0] for k in b.scene if k[1] == "/mine"}
            assert len(owners_a) == len(owners_b) == 1 and owners_a != owners_b
            wait_for(lambda: len(mini_server.get_clients()) == 2, 2, "the server to register both clients")
        wait_for(lambda: len(mini_server.get_clients()) == 0, 5, "both clients to close")

    run(main())


def test_scene_node_removal_is_tracked(mini_server):
    async def main():
        async with ViserClient(_url(mini_server)) as c:
            await c.wait_until(lambda: any(k[1] == "/mine" for k in c.scene), timeout=5)
            n0 = c.n_scene_nodes
            mini_server.scene.add_icosphere("/extra/ball", radius=0.1)
            await c.wait_until(lambda: any(k[1] == "/extra/ball" for k in c.scene), timeout=5)
            assert c.n_scene_nodes == n0 + 1
            mini_server.scene.remove_by_name("/extra")
            await c.wait_until(lambda: not any(k[1].startswith("/extra") for k in c.scene), timeout=5)
            assert c.n_scene_nodes == n0

    run(main())


def test_waits_are_bounded(mini_server):
    async def main():
        async with ViserClient(_url(mini_server)) as c:
            t = time.perf_counter()
            with pytest.raises(TimeoutError):
                await c.wait_for_gui("no such label", timeout=0.3)
            with pytest.raises(TimeoutError):
                await c.wait_for_value("echo", lambda s: s == "never", timeout=0.3)
            assert time.perf_counter() - t < 1.5
            with pytest.raises(KeyError):
                await c.set_value("no such label", 1.0)

    run(main())


def test_unregistered_client_gets_no_per_client_gui(mini_server):
    async def main():
        c = ViserClient(_url(mini_server))
        await c.connect(register=False)
        try:
            await asyncio.sleep(0.3)  # a window for per-client GUI to (wrongly) arrive; absence has no event
            assert c.find("x") == [] and c.value("shared") == "hello"
            assert len(mini_server.get_clients()) == 0
            await c.register()
            await c.wait_for_gui("x", timeout=5)
        finally:
            await c.close()

    run(main())


def test_wrong_subprotocol_is_rejected(mini_server):
    async def main():
        ws = await websockets.asyncio.client.connect(_url(mini_server), subprotocols=["viser-v0.0.0"], open_timeout=5)
        try:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as e:
                await asyncio.wait_for(ws.recv(), 5)
            assert e.value.rcvd is not None and e.value.rcvd.code == 1002
        finally:
            await ws.close()

    run(main())


def test_parse_run_marker_and_frame_guards():
    assert parse_run_marker("#12 λ=3.5") == (12, 3.5)
    assert parse_run_marker("#3 λ=1e-05 extra") == (3, 1e-05)
    assert parse_run_marker("") is None and parse_run_marker("#x λ=1") is None
    assert parse_run_marker(None) is None
    with pytest.raises(ProtocolError, match="shorter than its header"):
        decode_frame(b"\x00" * 8)


@given(n=st.integers(1, 10**9), lam=st.floats(1e-6, 50.0, allow_nan=False))
def test_parse_run_marker_inverts_the_apps_marker(n, lam):
    """bench parses the marker the app writes (app.tab.session.run_marker, its one definition)."""
    got_n, got_lam = parse_run_marker(run_marker(n, lam))
    assert got_n == n
    assert got_lam == pytest.approx(lam, rel=5e-6)  # the marker shows λ to 6 significant digits
