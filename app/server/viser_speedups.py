"""What viser 1.1.1 repeats for nothing, skipped: installed once by :mod:`app.server.lab`, same
results, less time under the interpreter lock.

viser's handles (:class:`viser._assignable_props_api.AssignablePropsBase`) and controls pay
for work whose answer never changes or that does nothing:

* **Type hints per handle.** Every new handle evaluates ``typing.get_type_hints`` of its props
  class, the first time one of its properties is read or set. A session
  creates hundreds of handles when its tab connects and a few per run (the paths), so 30 students
  joining at once paid seconds for it. Here the hints are evaluated once per props class.
* **Array hints per assignment.** Every property assignment compares the field's hint with
  ``npt.NDArray[np.float16]`` and three more, each subscripted anew: a run sets
  hundreds of properties. Here the four aliases are made once.
* **A pointless echo per client change.** A change from a tab to one of its own controls
  (``client.gui``) is queued back to that same tab, marked to be skipped when sent: a no-op
  that still costs a buffer push per message (hundreds a second under the class load), and that
  replaces in the buffer a value the server queued for that control and has not sent yet. Here a client's own controls
  have no echo; controls shared by every tab (``server.gui``) keep theirs.
* **A pose serialized per client.** Each client's sender turns every message it sends into a
  dict itself (``_message_producer``), so one pose update of the presenter's broadcast scene was
  serialized once per follower, 30 times a frame at 60 frames a second. Here a pose update keeps
  its dict after the first (it holds no array and never changes once queued).
* **A broadcast frame encoded per client.** Each client's sender packs and compresses every
  window of the broadcast scene it sends itself, so a presenter's frame was encoded once per
  follower. Here the sender of the broadcast buffer keeps its last few encoded frames, and a
  follower whose window holds the very same messages sends those bytes (:func:`_message_producer`).
* **``np.allclose`` per pose.** A node's ``position`` and ``wxyz`` setters test whether the value
  changed with ``np.allclose``, slow for three floats; a playing tab sets about twenty a frame.
  Here the same test runs on the floats in Python.

:class:`InlineCallback` is a seventh saving, opt-in per callback: a GUI update callback viser runs
on its event loop instead of handing it to its thread pool (a submission and a thread hand-over
per message), for the slider bindings whose work is a dictionary write and a queued run.

The replacements return exactly what the originals return (``tests/test_viser_speedups.py``
compares them; the time each saved is in docs/performance-history.md); viser is pinned
(``viser==1.1.1`` in pyproject.toml). :func:`install` patches only viser :data:`WRITTEN_FOR` whose
methods are still the ones it was written against, and says in one log line when it skips them; ``WMR_VISER_SPEEDUPS=0`` in the environment turns them off
(to compare with viser's own behaviour). What upgrading viser needs: docs/upgrading-viser.md.
"""

from __future__ import annotations

import collections
import functools
import logging
import math
import os
import time
import typing
from typing import Any

import msgspec.msgpack
import numpy as np
import numpy.typing as npt
import viser
import zstandard
from viser import _assignable_props_api as props_api
from viser import _gui_api, _messages, _scene_handles
from viser._scene_api import cast_vector
from viser.infra import _infra
from viser.infra import _messages as infra_messages
from viser.infra._async_message_buffer import AsyncMessageBuffer
from websockets.asyncio.server import ServerConnection

__all__ = ["WRITTEN_FOR", "InlineCallback", "install", "installed", "prop_hints_of", "skip_reason"]

#: The viser release these replacements were written against and compared with.
WRITTEN_FOR = "1.1.1"
#: The environment switch: ``WMR_VISER_SPEEDUPS=0`` leaves viser as it is.
ENV_SWITCH = "WMR_VISER_SPEEDUPS"

log = logging.getLogger(__name__)

_ARRAY_DTYPES: tuple[tuple[Any, Any], ...] = (
    (npt.NDArray[np.float16], np.float16),
    (npt.NDArray[np.float32], np.float32),
    (npt.NDArray[np.float64], np.float64),
)
_UINT8_ARRAY = npt.NDArray[np.uint8]
_ORIGINAL_CAST = props_api.AssignablePropsBase._cast_value_recursive
_ORIGINAL_CREATE_INPUT = _gui_api.GuiApi._create_gui_input
_ORIGINAL_SERIALIZE = infra_messages.Message.as_serializable_dict
_ORIGINAL_SET_POSE = _scene_handles._set_pose_vector
_ORIGINAL_PRODUCER = _infra._message_producer
#: Encoded broadcast frames a sender keeps for the other clients' senders: a follower a few frames
#: behind the others still finds its window here.
SHARED_FRAMES = 8
#: Pose updates: the messages of a playback frame, made anew for every change and never changed
#: once queued. A broadcast one (presenter mode) is serialized by every follower's connection.
_POSE_MESSAGES = (_messages.SetPositionMessage, _messages.SetOrientationMessage)


_HINTS: dict[type, dict[str, Any]] = {}


def prop_hints_of(props_class: type) -> dict[str, Any]:
    """``typing.get_type_hints(props_class)``, evaluated once per class (callers must not mutate it)."""
    hints = _HINTS.get(props_class)
    if hints is None:  # two threads may both evaluate it once: the same dict either way
        hints = _HINTS[props_class] = typing.get_type_hints(props_class)
    return hints


def _prop_hints(self: Any) -> dict[str, Any]:
    return prop_hints_of(type(self._impl.props))


def _cast_value_recursive(self: Any, hint: Any, value: Any, prop_name: str) -> Any:
    """viser's ``AssignablePropsBase._cast_value_recursive`` with its array hints made once."""
    for alias, dtype in _ARRAY_DTYPES:
        if hint == alias:
            return np.asarray(value).astype(dtype)
    if hint == _UINT8_ARRAY and "color" in prop_name:
        return props_api.colors_to_uint8(value)
    if isinstance(value, np.ndarray):
        return value
    if (
        isinstance(value, tuple)
        and hasattr(hint, "__origin__")
        and hint.__origin__ is tuple
        and hasattr(hint, "__args__")
        and len(hint.__args__) == 2
        and hint.__args__[1] is ...
    ):
        element_type = hint.__args__[0]
        return tuple(self._cast_value_recursive(element_type, item, prop_name) for item in value)
    return value


def _create_gui_input(self: Any, *args: Any, **kwargs: Any) -> Any:
    """viser's ``GuiApi._create_gui_input``; a client's own control gets no echo to itself."""
    from viser import ClientHandle

    state = _ORIGINAL_CREATE_INPUT(self, *args, **kwargs)
    if isinstance(self._owner, ClientHandle):
        state.sync_cb = None
    return state


async def _inline_template(event: Any) -> None:  # its code object marks InlineCallback as async
    return None


async def _done() -> None:
    return None


class InlineCallback:
    """``fn`` as a GUI update callback that viser runs on its event loop, not on its thread pool.

    viser awaits the callback of a coroutine function in its event loop and submits any other to
    a thread pool. This object calls ``fn(event)`` at once when called and hands viser an already
    finished coroutine for a change from a tab. It passes ``inspect.iscoroutinefunction`` (it
    carries an ``async def``'s code object), and a server-side assignment (``handle.value = x``,
    which viser calls back synchronously on the assigning thread) still runs ``fn`` there, so a
    caller's thread-local state (the form's "loading" flag) still applies. ``fn`` must not block:
    it runs on the thread that serves every tab's websocket.
    """

    __code__ = _inline_template.__code__
    __defaults__ = None
    __kwdefaults__ = None
    __annotations__: dict[str, Any] = {}

    def __init__(self, fn: Any) -> None:
        self.fn = fn
        self.__name__ = getattr(fn, "__name__", "inline_callback")

    def __call__(self, event: Any) -> Any:
        self.fn(event)
        return None if event.client is None else _done()


def _serialize_once(self: Any, binary_buffers: list[memoryview] | None = None) -> dict[str, Any]:
    """viser's ``Message.as_serializable_dict``, kept on a pose update's message after the first
    call: every client's sender serializes each message it sends itself (``_message_producer``),
    so a presenter's frame was serialized once per follower. A pose holds no array, so the dict
    is the same for every window it is sent in (a message with arrays is not kept: its
    placeholders number the buffers of one window)."""
    if type(self) not in _POSE_MESSAGES:
        return _ORIGINAL_SERIALIZE(self, binary_buffers)
    kept: dict[str, Any] | None = self.__dict__.get("_wmr_wire")
    if kept is not None:
        return kept
    before = None if binary_buffers is None else len(binary_buffers)
    out = _ORIGINAL_SERIALIZE(self, binary_buffers)
    if binary_buffers is not None and len(binary_buffers) == before:
        self.__dict__["_wmr_wire"] = out  # not a field: never on the wire, never compared
    return out


def _set_pose_vector(
    current: np.ndarray,
    value: Any,
    length: int,
    queue: Any,
    make_message: Any,
) -> None:
    """viser's ``_set_pose_vector`` (a node's ``position`` or ``wxyz`` setter) with its
    ``np.allclose`` test done on the 3 or 4 floats in Python: the same test (``|v - c| <= 1e-8 +
    1e-5 |c|``, a NaN never close, an infinity close only to itself), a tenth of the time. A playback frame
    sets about twenty of them, twice for a presenter (its own scene and the broadcast)."""
    value_cast = cast_vector(value, length)
    if all(
        v == c or (math.isfinite(c) and abs(v - c) <= 1e-8 + 1e-5 * abs(c))
        for v, c in zip(value_cast, current.tolist(), strict=True)
    ):
        return
    current[:] = value_cast
    queue(make_message(value_cast))


def _encode_window(outgoing: typing.Sequence[infra_messages.Message], zstd: zstandard.ZstdCompressor) -> bytes:
    """One window as viser's ``_message_producer`` puts it on the wire (its docstring: the
    zstd-compressed msgpack, then the raw buffers, 8-byte aligned)."""
    binary_buffers: list[memoryview] = []
    serialized = tuple(message.as_serializable_dict(binary_buffers) for message in outgoing)
    inner = msgspec.msgpack.encode(
        {
            "messages": serialized,
            "timestampSec": time.perf_counter(),
            "binaryBufferLengths": tuple(b.nbytes for b in binary_buffers),
        }
    )
    compressed = zstd.compress(inner)
    parts: list[bytes | memoryview] = [
        len(inner).to_bytes(8, "little"),
        len(compressed).to_bytes(8, "little"),
        compressed,
    ]
    _infra._append_aligned_buffers(parts, binary_buffers, 16 + len(compressed))
    return b"".join(parts)


#: A kept frame: the messages of a window (held, so their identities stay theirs) and their bytes.
SharedFrames = collections.deque[tuple[tuple[infra_messages.Message, ...], bytes]]


def _shared_frame(
    frames: SharedFrames, outgoing: typing.Sequence[infra_messages.Message], zstd: zstandard.ZstdCompressor
) -> bytes:
    """The bytes of ``outgoing``: a kept frame of the very same messages, else encoded and kept.

    The messages are compared by identity: a queued message never changes, and the kept tuple
    holds them, so an identity cannot be reused while its frame is kept. Every sender runs on the
    server's one event loop, so the deque needs no lock."""
    window = tuple(outgoing)
    for kept, data in frames:
        if len(kept) == len(window) and all(a is b for a, b in zip(kept, window, strict=True)):
            return data
    data = _encode_window(window, zstd)
    frames.append((window, data))
    return data


async def _message_producer(
    websocket: ServerConnection,
    buffer: AsyncMessageBuffer,
    client_id: int,
    backlog_done_message: infra_messages.Message | None = None,
) -> None:
    """viser's ``_message_producer`` (the loop that sends one client the windows of one buffer),
    sending a window of the broadcast buffer (the persistent one) that another client's sender
    has just encoded as those bytes: encoded once for the class. A client's own buffer is
    encoded as before. Its ``timestampSec`` is the first encoding's, which the browser reads only
    to pace the frames it receives."""
    window_generator = buffer.window_generator(client_id, backlog_done_message=backlog_done_message)
    zstd = zstandard.ZstdCompressor(level=1)
    frames: SharedFrames | None = None
    if buffer.persistent_messages:
        frames = buffer.__dict__.setdefault("_wmr_frames", collections.deque(maxlen=SHARED_FRAMES))
    try:
        while not buffer.done:
            try:
                outgoing = await window_generator.__anext__()
            except StopAsyncIteration:
                break
            if frames is None:
                data = _encode_window(outgoing, zstd)
            else:
                data = _shared_frame(frames, outgoing, zstd)
            await websocket.send(data)
    finally:
        await window_generator.aclose()


def installed() -> bool:
    """True once :func:`install` has replaced viser's methods."""
    return props_api.AssignablePropsBase._cast_value_recursive is _cast_value_recursive


def skip_reason(version: str | None = None) -> str | None:
    """Why :func:`install` would leave viser alone, or None when it patches.

    ``version`` stands for ``viser.__version__`` (the tests pass another release)."""
    version = viser.__version__ if version is None else version
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "false", "no", "off"):
        return f"{ENV_SWITCH}={os.environ[ENV_SWITCH]}"
    if version != WRITTEN_FOR:
        return f"viser {version} is installed; they were written for viser {WRITTEN_FOR}"
    hints = props_api.AssignablePropsBase.__dict__.get("_prop_hints")
    if (
        not isinstance(hints, functools.cached_property)
        or _ORIGINAL_CAST.__qualname__ != "AssignablePropsBase._cast_value_recursive"
        or _ORIGINAL_SERIALIZE.__qualname__ != "Message.as_serializable_dict"
        or _ORIGINAL_SET_POSE.__qualname__ != "_set_pose_vector"
        or _ORIGINAL_PRODUCER.__qualname__ != "_message_producer"
    ):
        return f"viser {version}'s methods are not the ones they replace"
    return None


def install() -> bool:
    """Replace viser's six functions (idempotent); True when they are in place.

    Skipped, with one log line that says why, on another viser than :data:`WRITTEN_FOR`, when the
    methods they replace changed, or when ``WMR_VISER_SPEEDUPS=0``."""
    if installed():
        return True
    reason = skip_reason()
    if reason is not None:
        log.warning("the lab's viser speed-ups are skipped: %s (app/server/viser_speedups.py)", reason)
        return False
    base = props_api.AssignablePropsBase
    cached = functools.cached_property(_prop_hints)
    cached.__set_name__(base, "_prop_hints")
    base._prop_hints = cached  # type: ignore[assignment]
    base._cast_value_recursive = _cast_value_recursive  # type: ignore[method-assign]
    _gui_api.GuiApi._create_gui_input = _create_gui_input  # type: ignore[method-assign]
    infra_messages.Message.as_serializable_dict = _serialize_once  # type: ignore[method-assign]
    _scene_handles._set_pose_vector = _set_pose_vector
    _infra._message_producer = _message_producer
    return True
