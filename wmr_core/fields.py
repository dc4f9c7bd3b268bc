"""One declaration per number a user sets: its validation range, label, unit and GUI range.

A model field declared with :func:`quantity` carries everything a form needs, so the GUI builds
its controls from the model instead of repeating ranges (and drifting from them):

* the validation range (``ge``/``gt``/``le``/``lt``): the truth, enforced by pydantic;
* ``label`` and ``unit`` (shown as ``"λ [1/s]"``), and a one-line ``hint``;
* an optional GUI range (``gui_min``, ``gui_max``, ``step``) where a slider should span less than
  the model accepts (λ's slider ends at 10 while the model takes up to 50).

:func:`field_spec` reads it back as a :class:`FieldSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import annotated_types
from pydantic import BaseModel, Field
from pydantic.fields import FieldInfo
from pydantic.json_schema import JsonDict

__all__ = ["quantity", "FieldSpec", "field_spec", "field_specs"]


def quantity(
    default: Any,
    *,
    label: str,
    unit: str = "",
    hint: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    gui_min: float | None = None,
    gui_max: float | None = None,
    step: float | None = None,
) -> Any:
    """A finite float field with its range, label, unit and GUI range (see the module docstring).

    The field is strict: a bool or a string is refused (pydantic's own message names the field).
    """
    extra: JsonDict = {"label": label, "unit": unit}
    for key, value in (("gui_min", gui_min), ("gui_max", gui_max), ("step", step)):
        if value is not None:
            extra[key] = value
    description = f"{hint or label} [{unit}]" if unit else (hint or label)
    # strict: a number must be a number; ``true`` or ``"2"`` in a file is refused, not read as 1.0 or 2.0
    # (an int is still a float in strict mode)
    return Field(
        default,
        ge=ge,
        gt=gt,
        le=le,
        lt=lt,
        allow_inf_nan=False,
        strict=True,
        description=description,
        json_schema_extra=extra,
    )


@dataclass(frozen=True)
class FieldSpec:
    """What a form needs to know of one numeric field."""

    name: str
    label: str
    unit: str
    hint: str
    default: Any
    minimum: float  # the model's bounds (exclusive ones as given)
    maximum: float
    gui_min: float  # the control's span: the GUI range where declared, else the model's bounds
    gui_max: float
    step: float | None

    @property
    def title(self) -> str:
        """The control's label with its unit, e.g. ``"λ [1/s]"``."""
        return f"{self.label} [{self.unit}]" if self.unit else self.label


def _bounds(info: FieldInfo) -> tuple[float, float]:
    lo, hi = -math.inf, math.inf
    for m in info.metadata:
        if isinstance(m, annotated_types.Ge):
            lo = float(m.ge)  # type: ignore[arg-type]  # numbers here: quantity() takes floats
        elif isinstance(m, annotated_types.Gt):
            lo = float(m.gt)  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Le):
            hi = float(m.le)  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Lt):
            hi = float(m.lt)  # type: ignore[arg-type]
    return lo, hi


def field_spec(model: type[BaseModel], name: str) -> FieldSpec:
    """The :class:`FieldSpec` of ``model.name``; raises ``KeyError`` for a field without a label."""
    info = model.model_fields[name]
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    if "label" not in extra:
        raise KeyError(f"{model.__name__}.{name} is not declared with quantity()")
    lo, hi = _bounds(info)
    gui_min = float(extra.get("gui_min", lo))  # type: ignore[arg-type]
    gui_max = float(extra.get("gui_max", hi))  # type: ignore[arg-type]
    step = extra.get("step")
    return FieldSpec(
        name=name,
        label=str(extra["label"]),
        unit=str(extra.get("unit", "")),
        hint=str(info.description or ""),
        default=info.default,
        minimum=lo,
        maximum=hi,
        gui_min=gui_min,
        gui_max=gui_max,
        step=None if step is None else float(step),  # type: ignore[arg-type]
    )


def field_specs(model: type[BaseModel]) -> dict[str, FieldSpec]:
    """Every field of ``model`` declared with :func:`quantity`, in declaration order."""
    out = {}
    for name, info in model.model_fields.items():
        extra = info.json_schema_extra
        if isinstance(extra, dict) and "label" in extra:
            out[name] = field_spec(model, name)
    return out
