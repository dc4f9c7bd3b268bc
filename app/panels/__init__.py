"""One builder per GUI panel. Each panel binds its controls to the session's ScenarioForm
(typed values in, validated Scenario out) and exposes a few typed properties; none of them
touches the simulation directly."""

from .controller import ControllerPanel
from .export import ExportPanel
from .initial import InitialErrorPanel
from .numbers import NumbersPanel
from .playback import PlaybackPanel
from .teaching import TeachingPanel
from .trajectory import TrajectoryPanel
from .vehicle import VehiclePanel

__all__ = [
    "ControllerPanel",
    "ExportPanel",
    "InitialErrorPanel",
    "NumbersPanel",
    "PlaybackPanel",
    "TeachingPanel",
    "TrajectoryPanel",
    "VehiclePanel",
]
