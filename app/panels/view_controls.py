"""View folder: this tab's camera and overlays.

"Frame path" frames the run on screen for this tab only (viser's own Reset View goes to one
server-wide camera, so it cannot be a tab's reset); "Plan view" looks straight down (the paper's
problem is planar: errors at true scale); "Follow robot" keeps the tricycle in the middle of the
view during playback; "Force arrows" draws the drive and steering torques at the front wheel and the ground's contact
forces on the wheels;
"Pin run" keeps the run on screen as an overlay (at most
:data:`app.scene.overlay.MAX_PINS`, each in its own hue, labelled by what differs), "Clear pins" drops
them. The camera itself is the session's :class:`app.scene.camera.CameraDirector`.
"""

from __future__ import annotations

from typing import cast

import viser

from ..scene.overlay import MAX_PINS
from .base import Panel, PanelContext, ViewActions

__all__ = ["ViewPanel", "ViewActions"]


class ViewPanel(Panel):
    """Frame path, Plan view, Follow robot, Force arrows, Pin run, Clear pins."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard = ctx.gui, ctx.guard
        actions = cast(ViewActions, ctx.actions)
        with gui.add_folder("View"):
            self.frame = gui.add_button(
                "Frame path", icon=viser.Icon.FOCUS_2, hint="frame the whole run in this tab's view"
            )
            self.plan = gui.add_checkbox(
                "Plan view", initial_value=False, hint="look straight down: the errors at true scale"
            )
            self.follow = gui.add_checkbox(
                "Follow robot", initial_value=False, hint="keep the tricycle in the middle of the view during playback"
            )
            self.forces = gui.add_checkbox(
                "Force arrows",
                initial_value=False,
                hint="arrows of the drive torque τ_f and the steering torque τ_α at the front wheel",
            )
            self.pin = gui.add_button(
                "Pin run",
                icon=viser.Icon.PIN,
                hint=f"keep the run on screen as an overlay (at most {MAX_PINS}; the oldest goes first)",
            )
            self.clear = gui.add_button("Clear pins", icon=viser.Icon.PINNED_OFF, disabled=True)

        @self.frame.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.frame_path()

        @self.plan.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.set_plan_view(bool(self.plan.value))

        @self.follow.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.set_follow_robot(bool(self.follow.value))

        @self.forces.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.set_force_arrows(bool(self.forces.value))

        @self.pin.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.pin_run()

        @self.clear.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            actions.clear_pins()

    def set_lecture(self, on: bool) -> None:
        """The lecture layout: the 3D view's legend in larger text (the session's :class:`app.scene.legend.Legend`)."""
        legend = getattr(self.ctx.actions, "legend", None)
        pinned = getattr(self.ctx.actions, "pinned", None)
        if legend is not None:
            legend.set_lecture(on, pinned() if pinned is not None else ())

    def set_pin_count(self, n: int) -> None:
        """``n`` runs are pinned: Clear pins is enabled when there are any."""
        disabled = n == 0
        if self.clear.disabled != disabled:
            self.clear.disabled = disabled
