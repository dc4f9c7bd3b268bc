"""Playback folder: play/pause, a time slider to scrub, speed 0.25x..4x, loop."""

from __future__ import annotations

import viser

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


class PlaybackPanel:
    def __init__(self, gui: viser.GuiApi, guard, on_play, on_scrub) -> None:
        with gui.add_folder("Playback"):
            self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.time = gui.add_slider("Time [s]", min=0.0, max=20.0, step=0.01, initial_value=0.0)
            self.speed_choice = gui.add_dropdown("Speed", options=SPEEDS, initial_value="1x")
            self.loop = gui.add_checkbox("Loop", initial_value=True)
        self._setting_time = False

        @self.play.on_click
        @guard
        def _(_event) -> None:
            on_play()

        @self.time.on_update
        @guard
        def _(_event) -> None:
            if not self._setting_time:
                on_scrub(float(self.time.value))

    @property
    def speed(self) -> float:
        return float(self.speed_choice.value.rstrip("x"))

    @property
    def looping(self) -> bool:
        return bool(self.loop.value)

    def set_playing(self, playing: bool) -> None:
        self.play.label = "Pause" if playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def set_duration(self, duration: float) -> None:
        if duration > 0 and abs(self.time.max - duration) > 1e-9:
            self.time.max = float(duration)

    def set_time(self, t: float) -> None:
        """Move the slider without treating it as a user scrub."""
        self._setting_time = True
        try:
            self.time.value = round(float(t), 2)
        finally:
            self._setting_time = False
