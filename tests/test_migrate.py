"""One versioned migrate(): every old shape loads, through every reader, to the scenario of its current shape.

The readers are the scenario file, the browser's stored scenario, a share link and a sweep file's
base; each must give for an old shape exactly what it gives for the shape the lab writes today,
and for a bad old value one line naming the field. The lab's own output is left as it is: the
steps change nothing of the current shape, and nothing the lab writes carries a version.
"""

from __future__ import annotations

import base64
import copy
import json
import zlib
from typing import Any

import pytest
from pydantic import ValidationError

from app.tab import share, store
from wmr_core import PRESETS, Scenario, ScenarioError, describe_error
from wmr_core.io import ScenarioFileError, scenario_from_json, scenario_json_schema, scenario_to_json
from wmr_core.migrate import SCHEMA_VERSION, STEPS, VERSION_KEY, data_version, migrate
from wmr_core.sweep.definition import parse_definition

#: (old shape, the same scenario in the shape the lab writes): one or more for each step of STEPS.
OLD_AND_NEW: list[tuple[dict[str, Any], dict[str, Any]]] = [
    ({"plant_model": "paper"}, {"plant": {"kind": "rigid", "model": "paper"}}),
    ({"plant_model": "exact", "payload": 5.0}, {"plant": {"kind": "rigid", "model": "exact"}, "payload": 5.0}),
    ({"controller": {"lam": 3.0}}, {"controller": {"kind": "tracking", "lam": 3.0}}),
    (
        {"controller": {"lam": 3.0, "k_s": 5.0, "eps": 0.01, "rate_hz": 500.0, "model": "exact"}},
        {"controller": {"kind": "tracking", "lam": 3.0, "k_s": 5.0, "eps": 0.01, "rate_hz": 500.0, "model": "exact"}},
    ),
    ({"plant": {"model": "paper"}}, {"plant": {"kind": "rigid", "model": "paper"}}),
    (
        {"controller": {"kind": "open_loop", "lam": 3.0, "k_s": 30.0, "eps": 0.001, "rate_hz": 500.0}},
        {"controller": {"kind": "open_loop", "lam": 3.0, "rate_hz": 500.0}},
    ),
    (  # all four at once, as a file from before the kinds could be
        {
            "trajectory": {"kind": "spline"},
            "controller": {"kind": "open_loop", "lam": 2.0, "k_s": 0.0, "eps": 0.0},
            "plant_model": "paper",
            "duration": 6.0,
        },
        {
            "trajectory": {"kind": "spline"},
            "controller": {"kind": "open_loop", "lam": 2.0},
            "plant": {"kind": "rigid", "model": "paper"},
            "duration": 6.0,
        },
    ),
]

#: (old shape with a bad value, the field its one line must name first).
BAD_OLD: list[tuple[dict[str, Any], str]] = [
    ({"plant_model": "other"}, "plant.rigid.model"),
    ({"plant_model": "paper", "plant": {"kind": "rigid"}}, "plant_model"),
    ({"controller": {"kind": "open_loop", "k_s": 1e300}}, "controller.open_loop.k_s"),
    ({"controller": {"kind": "open_loop", "eps": "small"}}, "controller.open_loop.eps"),
    ({"controller": {"kind": "open_loop", "gain": 1.0}}, "controller.open_loop.gain"),  # never a key of it
    ({"controller": {"lam": -1.0}}, "controller.tracking.lam"),
    ({VERSION_KEY: SCHEMA_VERSION + 1}, VERSION_KEY),
    ({VERSION_KEY: "1"}, VERSION_KEY),
    ({VERSION_KEY: True}, VERSION_KEY),
]


def _link(diff: dict[str, Any]) -> str:
    """A share link's ``lab=`` value carrying ``diff`` (the format of docs/share-link.md)."""
    packer = zlib.compressobj(9, zlib.DEFLATED, -15)
    raw = packer.compress(json.dumps({"s": diff}).encode("utf-8")) + packer.flush()
    return f"{share.VERSION}." + base64.urlsafe_b64encode(raw).decode("ascii").rstrip("=")


def _read_file(data: dict[str, Any]) -> Scenario:
    return scenario_from_json(json.dumps(data))


def _read_stored(data: dict[str, Any]) -> Scenario:
    found = store.decode(json.dumps(data))
    assert found is not None, "the stored scenario was dropped"
    return found


def _read_link(data: dict[str, Any]) -> Scenario:
    # A link carries the difference from the default; a group of the default's kind may leave its
    # kind out (it means "the default's kind"), so only groups of another kind are old shapes here.
    return share.decode(_link(data)).scenario


def _read_sweep(data: dict[str, Any]) -> Scenario:
    return parse_definition({"base": data, "grid": {"payload": [0.0]}}).base_scenario()


READERS = {
    "model": Scenario.model_validate,
    "file": _read_file,
    "stored": _read_stored,
    "link": _read_link,
    "sweep": _read_sweep,
}


def _link_can_carry(data: dict[str, Any]) -> bool:
    """A link's diff cannot be told from an old shape where it leaves out a kind (see _read_link);
    ``plant_model`` collides with the default's ``plant``, as it always has in a link."""
    return "plant_model" not in data and all(
        not isinstance(v, dict) or "kind" in v for k, v in data.items() if k in ("controller", "plant")
    )


@pytest.mark.parametrize(
    "reader, old, new",
    [(r, old, new) for old, new in OLD_AND_NEW for r in READERS if r != "link" or _link_can_carry(old)],
)
def test_an_old_shape_loads_to_the_scenario_of_its_new_shape(reader: str, old: dict, new: dict) -> None:
    read = READERS[reader]
    assert read(copy.deepcopy(old)) == read(new) == Scenario.model_validate(new)
    assert VERSION_KEY not in scenario_to_json(read(old))


@pytest.mark.parametrize("reader", ["model", "file", "sweep"])
@pytest.mark.parametrize("data, field", BAD_OLD)
def test_a_bad_old_value_is_one_line_naming_the_field(reader: str, data: dict, field: str) -> None:
    with pytest.raises((ValidationError, ScenarioFileError, ValueError)) as info:
        READERS[reader](data)
    line = str(info.value) if reader == "file" else describe_error(info.value)
    line = line.removeprefix("invalid scenario: ")
    expected = f"base.{field}" if reader == "sweep" else field
    assert "\n" not in line and line.startswith(f"{expected}: "), line


def test_the_stored_scenario_of_a_bad_old_shape_is_dropped() -> None:
    assert store.decode(json.dumps({"plant_model": "other"})) is None


def test_migrate_gives_the_new_shape_is_pure_and_a_second_run_changes_nothing() -> None:
    for old, new in OLD_AND_NEW:
        before = copy.deepcopy(old)
        once = migrate(old)
        assert once == new  # the steps themselves, not a model's own leniency, make the new shape
        assert old == before
        assert migrate(once) == once


def test_migrate_names_the_field_of_an_old_value_it_cannot_map() -> None:
    for data, field in [(d, f) for d, f in BAD_OLD if f in ("plant_model", "controller.open_loop.k_s", VERSION_KEY)]:
        with pytest.raises(ScenarioError) as info:
            migrate(data)
        assert info.value.field == field


def _current_dumps() -> list[dict[str, Any]]:
    return [Scenario().model_dump(mode="json")] + [p.scenario.model_dump(mode="json") for p in PRESETS]


def test_the_current_shape_passes_every_step_unchanged() -> None:
    """What the lab writes needs no version: no step changes it (so the lab writes none)."""
    for dump in _current_dumps():
        for step in STEPS:
            assert step.apply(dump) == dump, step.what
        assert migrate(dump) == dump


def test_nothing_the_lab_writes_carries_a_version() -> None:
    scenario = PRESETS.presets()[0].scenario
    assert VERSION_KEY not in json.loads(scenario_to_json(scenario))
    assert VERSION_KEY not in json.loads(store.encode(scenario))
    assert VERSION_KEY not in json.dumps(share.scenario_diff(Scenario(), scenario))


def test_a_stated_version_skips_the_steps_before_it() -> None:
    new = {"controller": {"kind": "tracking", "lam": 3.0}, "plant": {"kind": "rigid", "model": "paper"}}
    assert Scenario.model_validate({VERSION_KEY: SCHEMA_VERSION, **new}) == Scenario.model_validate(new)
    assert Scenario.model_validate({VERSION_KEY: 0, "plant_model": "paper"}).plant_model == "paper"
    with pytest.raises(ValidationError) as info:  # version 1 has kinds: an untagged controller is not one
        Scenario.model_validate({VERSION_KEY: 1, "controller": {"lam": 3.0}})
    assert describe_error(info.value).startswith("controller: ")
    assert data_version({}) == 0 and data_version({VERSION_KEY: 1}) == 1


def test_the_steps_are_one_ordered_list_ending_at_the_current_version() -> None:
    versions = [step.version for step in STEPS]
    assert versions == sorted(versions) and versions[-1] == SCHEMA_VERSION
    assert all(step.what and step.apply.__doc__ for step in STEPS)


def test_the_json_schema_accepts_the_version_key_the_readers_accept() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = scenario_json_schema()
    prop = schema["properties"][VERSION_KEY]
    assert (prop["minimum"], prop["maximum"]) == (0, SCHEMA_VERSION)
    jsonschema.validate({VERSION_KEY: SCHEMA_VERSION, "duration": 3.0}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({VERSION_KEY: SCHEMA_VERSION + 1}, schema)
    assert scenario_from_json(json.dumps({VERSION_KEY: SCHEMA_VERSION, "duration": 3.0})).duration == 3.0
