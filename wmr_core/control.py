"""Former home of the controllers; they are one module per kind in :mod:`wmr_core.controllers` now.

Kept as a thin re-export so that ``from wmr_core.control import tracking_law`` still works.
"""

from __future__ import annotations

from .controllers.open_loop import PlannedPath, ideal_error_norm, planned_error
from .controllers.tracking import tracking_law, tracking_law_trig

__all__ = ["tracking_law", "tracking_law_trig", "planned_error", "ideal_error_norm", "PlannedPath"]
