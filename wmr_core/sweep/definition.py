"""What a sweep varies: a grid of values or seeded random samples over dotted scenario fields.

A sweep file (``SWEEP.json``) holds one of::

    {"base": {...scenario...}, "grid": {"controller.lam": {"start": 0.5, "stop": 10, "num": 20},
                                        "payload": [0, 5, 10]}}
    {"base": {...}, "samples": {"n": 1000, "seed": 1,
                                "fields": {"payload": {"kind": "uniform", "low": 0, "high": 10},
                                           "initial.lateral": {"kind": "normal", "mean": 0.3, "std": 0.05},
                                           "initial.steering_rate": {"kind": "choice", "values": ["reference", "consistent"]}}}}

with optional ``"metrics": [names]`` and ``"series": points``. A grid axis is a list of values or a
``linspace`` (``start``, ``stop``, ``num``); the grid is the cartesian product of its axes, the
last axis varying fastest. Samples are drawn with numpy's ``default_rng(seed)``, one field after
the other in the order given, so the same file gives the same points everywhere.

:class:`SweepDefinition` refuses a malformed definition as a whole, before anything runs: a field
path that is not a field of the base scenario, an empty axis, ``n = 0``, an unknown distribution,
too many points. Each point is validated on its own when it runs (an invalid point is a row).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import ScenarioError, error_fields
from ..scenario import Scenario
from .metrics import METRICS

__all__ = [
    "MAX_POINTS",
    "MAX_SERIES_POINTS",
    "Uniform",
    "Normal",
    "Choice",
    "Distribution",
    "Linspace",
    "Samples",
    "SweepDefinition",
    "Point",
    "check_field_path",
    "point_data",
    "parse_definition",
]

#: Most points one sweep may have (a million: a cluster's study; one machine does ~300 runs/s).
MAX_POINTS = 1_000_000
#: Most samples of a run's decimated path kept for drawing.
MAX_SERIES_POINTS = 5000

#: One point of a sweep: its index and the values of the varied fields (dotted path -> value).
Point = tuple[int, dict[str, Any]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Uniform(_Strict):
    """Uniform on ``[low, high)``."""

    kind: Literal["uniform"] = "uniform"
    low: float = Field(allow_inf_nan=False)
    high: float = Field(allow_inf_nan=False)

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.high > self.low:
            raise ScenarioError("high", f"must be greater than low ({self.low:g}), got {self.high:g}")
        return self

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        return rng.uniform(self.low, self.high, n).tolist()


class Normal(_Strict):
    """Normal with ``mean`` and standard deviation ``std`` > 0."""

    kind: Literal["normal"] = "normal"
    mean: float = Field(allow_inf_nan=False)
    std: float = Field(gt=0.0, allow_inf_nan=False)

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        return rng.normal(self.mean, self.std, n).tolist()


class Choice(_Strict):
    """One of ``values``, each equally likely."""

    kind: Literal["choice"] = "choice"
    values: list[Any] = Field(min_length=1)

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        return [self.values[int(i)] for i in rng.integers(0, len(self.values), n)]


#: A distribution over one field, told apart by ``kind``.
Distribution = Annotated[Uniform | Normal | Choice, Field(discriminator="kind")]


class Linspace(_Strict):
    """``num`` evenly spaced values from ``start`` to ``stop`` inclusive (numpy's ``linspace``)."""

    start: float = Field(allow_inf_nan=False)
    stop: float = Field(allow_inf_nan=False)
    num: int = Field(ge=1, le=MAX_POINTS)

    def values(self) -> list[Any]:
        return np.linspace(self.start, self.stop, self.num).tolist()


class Samples(_Strict):
    """``n`` seeded random points; each field drawn from its own distribution."""

    n: int = Field(ge=1, le=MAX_POINTS, description="number of points")
    seed: int = Field(0, ge=0, description="numpy default_rng seed")
    fields: dict[str, Distribution] = Field(min_length=1)

    def points(self) -> list[Point]:
        """The points, reproducibly: the same ``seed`` and fields give the same values."""
        rng = np.random.default_rng(self.seed)
        columns = {path: dist.draw(rng, self.n) for path, dist in self.fields.items()}
        return [(i, {path: col[i] for path, col in columns.items()}) for i in range(self.n)]


def _axis_values(path: str, axis: Any) -> list[Any]:
    """One grid axis as a non-empty list (from a list, a tuple, an array or a ``linspace``)."""
    field = f"grid.{path}"
    if isinstance(axis, np.ndarray):
        axis = axis.tolist()
    if isinstance(axis, Mapping):
        try:
            axis = Linspace.model_validate(axis).values()
        except ValidationError as exc:
            inner, reason = error_fields(exc)[0]
            raise ScenarioError(f"{field}.{inner}" if inner else field, reason) from None
    elif isinstance(axis, (list, tuple)):
        axis = list(axis)
    else:
        raise ScenarioError(field, f"must be a list of values or {{start, stop, num}}, got {type(axis).__name__}")
    if not axis:
        raise ScenarioError(field, "is an empty range: give at least one value")
    return axis


def check_field_path(base: BaseModel, path: str, field: str) -> None:
    """Raise :class:`ScenarioError` unless ``path`` names a field of ``base`` (a scenario).

    Each dotted part must be a field of the model reached so far, so ``controller.lamda`` is
    refused with the fields that ``controller`` does have.
    """
    node: Any = base
    walked: list[str] = []
    for part in path.split("."):
        fields = type(node).model_fields if isinstance(node, BaseModel) else {}
        if part not in fields:
            where = ".".join(walked) or "the scenario"
            known = ", ".join(fields) if fields else "none (it is a value, not a group)"
            raise ScenarioError(field, f"{part!r} is not a field of {where}; its fields: {known}")
        walked.append(part)
        node = getattr(node, part)


class SweepDefinition(_Strict):
    """A whole sweep: the base scenario, what varies (``grid`` or ``samples``), what to measure.

    Attributes
    ----------
    base : dict
        The scenario every point starts from (``{}``: the lab's default scenario).
    grid : dict or None
        Dotted field path -> list of values or ``{start, stop, num}`` (normalised to lists).
    samples : Samples or None
    metrics : list of str or None
        Metric names (:data:`~wmr_core.sweep.metrics.METRICS`); None for all.
    series : int
        Points of each run's decimated path to keep (0: none), for drawing a fan.
    """

    base: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, Any] | None = None
    samples: Samples | None = None
    metrics: list[str] | None = None
    series: int = Field(0, ge=0, le=MAX_SERIES_POINTS)

    @model_validator(mode="after")
    def _well_formed(self) -> SweepDefinition:
        if (self.grid is None) == (self.samples is None):
            raise ScenarioError("grid", "give exactly one of grid or samples")
        base = self.base_scenario()
        METRICS.select(self.metrics)
        if self.grid is not None:
            if not self.grid:
                raise ScenarioError("grid", "is empty: name at least one field to vary")
            self.grid = {path: _axis_values(path, axis) for path, axis in self.grid.items()}
            for path in self.grid:
                check_field_path(base, path, f"grid.{path}")
        else:
            assert self.samples is not None
            for path in self.samples.fields:
                check_field_path(base, path, f"samples.fields.{path}")
        if self.size > MAX_POINTS:
            raise ScenarioError("grid", f"has {self.size} points, more than the limit of {MAX_POINTS}")
        return self

    def base_scenario(self) -> Scenario:
        """The base as a :class:`Scenario`; an invalid base is a :class:`ScenarioError` under ``base``."""
        try:
            return Scenario.model_validate(self.base)
        except (ValidationError, ScenarioError) as exc:
            inner, reason = error_fields(exc)[0]
            raise ScenarioError(f"base.{inner}" if inner else "base", reason) from None

    @property
    def parameters(self) -> tuple[str, ...]:
        """The varied field paths, in order (the table's first columns)."""
        return tuple(self.grid) if self.grid is not None else tuple(self.samples.fields)  # type: ignore[union-attr]

    @property
    def size(self) -> int:
        """Number of points."""
        if self.grid is not None:
            return math.prod(len(v) for v in self.grid.values())
        return self.samples.n  # type: ignore[union-attr]

    def points(self) -> Iterator[Point]:
        """Every point, in order (lazily for a grid, so a large one is not held twice)."""
        if self.samples is not None:
            yield from self.samples.points()
            return
        assert self.grid is not None
        paths = tuple(self.grid)
        for i, values in enumerate(itertools.product(*self.grid.values())):
            yield i, dict(zip(paths, values))


def parse_definition(data: Mapping[str, Any]) -> SweepDefinition:
    """A validated :class:`SweepDefinition`; a malformed one is one :class:`ScenarioError` naming the field."""
    try:
        return SweepDefinition.model_validate(data)
    except ValidationError as exc:
        field, reason = error_fields(exc)[0]
        raise ScenarioError(field, reason) from None


def _with_value(data: Mapping[str, Any], parts: Sequence[str], value: Any) -> dict[str, Any]:
    """A copy of ``data`` with ``value`` at ``parts``, copying only the dicts along the path."""
    out = dict(data)
    head = parts[0]
    out[head] = value if len(parts) == 1 else _with_value(data.get(head) or {}, parts[1:], value)
    return out


def point_data(base_data: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario data of one point: ``base_data`` with each varied field set (not validated)."""
    data = dict(base_data)
    for path, value in values.items():
        data = _with_value(data, path.split("."), value)
    return data
