"""Controller folder: the controller type (a kind of :data:`wmr_core.controllers.CONTROLLERS`) and
that kind's own parameters, built from its fields; the model inside the controller."""

from __future__ import annotations

import viser

from wmr_core.controllers import CONTROLLERS

from ..form import Handle
from .base import Panel, PanelContext
from .kinds import KindControls


class ControllerPanel(Panel):
    """The controller's kind dropdown and the kind's controls (rebuilt when the kind changes)."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        self.kinds = KindControls(
            gui,
            ctx.form,
            ctx.guard,
            gui.add_folder("Controller"),
            CONTROLLERS,
            "controller",
            label="Controller type",
            literal_labels={"model": "Controller model"},
            literal_hints={"model": "the dynamic model used inside the controller"},
        )

    @property
    def kind(self) -> viser.GuiDropdownHandle[str]:
        return self.kinds.kind

    def control(self, name: str) -> Handle:
        """The control of the current kind's field ``name`` (``"lam"``, ``"rate_hz"``, ...)."""
        return self.kinds.controls[name]
