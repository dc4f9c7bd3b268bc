"""WMR Trajectory Lab: the browser app (viser) on top of :mod:`wmr_core`.

Data flows one way: GUI controls -> :class:`~wmr_core.Scenario` -> simulation (a per-session
latest-wins worker thread) -> :class:`~wmr_core.SimulationResult` -> a prepared *view* (scene
geometry, decimated plot data, numbers) -> sent to that one client, the ``Run`` marker last.

Its folders are its layers: ``server/`` (the command line, the viser server, the page, the shared
simulation pool and run worker), ``tab/`` (one tab's session, presenter mode, playback, the share
link, the layout), ``views/`` (the pure view-models: charts, numbers, status line, geometry,
colours; no viser), ``scene/`` (the 3D view), ``panels/`` (one class per GUI folder, and the form
they bind to) and ``exports/`` (sharing a run as files).
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
