"""The scenario being edited by one client, as a plain nested dict bound to GUI handles.

Each control is bound to a path in the dict (``("controller", "lam")``) with converters both
ways. A control change writes its path and asks for a re-run; loading a scenario (upload, preset,
reset) rewrites the dict and pushes every value back to the GUI without triggering re-runs (the
callbacks viser fires synchronously on assignment are suppressed on this thread), then asks for
exactly one run. Unknown fields (e.g. ``steering_limit``, a line's start point) survive every
edit, because the dict is the scenario's own ``model_dump``.

Controls are built from the models' field declarations (:func:`wmr_core.fields.field_specs`):
:func:`add_field_control` makes a slider (or a number box for a fine step) with the field's GUI
range, ``spec.title`` as its label and ``spec.hint`` as its hint. A kind-tagged part (the
trajectory, the controller, the plant) switches kind as a whole: :meth:`ScenarioForm.set_kind`
keeps each trajectory kind's last values, :meth:`ScenarioForm.switch_kind` gives the controller or
plant the new kind's defaults with the values both kinds have carried over.
"""

from __future__ import annotations

import contextlib
import copy
import math
import threading
import typing
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import viser
from pydantic import BaseModel

from wmr_core import Scenario
from wmr_core.fields import FieldSpec, field_specs
from wmr_core.registry import Registry
from wmr_core.trajectories import TRAJECTORIES

from ..server.viser_speedups import InlineCallback

__all__ = [
    "ScenarioForm",
    "Binding",
    "add_field_control",
    "literal_options",
    "set_value",
    "QuietSetter",
    "trajectory_kinds",
    "MAX_SLIDER_STEPS",
]

#: A field whose GUI range holds more steps than this gets a number box rather than a slider.
MAX_SLIDER_STEPS = 1000

T = TypeVar("T")
Handle = viser.GuiInputHandle[Any]  # a slider, number box, dropdown or checkbox
H = TypeVar("H", bound=Handle)
Guard = Callable[[Callable[..., Any]], Callable[..., Any]]


def set_value(handle: viser.GuiInputHandle[T], value: T) -> None:
    """Assign a control's value (viser's own setter; its stubs show the property as read-only)."""
    handle.value = value  # type: ignore[misc]  # viser declares the setter on a base mypy does not see


class QuietSetter:
    """Sets a control's value from the server so that the control's own callback can tell it from a
    user's change: viser calls a control's update callbacks in the thread that assigns its value,
    so while :meth:`set` assigns, :attr:`active` is True in that thread only (a user's change,
    handled on another thread at that moment, is still taken)."""

    def __init__(self) -> None:
        self._local = threading.local()

    @property
    def active(self) -> bool:
        """True inside :meth:`set`, in the thread that calls it: the callback is the server's own."""
        return bool(getattr(self._local, "active", False))

    def set(self, handle: viser.GuiInputHandle[T], value: T) -> None:
        self._local.active = True
        try:
            set_value(handle, value)
        finally:
            self._local.active = False


def trajectory_kinds() -> tuple[str, ...]:
    """The registered trajectory kinds (the Trajectory dropdown's options)."""
    return TRAJECTORIES.kinds()


@dataclass
class Binding:
    handle: Handle
    path: tuple[str, ...]  # first element "trajectory:<kind>" addresses that kind's memory
    to_model: Callable[[Any], Any]
    to_gui: Callable[[Any], Any]
    also: dict[str, Any] | None = None  # sibling keys set with this one (a spline's speed clears its times)


def _default_trajectories() -> dict[str, dict[str, Any]]:
    return {kind: TRAJECTORIES.create(kind).model_dump(mode="json") for kind in TRAJECTORIES.kinds()}


def add_field_control(gui: viser.GuiApi, spec: FieldSpec, initial: float | None = None) -> Handle:
    """A slider for ``spec`` (a number box when its step is fine for its range), labelled ``spec.title``.

    ``initial``: the value shown before the form pushes the scenario's (default: the field's default;
    a field whose default is None needs one).
    """
    lo, hi = spec.gui_min, spec.gui_max
    value = spec.default if isinstance(spec.default, (int, float)) else initial
    if value is None:
        value = lo if math.isfinite(lo) else 0.0
    step = spec.step
    finite = math.isfinite(lo) and math.isfinite(hi)
    if finite and step is not None and (hi - lo) / step <= MAX_SLIDER_STEPS:
        value = min(max(float(value), lo), hi)
        return gui.add_slider(spec.title, min=lo, max=hi, step=step, initial_value=value, hint=spec.hint or None)
    return gui.add_number(
        spec.title,
        initial_value=float(value),
        min=lo if math.isfinite(lo) else None,
        max=hi if math.isfinite(hi) else None,
        step=step,
        hint=spec.hint or None,
    )


def literal_options(model: type[BaseModel], name: str) -> tuple[str, ...] | None:
    """The choices of a ``Literal[...]`` string field (a dropdown's options), else None."""
    annotation = model.model_fields[name].annotation
    if typing.get_origin(annotation) is typing.Literal:
        args = typing.get_args(annotation)
        if all(isinstance(a, str) for a in args):
            return tuple(args)
    return None


def _copy_tree(value: Any) -> Any:
    """A copy of the form's plain tree (dicts, lists, tuples of JSON values), cheaper than
    ``copy.deepcopy``, which a dragged slider paid on every run it asked for (figures:
    docs/performance-history.md)."""
    if type(value) is dict:
        return {k: _copy_tree(v) for k, v in value.items()}
    if type(value) is list or type(value) is tuple:
        return type(value)(_copy_tree(v) for v in value)
    return copy.deepcopy(value) if isinstance(value, (dict, list, set)) else value


class ScenarioForm:
    """Holds the edited scenario dict; ``on_change()`` is called after every user edit."""

    def __init__(self, scenario: Scenario, on_change: Callable[[], None]) -> None:
        self._on_change = on_change
        self._local = threading.local()
        self._lock = threading.RLock()
        self.bindings: list[Binding] = []
        self.load_hooks: list[Callable[[], None]] = []
        self.trajectories = _default_trajectories()
        self.state: dict[str, Any] = {}
        self._set_state(scenario)

    # -- state ----------------------------------------------------------------------------
    def _set_state(self, scenario: Scenario) -> None:
        state = scenario.model_dump(mode="json")
        kind = state["trajectory"]["kind"]
        self.trajectories[kind] = state["trajectory"]
        self.state = state

    @property
    def kind(self) -> str:
        """The trajectory kind being edited."""
        return str(self.state["trajectory"]["kind"])

    def kind_of(self, head: str) -> str:
        """The ``kind`` of a tagged part (``"controller"``, ``"plant"``)."""
        return str(self.state[head]["kind"])

    def scenario(self) -> Scenario:
        """Validate the current dict into a Scenario (raises pydantic.ValidationError/ValueError)."""
        with self._lock:
            snapshot = _copy_tree(self.state)
        return Scenario.model_validate(snapshot)

    def scenario_or_none(self) -> Scenario | None:
        try:
            return self.scenario()
        except ValueError:  # the caller falls back to defaults
            return None

    @property
    def suppressed(self) -> bool:
        return getattr(self._local, "loading", 0) > 0

    def _get(self, path: tuple[str, ...]) -> Any:
        if len(path) == 1 and not path[0].startswith("trajectory:"):
            return self.state.get(path[0])
        node = self._container(path)
        return node.get(path[-1])

    def _container(self, path: tuple[str, ...]) -> dict[str, Any]:
        head = path[0]
        if head.startswith("trajectory:"):
            node = self.trajectories[head.split(":", 1)[1]]
        else:
            node = self.state[head]
        for key in path[1:-1]:
            node = node[key]
        return node

    def set(self, path: tuple[str, ...], value: Any, *, rerun: bool = True) -> None:
        with self._lock:
            if len(path) == 1 and not path[0].startswith("trajectory:"):
                self.state[path[0]] = value
            else:
                self._container(path)[path[-1]] = value
        if rerun and not self.suppressed:
            self._on_change()

    def changed(self) -> None:
        """Ask for a re-run after edits made with ``rerun=False``."""
        if not self.suppressed:
            self._on_change()

    def _after_kind_change(self) -> None:
        """Let the panels follow a kind change (quietly), then ask for one run."""
        if self.suppressed:
            return
        with self.quietly():
            for hook in self.load_hooks:
                hook()
        self._on_change()

    def set_kind(self, kind: str) -> None:
        """Edit the trajectory kind ``kind`` (each kind keeps its last values)."""
        TRAJECTORIES.get(kind, field="trajectory.kind")  # an unknown kind: one clear line
        with self._lock:
            if self.state["trajectory"]["kind"] == kind:
                return
            self.state["trajectory"] = self.trajectories[kind]
        self._after_kind_change()

    def switch_kind(self, head: str, registry: Registry[Any], kind: str) -> None:
        """Give ``state[head]`` (the controller, the plant) the defaults of ``kind``, with the values
        both kinds have (``rate_hz``, ``lam``, ...) carried over where the new kind accepts them."""
        cls = registry.get(kind, field=f"{head}.kind")
        with self._lock:
            old = self.state[head]
            if old.get("kind") == kind:
                return
            new = cls().model_dump(mode="json")
            shared = {key: old[key] for key in new if key != "kind" and key in old}
            try:
                new = cls.model_validate({**new, **shared}).model_dump(mode="json")
            except ValueError:  # a shared value the new kind does not accept: its defaults
                pass
            self.state[head] = new
        self._after_kind_change()

    # -- bindings -------------------------------------------------------------------------
    def bind(
        self,
        handle: H,
        *path: str,
        to_model: Callable[[Any], Any] = float,
        to_gui: Callable[[Any], Any] = lambda v: v,
        guard: Guard | None = None,
        also: dict[str, Any] | None = None,
    ) -> H:
        """Bind ``handle`` to ``path``: push the current value to it, write it back on every change."""
        b = Binding(handle, tuple(path), to_model, to_gui, also)
        self.bindings.append(b)

        def on_update(_event: viser.GuiEvent) -> None:
            if self.suppressed:
                return
            try:
                value = b.to_model(handle.value)
            except ValueError:  # a value the model cannot take (a fractional seed): the control snaps back
                with self.quietly():
                    self._push(b)
                raise
            for key, also_value in (b.also or {}).items():
                self.set((*b.path[:-1], key), also_value, rerun=False)
            self.set(b.path, value)

        # Push the value first: viser runs update callbacks on a server-side assignment too, and
        # a session still being built must not re-run from inside its own constructor.
        self._push(b)
        # On viser's event loop, not its thread pool: the work is a dict write and a queued run
        # (app/server/viser_speedups.py), and a drag sends 20 changes a second.
        handle.on_update(InlineCallback(guard(on_update) if guard is not None else on_update))
        return handle

    def bind_fields(
        self,
        gui: viser.GuiApi,
        model: type[BaseModel],
        head: str,
        guard: Guard,
        *,
        names: tuple[str, ...] | None = None,
        initial: dict[str, float] | None = None,
        also: dict[str, dict[str, Any]] | None = None,
    ) -> dict[str, Handle]:
        """A control per :func:`~wmr_core.fields.quantity` field of ``model`` (or of ``names``),
        bound to ``(head, name)``; the model's own fields first, then the inherited ones."""
        specs = field_specs(model)
        order = names if names is not None else _own_first(model, tuple(specs))
        handles: dict[str, Handle] = {}
        for name in order:
            spec = specs[name]
            control = add_field_control(gui, spec, (initial or {}).get(name))
            handles[name] = self.bind(control, head, name, guard=guard, also=(also or {}).get(name))
        return handles

    def unbind(self, handles: list[Handle]) -> None:
        """Forget the bindings of ``handles`` (their controls are being removed)."""
        gone = {id(h) for h in handles}
        self.bindings = [b for b in self.bindings if id(b.handle) not in gone]

    def _push(self, b: Binding) -> None:
        value = self._get(b.path)
        if value is None:
            return
        gui_value = b.to_gui(value)
        h = b.handle
        numeric = isinstance(gui_value, (int, float)) and not isinstance(gui_value, bool)
        if isinstance(h, (viser.GuiSliderHandle, viser.GuiNumberHandle)) and numeric:
            # Widen a slider for a loaded value outside its range rather than clamping it.
            if h.max is not None and gui_value > h.max:
                h.max = gui_value
            if h.min is not None and gui_value < h.min:
                h.min = gui_value
        set_value(h, gui_value)

    def load(self, scenario: Scenario, *, rerun: bool = True) -> None:
        """Replace the whole scenario and push it to every control, with no re-run per control;
        then one run (``rerun=False``: the caller submits it)."""
        with self.quietly():
            with self._lock:
                self.trajectories = _default_trajectories()
                self._set_state(scenario)
            for b in list(self.bindings):
                self._push(b)
            for hook in self.load_hooks:
                hook()
        if rerun:
            self._on_change()

    def revert(self, scenario: Scenario) -> None:
        """Snap every control back to ``scenario`` (the run on screen) after an invalid or impossible
        value, with no re-run; unlike :meth:`load`, the other trajectory kinds keep their last values."""
        with self.quietly():
            with self._lock:
                self._set_state(scenario)
            for b in list(self.bindings):
                self._push(b)
            for hook in self.load_hooks:
                hook()

    @contextlib.contextmanager
    def quietly(self) -> Iterator[None]:
        """Context: GUI assignments on this thread do not trigger re-runs."""
        self._local.loading = getattr(self._local, "loading", 0) + 1
        try:
            yield
        finally:
            self._local.loading -= 1


def _own_first(model: type[BaseModel], names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` with the fields ``model`` declares itself before those it inherits."""
    inherited = {
        n
        for base in model.__mro__[1:]
        if isinstance(base, type) and issubclass(base, BaseModel)
        for n in base.model_fields
    }
    return tuple(n for n in names if n not in inherited) + tuple(n for n in names if n in inherited)
