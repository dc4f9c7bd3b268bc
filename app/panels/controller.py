"""Controller folder: the controller type (a kind of :data:`wmr_core.controllers.CONTROLLERS`) and
that kind's own parameters, built from its fields; the model inside the controller."""

from __future__ import annotations

import viser

from wmr_core.controllers import CONTROLLERS

from .base import Panel, PanelContext
from .form import Handle
from .kinds import KindControls

#: What the controller's model choice means (docs/physics.md §2, §3).
MODEL_HINT = (
    "the dynamic model the controller computes its torques from: paper = the paper's model (§2, with its "
    "errata), exact = the exact multibody model (§3); the plant's own model is under Vehicle > Plant"
)
MODEL_NOTE = "_Controller model: what the controller believes (paper §2 or exact §3); the robot obeys the plant model._"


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
            literal_hints={"model": MODEL_HINT},
            literal_notes={"model": MODEL_NOTE},
        )

    @property
    def kind(self) -> viser.GuiDropdownHandle[str]:
        return self.kinds.kind

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps the controller type and λ."""
        self.kinds.set_lecture(on, keep=("lam",))

    def control(self, name: str) -> Handle:
        """The control of the current kind's field ``name`` (``"lam"``, ``"rate_hz"``, ...)."""
        return self.kinds.controls[name]
