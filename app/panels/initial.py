"""Initial error folder: offsets in the path frame at t0 (built from :class:`~wmr_core.scenario.InitialError`'s
fields) and the initial steering rate."""

from __future__ import annotations

from wmr_core.scenario import InitialError

from .base import Panel, PanelContext


def _rate_to_gui(v: str | float) -> str:
    return v if isinstance(v, str) else "reference"


class InitialErrorPanel(Panel):
    """Offsets from the reference at t0 and the initial steering rate."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        with gui.add_folder("Initial error", expand_by_default=False) as self.folder:
            offsets = form.bind_fields(
                gui, InitialError, "initial", guard, names=("lateral", "longitudinal", "heading")
            )
            self.lateral, self.longitudinal, self.heading = (
                offsets["lateral"],
                offsets["longitudinal"],
                offsets["heading"],
            )
            self.steering_rate = form.bind(
                gui.add_dropdown(
                    "Initial α̇",
                    options=("reference", "consistent"),
                    initial_value="reference",
                    hint="reference: the reference's α̇_d(t0); consistent: α̇*(t0), reproduces the ideal curve",
                ),
                "initial",
                "steering_rate",
                to_model=str,
                to_gui=_rate_to_gui,
                guard=guard,
            )

    def set_lecture(self, on: bool) -> None:
        """A rare control in a demo (the default 0.3 m offset shows the decay): hidden in the lecture layout."""
        self.folder.visible = not on
