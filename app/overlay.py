"""Pinned runs: earlier runs kept on screen beside the current one, in the 3D view and the charts.

This module is the one overlay the lab draws through (the lecture screen's "Pin run", the
controller comparison, the sweeps' fan). A :class:`PinnedRun` is what every consumer reads: its
label (what differs from the run on screen), its hue (:mod:`app.colors`) and its prepared view.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .view import RunView

__all__ = ["MAX_PINS", "PinnedRun"]

#: At most this many earlier runs are pinned at once.
MAX_PINS = 4


@dataclass(frozen=True)
class PinnedRun:
    """One pinned run: ``label`` says what differs ("λ = 0.5", "open loop"), ``slot`` is its place
    in :data:`app.colors.RUN_HUES` (1..MAX_PINS), ``color`` that hue as ``"#rrggbb"``."""

    label: str
    slot: int
    color: str
    view: RunView
