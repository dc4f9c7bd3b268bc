"""The pinned runs an export draws beside the run: what the session hands the exporter.

The lab's pins (:class:`app.scene.overlay.PinnedRun`) hold their prepared views; an export runs in the
export worker process (:mod:`.queue`), so it gets a small picklable record instead: the pin's
label (what differs from the run on screen, "λ = 0.5"), its slot (its hue family in
:mod:`app.views.colors`) and its lean run.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from wmr_core import SimulationResult

if TYPE_CHECKING:
    from ..scene.overlay import PinnedRun

__all__ = ["ExportPin", "export_pins"]


@dataclass(frozen=True)
class ExportPin:
    """One pinned run for an export: ``label`` as the lab shows it ("λ = 0.5"), ``slot`` its place
    in :data:`app.views.colors.RUN_FAMILIES` (1..4), ``result`` the run."""

    label: str
    slot: int
    result: SimulationResult


def export_pins(pinned: Iterable[PinnedRun]) -> tuple[ExportPin, ...]:
    """The lab's pinned runs (oldest first) as the exports take them."""
    return tuple(ExportPin(p.label, p.slot, p.view.result) for p in pinned)
