"""The presets menu (:data:`wmr_core.presets.PRESETS`) with "Reset all", and the Teaching folder: notes
from static/teaching.md and what the loaded preset shows.

The presets menu is its own folder near the top of the controls (:class:`PresetsPanel`): it is
what a lecturer reaches for in a demo, and the lecture layout keeps it. Loading a preset runs it
through the session's worker like any other run; when that run is published, the Teaching folder
shows what the preset demonstrates and, for the paper's worked examples, the paper's predicted
torques beside the simulated ones (docs/physics.md §5a, §5b; made with the run's view:
:func:`app.views.numbers.comparison_markdown`). "Reset all" returns the tab to the
server's start scenario and makes the browser forget the one it saved (app/tab/store.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import viser

from wmr_core.errors import ScenarioError
from wmr_core.presets import PRESETS

from ..server.static_files import read_static_text
from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..views.run import RunView

__all__ = ["PresetsPanel", "TeachingPanel"]


#: The presets menu's first entry: no preset chosen yet.
CHOOSE = "(choose a demo)"


class PresetsPanel(Panel):
    """The presets menu: a dropdown of the presets' titles, "Load preset" and "Reset all"."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard, actions = ctx.gui, ctx.guard, ctx.actions
        self._names = {p.title: p.name for p in PRESETS.presets()}
        with gui.add_folder("Presets") as self.folder:
            # A placeholder first: the menu never claims the scenario on screen is a preset it is not.
            titles = (CHOOSE,) + tuple(self._names)
            self.preset = gui.add_dropdown(
                "Preset", options=titles, initial_value=CHOOSE, hint="a named scenario that shows one thing"
            )
            self.button = gui.add_button(
                "Load preset",
                icon=viser.Icon.BOOK,
                hint="load the chosen preset; the paper's examples compare its torques with the simulation (Teaching)",
            )
            self.reset = gui.add_button(
                "Reset all",
                icon=viser.Icon.REFRESH,
                hint="back to the lab's start scenario; the browser forgets the scenario it saved",
            )

        @self.button.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.load_preset(self.selected)

        @self.reset.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.reset_all()

    @property
    def selected(self) -> str:
        """The name of the preset chosen in the dropdown."""
        value = str(self.preset.value)
        if value == CHOOSE:
            raise ScenarioError("Preset", "choose a preset in the menu first")
        try:
            return self._names[value]
        except KeyError:  # a value the dropdown never offered (a hand-made message): one clear line
            raise ScenarioError("Preset", f"choose one of {', '.join(self._names)}") from None


class TeachingPanel(Panel):
    """The notes, and what the loaded preset shows (the paper's torques beside the simulated ones)."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        with gui.add_folder("Teaching", expand_by_default=False) as self.folder:
            try:
                notes = read_static_text("teaching.md")
            except (OSError, ValueError) as exc:
                notes = f"_teaching notes not found: {exc}_"
            self.notes = gui.add_markdown(notes)
            self.comparison = gui.add_markdown("")

    def show(self, view: RunView) -> None:
        if view.comparison is not None:
            self.comparison.content = view.comparison

    @property
    def text(self) -> str:
        """What the loaded preset shows, as on screen (a follower mirrors the presenter's)."""
        return str(self.comparison.content)

    def set_text(self, text: str) -> None:
        if self.comparison.content != text:
            self.comparison.content = text

    def set_lecture(self, on: bool) -> None:
        """The notes are the lecturer's own reading: hidden in the lecture layout (what a preset
        shows stays)."""
        self.notes.visible = not on
