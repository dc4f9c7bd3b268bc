"""What every panel gets and what it may implement.

A panel is built with one :class:`PanelContext` (the client's GUI, the session's form, its error
guard and the session's actions) and may react to two events of its session: a run published
(:meth:`Panel.show`, inside the run's atomic group) and the playback time moved
(:meth:`Panel.set_time`). Both default to doing nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import viser

from .form import ScenarioForm

if TYPE_CHECKING:
    from ..views.run import RunView

__all__ = ["Actions", "ViewActions", "Guard", "Panel", "PanelContext"]

F = TypeVar("F", bound=Callable[..., Any])


class Guard(Protocol):
    """Wraps a GUI callback so that an error is reported to the client, never lost."""

    def __call__(self, fn: F) -> F: ...


class ViewActions(Protocol):
    """The 3D view's camera, force arrows and pinned runs (app/scene/camera.py, app/scene/overlay.py; the View
    folder, app/panels/view_controls.py)."""

    def frame_path(self) -> None: ...

    def set_plan_view(self, on: bool) -> None: ...

    def set_follow_robot(self, on: bool) -> None: ...

    def set_force_arrows(self, on: bool) -> None: ...

    def pin_run(self) -> None: ...

    def clear_pins(self) -> None: ...


class Actions(ViewActions, Protocol):
    """What a panel may ask its session to do (implemented by :class:`app.tab.session.Session`)."""

    def toggle_play(self) -> None: ...

    def scrub(self, t: float) -> None: ...

    def download(self, what: str) -> None: ...

    def upload(self, name: str, content: bytes) -> None: ...

    def load_preset(self, name: str) -> None: ...

    def sync_waypoints(self) -> None: ...

    def charts_resized(self) -> None: ...

    def reset_all(self) -> None: ...

    # Presenter mode (app/tab/presenter.py, app/panels/presenter.py)
    def presenter_enabled(self) -> bool: ...

    def present(self, code: str) -> None: ...

    def stop_presenting(self) -> None: ...

    def follow_presenter(self, on: bool) -> None: ...

    def copy_presenter_scenario(self) -> None: ...


@dataclass(frozen=True)
class PanelContext:
    """Everything a panel's builder needs."""

    gui: viser.GuiApi
    form: ScenarioForm
    guard: Guard
    actions: Actions


class Panel:
    """Base of the panels listed in :data:`app.panels.PANELS`; builds its controls in ``__init__``."""

    def __init__(self, ctx: PanelContext) -> None:
        self.ctx = ctx

    def show(self, view: RunView) -> None:
        """Draw a published run (called inside the run's atomic group, before the Run marker)."""

    def set_time(self, t: float, *, scrubbed: bool = False) -> None:
        """The playback time moved to ``t`` [s]; ``scrubbed`` when the user moved the time slider."""

    def set_lecture(self, on: bool) -> None:
        """The lecture layout was switched ``on`` (or off): hide (or show again) what a demo in a
        lecture hall does not need (debugging fields, rarely used controls). Default: nothing."""
