"""Vehicle folder: the plant (a kind of :data:`wmr_core.plants.PLANTS` and its fields), payload,
masses, inertias, geometry, contact (h, μ, g), reset to defaults.

Every number control is built from its field's declaration (:func:`wmr_core.fields.quantity` in
:class:`~wmr_core.VehicleParams` and :class:`~wmr_core.Scenario`): label, unit, GUI range and
step live there, once. ``mu_front`` and ``mu_rear`` default to None ("same as μ"): each gets a
checkbox beside its slider (:class:`OptionalField`, also used for the Robustness folder's limits).
"""

from __future__ import annotations

from collections.abc import Callable

import viser
from pydantic import BaseModel

from wmr_core import Scenario, VehicleParams
from wmr_core.fields import field_spec
from wmr_core.plants import PLANTS

from .base import Panel, PanelContext
from .form import Guard, Handle, ScenarioForm, add_field_control, set_value
from .kinds import KindControls

# The vehicle's fields per sub-folder (labels, ranges and steps come from the fields).
MASSES = ("m1", "m_f", "m_r", "m_l")
INERTIAS = ("J1", "I_f", "I_r", "I_l", "J_f1", "J_r1", "J_l1")
GEOMETRY = ("r_f", "r_w", "l_f", "l_r", "d")
CONTACT = ("h", "mu", "g")
#: Per-wheel friction overrides (None: the wheel uses ``mu``) and their "same as μ" checkbox labels.
OPTIONAL_MU = {"mu_front": "Front μ same as μ", "mu_rear": "Rear μ same as μ"}


#: What the plant's model choice means (docs/physics.md §2, §3).
PLANT_MODEL_HINT = (
    "the model the simulated robot obeys: paper = the paper's model (§2), exact = the exact multibody model "
    "(§3); they move alike when m_r = m_l and differ in the lateral forces λ2, λ5"
)
PLANT_MODEL_NOTE = "_Plant model: what the simulated robot obeys; the controller's own model is under Controller._"


class OptionalField:
    """A field whose None means "not set" (``mu_front``: same as μ; ``tau_f_max``: unlimited): a
    checkbox (checked: None) and the field's control, disabled while the box is checked.

    Parameters
    ----------
    gui, form, guard
        The panel's GUI, form and guard.
    model : type
        The model declaring ``name`` with :func:`~wmr_core.fields.quantity`.
    head, name : str
        The field's place in the scenario (``("vehicle", "mu_front")``).
    label : str
        The checkbox's label (``"Front μ same as μ"``).
    shown : callable
        The value the disabled control shows while the field is None (μ for a wheel's μ).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        form: ScenarioForm,
        guard: Guard,
        model: type[BaseModel],
        head: str,
        name: str,
        label: str,
        shown: Callable[[], float],
    ) -> None:
        self._form = form
        self._head = head
        self._name = name
        self._shown = shown
        spec = field_spec(model, name)
        self.unset = gui.add_checkbox(label, initial_value=True, hint=f"{head}.{name} = None: {spec.hint}")
        self.control = form.bind(add_field_control(gui, spec, shown()), head, name, guard=guard)

        @self.unset.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if form.suppressed:
                return
            self.control.disabled = bool(self.unset.value)
            form.set((head, name), None if self.unset.value else float(self.control.value))

        form.load_hooks.append(self.follow)
        self.follow()

    def follow(self) -> None:
        """Show the form's value: checked (the control disabled, showing ``shown()``) when it is None."""
        unset = self._form.state[self._head].get(self._name) is None
        with self._form.quietly():
            if bool(self.unset.value) != unset:
                set_value(self.unset, unset)
            if unset:
                set_value(self.control, float(self._shown()))
        self.control.disabled = unset


class VehiclePanel(Panel):
    """The plant, the payload and the vehicle's parameters."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, form, guard = ctx.gui, ctx.form, ctx.guard
        self.sliders: dict[str, Handle] = {}  # one per vehicle field, by name
        self._form = form
        self.rare: list[viser.GuiFolderHandle | viser.GuiButtonHandle] = []  # hidden in the lecture layout
        with gui.add_folder("Vehicle", expand_by_default=False):
            plant_folder = gui.add_folder("Plant")
            self.rare.append(plant_folder)
            self.plant = KindControls(
                gui,
                form,
                guard,
                plant_folder,
                PLANTS,
                "plant",
                label="Plant type",
                literal_labels={"model": "Plant model"},
                literal_hints={"model": PLANT_MODEL_HINT},
                literal_notes={"model": PLANT_MODEL_NOTE},
            )
            self.payload = form.bind(add_field_control(gui, field_spec(Scenario, "payload")), "payload", guard=guard)
            for title, names in (("Masses", MASSES), ("Inertias", INERTIAS), ("Geometry", GEOMETRY)):
                with gui.add_folder(title, expand_by_default=title == "Geometry") as sub:
                    self.rare.append(sub)
                    self.sliders.update(form.bind_fields(gui, VehicleParams, "vehicle", guard, names=names))
            with gui.add_folder("Contact", expand_by_default=False) as contact:
                self.rare.append(contact)
                self.sliders.update(form.bind_fields(gui, VehicleParams, "vehicle", guard, names=CONTACT))
                self.same_as_mu = {
                    name: OptionalField(gui, form, guard, VehicleParams, "vehicle", name, label, self._mu)
                    for name, label in OPTIONAL_MU.items()
                }
                self.sliders.update({name: c.control for name, c in self.same_as_mu.items()})
            self.reset = gui.add_button("Reset vehicle to defaults", icon=viser.Icon.REFRESH)
            self.rare.append(self.reset)

        @self.sliders["mu"].on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            for override in self.same_as_mu.values():  # a disabled "same as μ" slider shows μ
                override.follow()

        @self.reset.on_click
        @guard
        def _(_event: viser.GuiEvent) -> None:
            self.reset_to_defaults()

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps the payload (the controller does not know it) and hides the rest."""
        for handle in self.rare:
            handle.visible = not on

    def _mu(self) -> float:
        """μ as the form holds it (what a wheel "same as μ" uses)."""
        return float(self._form.state["vehicle"].get("mu", VehicleParams().mu))

    def reset_to_defaults(self) -> None:
        scenario = self._form.scenario_or_none()
        defaults = VehicleParams()
        if scenario is None:
            self._form.set(("vehicle",), defaults.model_dump(mode="json"), rerun=False)
            self._form.set(("payload",), 0.0, rerun=False)
            scenario = self._form.scenario()
        self._form.load(scenario.model_copy(update={"vehicle": defaults, "payload": 0.0}))
