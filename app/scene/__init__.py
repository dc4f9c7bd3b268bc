"""The 3D view: the scene, its camera, the pinned runs' overlay and its legend.

The tricycle, the paths, the ghost and the force arrows (:mod:`.view`, :class:`~.view.SceneView`),
framing, plan view and following the robot (:mod:`.camera`), pinned runs and the path layers
every overlay draws through (:mod:`.overlay`), and the legend beside the view (:mod:`.legend`). A
change to what the 3D view shows or how it moves belongs here.
"""
