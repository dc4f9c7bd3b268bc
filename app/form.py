"""The scenario being edited by one client, as a plain nested dict bound to GUI handles.

Each control is bound to a path in the dict (``("controller", "lam")``) with converters both
ways. A control change writes its path and asks for a re-run; loading a scenario (upload, paper
example, reset) rewrites the dict and pushes every value back to the GUI without triggering
re-runs (the callbacks viser fires synchronously on assignment are suppressed on this thread),
then asks for exactly one run. Unknown fields (e.g. ``steering_limit``, a line's start point)
survive every edit, because the dict is the scenario's own ``model_dump``.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["ScenarioForm", "Binding", "TRAJECTORY_KINDS"]

TRAJECTORY_KINDS = ("line", "circle", "spline")


@dataclass
class Binding:
    handle: Any
    path: tuple[str, ...]  # first element "trajectory:<kind>" addresses that kind's memory
    to_model: Callable[[Any], Any]
    to_gui: Callable[[Any], Any]


def _default_trajectories() -> dict[str, dict]:
    from wmr_core.trajectories import CircleTrajectory, LineTrajectory, SplineTrajectory

    return {
        "line": LineTrajectory().model_dump(mode="json"),
        "circle": CircleTrajectory().model_dump(mode="json"),
        "spline": SplineTrajectory().model_dump(mode="json"),
    }


class ScenarioForm:
    """Holds the edited scenario dict; ``on_change()`` is called after every user edit."""

    def __init__(self, scenario, on_change: Callable[[], None]) -> None:
        self._on_change = on_change
        self._local = threading.local()
        self._lock = threading.RLock()
        self.bindings: list[Binding] = []
        self.load_hooks: list[Callable[[], None]] = []
        self.trajectories = _default_trajectories()
        self.state: dict = {}
        self._set_state(scenario)

    # -- state ----------------------------------------------------------------------------
    def _set_state(self, scenario) -> None:
        state = scenario.model_dump(mode="json")
        kind = state["trajectory"]["kind"]
        self.trajectories[kind] = state["trajectory"]
        self.state = state

    @property
    def kind(self) -> str:
        return self.state["trajectory"]["kind"]

    def scenario(self):
        """Validate the current dict into a Scenario (raises pydantic.ValidationError/ValueError)."""
        from wmr_core import Scenario

        with self._lock:
            snapshot = copy.deepcopy(self.state)
        return Scenario.model_validate(snapshot)

    def scenario_or_none(self):
        try:
            return self.scenario()
        except Exception:  # noqa: BLE001 - the caller falls back to defaults
            return None

    @property
    def suppressed(self) -> bool:
        return getattr(self._local, "loading", 0) > 0

    def _get(self, path: tuple[str, ...]) -> Any:
        if len(path) == 1 and not path[0].startswith("trajectory:"):
            return self.state.get(path[0])
        node = self._container(path)
        return node.get(path[-1])

    def _container(self, path: tuple[str, ...]) -> dict:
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

    def set_kind(self, kind: str) -> None:
        if kind not in TRAJECTORY_KINDS:
            raise ValueError(f"unknown trajectory kind {kind!r}; choose one of {', '.join(TRAJECTORY_KINDS)}")
        with self._lock:
            self.state["trajectory"] = self.trajectories[kind]
        if not self.suppressed:
            for hook in self.load_hooks:
                hook()
            self._on_change()

    # -- bindings -------------------------------------------------------------------------
    def bind(self, handle, *path: str, to_model: Callable = float, to_gui: Callable = lambda v: v, guard=None):
        b = Binding(handle, tuple(path), to_model, to_gui)
        self.bindings.append(b)

        def on_update(_event) -> None:
            if self.suppressed:
                return
            self.set(b.path, b.to_model(handle.value))

        # Push the value first: viser runs update callbacks on a server-side assignment too, and
        # a session still being built must not re-run from inside its own constructor.
        self._push(b)
        handle.on_update(guard(on_update) if guard is not None else on_update)
        return handle

    def _push(self, b: Binding) -> None:
        value = self._get(b.path)
        if value is None:
            return
        gui_value = b.to_gui(value)
        h = b.handle
        if hasattr(h, "max") and isinstance(gui_value, (int, float)) and not isinstance(gui_value, bool):
            # Widen a slider for a loaded value outside its range rather than clamping it.
            if gui_value > h.max:
                h.max = gui_value
            if gui_value < h.min:
                h.min = gui_value
        h.value = gui_value

    def load(self, scenario) -> None:
        """Replace the whole scenario and push it to every control, with no re-run per control."""
        self._local.loading = getattr(self._local, "loading", 0) + 1
        try:
            with self._lock:
                self.trajectories = _default_trajectories()
                self._set_state(scenario)
            for b in self.bindings:
                self._push(b)
            for hook in self.load_hooks:
                hook()
        finally:
            self._local.loading -= 1
        self._on_change()

    def quietly(self):
        """Context: GUI assignments on this thread do not trigger re-runs."""
        form = self

        class _Quiet:
            def __enter__(self_inner):
                form._local.loading = getattr(form._local, "loading", 0) + 1

            def __exit__(self_inner, *exc):
                form._local.loading -= 1

        return _Quiet()
