"""A minimal asyncio websocket client that speaks viser 1.1.1's protocol.

It is what the latency, playback, load and soak benchmarks use instead of a
browser: it connects like the stock web client, consumes the replay, registers
itself with a ``ViewerCameraMessage`` and then keeps a model of what a browser
would show -- the GUI (labels, uuids, values; shared and per-client elements
alike) and the scene tree (node adds and removes) -- plus the arrival time and
size of every frame the server sends.

Protocol, as implemented by the installed viser (``viser/infra/_infra.py``,
``viser/_messages.py``, ``viser/_viser.py``, ``viser/_gui_api.py``):

* ``ws://host:port/`` with subprotocol ``viser-v<version>``; any other version
  is closed with code 1002.
* Server -> client: one binary websocket message per window (1/60 s or on
  ``flush()``)::

      [u64 LE len(inner)] [u64 LE len(zstd)] [zstd(inner)] [pad to 8] [buf0] [pad] [buf1] ...
      inner = msgpack {"messages": [...], "timestampSec": perf_counter(),
                       "binaryBufferLengths": [n0, n1, ...]}

  Padding is computed from the start of the websocket message; numpy arrays in
  messages are replaced by ``{"__binary_index": i, "dtype": "<f4"}``.
* The broadcast buffer's replay ends with ``ReplayDoneMessage``.  Only after
  the client sends its first ``ViewerCameraMessage`` is it registered
  (``get_clients()``) and do ``on_client_connect`` callbacks run, so per-client
  GUI arrives after that.
* Client -> server: one plain msgpack map per websocket message, for example
  ``{"type": "GuiUpdateMessage", "uuid": U, "updates": {"value": v}}``.  The
  server ignores a value equal to its current one (except for buttons).

Times are ``time.perf_counter()`` (CLOCK_MONOTONIC on Linux, shared by all
processes on the machine, so a frame's ``timestampSec`` -- the server's
``perf_counter()`` at encode time -- is directly comparable with our arrival
time on the same host).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import math
import socket
import time
from collections.abc import Callable, Iterable
from typing import Any

import msgspec
import numpy as np
import websockets
import websockets.asyncio.client
import websockets.exceptions
import zstandard
from websockets.typing import Subprotocol

from app.tab.session import run_marker  # noqa: F401 - re-exported: the one marker format, parsed below

try:  # Used only to derive message-type sets and the protocol version.
    import viser
    import viser._messages as _vm

    VISER_VERSION: str = viser.__version__

    def _subclass_names(cls: type) -> frozenset[str]:
        out: set[str] = set()
        stack: list[type] = [cls]
        while stack:
            subclasses: list[type] = stack.pop().__subclasses__()
            for s in subclasses:
                if not s.__name__.startswith("_"):
                    out.add(s.__name__)
                stack.append(s)
        return frozenset(out)

    SCENE_CREATE_TYPES = _subclass_names(_vm._CreateSceneNodeMessage)
    GUI_CREATE_TYPES = _subclass_names(_vm._CreateGuiComponentMessage)
except (ImportError, AttributeError):  # pragma: no cover - the lab always has viser (and these internals)
    VISER_VERSION = "1.1.1"
    SCENE_CREATE_TYPES = frozenset()
    GUI_CREATE_TYPES = frozenset()

#: Message types that move an existing scene node (what playback streams).
POSE_UPDATE_TYPES = frozenset({"SetPositionMessage", "SetOrientationMessage", "SceneNodeUpdateMessage"})

_HEADER = 16


class ProtocolError(RuntimeError):
    """The server sent something this client cannot decode."""


# --------------------------------------------------------------------------- #
# Frame decoding
# --------------------------------------------------------------------------- #


def _resolve_placeholders(obj: Any, arrays: list[np.ndarray]) -> Any:
    if isinstance(obj, dict):
        if "__binary_index" in obj and "dtype" in obj and len(obj) == 2:
            return arrays[obj["__binary_index"]]
        return {k: _resolve_placeholders(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_resolve_placeholders(v, arrays) for v in obj]
    return obj


def _collect_dtypes(obj: Any, out: dict[int, str]) -> None:
    if isinstance(obj, dict):
        if "__binary_index" in obj and "dtype" in obj and len(obj) == 2:
            out[obj["__binary_index"]] = obj["dtype"]
            return
        for v in obj.values():
            _collect_dtypes(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _collect_dtypes(v, out)


_dctx = zstandard.ZstdDecompressor()
_msgpack_decoder = msgspec.msgpack.Decoder()


def decode_frame(data: bytes, resolve_arrays: bool = True) -> tuple[list[dict], float]:
    """Decode one server->client websocket message.

    Returns ``(messages, timestampSec)``.  With ``resolve_arrays`` binary
    placeholders are replaced by read-only numpy views into ``data``;
    otherwise they are left as placeholder dicts (cheaper)."""
    if len(data) < _HEADER:
        raise ProtocolError(f"frame of {len(data)} bytes is shorter than its header")
    raw_len = int.from_bytes(data[0:8], "little")
    z_len = int.from_bytes(data[8:16], "little")
    if _HEADER + z_len > len(data):
        raise ProtocolError(f"frame claims {z_len} compressed bytes but has {len(data) - _HEADER}")
    inner = _dctx.decompress(data[_HEADER : _HEADER + z_len], max_output_size=raw_len)
    if len(inner) != raw_len:
        raise ProtocolError(f"decompressed {len(inner)} bytes, header said {raw_len}")
    payload = _msgpack_decoder.decode(inner)
    messages = payload.get("messages", [])
    ts = float(payload.get("timestampSec", math.nan))
    lengths = payload.get("binaryBufferLengths", ()) or ()
    if lengths:
        offset = _HEADER + z_len
        spans = []
        for n in lengths:
            offset += (8 - offset % 8) % 8
            spans.append((offset, n))
            offset += n
        if offset > len(data):
            raise ProtocolError(f"binary buffers need {offset} bytes, frame has {len(data)}")
        if resolve_arrays:
            dtypes: dict[int, str] = {}
            _collect_dtypes(messages, dtypes)
            mv = memoryview(data)
            arrays = []
            for i, (off, n) in enumerate(spans):
                dt = np.dtype(dtypes.get(i, "|u1"))
                arrays.append(np.frombuffer(mv[off : off + n], dtype=dt))
            messages = _resolve_placeholders(messages, arrays)
    return messages, ts


@dataclasses.dataclass(frozen=True)
class MessageBytes:
    """One message of a frame and the wire bytes it accounts for."""

    message: dict[str, Any]  # binary placeholders left in place
    binary: int  # raw bytes of the arrays it references (uncompressed on the wire, with padding)
    packed: int  # its share of the frame's zstd part and header (by its msgpack size)

    @property
    def nbytes(self) -> int:
        return self.binary + self.packed


def frame_breakdown(data: bytes) -> list[MessageBytes]:
    """Split the wire bytes of one server->client frame among its messages.

    The numpy buffers travel uncompressed after the zstd part, so each buffer (and its padding
    to 8 bytes) is charged to the message whose placeholder references it. The header and the
    zstd part are shared out in proportion to each message's own msgpack size. The charges add
    up to ``len(data)`` exactly (the rounding remainder goes to the last message).
    """
    messages, _ = decode_frame(data, resolve_arrays=False)
    if not messages:
        return []
    raw_len = int.from_bytes(data[0:8], "little")
    z_len = int.from_bytes(data[8:16], "little")
    inner = _dctx.decompress(data[_HEADER : _HEADER + z_len], max_output_size=raw_len)
    lengths = list(_msgpack_decoder.decode(inner).get("binaryBufferLengths", ()) or ())
    padded: list[int] = []
    offset = _HEADER + z_len
    for n in lengths:
        pad = (8 - offset % 8) % 8
        padded.append(pad + n)
        offset += pad + n
    binary = [0] * len(messages)
    seen: set[int] = set()
    for i, m in enumerate(messages):
        dtypes: dict[int, str] = {}
        _collect_dtypes(m, dtypes)
        for j in dtypes:
            if j not in seen and j < len(padded):
                seen.add(j)
                binary[i] += padded[j]
    packed_total = len(data) - sum(binary)
    sizes = [len(msgspec.msgpack.encode(m)) for m in messages]
    whole = max(sum(sizes), 1)
    packed = [packed_total * s // whole for s in sizes]
    packed[-1] += packed_total - sum(packed)
    return [MessageBytes(m, b, p) for m, b, p in zip(messages, binary, packed)]


def encode_client_message(msg: dict[str, Any]) -> bytes:
    """Encode one client->server message (a plain msgpack map with ``type``)."""
    assert "type" in msg
    return msgspec.msgpack.encode(msg)


def default_camera_message() -> dict[str, Any]:
    """A valid ``ViewerCameraMessage`` (fields as in ``viser/_messages.py``)."""
    return {
        "type": "ViewerCameraMessage",
        "wxyz": [1.0, 0.0, 0.0, 0.0],
        "position": [3.0, 3.0, 3.0],
        "fov": 1.3,
        "near": 0.01,
        "far": 1000.0,
        "image_height": 720,
        "image_width": 1280,
        "look_at": [0.0, 0.0, 0.0],
        "up_direction": [0.0, 0.0, 1.0],
    }


# --------------------------------------------------------------------------- #
# Model
# --------------------------------------------------------------------------- #


@dataclasses.dataclass
class GuiElement:
    uuid: str
    type: str
    label: str | None
    value: Any
    props: dict[str, Any]
    container_uuid: str | None
    t_added: float
    t_updated: float
    n_updates: int = 0


@dataclasses.dataclass
class FrameInfo:
    t_arrival: float  # perf_counter() when the frame was received
    server_ts: float  # the server's timestampSec (perf_counter at encode)
    nbytes: int  # websocket payload size
    n_messages: int
    types: tuple[str, ...]  # message type of each message, in order


@dataclasses.dataclass
class ValueEvent:
    t: float  # arrival time of the frame carrying the update
    value: Any
    frame_index: int


class _Waiter:
    __slots__ = ("pred", "fut")

    def __init__(self, pred: Callable[[], Any], fut: asyncio.Future) -> None:
        self.pred = pred
        self.fut = fut


class ViserClient:
    """Websocket client for one viser session.

    Usage::

        async with ViserClient("ws://127.0.0.1:8080") as c:
            await c.wait_for_gui("λ [1/s]")
            t0 = await c.set_value("λ [1/s]", 3.0)
            ev = await c.wait_for_value("Run", lambda v: "λ=3" in v, timeout=5)
            latency = ev.t - t0
    """

    def __init__(
        self,
        url: str,
        *,
        open_timeout: float = 10.0,
        replay_timeout: float = 30.0,
        close_timeout: float = 3.0,
        camera: dict[str, Any] | None = None,
        resolve_arrays: bool = False,
        keep_frames: int = 100_000,
        watch_labels: Iterable[str] = (),
        keep_history: int = 10_000,
        name: str = "",
    ) -> None:
        if not url.startswith(("ws://", "wss://")):
            raise ValueError(f"not a websocket url: {url!r}")
        self.url = url
        self.name = name
        self.open_timeout = open_timeout
        self.replay_timeout = replay_timeout
        self.close_timeout = close_timeout
        self.camera = camera or default_camera_message()
        self.resolve_arrays = resolve_arrays

        self.gui: dict[str, GuiElement] = {}
        self.scene: dict[tuple[str, str], dict[str, Any]] = {}
        self.frames: collections.deque[FrameInfo] = collections.deque(maxlen=keep_frames)
        self.n_frames = 0
        self.n_bytes = 0
        self.n_messages = 0
        self.type_counts: collections.Counter = collections.Counter()
        self.replay_done = False
        self.t_connected = math.nan
        self.t_replay_done = math.nan
        self.t_registered = math.nan
        self.closed = False
        self.close_reason: str | None = None
        self.error: BaseException | None = None
        self.n_sent = 0
        self.notifications: list[dict[str, Any]] = []

        # Per-label value histories (label -> deque of ValueEvent), for labels
        # asked for up front or via watch().
        self._keep_history = keep_history
        self.history: dict[str, collections.deque[ValueEvent]] = {}
        for lab in watch_labels:
            self.watch(lab)
        self._listeners: list[Callable[[str, GuiElement, ValueEvent], None]] = []
        self._frame_listeners: list[Callable[[FrameInfo, list[dict]], None]] = []
        self._raw_listeners: list[Callable[[bytes, float], None]] = []

        self._ws: websockets.asyncio.client.ClientConnection | None = None
        self._reader: asyncio.Task | None = None
        self._waiters: list[_Waiter] = []
        self._send_lock: asyncio.Lock | None = None

    # -- lifecycle ---------------------------------------------------------- #

    async def __aenter__(self) -> ViserClient:
        await self.connect()
        return self

    async def __aexit__(self, *exc: Any) -> None:
        await self.close()

    async def connect(self, register: bool = True, sock: socket.socket | None = None) -> None:
        """Open the socket, consume the replay, and (by default) register by
        sending the camera message.  Every step is bounded by a timeout.

        ``sock``: an already connected socket to speak websocket over (one
        with its own options, such as a small receive buffer)."""
        self._send_lock = asyncio.Lock()
        self._ws = await websockets.asyncio.client.connect(
            self.url,
            sock=sock,
            subprotocols=[Subprotocol(f"viser-v{VISER_VERSION}")],
            open_timeout=self.open_timeout,
            close_timeout=self.close_timeout,
            max_size=None,
            compression=None,
            # Our reader never stalls for long, but an overloaded server may
            # take a while to answer pings; do not let that kill a benchmark.
            ping_interval=None,
            max_queue=None,
        )
        self.t_connected = time.perf_counter()
        self._reader = asyncio.get_running_loop().create_task(self._read_loop())
        try:
            await self.wait_until(lambda: self.replay_done, timeout=self.replay_timeout, what="ReplayDoneMessage")
            if register:
                await self.register()
        except BaseException:
            await self.close()
            raise

    async def register(self) -> None:
        await self.send(self.camera)
        self.t_registered = time.perf_counter()

    async def close(self) -> None:
        if self._ws is not None and not self.closed:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._ws.close(), timeout=self.close_timeout + 1)
        if self._reader is not None:
            if not self._reader.done():
                self._reader.cancel()
            with contextlib.suppress(BaseException):
                await asyncio.wait_for(self._reader, timeout=self.close_timeout + 1)
        self.closed = True
        self._fail_waiters(ConnectionError(f"client {self.name} closed"))

    async def abort(self) -> None:
        """Drop the TCP connection without a closing handshake (a tab crash)."""
        if self._ws is not None:
            with contextlib.suppress(Exception):
                self._ws.transport.abort()
        await self.close()

    # -- sending ------------------------------------------------------------ #

    async def send(self, msg: dict[str, Any]) -> float:
        """Send one message; returns perf_counter() just before sending."""
        if self._ws is None or self.closed:
            raise ConnectionError("not connected")
        data = encode_client_message(msg)
        assert self._send_lock is not None
        async with self._send_lock:
            t = time.perf_counter()
            await asyncio.wait_for(self._ws.send(data), timeout=10.0)
        self.n_sent += 1
        return t

    async def set_value(self, label_or_uuid: str, value: Any, *, type: str | None = None) -> float:
        """Send a GUI value change, as the browser does; returns the send time.

        The local model is updated too (the browser shows its own value at
        once; the server does not echo a change back to its sender)."""
        el = self.element(label_or_uuid, type=type)
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, tuple):
            value = list(value)
        t = await self.send({"type": "GuiUpdateMessage", "uuid": el.uuid, "updates": {"value": value}})
        el.value = value
        return t

    async def click(self, label_or_uuid: str) -> float:
        """Press a button (a ``value: True`` update, which the server always
        dispatches for buttons)."""
        el = self.element(label_or_uuid, type="GuiButtonMessage")
        return await self.send({"type": "GuiUpdateMessage", "uuid": el.uuid, "updates": {"value": True}})

    # -- model queries ------------------------------------------------------ #

    def find(self, label: str, *, type: str | None = None) -> list[GuiElement]:
        """Elements with this label (newest first; per-client GUI is newer
        than the shared GUI replayed at connect)."""
        out = [e for e in self.gui.values() if e.label == label and (type is None or e.type == type)]
        out.sort(key=lambda e: e.t_added, reverse=True)
        return out

    def element(self, label_or_uuid: str, *, type: str | None = None) -> GuiElement:
        el = self.gui.get(label_or_uuid)
        if el is not None and (type is None or el.type == type):
            return el
        found = self.find(label_or_uuid, type=type)
        if not found:
            raise KeyError(
                f"no GUI element labelled {label_or_uuid!r}"
                + (f" of type {type}" if type else "")
                + f"; labels: {sorted({str(e.label) for e in self.gui.values()})}"
            )
        return found[0]

    def value(self, label_or_uuid: str) -> Any:
        return self.element(label_or_uuid).value

    def labels(self) -> list[str]:
        return sorted({e.label for e in self.gui.values() if e.label is not None})

    @property
    def n_scene_nodes(self) -> int:
        """Real (non-virtual) scene nodes this client currently holds."""
        return sum(1 for v in self.scene.values() if not v.get("virtual"))

    @property
    def n_scene_nodes_all(self) -> int:
        return len(self.scene)

    def watch(self, label: str) -> collections.deque[ValueEvent]:
        """Keep a history of every value a GUI element with this label takes."""
        if label not in self.history:
            self.history[label] = collections.deque(maxlen=self._keep_history)
        return self.history[label]

    def add_listener(self, cb: Callable[[str, GuiElement, ValueEvent], None]) -> None:
        """``cb(label, element, event)`` on every value a GUI element receives
        from the server (called on the event loop, keep it cheap)."""
        self._listeners.append(cb)

    def add_frame_listener(self, cb: Callable[[FrameInfo, list[dict]], None]) -> None:
        self._frame_listeners.append(cb)

    def add_raw_listener(self, cb: Callable[[bytes, float], None]) -> None:
        """``cb(data, t_arrival)`` with every frame's wire bytes, before it is applied to the model
        (for byte accounting: :func:`frame_breakdown`)."""
        self._raw_listeners.append(cb)

    def remove_raw_listener(self, cb: Callable[[bytes, float], None]) -> None:
        with contextlib.suppress(ValueError):
            self._raw_listeners.remove(cb)

    # -- waiting ------------------------------------------------------------ #

    async def wait_until(self, pred: Callable[[], Any], timeout: float = 10.0, what: str = "condition") -> Any:
        """Wait until ``pred()`` is truthy (checked after every frame);
        returns its value.  Raises ``TimeoutError`` after ``timeout`` s."""
        r = pred()
        if r:
            return r
        if self.closed or (self._reader is not None and self._reader.done()):
            raise ConnectionError(f"{self.name}: connection closed ({self.close_reason}) while waiting for {what}")
        fut = asyncio.get_running_loop().create_future()
        w = _Waiter(pred, fut)
        self._waiters.append(w)
        try:
            return await asyncio.wait_for(fut, timeout=timeout)
        except asyncio.TimeoutError:
            raise TimeoutError(f"{self.name}: timed out after {timeout} s waiting for {what}") from None
        finally:
            with contextlib.suppress(ValueError):
                self._waiters.remove(w)

    async def wait_for_gui(self, label: str, timeout: float = 10.0, *, type: str | None = None) -> GuiElement:
        return await self.wait_until(
            lambda: next(iter(self.find(label, type=type)), None),
            timeout=timeout,
            what=f"GUI element {label!r}",
        )

    async def wait_for_value(self, label: str, pred: Callable[[Any], bool], timeout: float = 10.0) -> ValueEvent:
        """Wait until the GUI element ``label`` holds a value satisfying
        ``pred``; returns the value and the arrival time of the frame that
        brought it (or now, if it already holds)."""

        def check() -> ValueEvent | None:
            found = self.find(label)
            if not found:
                return None
            el = found[0]
            try:
                ok = pred(el.value)
            except Exception:  # noqa: BLE001 - a value the predicate cannot read yet is "not yet"
                ok = False
            if ok:
                return ValueEvent(el.t_updated, el.value, self.n_frames)
            return None

        return await self.wait_until(check, timeout=timeout, what=f"value of {label!r}")

    def _notify(self) -> None:
        if not self._waiters:
            return
        for w in list(self._waiters):
            if w.fut.done():
                continue
            try:
                r = w.pred()
            except Exception as e:  # noqa: BLE001 - a broken predicate fails its own waiter, not the reader
                w.fut.set_exception(e)
                continue
            if r:
                w.fut.set_result(r)

    def _fail_waiters(self, exc: BaseException) -> None:
        for w in list(self._waiters):
            if not w.fut.done():
                w.fut.set_exception(exc)

    # -- receiving ---------------------------------------------------------- #

    async def _read_loop(self) -> None:
        assert self._ws is not None
        try:
            async for data in self._ws:
                t = time.perf_counter()
                if isinstance(data, str):
                    raise ProtocolError("server sent a text frame")
                self._handle_frame(data, t)
                self._notify()
        except websockets.exceptions.ConnectionClosed as e:
            self.close_reason = f"{e.rcvd.code if e.rcvd else None} {e.rcvd.reason if e.rcvd else ''}".strip()
        except asyncio.CancelledError:
            self.close_reason = self.close_reason or "cancelled"
            raise
        except Exception as e:  # noqa: BLE001 - a decoding bug: remember it, stop reading, fail the waiters
            self.error = e
            self.close_reason = f"error: {e!r}"
        finally:
            if self.close_reason is None:
                rc = getattr(self._ws, "close_code", None)
                self.close_reason = f"closed ({rc})"
            self._fail_waiters(ConnectionError(f"{self.name}: connection closed: {self.close_reason}"))

    def _handle_frame(self, data: bytes, t: float) -> None:
        for raw in self._raw_listeners:
            raw(data, t)
        messages, ts = decode_frame(data, resolve_arrays=self.resolve_arrays)
        idx = self.n_frames
        self.n_frames += 1
        self.n_bytes += len(data)
        self.n_messages += len(messages)
        types = tuple(m.get("type", "?") for m in messages)
        info = FrameInfo(t, ts, len(data), len(messages), types)
        self.frames.append(info)
        for m in messages:
            self._apply(m, t, idx)
        for cb in self._frame_listeners:
            cb(info, messages)

    def _value_event(self, el: GuiElement, t: float, idx: int) -> None:
        ev = ValueEvent(t, el.value, idx)
        if el.label is not None:
            h = self.history.get(el.label)
            if h is not None:
                h.append(ev)
        for cb in self._listeners:
            cb(el.label or "", el, ev)

    def _apply(self, m: dict[str, Any], t: float, idx: int) -> None:
        typ = m.get("type", "?")
        self.type_counts[typ] += 1
        if typ in GUI_CREATE_TYPES:
            props = m.get("props") or {}
            el = GuiElement(
                uuid=m["uuid"],
                type=typ,
                label=props.get("label"),
                value=m.get("value"),
                props=dict(props),
                container_uuid=m.get("container_uuid"),
                t_added=t,
                t_updated=t,
            )
            self.gui[el.uuid] = el
            if "value" in m:
                self._value_event(el, t, idx)
        elif typ == "GuiUpdateMessage":
            found = self.gui.get(str(m.get("uuid")))
            if found is None:
                return
            el = found
            updates = m.get("updates") or {}
            for k, v in updates.items():
                if k == "value":
                    el.value = v
                else:
                    el.props[k] = v
                    if k == "label":
                        el.label = v
            el.t_updated = t
            el.n_updates += 1
            if "value" in updates:
                self._value_event(el, t, idx)
        elif typ == "GuiRemoveMessage":
            self.gui.pop(str(m.get("uuid")), None)
        elif typ == "ResetGuiMessage":
            self.gui.clear()
        elif typ in SCENE_CREATE_TYPES:
            self.scene[(m.get("owner", ""), m["name"])] = {
                "type": typ,
                "virtual": bool(m.get("virtual", False)),
                "t": t,
            }
        elif typ == "RemoveSceneNodeMessage":
            self.scene.pop((str(m.get("owner", "")), str(m.get("name"))), None)
        elif typ == "ReplayDoneMessage":
            if not self.replay_done:
                self.replay_done = True
                self.t_replay_done = t
        elif typ == "NotificationShowMessage":
            if len(self.notifications) < 1000:
                self.notifications.append(m)

    # -- statistics --------------------------------------------------------- #

    def frames_since(self, t0: float) -> list[FrameInfo]:
        return [f for f in self.frames if f.t_arrival >= t0]


# --------------------------------------------------------------------------- #
# Helpers shared by the benchmark scripts
# --------------------------------------------------------------------------- #


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank-interpolated percentile (numpy's default), NaN if empty."""
    if not values:
        return math.nan
    return float(np.percentile(np.asarray(values, dtype=float), q))


def summarize_ms(values_s: list[float]) -> dict[str, float]:
    ms = [v * 1000.0 for v in values_s]
    return {
        "n": len(ms),
        "p50": percentile(ms, 50),
        "p95": percentile(ms, 95),
        "p99": percentile(ms, 99),
        "max": max(ms) if ms else math.nan,
        "mean": float(np.mean(ms)) if ms else math.nan,
    }


def parse_run_marker(text: Any) -> tuple[int, float] | None:
    """Invert :func:`app.tab.session.run_marker` (``#<n> λ=<value>``), the app's one definition of
    the marker; extra text after the value is tolerated. None for anything else."""
    if not isinstance(text, str) or not text.startswith("#"):
        return None
    try:
        head, _, rest = text[1:].partition(" ")
        n = int(head)
        i = rest.find("λ=")
        if i < 0:
            return None
        num = rest[i + 2 :].split()[0].rstrip(",;")
        return n, float(num)
    except (ValueError, IndexError):
        return None
