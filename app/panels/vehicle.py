"""Vehicle folder: the plant (a kind of :data:`wmr_core.plants.PLANTS` and its fields), payload,
masses, inertias, geometry, reset to defaults."""

from __future__ import annotations

import viser

from wmr_core import VehicleParams
from wmr_core.plants import PLANTS

from .base import Panel, PanelContext
from .kinds import KindControls

# (field, label, min, max, step)
MASSES = (
    ("m1", "Frame mass m1 [kg]", 1.0, 200.0, 0.5),
    ("m_f", "Front wheel m_f [kg]", 0.1, 20.0, 0.1),
    ("m_r", "Right rear m_r [kg]", 0.1, 20.0, 0.1),
    ("m_l", "Left rear m_l [kg]", 0.1, 20.0, 0.1),
)
INERTIAS = (
    ("J1", "Frame yaw J1 [kg m²]", 0.0, 50.0, 0.01),
    ("I_f", "Front spin I_f [kg m²]", 0.0, 0.5, 0.001),
    ("I_r", "Right spin I_r [kg m²]", 0.0, 0.5, 0.001),
    ("I_l", "Left spin I_l [kg m²]", 0.0, 0.5, 0.001),
    ("J_f1", "Front yaw J_f1 [kg m²]", 0.0005, 0.5, 0.0005),
    ("J_r1", "Right yaw J_r1 [kg m²]", 0.0, 0.5, 0.0005),
    ("J_l1", "Left yaw J_l1 [kg m²]", 0.0, 0.5, 0.0005),
)
GEOMETRY = (
    ("r_f", "Front radius r_f [m]", 0.02, 0.5, 0.01),
    ("r_w", "Rear radius r_w [m]", 0.02, 0.5, 0.01),
    ("l_f", "c to front l_f [m]", 0.05, 2.0, 0.01),
    ("l_r", "c to rear axle l_r [m]", 0.05, 2.0, 0.01),
    ("d", "Half track d [m]", 0.05, 1.0, 0.01),
)


class VehiclePanel(Panel):
    """The plant, the payload and the vehicle's parameters."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        defaults = VehicleParams()
        self.sliders: dict[str, viser.GuiSliderHandle[float]] = {}
        self._form = form
        with gui.add_folder("Vehicle", expand_by_default=False):
            self.plant = KindControls(
                gui,
                form,
                guard,
                gui.add_folder("Plant"),
                PLANTS,
                "plant",
                label="Plant type",
                literal_labels={"model": "Plant model"},
            )
            self.payload = form.bind(
                gui.add_slider(
                    "Payload [kg]",
                    min=0.0,
                    max=100.0,
                    step=0.5,
                    initial_value=0.0,
                    hint="mass added to the plant at c; the controller does not know it",
                ),
                "payload",
                guard=guard,
            )
            for title, group in (("Masses", MASSES), ("Inertias", INERTIAS), ("Geometry", GEOMETRY)):
                with gui.add_folder(title, expand_by_default=title == "Geometry"):
                    for field, label, lo, hi, step in group:
                        init = float(getattr(defaults, field))
                        self.sliders[field] = form.bind(
                            gui.add_slider(label, min=lo, max=hi, step=step, initial_value=init),
                            "vehicle",
                            field,
                            guard=guard,
                        )
            self.reset = gui.add_button("Reset vehicle to defaults", icon=viser.Icon.REFRESH)

        @self.reset.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            self.reset_to_defaults()

    def reset_to_defaults(self) -> None:
        scenario = self._form.scenario_or_none()
        defaults = VehicleParams()
        if scenario is None:
            self._form.set(("vehicle",), defaults.model_dump(mode="json"), rerun=False)
            self._form.set(("payload",), 0.0, rerun=False)
            scenario = self._form.scenario()
        self._form.load(scenario.model_copy(update={"vehicle": defaults, "payload": 0.0}))
