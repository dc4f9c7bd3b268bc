"""Reference trajectories r_d(t) with analytic derivatives up to the third (docs/physics.md §9 "Trajectories").

``TRAJECTORIES`` lists the kinds; :data:`Trajectory` is the scenario field's type, the
discriminated union of the registered kinds told apart by ``kind``, and the scenario schema, the
JSON schema, the CLI's choices and the GUI's dropdown all read the registry. Today's kinds, in the
GUI's order:

* ``"line"`` (:mod:`.line`): start point, heading, initial speed, constant acceleration; the
  paper's example (a) from rest (docs/physics.md §5a);
* ``"circle"`` (:mod:`.circle`): the paper's example (b) (docs/physics.md §5b);
* ``"spline"`` (:mod:`.spline`): a quintic spline through waypoints, by default the one of
  docs/physics.md §6.3.

Adding a trajectory kind: a module here with a class deriving :class:`TrajectoryBase` (a literal
``kind``, :meth:`~TrajectoryBase.evaluate` giving r and its first three derivatives, its numbers
declared with :func:`wmr_core.fields.quantity` so the GUI builds their controls, and, where the
base class's defaults do not fit, ``check_forward``, ``velocity``, ``closed_form_heading`` and
``end_time_hint``), decorated ``@TRAJECTORIES.register``, imported below.
"""

from __future__ import annotations

from typing import Annotated

from .base import (
    MAX_EXTENT,
    MAX_HEADING_STEPS,
    MAX_SPEED,
    MIN_SPEED,
    PATH_TABLE_MAX_ROWS,
    PATH_TABLE_PER_METRE,
    TRAJECTORIES,
    ReferenceInvalid,
    TrajectoryBase,
)

# Importing a kind's module registers it; the registration order is the GUI's.
# isort: split
from .line import MAX_ACCEL, MAX_HEADING, LineTrajectory

# isort: split
from .circle import MAX_OMEGA, MAX_RADIUS, CircleTrajectory

# isort: split
from .spline import MAX_KNOT_TIME, MAX_WAYPOINTS, MIN_CHORD, SplineTrajectory

__all__ = [
    "TRAJECTORIES",
    "TrajectoryBase",
    "ReferenceInvalid",
    "LineTrajectory",
    "CircleTrajectory",
    "SplineTrajectory",
    "Trajectory",
    "MIN_SPEED",
    "MAX_SPEED",
    "MAX_ACCEL",
    "MAX_OMEGA",
    "MAX_RADIUS",
    "MAX_EXTENT",
    "MAX_HEADING",
    "MIN_CHORD",
    "MAX_KNOT_TIME",
    "MAX_HEADING_STEPS",
    "MAX_WAYPOINTS",
    "PATH_TABLE_PER_METRE",
    "PATH_TABLE_MAX_ROWS",
]

#: Any registered trajectory, told apart by ``kind`` (for scenario files and the GUI): validates as
#: the discriminated union of :data:`TRAJECTORIES` at the time the enclosing model is built.
Trajectory = Annotated[TrajectoryBase, TRAJECTORIES.field()]
