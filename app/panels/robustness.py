"""Robustness folder: what the paper's controller is not told (docs/physics.md §10, §11).

Built from the fields of :class:`wmr_core.plants.Robustness` (:func:`wmr_core.fields.field_specs`):
the actuator limits (each "unlimited" by default: a checkbox beside its control), the sensor noise
levels and the noise seed; and a switch to the friction plant, whose wheels can slide (its own
parameters are in the Vehicle folder's Plant choice, the same ``plant`` of the scenario).
"""

from __future__ import annotations

import functools
import math

import viser

from wmr_core.errors import ScenarioError
from wmr_core.fields import field_specs
from wmr_core.plants import PLANTS, Robustness

from .base import Panel, PanelContext
from .form import Handle, set_value
from .vehicle import OptionalField

#: The plant kind the "can slide" switch selects, and the one it returns to.
SLIDING_PLANT, ROLLING_PLANT = "friction", "rigid"
#: The actuator limits (None: unlimited) and their checkboxes' labels.
LIMITS = {
    "tau_f_max": "Drive torque unlimited",
    "tau_alpha_max": "Steering torque unlimited",
    "steering_rate_max": "Steering rate unlimited",
}
#: Largest seed the GUI's number box offers (a browser's numbers are exact to 2**53).
GUI_MAX_SEED = 2**53 - 1


class RobustnessPanel(Panel):
    """Actuator limits, sensor noise (and its seed) and the sliding plant."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        self._form = form
        specs = field_specs(Robustness)
        noise = tuple(name for name in specs if name not in LIMITS)
        with gui.add_folder("Robustness", expand_by_default=False) as self.folder:
            self.sliding = gui.add_checkbox(
                "Wheels can slide (friction plant)",
                initial_value=form.kind_of("plant") == SLIDING_PLANT,
                hint="the friction plant: lateral friction −μN tanh(v_lat/v_ε) instead of rolling without slip "
                "(docs/physics.md §11); its v_ε is under Vehicle > Plant",
            )
            with gui.add_folder("Actuator limits"):
                self.limits = {
                    # an unlimited limit's disabled control shows the top of its GUI range
                    name: OptionalField(
                        gui,
                        form,
                        guard,
                        Robustness,
                        "robustness",
                        name,
                        label,
                        functools.partial(float, specs[name].gui_max),
                    )
                    for name, label in LIMITS.items()
                }
            with gui.add_folder("Sensor noise"):
                self.noise: dict[str, Handle] = form.bind_fields(gui, Robustness, "robustness", guard, names=noise)
                self.seed = form.bind(
                    gui.add_number(
                        "Noise seed",
                        initial_value=0,
                        min=0,
                        max=GUI_MAX_SEED,
                        step=1,
                        hint=str(Robustness.model_fields["seed"].description),
                    ),
                    "robustness",
                    "seed",
                    to_model=_seed,
                    guard=guard,
                )
        self.controls: dict[str, Handle] = {name: c.control for name, c in self.limits.items()} | self.noise

        @self.sliding.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if form.suppressed:
                return
            form.switch_kind("plant", PLANTS, SLIDING_PLANT if self.sliding.value else ROLLING_PLANT)

        form.load_hooks.append(self._follow)

    def set_lecture(self, on: bool) -> None:
        """Hidden in the lecture layout: the robustness demos are presets (Presets folder)."""
        self.folder.visible = not on

    def _follow(self) -> None:
        """After a load or a plant switch: the checkbox says whether the plant can slide."""
        sliding = self._form.kind_of("plant") == SLIDING_PLANT
        if bool(self.sliding.value) != sliding:
            set_value(self.sliding, sliding)


def _seed(value: float) -> int:
    """The number box's value as the model's integer seed (a fraction is an error, not rounded)."""
    if not math.isfinite(value) or value != int(value):
        raise ScenarioError("robustness.seed", f"must be a whole number from 0 to {GUI_MAX_SEED}, got {value}")
    return int(value)
