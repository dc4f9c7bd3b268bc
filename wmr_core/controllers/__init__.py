"""Controllers: one module per kind, each its config (a pydantic model) and its kernel step.

``CONTROLLERS`` lists the kinds; :data:`ControllerConfig` is the scenario field's type, the
discriminated union of the registered kinds (an unknown ``kind`` is pydantic's error naming the
field). Today's kinds, in the GUI's order:

* ``"tracking"`` (:mod:`.tracking`): the law of docs/physics.md §6.2 on the measured state;
* ``"open_loop"`` (:mod:`.open_loop`): the paper's route of docs/physics.md §9;
* ``"pure_pursuit"`` (:mod:`.pure_pursuit`) and ``"stanley"`` (:mod:`.stanley`): geometric path trackers
  with a computed-torque inner loop (docs/physics.md §12).

Adding a controller: a module here with a class deriving :class:`ControllerBase` (a literal
``kind``, its parameters declared with :func:`wmr_core.fields.quantity`, and
:meth:`~ControllerBase.kernel_inputs`), decorated ``@CONTROLLERS.register``, imported below; a
new compiled step also gets its ``MODE_*`` and one dispatch line in :func:`wmr_core.kernel.run_loop`.
"""

from __future__ import annotations

from typing import Annotated, Any

from .base import CONTROLLERS, ControllerBase, KernelInputs, ModelName

# Importing a kind's module registers it; the registration order is the GUI's.
# isort: split
from .tracking import TrackingController

# isort: split
from .open_loop import OpenLoopController

# isort: split
from .pure_pursuit import PurePursuitController

# isort: split
from .stanley import StanleyController

__all__ = [
    "CONTROLLERS",
    "ControllerBase",
    "ControllerConfig",
    "DEFAULT_KIND",
    "KernelInputs",
    "ModelName",
    "TrackingController",
    "OpenLoopController",
    "PurePursuitController",
    "StanleyController",
    "with_default_kind",
]

#: The kind a controller given without ``kind`` is (files and calls from before the kinds).
DEFAULT_KIND = "tracking"

#: A scenario's controller: the union of the registered kinds, tagged by ``kind``.
ControllerConfig = Annotated[ControllerBase, CONTROLLERS.field()]


def with_default_kind(value: Any) -> Any:
    """A controller mapping without ``kind`` gets :data:`DEFAULT_KIND` (anything else passes unchanged)."""
    if isinstance(value, dict) and "kind" not in value:
        return {"kind": DEFAULT_KIND, **value}
    return value
