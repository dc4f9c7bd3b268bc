"""Pinned runs: earlier runs kept on screen beside the current one, in the 3D view and the charts.

This module is the one overlay the lab draws through (the lecture screen's "Pin run", the
controller comparison, the sweeps' fan). A :class:`PinnedRun` is what every consumer reads: its
label (what differs from the run on screen, :mod:`app.views.run_names`), its hue
(:mod:`app.views.colors`) and its prepared view.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import viser

from ..views.colors import RGB, hex_of, run_hue
from ..views.run_names import current_label, pin_label, scenario_diff

if TYPE_CHECKING:
    from wmr_core import Scenario

    from ..views.run import RunView

__all__ = [
    "MAX_PINS",
    "PinnedRun",
    "OverlayPath",
    "PathLayer",
    "Pins",
    "scenario_diff",
    "pin_label",
    "pin_paths",
]

#: At most this many earlier runs are pinned at once.
MAX_PINS = 4


@dataclass(frozen=True)
class PinnedRun:
    """One pinned run: ``label`` says what differs ("λ = 0.5", "open loop"), ``slot`` is its place
    in :data:`app.views.colors.RUN_HUES` (1..MAX_PINS), ``color`` that hue as ``"#rrggbb"``."""

    label: str
    slot: int
    color: str
    view: RunView


# -- the pins of one tab ------------------------------------------------------------------------
@dataclass(frozen=True)
class _Pin:
    n: int
    scenario: Scenario
    view: RunView
    slot: int


class Pins:
    """One tab's pinned runs: at most ``max_pins``, each in a slot 1..max_pins (its hue); pinning
    one more drops the oldest. No viser here: :meth:`pinned` gives the :class:`PinnedRun` records
    (labelled against the run on screen) every consumer draws."""

    def __init__(self, max_pins: int = MAX_PINS) -> None:
        if max_pins < 1:
            raise ValueError(f"max_pins: at least 1, got {max_pins}")
        self.max_pins = max_pins
        self._pins: list[_Pin] = []

    def __len__(self) -> int:
        return len(self._pins)

    def pin(self, n: int, scenario: Scenario, view: RunView) -> bool:
        """Pin run ``n``; False when it is pinned already. The oldest pin goes when all are used."""
        if any(p.n == n for p in self._pins):
            return False
        if len(self._pins) >= self.max_pins:
            self._pins.pop(0)
        used = {p.slot for p in self._pins}
        slot = next(s for s in range(1, self.max_pins + 1) if s not in used)
        self._pins.append(_Pin(n, scenario, view, slot))
        return True

    def clear(self) -> None:
        self._pins.clear()

    def views(self) -> list[tuple[int, RunView]]:
        """Each pin's run number and view, oldest first."""
        return [(p.n, p.view) for p in self._pins]

    def replace(self, n: int, old: RunView, new: RunView) -> bool:
        """Put ``new`` in place of pin ``n``'s view while that is still ``old`` (its charts made again
        for other plot areas); False when pin ``n`` is gone or holds another view."""
        for i, p in enumerate(self._pins):
            if p.n == n and p.view is old:
                self._pins[i] = replace(p, view=new)
                return True
        return False

    def pinned(self, current: Scenario | None) -> list[PinnedRun]:
        """The pins, oldest first, each labelled by what differs from ``current``."""
        out = []
        for p in self._pins:
            label = pin_label(current, p.scenario, p.n) if current is not None else f"run #{p.n}"
            out.append(PinnedRun(label, p.slot, hex_of(run_hue(p.slot)), p.view))
        return out

    def current_label(self, current: Scenario | None) -> str:
        """The run on screen's name beside the pins (:func:`app.views.run_names.current_label`):
        ``"λ = 2"`` beside ``"λ = 0.5"``; ``""`` without pins."""
        if current is None or not self._pins:
            return ""
        return current_label(current, [p.scenario for p in self._pins])


# -- drawing many paths into a scene ------------------------------------------------------------
@dataclass(frozen=True)
class OverlayPath:
    """One path an overlay draws: its node name (relative to the layer's root), ``(K, 2, 3)``
    segments, colour and width in screen pixels."""

    name: str
    segments: np.ndarray
    color: RGB
    thickness: float = 2.5


class PathLayer:
    """Paths drawn under one root node of a scene (``/pins``, a sweep's fan, a comparison), kept
    in step with a list: :meth:`show` adds, updates (points, colour) and removes nodes so that
    exactly the given paths are on screen, sending only what changed."""

    def __init__(self, scene: viser.SceneApi, root: str) -> None:
        self.scene = scene
        self.root = root.rstrip("/")
        self.nodes: dict[str, viser.LineSegmentsHandle] = {}
        self._colors: dict[str, RGB] = {}
        self._thickness: dict[str, float] = {}

    def show(self, paths: Iterable[OverlayPath]) -> None:
        wanted = {p.name: p for p in paths}
        for name in [n for n in self.nodes if n not in wanted]:
            self._remove(name)
        for name, p in wanted.items():
            segs = np.ascontiguousarray(p.segments, dtype=np.float32)
            node = self.nodes.get(name)
            if node is not None and self._thickness.get(name) != p.thickness:
                self._remove(name)
                node = None
            if node is None:
                self.nodes[name] = self.scene.add_line_segments(
                    f"{self.root}/{name}", segs, p.color, thickness=p.thickness, thickness_units="screen"
                )
                self._colors[name], self._thickness[name] = p.color, p.thickness
                continue
            if node.points.shape != segs.shape or not np.array_equal(node.points, segs):
                node.points = segs
            if self._colors.get(name) != p.color:
                node.colors = np.tile(np.array(p.color, np.uint8), (len(segs), 2, 1))
                self._colors[name] = p.color

    def _remove(self, name: str) -> None:
        node = self.nodes.pop(name)
        self._colors.pop(name, None)
        self._thickness.pop(name, None)
        try:
            node.remove()
        except Exception:  # noqa: BLE001 - already gone with the client
            pass

    def clear(self) -> None:
        for name in list(self.nodes):
            self._remove(name)


def pin_paths(pins: Sequence[PinnedRun], z: float = 0.008) -> list[OverlayPath]:
    """The 3D paths of the pinned runs: each one's actual path c(t) in its hue, between the desired
    path (z = 0.004) and the actual one on screen (z = 0.012)."""
    out = []
    for pin in pins:
        segs = np.array(pin.view.paths.actual, dtype=np.float32, copy=True)
        segs[..., 2] = z
        out.append(OverlayPath(f"pin{pin.slot}", segs, run_hue(pin.slot), 2.5))
    return out
