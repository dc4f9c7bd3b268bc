"""Controller folder: λ, k_s, control rate, controller type and the model inside the controller."""

from __future__ import annotations

import viser

from ..form import ScenarioForm


class ControllerPanel:
    def __init__(self, gui: viser.GuiApi, form: ScenarioForm, guard) -> None:
        with gui.add_folder("Controller"):
            self.lam = form.bind(
                gui.add_slider(
                    "λ",
                    min=0.1,
                    max=10.0,
                    step=0.1,
                    initial_value=2.0,
                    hint="pole of the error dynamics e'' + 2λe' + λ²e = 0 [1/s]",
                ),
                "controller",
                "lam",
                guard=guard,
            )
            self.k_s = form.bind(
                gui.add_slider(
                    "k_s",
                    min=0.0,
                    max=100.0,
                    step=1.0,
                    initial_value=30.0,
                    hint="steering-rate gain: how fast α̇ is pulled onto α̇* [1/s]",
                ),
                "controller",
                "k_s",
                guard=guard,
            )
            self.rate = form.bind(
                gui.add_slider(
                    "Control rate [Hz]",
                    min=50.0,
                    max=2000.0,
                    step=50.0,
                    initial_value=1000.0,
                    hint="torques are held constant between control steps (ZOH)",
                ),
                "controller",
                "rate_hz",
                guard=guard,
            )
            self.eps = form.bind(
                gui.add_number(
                    "ε regulariser",
                    initial_value=1e-3,
                    min=0.0,
                    max=1.0,
                    step=1e-4,
                    hint="damped inverse near u = 0; from rest use ε >= 0.05",
                ),
                "controller",
                "eps",
                guard=guard,
            )
            self.kind = form.bind(
                gui.add_dropdown(
                    "Controller type",
                    options=("tracking", "open_loop"),
                    initial_value="tracking",
                    hint="tracking: the spec's closed-loop law; open_loop: the paper's planned route",
                ),
                "controller",
                "kind",
                to_model=str,
                guard=guard,
            )
            self.model = form.bind(
                gui.add_dropdown(
                    "Controller model",
                    options=("paper", "exact"),
                    initial_value="paper",
                    hint="the dynamic model used inside the controller",
                ),
                "controller",
                "model",
                to_model=str,
                guard=guard,
            )

    @property
    def lam_value(self) -> float:
        return float(self.lam.value)
