"""Initial error folder: offsets in the path frame at t0 and the initial steering rate."""

from __future__ import annotations

from .base import Panel, PanelContext


def _rate_to_gui(v: str | float) -> str:
    return v if isinstance(v, str) else "reference"


class InitialErrorPanel(Panel):
    """Offsets from the reference at t0 and the initial steering rate."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        with gui.add_folder("Initial error", expand_by_default=False):
            self.lateral = form.bind(
                gui.add_slider(
                    "Lateral [m]",
                    min=-1.0,
                    max=1.0,
                    step=0.01,
                    initial_value=0.3,
                    hint="offset along the path's left normal at t0",
                ),
                "initial",
                "lateral",
                guard=guard,
            )
            self.longitudinal = form.bind(
                gui.add_slider(
                    "Longitudinal [m]",
                    min=-1.0,
                    max=1.0,
                    step=0.01,
                    initial_value=0.0,
                    hint="offset along the path tangent at t0",
                ),
                "initial",
                "longitudinal",
                guard=guard,
            )
            self.heading = form.bind(
                gui.add_slider(
                    "Heading [rad]",
                    min=-0.8,
                    max=0.8,
                    step=0.01,
                    initial_value=0.0,
                    hint="heading error at t0 (gives ė0 ≠ 0)",
                ),
                "initial",
                "heading",
                guard=guard,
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
