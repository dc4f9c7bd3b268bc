"""The view-models: pure functions from a run (a comparison, a sweep) to what the screen shows.

No module here imports viser, directly or through what it imports (tests/test_code_rules.py
checks it in a fresh interpreter), so each is tested without a browser and runs in the run worker
process: the chart table and its series (:mod:`.charts`), the charts' simplification to their
pixels (:mod:`.simplify`), the screen's geometry and the charts' pixel sizes (:mod:`.geometry`),
everything one run puts on screen (:mod:`.run`), the status line (:mod:`.status`) and the Numbers
table (:mod:`.numbers`), the comparison's and the sweep's views (:mod:`.compare`, :mod:`.sweep`)
and the one colour rule (:mod:`.colors`, measured by :mod:`.color_vision`). The panels
(app/panels/) and the scene (app/scene/) import these, never the reverse.
"""
