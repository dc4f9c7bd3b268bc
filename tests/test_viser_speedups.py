"""app/server/viser_speedups.py: viser's replaced methods give what the originals give, the type hints
of a props class are evaluated once however many handles it has, and a pose update is
serialized once however many clients it is sent to."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import subprocess
import sys
import threading
import typing
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
import viser
from viser import _messages

from app.server import viser_speedups
from app.server.viser_speedups import (
    _ORIGINAL_CAST,
    _ORIGINAL_PRODUCER,
    _ORIGINAL_SERIALIZE,
    _ORIGINAL_SET_POSE,
    InlineCallback,
    _cast_value_recursive,
    _serialize_once,
    _set_pose_vector,
    install,
    installed,
    prop_hints_of,
)
from labharness.viser_ws import ViserClient
from labharness.wait import wait_for_async
from tests.helpers import wait_for

PROPS_CLASSES = sorted(
    (c for n, c in vars(_messages).items() if n.endswith("Props") and dataclasses.is_dataclass(c)),
    key=lambda c: c.__name__,
)


def test_there_are_props_classes_to_check():
    assert len(PROPS_CLASSES) > 20


@pytest.mark.parametrize("props_class", PROPS_CLASSES, ids=lambda c: c.__name__)
def test_cached_hints_are_the_type_hints(props_class):
    assert prop_hints_of(props_class) == typing.get_type_hints(props_class)


class _Handle:
    """Enough of a handle for the cast method, which uses only ``self`` to recurse."""

    _cast_value_recursive = _cast_value_recursive


class _OriginalHandle:
    _cast_value_recursive = _ORIGINAL_CAST


CASES = [
    (npt.NDArray[np.float16], [1.5, 2.25], "points"),
    (npt.NDArray[np.float32], np.arange(6, dtype=np.float64).reshape(2, 3), "points"),
    (npt.NDArray[np.float64], (1, 2, 3), "data"),
    (npt.NDArray[np.uint8], np.array([[0.0, 0.5, 1.0]]), "colors"),
    (npt.NDArray[np.uint8], np.array([[0, 128, 300]]), "colors"),
    (npt.NDArray[np.uint8], np.array([1, 2], dtype=np.int64), "indices"),
    (tuple[npt.NDArray[np.float64], ...], (np.arange(3), [4, 5, 6]), "data"),
    (tuple[tuple[float, float], ...], ((1.0, 2.0), (3.0, 4.0)), "line"),
    (tuple[float, float, float], (1.0, 2.0, 3.0), "position"),
    (str, "label", "text"),
    (float | None, None, "value"),
]


@pytest.mark.parametrize(("hint", "value", "name"), CASES)
def test_cast_gives_what_vipers_own_gives(hint, value, name):
    ours = _Handle()._cast_value_recursive(hint, value, name)
    theirs = _OriginalHandle()._cast_value_recursive(hint, value, name)
    assert type(ours) is type(theirs)
    if isinstance(theirs, np.ndarray):
        assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs)
    elif isinstance(theirs, tuple):
        assert len(ours) == len(theirs)
        for a, b in zip(ours, theirs, strict=True):
            assert type(a) is type(b)
            if isinstance(b, np.ndarray):
                assert a.dtype == b.dtype and np.array_equal(a, b)
            else:
                assert a == b
    else:
        assert ours == theirs


def test_installed_handles_evaluate_hints_once_per_class(monkeypatch):
    install()
    assert installed()
    calls: list[type] = []
    real = typing.get_type_hints

    def counting(obj, *args, **kwargs):
        calls.append(obj)
        return real(obj, *args, **kwargs)

    monkeypatch.setattr(viser_speedups, "_HINTS", {})
    monkeypatch.setattr(viser_speedups.typing, "get_type_hints", counting)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        handles = [
            server.scene.add_line_segments(
                f"/segments/{i}", np.zeros((2, 2, 3)), (10, 20, 30), thickness=2.0, thickness_units="screen"
            )
            for i in range(5)
        ]
        for i, h in enumerate(handles):
            h.points = np.full((3, 2, 3), float(i))  # a new shape: replaced, cast to float32
            h.thickness = 3.0 + i
        assert calls.count(_messages.LineSegmentsProps) == 1
        assert handles[4].points.dtype == np.float32 and handles[4].points.shape == (3, 2, 3)
        assert float(handles[4].points[0, 0, 0]) == 4.0 and handles[4].thickness == 7.0
        assert handles[0].colors.dtype == np.uint8
    finally:
        server.stop()


# -- a client's own controls: no echo, and callbacks on the event loop ---------------------------
def _url(server: viser.ViserServer) -> str:
    return f"ws://127.0.0.1:{server.get_port()}"


def test_a_clients_own_slider_has_no_echo_and_runs_an_inline_callback_on_the_event_loop():
    """A real viser server and a real websocket client: the change reaches the callback on the
    event loop's thread (not viser's thread pool); a server-side assignment runs it at once on
    the assigning thread; a shared control keeps its sync to the other tabs."""
    install()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    shared = server.gui.add_slider("shared", min=0.0, max=10.0, step=0.5, initial_value=1.0)
    calls: list[tuple[float, str, bool]] = []
    sliders: list[viser.GuiInputHandle[float]] = []

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        slider = client.gui.add_slider("mine", min=0.0, max=10.0, step=0.5, initial_value=1.0)
        slider.on_update(
            InlineCallback(lambda e: calls.append((slider.value, threading.current_thread().name, e.client is None)))
        )
        sliders.append(slider)

    async def main() -> None:
        async with ViserClient(_url(server)) as c:
            await c.wait_for_gui("mine", timeout=10)
            wait_for(lambda: sliders, 10, "the client's slider")
            assert sliders[0]._impl.sync_cb is None and shared._impl.sync_cb is not None
            await c.set_value("mine", 4.5)
            wait_for(lambda: calls, 10, "the callback")  # it sends nothing back: poll, not a frame wait
            ((value, thread, server_side),) = calls
            assert value == 4.5 and not server_side
            assert not thread.startswith("ThreadPoolExecutor")  # viser's pool names its threads so
            assert thread != threading.current_thread().name
            sliders[0].value = 2.0  # a server-side assignment: called back before it returns
            assert calls[-1] == (2.0, threading.current_thread().name, True)
            await c.wait_until(lambda: c.value("mine") == 2.0, timeout=10, what="the server's value")

    try:
        asyncio.run(main())
    finally:
        server.stop()


def _pose_messages() -> list[_messages.Message]:
    out: list[_messages.Message] = [
        _messages.SetPositionMessage(name="/tricycle", position=(1.0, -2.5, 0.0)),
        _messages.SetOrientationMessage(name="/tricycle/steer", wxyz=(0.9, 0.0, 0.0, 0.43588989)),
    ]
    for m in out:
        m.owner = "server"  # as the scene api stamps it before queueing
    return out


def test_a_pose_update_is_serialized_once_and_as_viser_serializes_it():
    for message in _pose_messages():
        buffers: list[memoryview] = []
        first = _serialize_once(message, buffers)
        assert first == _ORIGINAL_SERIALIZE(message, [])  # the original, on a fresh window
        assert _serialize_once(message, []) is first  # the next window (client) reuses it
        assert buffers == []
        assert first["type"] == type(message).__name__ and first["owner"] == "server"
        assert "_wmr_wire" not in {f.name for f in dataclasses.fields(message)}


def test_a_message_with_arrays_is_serialized_for_each_window():
    """Its placeholders number the buffers of one window: it is never kept."""
    props = _messages.LineSegmentsProps(
        points=np.zeros((2, 2, 3), dtype=np.float32),
        thickness=2.0,
        colors=np.zeros((2, 2, 3), dtype=np.uint8),
        scale=1.0,
        thickness_units="screen",
    )
    message = _messages.LineSegmentsMessage(name="/paths/actual", props=props)
    message.owner = "server"
    one: list[memoryview] = [memoryview(b"x")]  # a window with a buffer already in it
    two: list[memoryview] = []
    a = _serialize_once(message, one)
    b = _serialize_once(message, two)
    assert a is not b and len(one) == 1 + len(two) and len(two) >= 1
    assert b == _ORIGINAL_SERIALIZE(message, [])


def test_every_client_gets_the_broadcast_poses():
    """A real server and two real websocket clients: each client receives the pose updates of a
    server-wide node (viser may drop a superseded one before it is sent), in order, ending with the
    newest, the serialization kept once for both."""
    install()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    frame = server.scene.add_frame("/broadcast", show_axes=False)
    want = [(0.125 * k, 0.0, 0.0) for k in range(1, 11)]

    async def main() -> None:
        async with ViserClient(_url(server)) as a, ViserClient(_url(server)) as b:
            seen: dict[int, list[tuple[float, ...]]] = {id(a): [], id(b): []}

            def listen(client: ViserClient) -> None:
                def on_frame(info: object, messages: list[dict]) -> None:
                    for m in messages:
                        if m.get("type") == "SetPositionMessage" and m.get("name") == "/broadcast":
                            seen[id(client)].append(tuple(m["position"]))

                client.add_frame_listener(on_frame)

            listen(a)
            listen(b)
            for position in want:
                frame.position = position
                server.flush()
                await asyncio.sleep(0.02)
            for client in (a, b):
                await client.wait_until(
                    lambda c=client: seen[id(c)][-1:] == [want[-1]], timeout=10, what="the newest pose"
                )
                got = seen[id(client)]
                assert len(got) >= 2 and got == sorted(got) and set(got) <= set(want), got

    try:
        asyncio.run(main())
    finally:
        server.stop()


_INF, _NAN = float("inf"), float("nan")
POSE_CASES = [
    ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0)),
    ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0 + 1e-9)),  # within atol: no message
    ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0 + 1e-4)),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 2e-8)),
    ((1e6, 0.0, 0.0), (1e6 + 5.0, 0.0, 0.0)),  # within rtol of a large value
    ((1e6, 0.0, 0.0), (1e6 + 20.0, 0.0, 0.0)),
    ((_INF, 0.0, 0.0), (_INF, 0.0, 0.0)),
    ((_INF, 0.0, 0.0), (-_INF, 0.0, 0.0)),
    ((_NAN, 0.0, 0.0), (_NAN, 0.0, 0.0)),  # NaN is never close: sent again
    ((1.0, 0.0, 0.0, 0.0), np.array([0.70710678, 0.0, 0.0, 0.70710678])),
    ((1.0, 0.0, 0.0, 0.0), [1, 0, 0, 0]),
]


@pytest.mark.parametrize(("current", "value"), POSE_CASES)
def test_pose_setter_sends_and_stores_as_vipers_own(current, value):
    outcomes = []
    for setter in (_ORIGINAL_SET_POSE, _set_pose_vector):
        stored = np.array(current, dtype=np.float64)
        sent: list[object] = []
        setter(stored, value, len(current), sent.append, lambda v: ("message", v))
        outcomes.append((stored, sent))
    (want_stored, want_sent), (got_stored, got_sent) = outcomes
    np.testing.assert_array_equal(got_stored, want_stored)
    assert repr(got_sent) == repr(want_sent)  # repr: NaN == NaN


def test_pose_setter_refuses_a_wrong_length_as_viser_does():
    for setter in (_ORIGINAL_SET_POSE, _set_pose_vector):
        with pytest.raises(ValueError, match="length 3"):
            setter(np.zeros(3), (1.0, 2.0), 3, print, print)


# -- the version gate ------------------------------------------------------------------------
def test_the_pinned_viser_is_the_one_the_speedups_were_written_for():
    """Bumping viser's pin fails here first: docs/upgrading-viser.md says what to check."""
    tomllib = pytest.importorskip("tomllib")
    deps = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    pins = [d for d in deps["dependencies"] if d.replace(" ", "").startswith("viser==")]
    assert pins == [f"viser=={viser_speedups.WRITTEN_FOR}"]
    assert viser.__version__ == viser_speedups.WRITTEN_FOR
    assert viser_speedups.skip_reason() is None


def test_another_viser_or_the_switch_skips_them_with_one_line(monkeypatch):
    assert "written for viser 1.1.1" in (viser_speedups.skip_reason("1.2.0") or "")
    monkeypatch.setenv(viser_speedups.ENV_SWITCH, "0")
    assert viser_speedups.skip_reason() == f"{viser_speedups.ENV_SWITCH}=0"


def test_a_fresh_interpreter_skips_them_and_logs_why():
    code = (
        "import logging, viser; logging.basicConfig(level=logging.WARNING, format='%(message)s');"
        "viser.__version__ = '9.9.9';"
        "from app.server import viser_speedups as v; print(v.install(), v.installed())"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.split() == ["False", "False"]
    lines = [line for line in done.stderr.splitlines() if "speed-ups are skipped" in line]
    assert lines == [
        "the lab's viser speed-ups are skipped: viser 9.9.9 is installed; they were written for viser 1.1.1 (app/server/viser_speedups.py)"
    ]
    off = subprocess.run(
        [sys.executable, "-c", "from app.server import viser_speedups as v; print(v.install())"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
        env={**os.environ, viser_speedups.ENV_SWITCH: "0"},
    )
    assert off.stdout.split() == ["False"] and "WMR_VISER_SPEEDUPS=0" in off.stderr


class _Socket:
    """A websocket that records what a producer sends it."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    async def send(self, data: bytes) -> None:
        self.sent.append(data)


def _produce(
    producer: typing.Any, persistent: bool, windows: list[list[_messages.Message]], clients: int
) -> list[_Socket]:
    """Run ``producer`` for ``clients`` senders of one buffer (persistent: the broadcast one) while
    ``windows`` are pushed, one flush each; the sockets hold what each sender sent."""
    from viser.infra._async_message_buffer import AsyncMessageBuffer

    async def main() -> list[_Socket]:
        buffer = AsyncMessageBuffer(asyncio.get_running_loop(), persistent_messages=persistent)
        sockets = [_Socket() for _ in range(clients)]
        tasks = [asyncio.create_task(producer(s, buffer, i)) for i, s in enumerate(sockets)]
        for k, window in enumerate(windows, start=1):
            buffer.atomic_start()
            for m in window:
                buffer.push(m)
            buffer.atomic_end()
            buffer.flush()
            await wait_for_async(lambda k=k: all(len(s.sent) >= k for s in sockets), 10, "every sender's window")
        buffer.set_done()
        await asyncio.wait_for(asyncio.gather(*tasks), 10)
        return sockets

    return asyncio.run(main())


def _decoded(frame: bytes) -> typing.Any:
    """A frame's messages, their arrays as (dtype, lists): comparable with ``==``."""
    from labharness.viser_ws import decode_frame

    def plain(x: typing.Any) -> typing.Any:
        if isinstance(x, np.ndarray):
            return (str(x.dtype), x.tolist())
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [plain(v) for v in x]
        return x

    return plain(decode_frame(frame)[0])


def _windows() -> list[list[_messages.Message]]:
    out = []
    for k in range(3):
        pose = _messages.SetPositionMessage(name="/tricycle", position=(0.5 * k, -2.5, 0.0))
        props = _messages.LineSegmentsProps(
            points=np.full((1, 2, 3), k, dtype=np.float32),
            thickness=2.0,
            colors=np.zeros((1, 2, 3), dtype=np.uint8),
            scale=1.0,
            thickness_units="screen",
        )
        segment = _messages.LineSegmentsMessage(name=f"/error{k}", props=props)
        for m in (pose, segment):
            m.owner = "server"
        out.append([pose, segment])
    return out


def test_a_broadcast_window_is_encoded_once_for_every_client_and_as_viser_encodes_it(monkeypatch):
    """Three senders of the broadcast buffer send the very same bytes for each window, encoded once,
    and they decode to what viser's own sender sends (its messages and their arrays)."""
    windows = _windows()
    encoded: list[int] = []
    real = viser_speedups._encode_window
    monkeypatch.setattr(viser_speedups, "_encode_window", lambda w, z: encoded.append(len(w)) or real(w, z))
    ours = _produce(viser_speedups._message_producer, True, windows, 3)
    assert [len(s.sent) for s in ours] == [3, 3, 3]
    for k in range(3):
        assert ours[0].sent[k] is ours[1].sent[k] is ours[2].sent[k]
    assert len(encoded) == 3  # once per window, not per client
    theirs = _produce(_ORIGINAL_PRODUCER, True, windows, 1)
    assert [_decoded(f) for f in ours[0].sent] == [_decoded(f) for f in theirs[0].sent]
    positions = [m["position"] for f in ours[0].sent for m in _decoded(f) if m["type"] == "SetPositionMessage"]
    assert positions == [[0.0, -2.5, 0.0], [0.5, -2.5, 0.0], [1.0, -2.5, 0.0]]


def test_a_clients_own_buffer_is_encoded_for_it_alone(monkeypatch):
    encoded: list[int] = []
    real = viser_speedups._encode_window
    monkeypatch.setattr(viser_speedups, "_encode_window", lambda w, z: encoded.append(len(w)) or real(w, z))
    windows = _windows()
    ours = _produce(viser_speedups._message_producer, False, windows, 1)
    theirs = _produce(_ORIGINAL_PRODUCER, False, windows, 1)
    assert len(encoded) == 3
    assert [_decoded(f) for f in ours[0].sent] == [_decoded(f) for f in theirs[0].sent]
