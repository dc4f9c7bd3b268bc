"""The names of the runs on screen: each run named by what differs between them; pure, no viser.

"Which one is λ = 8?" has an answer on screen only when every run carries a name: the pinned runs
(what differs in each from the run on screen: "λ = 0.5", "open loop", "payload = 10 kg, λ = 4") and
the run on screen too (its own values of the fields any pin differs in: "λ = 2"). The charts'
legends, the 3D legend and the pinned runs' table all read :func:`run_names`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from wmr_core.fields import field_specs

if TYPE_CHECKING:
    from wmr_core import Scenario

__all__ = ["RunNames", "scenario_diff", "pin_label", "current_label", "run_names"]


@dataclass(frozen=True)
class RunNames:
    """The run on screen's name (``""``: no pin, so nothing to tell apart) and each pin's, in order."""

    current: str
    pins: tuple[str, ...]


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, path + "."))
        else:
            out[path] = value
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return bool(a == b)


def scenario_diff(base: Scenario, other: Scenario) -> list[tuple[str, Any]]:
    """The dotted fields whose value in ``other`` differs from ``base``, with ``other``'s value,
    in ``model_dump()`` order. A differing ``kind`` (controller, trajectory, plant) stands for its
    whole group: the parameters of two different kinds do not compare."""
    a, b = _flatten(base.model_dump()), _flatten(other.model_dump())
    kinds = {p.rsplit(".", 1)[0] for p in b if p.endswith(".kind") and not _same(a.get(p), b[p])}
    out: list[tuple[str, Any]] = []
    for path, value in b.items():
        head = path.rsplit(".", 1)[0] if "." in path else ""
        if head in kinds and not path.endswith(".kind"):
            continue
        if path not in a or not _same(a[path], value):
            out.append((path, value))
    return out


def _title(scenario: Scenario, path: str) -> tuple[str, str]:
    """(label, unit) of a dotted field from its ``quantity()`` declaration, else its own name."""
    model: Any = scenario
    parts = path.split(".")
    for part in parts[:-1]:
        model = getattr(model, part, None)
        if not isinstance(model, BaseModel):
            return parts[-1], ""
    spec = field_specs(type(model)).get(parts[-1])
    return (spec.label, spec.unit) if spec is not None else (parts[-1].replace("_", " "), "")


def _value_text(value: Any, unit: str) -> str:
    if isinstance(value, float):
        text = f"{value:.3g}"
    elif isinstance(value, list | tuple):
        text = f"{len(value)} items"
    else:
        text = str(value)
    return f"{text} {unit}" if unit and unit != "1/s" else text


def _words(scenario: Scenario, fields: Sequence[tuple[str, Any]]) -> list[str]:
    """``"λ = 0.5"`` for a field, the kind itself (``"open loop"``) for a kind."""
    out = []
    for path, value in fields:
        if path.endswith(".kind"):
            out.append(str(value).replace("_", " "))
        else:
            label, unit = _title(scenario, path)
            out.append(f"{label} = {_value_text(value, unit)}")
    return out


def _joined(words: list[str], most: int) -> str:
    more = len(words) - most
    return ", ".join(words[:most]) + (f" (+{more} more)" if more > 0 else "")


def pin_label(current: Scenario, pinned: Scenario, n: int, *, most: int = 2) -> str:
    """What differs in the pinned run from the run on screen, in words: ``"λ = 0.5"``,
    ``"open loop"``, ``"payload = 10 kg, λ = 4"``; ``"same as on screen (#3)"`` when nothing does."""
    words = _words(pinned, scenario_diff(current, pinned))
    return _joined(words, most) if words else f"same as on screen (#{n})"


def current_label(current: Scenario, pinned: Sequence[Scenario], *, most: int = 2) -> str:
    """The run on screen named by its own values of every field some pin differs in (``"λ = 2"``
    beside pins ``"λ = 0.5"`` and ``"λ = 8"``), in ``model_dump()`` order; ``""`` without pins,
    ``"on screen"`` when no pin differs from it."""
    if not pinned:
        return ""
    differing: set[str] = set()
    for other in pinned:
        differing.update(path for path, _ in scenario_diff(current, other))
    mine = [(path, value) for path, value in _flatten(current.model_dump()).items() if path in differing]
    return _joined(_words(current, mine), most) if mine else "on screen"


def run_names(current: Scenario, pinned: Sequence[tuple[int, Scenario]], *, most: int = 2) -> RunNames:
    """Every run's name: the run on screen's (:func:`current_label`) and each pin's
    (:func:`pin_label`; ``pinned`` is ``(run number, scenario)`` oldest first)."""
    scenarios = [s for _, s in pinned]
    return RunNames(
        current_label(current, scenarios, most=most),
        tuple(pin_label(current, s, n, most=most) for n, s in pinned),
    )
