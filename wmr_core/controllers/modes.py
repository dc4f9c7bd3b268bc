"""The kernel's controller modes: one number per compiled step, each listed once, checked when imported.

:func:`wmr_core.kernel.run_loop` dispatches on these (one line per member), and a controller's
:meth:`~wmr_core.controllers.ControllerBase.kernel_inputs` names its member. ``@unique`` makes a
clash (two steps given one number, which would silently run the other controller) a ``ValueError``
at import time. numba compiles the members as integer constants.
"""

from __future__ import annotations

from enum import IntEnum, unique

__all__ = ["Mode"]


@unique
class Mode(IntEnum):
    """The compiled steps of the kernel."""

    #: The docs/physics.md §6.2 law on the measured state (:mod:`.tracking`).
    TRACKING = 0
    #: The paper's route: torques computed on the planned state, fed forward (§9, :mod:`.open_loop`).
    OPEN_LOOP = 1
    #: Pure pursuit of the rear-axle midpoint (§12, :mod:`.pure_pursuit`).
    PURE_PURSUIT = 2
    #: Stanley's law at the front contact point (§12, :mod:`.stanley`).
    STANLEY = 3
