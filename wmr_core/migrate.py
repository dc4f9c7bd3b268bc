"""Scenario data of older shapes, brought to the current one by one versioned :func:`migrate`.

A scenario mapping may say which shape it has with ``"schema_version": n``; one without the key is
version 0, the oldest. :func:`migrate` applies, in order, every step of :data:`STEPS` whose version
is above the data's, and returns the mapping in the shape of :data:`SCHEMA_VERSION`, the key
removed. Each step is a small pure function of one old shape; a step that cannot map a value (both
``plant`` and ``plant_model``, an old gain out of its old range) raises a
:class:`~wmr_core.errors.ScenarioError` naming the field, so bad input is still one clear line.

Version 0 is the scenario from before the controller and plant kinds: one controller model with
every gain (``kind`` optional, ``"tracking"`` by default) and ``"plant_model": m``. Version 1, the
current, has one registered kind per controller and per plant, each tagged by ``kind``.

Where it runs: :class:`~wmr_core.scenario.Scenario` calls it first thing when it validates a
mapping, so every reader gets it without a call of its own and none can skip it: scenario files and
the browser's stored scenario (:func:`wmr_core.io.scenario_from_json`), share links
(``app/share.py`` validates the merged diff), sweep files (the base and every point), the CLI,
the presets, the GUI's form and Python callers (``Scenario(controller={"lam": 3.0})``).

The lab writes no ``schema_version``: every file it writes keeps its JSON as it is today. Every
step leaves data already in the current shape unchanged (the tests check the default, every preset
and the steps run twice), so an unversioned file of today's shape loads the same as an old one.
Writing the key would make the lab's files unreadable to older labs, which refuse unknown keys,
lengthen the share links, which carry only the differences from the default, and change every
embedded dump (the CSV header, the result JSON). A reader accepts the key, 0 to
:data:`SCHEMA_VERSION`, and the JSON schema (``wmr-lab schema``) lists it, so a file that states its
version is valid to both; a file from a newer lab is refused by name. A future step that would
change data of the current shape needs the writers to add the key first.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .controllers import DEFAULT_KIND
from .errors import ScenarioError, error_fields

__all__ = [
    "SCHEMA_VERSION",
    "VERSION_KEY",
    "DEFAULT_PLANT_KIND",
    "Step",
    "STEPS",
    "migrate",
    "data_version",
    "json_schema_property",
]

#: The key a scenario mapping may state its shape's version under (the lab writes none).
VERSION_KEY = "schema_version"

#: The plant kind of a plant given without ``kind``, and of a version-0 ``plant_model``.
DEFAULT_PLANT_KIND = "rigid"

#: Data is a plain mapping: the JSON object of a file, a link or a form.
Data = dict[str, Any]


@dataclass(frozen=True)
class Step:
    """One migration: ``apply`` takes data of a version below ``version`` one change closer to it.

    Attributes
    ----------
    version : int
        The version the step belongs to: it runs on data of any lower version.
    what : str
        The change, for the reader of :data:`STEPS`.
    apply : callable
        ``data -> data``, pure: returns a new mapping when it changes one, the same otherwise.
    """

    version: int
    what: str
    apply: Callable[[Data], Data]


# -- the steps of version 1: controller and plant kinds ------------------------------------------
def plant_model_to_plant(data: Data) -> Data:
    """``"plant_model": m`` is ``"plant": {"kind": "rigid", "model": m}``."""
    if "plant_model" not in data:
        return data
    if "plant" in data:
        raise ScenarioError("plant_model", "give either plant or the older plant_model, not both")
    out = {key: value for key, value in data.items() if key != "plant_model"}
    out["plant"] = {"kind": DEFAULT_PLANT_KIND, "model": data["plant_model"]}
    return out


def _with_kind(data: Data, part: str, kind: str) -> Data:
    value = data.get(part)
    if isinstance(value, Mapping) and "kind" not in value:
        return {**data, part: {"kind": kind, **value}}
    return data


def controller_kind(data: Data) -> Data:
    """A controller without ``kind`` is the tracking controller (the old model's default)."""
    return _with_kind(data, "controller", DEFAULT_KIND)


def plant_kind(data: Data) -> Data:
    """A plant without ``kind`` is the rigid plant."""
    return _with_kind(data, "plant", DEFAULT_PLANT_KIND)


class _OldGains(BaseModel):
    """The ranges the version-0 controller model checked ``k_s`` and ``eps`` against."""

    model_config = ConfigDict(extra="ignore")

    k_s: float = Field(30.0, ge=0.0, le=1000.0, allow_inf_nan=False)
    eps: float = Field(1e-3, ge=0.0, le=10.0, allow_inf_nan=False)


#: The gains a version-0 open-loop controller was dumped with and the route never read (its
#: k_s is 0 and its ε ≈ 0 by construction, docs/physics.md §9).
OPEN_LOOP_UNREAD = ("k_s", "eps")


def open_loop_unread_gains(data: Data) -> Data:
    """An open-loop controller's ``k_s`` and ``eps`` are dropped, after their old range check (a bad
    value is still an error naming its field, never silently ignored)."""
    controller = data.get("controller")
    if not (isinstance(controller, Mapping) and controller.get("kind") == "open_loop"):
        return data
    unread = {key: controller[key] for key in OPEN_LOOP_UNREAD if key in controller}
    if not unread:
        return data
    try:
        _OldGains.model_validate(unread)
    except ValidationError as exc:
        key, reason = error_fields(exc)[0]
        raise ScenarioError(f"controller.open_loop.{key}", reason) from None
    return {**data, "controller": {key: value for key, value in controller.items() if key not in unread}}


#: Every migration, oldest first: the one list :func:`migrate` reads.
STEPS: tuple[Step, ...] = (
    Step(1, "plant_model: m -> plant: {kind: rigid, model: m}", plant_model_to_plant),
    Step(1, "a controller without kind is tracking", controller_kind),
    Step(1, "a plant without kind is rigid", plant_kind),
    Step(1, "an open-loop controller's unread k_s and eps are dropped", open_loop_unread_gains),
)

#: The version of the shape the lab reads and writes.
SCHEMA_VERSION = max(step.version for step in STEPS)


def data_version(data: Mapping[str, Any]) -> int:
    """The version ``data`` states (0 without :data:`VERSION_KEY`); one this lab cannot read is a
    :class:`ScenarioError` naming the key."""
    version = data.get(VERSION_KEY, 0)
    if isinstance(version, bool) or not isinstance(version, int) or not 0 <= version <= SCHEMA_VERSION:
        raise ScenarioError(
            VERSION_KEY,
            f"this lab reads scenario versions 0 to {SCHEMA_VERSION} (without the key: 0), got {version!r}",
        )
    return version


def migrate(data: Mapping[str, Any]) -> Data:
    """``data`` in the current shape: the steps after its version applied in order, the version key removed.

    Pure: ``data`` is not changed. Raises :class:`ScenarioError` naming the field for a version this
    lab cannot read or an old value no step can map.
    """
    version = data_version(data)
    out = {key: value for key, value in data.items() if key != VERSION_KEY}
    for step in STEPS:
        if step.version > version:
            out = step.apply(out)
    return out


def json_schema_property() -> dict[str, Any]:
    """The JSON schema of :data:`VERSION_KEY` (the scenario schema lists it: a reader accepts it)."""
    return {
        "type": "integer",
        "minimum": 0,
        "maximum": SCHEMA_VERSION,
        "title": "Schema Version",
        "description": f"the shape of this scenario, 0 to {SCHEMA_VERSION}; without it 0, the oldest "
        "(older shapes are migrated on loading; the lab writes none)",
    }
