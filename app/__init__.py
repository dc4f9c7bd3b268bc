"""WMR Trajectory Lab: the browser app (viser) on top of :mod:`wmr_core`.

Data flows one way: GUI controls -> :class:`~wmr_core.Scenario` -> simulation (a per-session
latest-wins worker thread) -> :class:`~wmr_core.SimulationResult` -> a prepared *view* (scene
geometry, decimated plot data, numbers) -> sent to that one client, the ``Run`` marker last.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
