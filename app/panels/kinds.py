"""A dropdown of a registry's kinds and the selected kind's controls, rebuilt when the kind changes.

Used for the controller (:data:`wmr_core.controllers.CONTROLLERS`) and the plant
(:data:`wmr_core.plants.PLANTS`): each kind is a model with its own fields, so switching kind
replaces the whole part of the scenario (:meth:`app.panels.form.ScenarioForm.switch_kind`) and the
controls below the dropdown are those of the new kind's fields (numbers declared with
:func:`wmr_core.fields.quantity`, and a dropdown for each ``Literal`` string field).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import viser

from wmr_core.controllers import CONTROLLERS
from wmr_core.registry import Registry

from .form import Guard, Handle, ScenarioForm, literal_options, set_value

__all__ = ["KindControls", "KIND_LABELS", "kind_label"]

#: Plain names of the registered kinds in the dropdowns (the schema's ``kind`` strings stay as they
#: are: they are interface in files and on the command line). A controller's is its class's label
#: (read from the registry); a kind not listed shows its own name.
KIND_LABELS: dict[str, Mapping[str, str]] = {
    "controller": CONTROLLERS.view(lambda cls: cls.display_label()),
    "plant": {
        "rigid": "rolling without slip (rigid)",
        "friction": "wheels can slide (friction)",
    },
}


def kind_label(head: str, kind: str) -> str:
    """The dropdown's name of ``head``'s kind ``kind`` (:data:`KIND_LABELS`, else the kind itself)."""
    return KIND_LABELS.get(head, {}).get(kind, kind)


def _summary(cls: type) -> str:
    """The first line of a class's docstring, without its final full stop."""
    return (cls.__doc__ or cls.__name__).strip().splitlines()[0].rstrip(".")


class KindControls:
    """The kind dropdown of ``registry`` at ``head`` and the chosen kind's controls.

    Parameters
    ----------
    gui, form, guard
        The panel's GUI, form and guard.
    folder : viser.GuiFolderHandle
        The folder the controls live in (and are rebuilt in, from a callback), not entered by the
        caller; nothing follows them there.
    registry : Registry
        The kinds to choose from (the dropdown's options, in registration order).
    head : str
        The scenario key (``"controller"``, ``"plant"``).
    label, hint : str
        The kind dropdown's label and hint (default: each kind's docstring summary).
    literal_labels : dict
        Labels of the ``Literal`` fields' dropdowns (``{"model": "Controller model"}``); a Literal
        field not listed here gets no control.
    literal_hints : dict
        Their hints (default: the field's description).
    literal_notes : dict
        A one-line markdown under a Literal field's dropdown (what the choice means, where it sits).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        form: ScenarioForm,
        guard: Guard,
        folder: viser.GuiFolderHandle,
        registry: Registry[Any],
        head: str,
        *,
        label: str,
        hint: str | None = None,
        literal_labels: dict[str, str],
        literal_hints: dict[str, str] | None = None,
        literal_notes: dict[str, str] | None = None,
    ) -> None:
        self._gui = gui
        self._folder = folder
        self._form = form
        self._guard = guard
        self._registry = registry
        self._head = head
        self._literal_labels = literal_labels
        self._literal_hints = literal_hints or {}
        self._literal_notes = literal_notes or {}
        self._labels = {k: kind_label(head, k) for k in registry.kinds()}
        self._kinds = {label: k for k, label in self._labels.items()}
        if hint is None:
            hint = "; ".join(f"{self._labels[k]}: {_summary(registry.get(k))}" for k in registry.kinds())
        with folder:
            self.kind = gui.add_dropdown(
                label, options=tuple(self._labels.values()), initial_value=self.label_of(form.kind_of(head)), hint=hint
            )
        self.controls: dict[str, Handle] = {}
        self.notes: list[viser.GuiMarkdownHandle] = []
        self._lecture = False
        self._keep: tuple[str, ...] = ()
        self._built: str | None = None
        self._build()

        @self.kind.on_update
        @guard
        def _(_event: viser.GuiEvent) -> None:
            if form.suppressed:
                return
            form.switch_kind(head, registry, self.kind_of(str(self.kind.value)))

        form.load_hooks.append(self._follow)

    def label_of(self, kind: str) -> str:
        """The dropdown option of ``kind``."""
        return self._labels.get(kind, kind)

    def kind_of(self, option: str) -> str:
        """The registry kind of a dropdown option (a kind's own name is accepted too: a hand-made message)."""
        return self._kinds.get(option, option)

    @property
    def selected_kind(self) -> str:
        """The registry kind the dropdown shows."""
        return self.kind_of(str(self.kind.value))

    @property
    def built_kind(self) -> str | None:
        """The kind whose controls are shown."""
        return self._built

    def _follow(self) -> None:
        """After a load or a kind switch: the dropdown shows the kind, the controls are its own."""
        kind = self._form.kind_of(self._head)
        if self.kind.value != self.label_of(kind):
            set_value(self.kind, self.label_of(kind))
        if kind != self._built:
            self._build()

    def _build(self) -> None:
        """(Re)build the controls of the form's current kind, below the dropdown."""
        for handle in self.controls.values():
            handle.remove()
        for note in self.notes:
            note.remove()
        self.notes = []
        self._form.unbind(list(self.controls.values()))
        kind = self._form.kind_of(self._head)
        cls = self._registry.get(kind, field=f"{self._head}.kind")
        with self._folder:  # also from a callback, where the current container is the root
            self.controls = dict(self._form.bind_fields(self._gui, cls, self._head, self._guard))
            for name, label in self._literal_labels.items():
                options = literal_options(cls, name) if name in cls.model_fields else None
                if options is None:
                    continue
                self.controls[name] = self._form.bind(
                    self._gui.add_dropdown(
                        label,
                        options=options,
                        initial_value=options[0],
                        hint=self._literal_hints.get(name) or cls.model_fields[name].description,
                    ),
                    self._head,
                    name,
                    to_model=str,
                    guard=self._guard,
                )
                text = self._literal_notes.get(name)
                if text:
                    self.notes.append(self._gui.add_markdown(text))
        self._built = kind
        self._apply_lecture()

    def set_lecture(self, on: bool, keep: tuple[str, ...] = ()) -> None:
        """In the lecture layout only the controls of ``keep`` (``("lam",)``) and the kind stay shown."""
        self._lecture, self._keep = on, keep
        self._apply_lecture()

    def _apply_lecture(self) -> None:
        for name, handle in self.controls.items():
            handle.visible = not self._lecture or name in self._keep
        for note in self.notes:
            note.visible = not self._lecture
