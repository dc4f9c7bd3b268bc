"""The lab's panels: one builder class each, built by every session from :data:`PANELS`.

A panel derives :class:`~app.panels.base.Panel`. Its ``__init__(ctx)`` builds its folder and
controls on ``ctx.gui`` and binds them to the session's form (``ctx.form``, typed values in, a
validated Scenario out), wrapping each callback in ``ctx.guard``; it asks the session for anything
else through ``ctx.actions`` (play, scrub, download, upload, load a preset). It may implement
``show(view)`` (a run was published: draw it from the :class:`~app.views.run.RunView`) and
``set_time(t)`` (the playback time moved). No panel touches the simulation.

Adding a panel: write its class in a module of this package and add it to :data:`PANELS`, in
the position its folder should appear. That is all: the session builds, publishes to and times
every panel of the list.
"""

from .base import Actions, Panel, PanelContext
from .compare import CompareControllersPanel
from .controller import ControllerPanel
from .export import ExportPanel
from .initial import InitialErrorPanel
from .numbers import NumbersPanel
from .playback import PlaybackPanel
from .plots import PlotsPanel
from .presenter import PresenterPanel
from .robustness import RobustnessPanel
from .share import SharePanel
from .sweep import SweepPanel
from .teaching import PresetsPanel, TeachingPanel
from .trajectory import TrajectoryPanel
from .vehicle import VehiclePanel
from .view_controls import ViewPanel

#: Every panel of a session, in the order of their folders in the GUI.
PANELS: tuple[type[Panel], ...] = (
    SharePanel,  # first: its Fingerprint sits beside the Run marker
    NumbersPanel,
    PresetsPanel,
    TrajectoryPanel,
    ControllerPanel,
    InitialErrorPanel,
    VehiclePanel,
    RobustnessPanel,
    PlaybackPanel,
    ViewPanel,
    PlotsPanel,
    SweepPanel,
    CompareControllersPanel,
    TeachingPanel,
    ExportPanel,
    PresenterPanel,
)

__all__ = [
    "PANELS",
    "Actions",
    "Panel",
    "PanelContext",
    "CompareControllersPanel",
    "ControllerPanel",
    "ExportPanel",
    "InitialErrorPanel",
    "NumbersPanel",
    "PlaybackPanel",
    "PlotsPanel",
    "PresetsPanel",
    "PresenterPanel",
    "RobustnessPanel",
    "SharePanel",
    "SweepPanel",
    "TeachingPanel",
    "TrajectoryPanel",
    "VehiclePanel",
    "ViewPanel",
]
