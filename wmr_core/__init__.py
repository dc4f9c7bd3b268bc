"""wmr_core: dynamics and tracking control of Deng & Brady's tricycle robot (no GUI).

The derivation followed is ``docs/physics.md``; docstrings cite its sections and equation numbers.
Every input error is a :class:`ScenarioError` (or pydantic's own check) naming the field.
Data flows one way: :class:`Scenario` -> :func:`simulate` -> :class:`SimulationResult`.
"""

from .controllers import CONTROLLERS, OpenLoopController, TrackingController
from .dynamics import DynamicsResult, forward_dynamics, inverse_dynamics
from .errors import ScenarioError, describe_error
from .memory import keep_freed_memory
from .params import PaperModelError, VehicleParams
from .plants import PLANTS, RigidPlant
from .presets import PRESETS, Preset
from .results import SimulationResult
from .scenario import ControllerConfig, InitialError, PlantConfig, Scenario
from .simulation import simulate
from .summary import RunSummary
from .sweep import sweep
from .trajectories import (
    TRAJECTORIES,
    CircleTrajectory,
    LineTrajectory,
    ReferenceInvalid,
    SplineTrajectory,
    Trajectory,
    TrajectoryBase,
)
from .warm import warm_up

__all__ = [
    "ScenarioError",
    "describe_error",
    "VehicleParams",
    "PaperModelError",
    "DynamicsResult",
    "inverse_dynamics",
    "forward_dynamics",
    "LineTrajectory",
    "CircleTrajectory",
    "SplineTrajectory",
    "ReferenceInvalid",
    "TRAJECTORIES",
    "Trajectory",
    "TrajectoryBase",
    "PRESETS",
    "Preset",
    "ControllerConfig",
    "CONTROLLERS",
    "TrackingController",
    "OpenLoopController",
    "PlantConfig",
    "PLANTS",
    "RigidPlant",
    "InitialError",
    "Scenario",
    "SimulationResult",
    "RunSummary",
    "simulate",
    "warm_up",
    "sweep",
    "keep_freed_memory",
]
