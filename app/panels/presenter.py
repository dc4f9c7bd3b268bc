"""Presenter folder: become the presenter (passcode), follow the presenter, copy its scenario.

Every control is this tab's own (``client.gui``): ``server.gui`` is shared and writable by every
client, so a student's switch never moves anyone else's. The presenter's scene is mirrored by
:class:`app.tab.presenter.PresenterHub`; this panel only shows its state and asks the session
(``ctx.actions``) to present, follow or copy.
"""

from __future__ import annotations

import viser

from .base import Panel, PanelContext
from .form import QuietSetter, set_value

__all__ = ["PresenterPanel", "whose_run_text", "FOLLOW_LABEL", "RUN_LABEL", "COPY_LABEL", "PRESENT_LABEL", "STOP_LABEL"]

FOLLOW_LABEL = "Follow presenter"
RUN_LABEL = "Presenter run"
COPY_LABEL = "Copy presenter's scenario"
PRESENT_LABEL = "Present"
STOP_LABEL = "Stop presenting"
WAITING = "(waiting for the presenter)"


def whose_run_text(presenter_marker: str | None, presenter_tab: int | None, own_marker: str, camera: str) -> str:
    """The follower's line under ``Presenter run``: whose run is on screen, and where its own went."""
    who = "the presenter" if presenter_tab is None else f"the presenter (tab {presenter_tab})"
    shown = f"run {presenter_marker} of {who}" if presenter_marker else f"no run of {who} yet"
    return (
        f"**On screen: {shown}**, with its pins, sweep, comparison and camera ({camera}). "
        f"Your own run {own_marker} stays in `Run`: switch off {FOLLOW_LABEL} to see it."
    )


class PresenterPanel(Panel):
    """The "Presenter" folder of one tab."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard, actions = ctx.gui, ctx.guard, ctx.actions
        self.enabled = bool(actions.presenter_enabled())
        self.following = False
        self._presenting = False
        self._setting = QuietSetter()  # the hub sets the switch: not a user's change
        # With presenter mode on, the folder comes first (a student on a phone finds the switch
        # without scrolling); off, it stays last, folded, in its place in PANELS.
        order = 0.0 if self.enabled else None
        with gui.add_folder("Presenter", order=order, expand_by_default=self.enabled):
            self.status = gui.add_markdown(
                "Nobody is presenting."
                if self.enabled
                else "Presenter mode is off: start the lab with --presenter-code CODE (or WMR_PRESENTER_CODE)."
            )
            self.follow = gui.add_checkbox(
                FOLLOW_LABEL,
                initial_value=False,
                disabled=not self.enabled,
                hint="show the presenter's scene and charts here, read-only; off: your own run again",
            )
            self.presenter_run = gui.add_text(
                RUN_LABEL,
                initial_value=WAITING,
                disabled=True,
                visible=False,
                hint="the presenter's run on your screen: #<n> λ=<value> (your own run stays in 'Run')",
            )
            # Whose run is on screen, in words: the field above is easy to misread beside Run.
            self.whose = gui.add_markdown("", visible=False)
            self.copy = gui.add_button(COPY_LABEL, disabled=not self.enabled, icon=viser.Icon.COPY)
            # The lecturer's part, folded: students need only the switch and the copy button.
            with gui.add_folder("Lecturer", expand_by_default=False, visible=self.enabled):
                self.passcode = gui.add_text(
                    "Passcode", initial_value="", hint="the lecturer's code (--presenter-code)"
                )
                self.present = gui.add_button(PRESENT_LABEL, icon=viser.Icon.PRESENTATION)

        @self.follow.on_update
        def _(_event: viser.GuiEvent) -> None:
            if self._setting.active:
                return
            on = bool(self.follow.value)
            guard(actions.follow_presenter)(on)
            if self.following != on:  # refused (one line was shown): the switch snaps back
                self._set_follow(self.following)

        @self.copy.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.copy_presenter_scenario()

        @self.present.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if self._presenting:
                actions.stop_presenting()
            else:
                code = str(self.passcode.value)
                set_value(self.passcode, "")  # never left on screen, right or wrong
                actions.present(code)

    def _set_follow(self, on: bool) -> None:
        self._setting.set(self.follow, on)

    # -- told by the hub ------------------------------------------------------------------
    def set_following(self, on: bool, marker: str | None) -> None:
        """This tab now follows (or no longer follows) the presenter."""
        self.following = on
        if bool(self.follow.value) != on:
            self._set_follow(on)
        if on:
            set_value(self.presenter_run, marker or WAITING)
        self.presenter_run.visible = on
        self.whose.visible = on

    def set_whose(self, text: str) -> None:
        """The line that says whose run is on screen (see :func:`whose_run_text`)."""
        if self.whose.content != text:
            self.whose.content = text

    def set_presenter_run(self, marker: str) -> None:
        """The presenter's run ``#<n> λ=<value>`` is now on this tab's screen."""
        set_value(self.presenter_run, marker)

    def set_status(self, text: str, *, presenting: bool) -> None:
        self.status.content = text
        if presenting != self._presenting:
            self._presenting = presenting
            self.present.label = STOP_LABEL if presenting else PRESENT_LABEL
            self.passcode.visible = not presenting
            # The presenter's own tab (often the projected one) keeps only its status and the stop
            # button: following or copying itself means nothing.
            self.follow.visible = not presenting
            self.copy.visible = not presenting
