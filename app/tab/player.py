"""Playback of one session: a clock, play/pause/scrub/loop/speed, and the thread that draws frames.

The player knows only time: it advances ``time`` by ``speed() / fps`` per frame over
``[0, duration]`` and calls ``draw(t, slow_ui)`` for each frame (the session draws the pose and
flushes it to its client). Every state change and every frame happens under the session's lock,
so a frame never interleaves with the publishing of a new run.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

__all__ = ["Player", "PLAYBACK_FPS", "SLOW_UI_EVERY"]

log = logging.getLogger(__name__)

PLAYBACK_FPS = 60.0
SLOW_UI_EVERY = 4  # time slider and playhead chart: every 4th frame (15 Hz)


class Player:
    """The playback clock and its thread.

    Parameters
    ----------
    draw : callable ``(t, slow_ui) -> None``
        Draws the frame at time ``t``; ``slow_ui`` also moves the time slider and the playhead.
    lock : threading.RLock
        The session's lock, held for every state change and frame.
    speed, looping : callables
        The current playback speed (×) and whether to loop (the Playback panel's controls).
    on_playing : callable ``(playing) -> None``
        Told when playback starts or stops (the Play button's label).
    fps : float
        Frames per second of the thread.
    name : str
        The thread's name.
    """

    def __init__(
        self,
        draw: Callable[[float, bool], None],
        lock: threading.RLock,
        *,
        speed: Callable[[], float],
        looping: Callable[[], bool],
        on_playing: Callable[[bool], None],
        fps: float = PLAYBACK_FPS,
        name: str = "wmr-play",
    ) -> None:
        self._draw = draw
        self._lock = lock
        self._speed = speed
        self._looping = looping
        self._on_playing = on_playing
        self._frame_dt = 1.0 / fps
        self.playing = False
        self.time = 0.0
        self.duration = 0.0
        self.frames_sent = 0
        self._closed = False
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def set_duration(self, duration: float) -> None:
        """A new run's length: the clock stays where it was, within the new run."""
        with self._lock:
            self.duration = max(0.0, float(duration))
            self.time = min(self.time, self.duration)

    def toggle(self) -> bool:
        """Play (from the start if at the end) or pause; the new state."""
        with self._lock:
            self._set_playing(not self.playing)
            if self.playing and self.time >= self.duration - 1e-9:
                self.time = 0.0
            return self.playing

    def scrub(self, t: float) -> float:
        """Move the clock to ``t`` (>= 0; a non-finite time is a ValueError); the time set."""
        if not math.isfinite(t):
            raise ValueError("time must be finite")
        with self._lock:
            self.time = max(0.0, float(t))
            return self.time

    def close(self, timeout: float = 2.0) -> None:
        """End the thread (bounded wait)."""
        self._closed = True
        self._wake.set()
        self._thread.join(timeout)

    def _set_playing(self, playing: bool) -> None:
        self.playing = playing
        self._on_playing(playing)
        if playing:
            self._wake.set()
        else:
            self._wake.clear()

    def _advance(self) -> bool:
        """One frame's step of the clock; whether to draw with the slow UI too."""
        self.time += self._frame_dt * self._speed()
        if self.time > self.duration:
            if self._looping():
                self.time = 0.0
            else:
                self.time = self.duration
                self._set_playing(False)
        return not self.playing

    def _loop(self) -> None:
        frame = 0
        next_t = time.perf_counter()
        while not self._closed:
            if not self._wake.wait(0.5):
                next_t = time.perf_counter()
                continue
            if self._closed:
                return
            try:
                with self._lock:
                    if self.playing:
                        stopped = self._advance()
                        frame += 1
                        self._draw(self.time, stopped or frame % SLOW_UI_EVERY == 0)
                        self.frames_sent += 1
            except Exception:
                log.exception("%s: playback frame failed", self._thread.name)
                self.playing = False  # not through on_playing: the GUI may be what failed
                self._wake.clear()
            next_t += self._frame_dt
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()
