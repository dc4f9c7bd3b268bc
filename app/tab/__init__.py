"""One browser tab: its session and what it keeps, plays, shares and lays out.

The session (:mod:`.session`: form -> worker -> view -> panels, one per tab), presenter mode
(:mod:`.presenter`: one tab's runs broadcast to its followers), the ``Run`` marker's text
(:mod:`.run_marker`), one toast per title (:mod:`.notices`), playback (:mod:`.player`), the share
link's format and the run's fingerprint (:mod:`.share`), the scenario kept in the browser across
reloads (:mod:`.store`) and the screen's layout applied to the tab's client (:mod:`.layout`). A
change to what happens in a tab between a control and the screen belongs here; what is drawn is
the views' and the panels', the 3D view the scene's.
"""
