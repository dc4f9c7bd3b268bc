"""Controllers: one module per kind, each its config (a pydantic model) and its kernel step.

``CONTROLLERS`` lists the kinds; :data:`ControllerConfig` is the scenario field's type, the
discriminated union of the registered kinds (an unknown ``kind`` is pydantic's error naming the
field). Today's kinds, in the GUI's order:

* ``"tracking"`` (:mod:`.tracking`): the law of docs/physics.md §6.2 on the measured state;
* ``"open_loop"`` (:mod:`.open_loop`): the paper's route of docs/physics.md §9;
* ``"pure_pursuit"`` (:mod:`.pure_pursuit`) and ``"stanley"`` (:mod:`.stanley`): geometric path trackers
  with a computed-torque inner loop (docs/physics.md §12).

Adding a controller is its module: a class deriving :class:`ControllerBase`, decorated
``@CONTROLLERS.register``, with a literal ``kind``, its parameters declared with
:func:`wmr_core.fields.quantity`, and on the class what the lab shows of it: ``label`` (the GUI's
controller list, the comparison's legend and table), ``hue`` (a palette name app/views/colors.py
resolves), ``regulated`` and :meth:`~ControllerBase.regulated_offset` (the point the comparison
measures), :meth:`~ControllerBase.look_ahead`, ``compared`` (whether :func:`wmr_core.compare.compare`
runs it), :meth:`~ControllerBase.ideal_lambda` (its designed λ, if any), :meth:`~ControllerBase.gains`
(the compiled step's gains vector) and :meth:`~ControllerBase.kernel_inputs`. The GUI's list, the
comparison (its table, hues and legend), ``warm_up`` and the CLI's ``--controller`` read the
registry, so nothing else lists the kind.

Its compiled step has the signature of :func:`wmr_core.kernel.unlisted_step` after ``mode``
(``c, gains, ref, planned, m, sin_t, cos_t, sin_a, cos_a, k, n, progress -> τ_f, τ_α, progress``).
numba compiles the loop with its branches known and keeps it in its disk cache, so a step reaches
the loop in one of two ways:

* in this package: a member of :class:`~wmr_core.controllers.modes.Mode` (``@unique``: a clash is an
  error at import) and ONE dispatch line in :func:`wmr_core.kernel.run_loop`; the module is
  imported below (the registration order is the GUI's);
* outside it (a plug-in, ``tests/test_extension_controller.py``): ``kernel_inputs`` returns
  ``KernelInputs(..., loop=loop_with(mode, step))`` with a mode none of :class:`Mode`'s;
  :func:`wmr_core.kernel.loop_with` is :func:`~wmr_core.kernel.run_loop`'s own code with that one
  line added, compiled once per process and not cached on disk. A dispatch line in the shipped
  kernel for a controller it does not ship would make the lab depend on a test. A controller that
  reuses a shipped step (its own preparation of ``ref`` and ``planned``) needs neither.
"""

from __future__ import annotations

from typing import Annotated, Any

from .base import CONTROLLERS, ControllerBase, KernelInputs, ModelName
from .modes import Mode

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
    "Mode",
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
