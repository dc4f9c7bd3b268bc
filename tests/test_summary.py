"""The typed run summary (wmr_core/summary.py) and its JSON, which stayed as the untyped dict's was.

tests/golden/summary_json_shapes.json holds the JSON the untyped ``summary()`` dict gave for five
runs (written before the summary became typed), each value replaced by its kind: ``"<int>"``,
``"<float>"``, ``"<str>"``, and null, true and false kept. The typed summary's JSON must give the
same keys in the same order, the same kinds and the same nulls; its values are checked against
the run itself.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wmr_core import RunSummary, Scenario, simulate
from wmr_core.io import result_to_json
from wmr_core.presets import PRESETS

GOLDEN = Path(__file__).parent / "golden" / "summary_json_shapes.json"

RUNS = {
    "default": lambda: Scenario(duration=2.0),
    "friction_sliding": lambda: Scenario(controller={"lam": 10.0}, plant={"kind": "friction"}, duration=1.0),
    "torque_limit": lambda: Scenario(robustness={"tau_f_max": 0.5}, duration=3.0),
    "tips_over": lambda: PRESETS.get("tips-over").scenario.model_copy(update={"duration": 2.0}),
    "steering_limit": lambda: Scenario(duration=3.0, steering_limit=0.5, controller={"lam": 6.0}),
}


def kinds(value: Any) -> Any:
    """``value`` (parsed JSON) with every number and string replaced by its kind, in the same order."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return "<int>"
    if isinstance(value, float):
        return "<float>"
    if isinstance(value, str):
        return "<str>"
    if isinstance(value, list):
        return [kinds(v) for v in value]
    return {k: kinds(v) for k, v in value.items()}


def test_the_kinds_tell_an_int_from_a_float_and_keep_the_order():
    assert json.dumps(kinds(json.loads('{"b": 1, "a": 1.0, "c": [null, true, "x"]}'))) == (
        '{"b": "<int>", "a": "<float>", "c": [null, true, "<str>"]}'
    )


@pytest.mark.parametrize("name", list(RUNS))
def test_the_summary_json_is_the_untyped_dict_s(name: str) -> None:
    result = simulate(RUNS[name]())
    summary = result.summary()
    assert isinstance(summary, RunSummary)
    text = json.dumps(summary.as_dict(), indent=2)  # what ``wmr-lab simulate --json`` prints
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))[name]
    assert json.dumps(kinds(json.loads(text)), indent=2) == json.dumps(golden, indent=2)
    # the run's JSON export carries the same summary
    assert json.loads(result_to_json(result))["summary"] == json.loads(json.dumps(summary.as_dict()))
    # and the values are the run's
    data = json.loads(text)
    e = np.asarray(result.error_norm)
    assert (data["status"], data["ended_early"], data["reason"]) == (result.status, result.ended_early, result.reason)
    assert data["final_error"] == float(e[-1]) and data["peak_error"] == float(e.max())
    assert data["peak_tau_f"] == float(np.abs(result.tau[:, 0]).max())
    assert data["samples"] == result.t.size and data["t_end"] == float(result.t[-1])
    assert data["contact"] == json.loads(json.dumps(result.contact.as_dict()))
    assert data["robustness"]["lines"] == list(summary.robustness.lines)
    for wheel, j in (("front", 0), ("right", 1), ("left", 2)):
        assert data["robustness"]["sliding"][wheel]["slides"] == bool(result.sliding[:, j].any())


def test_the_summary_is_read_by_attribute():
    result = simulate(RUNS["torque_limit"]())
    summary = result.summary()
    assert summary.robustness.saturated_time["tau_f"] > 0  # the limit acts
    assert any(line.startswith("tau_f saturated for") for line in summary.robustness.lines)
    assert summary.contact.feasible == result.contact.feasible and summary.samples == result.t.size


def test_a_run_stopped_at_its_first_sample_says_what_is_known() -> None:
    """A steering limit below the start's |α| stops the run at its first sample: no torque, load or
    force was computed there. Its JSON is strict (no NaN, no raise), the unknown figures are null, the
    Numbers table says "not known" and never reads "nan", "within friction" or a zero saturation."""
    from app.views.numbers import numbers_report

    result = simulate(Scenario(duration=3.0, steering_limit=0.05))
    assert result.t.size == 1 and result.ended_early
    document = json.loads(result_to_json(result))  # allow_nan=False: raised before
    summary = document["summary"]
    assert summary["peak_tau_f"] is None and summary["peak_tau_alpha"] is None
    assert summary["robustness"]["peak_slip_speed"] is None and summary["robustness"]["lines"] == []
    assert summary["final_error"] == pytest.approx(float(result.error_norm[0]))
    assert summary["contact"]["lines"] == [
        "friction and tipping not known: no loads were computed (the run took no step)"
    ]
    numbers = numbers_report(result).numbers
    assert "nan" not in numbers.lower() and "within friction" not in numbers.lower()
    assert "saturated" not in numbers.lower() and "off the ground" not in numbers
    cells = [re.split(r"(?<!\\)\|", line)[1:-1] for line in numbers.splitlines() if line.startswith("| ")]
    assert all(len(row) == 2 for row in cells)  # the reason's |alpha| is escaped: two cells a row
    rows = {key.strip(): value.strip() for key, value in cells}
    assert rows["Peak drive torque τ_f"] == "not known (the run took no step)"
    assert rows["Tips at"] == "not known (no loads computed)"
    assert rows["Ended early"].startswith("\\|alpha\\| exceeded the steering limit")
