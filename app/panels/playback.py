"""Playback folder: play/pause, a time slider to scrub, speed 0.25x..4x, loop."""

from __future__ import annotations

from typing import TYPE_CHECKING

import viser

from .base import Panel, PanelContext
from .form import QuietSetter

if TYPE_CHECKING:
    from ..views.run import RunView

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


class PlaybackPanel(Panel):
    """Play/pause, the time slider, speed and loop; the session's player reads speed and loop."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard, actions = ctx.gui, ctx.guard, ctx.actions
        with gui.add_folder("Playback"):
            self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.time = gui.add_slider("Time [s]", min=0.0, max=20.0, step=0.01, initial_value=0.0)
            self.speed_choice = gui.add_dropdown("Speed", options=SPEEDS, initial_value="1x")
            self.loop = gui.add_checkbox("Loop", initial_value=True)
        self._setting_time = QuietSetter()  # the player moves the slider: not a user's scrub

        @self.play.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.toggle_play()

        @self.time.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if not self._setting_time.active:
                actions.scrub(float(self.time.value))

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps play, the time slider and the speed; the loop switch is hidden."""
        self.loop.visible = not on

    @property
    def speed(self) -> float:
        return float(self.speed_choice.value.rstrip("x"))

    @property
    def looping(self) -> bool:
        return bool(self.loop.value)

    def set_playing(self, playing: bool) -> None:
        self.play.label = "Pause" if playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def show(self, view: RunView) -> None:
        duration = view.track.duration
        if duration > 0 and abs(self.time.max - duration) > 1e-9:
            self.time.max = float(duration)

    def set_time(self, t: float, *, scrubbed: bool = False) -> None:
        """Move the slider without treating it as a user scrub (not while the user moves it)."""
        if scrubbed:
            return
        self._setting_time.set(self.time, round(float(t), 2))
