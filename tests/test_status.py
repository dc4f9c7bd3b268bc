"""The status line in plain words (app/views/status.py) and the numbers' "≈ 0" and settling rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.views.numbers import numbers_markdown, numbers_report
from app.views.status import (
    ErrorFloor,
    RunFacts,
    RunReport,
    approx_zero,
    error_floor,
    facts_from_result,
    format_length,
    run_report,
    settled_after,
    settling_row,
    status_markdown,
    status_sentence,
)
from wmr_core import Scenario, simulate
from wmr_core.presets import PRESETS
from wmr_core.sweep.metrics import ideal_settling_time


def facts(**kw: object) -> RunFacts:
    base: dict[str, object] = dict(
        status="completed", t_end=20.0, final_error=1e-13, settled_at=3.9, open_loop=False, lam=2.0, e0=0.3
    )
    base.update(kw)
    return RunFacts(**base)  # type: ignore[arg-type]


def test_tracking_sentence_with_the_ideal_yardstick() -> None:
    line = status_sentence(facts())
    assert line.startswith("tracking: |e| < 1 mm after 3.9 s")
    assert "5.83/λ = 2.9 s" in line


def test_tracking_without_initial_error_is_on_the_path_throughout() -> None:
    line = status_sentence(facts(settled_at=0.0, e0=0.0))
    assert line == "tracking: |e| < 1 mm throughout"


def test_tracking_that_never_gets_below_1_mm_says_where_it_ended() -> None:
    line = status_sentence(facts(settled_at=None, final_error=0.148))
    assert line == "tracking: |e| = 148 mm at 20 s, not below 1 mm"


def test_open_loop_drift() -> None:
    assert status_sentence(facts(open_loop=True, final_error=8.2, settled_at=None)) == (
        "open loop drifted: |e| = 8.2 m at 20 s"
    )


def test_early_stop_names_the_cause_and_says_nothing_of_tracking() -> None:
    line = status_sentence(facts(status="steering_limit", t_end=0.9, settled_at=None))
    assert line == "stopped at 0.9 s: steering limit"
    assert "diverged" in status_sentence(facts(status="not_finite", t_end=1.25))


def test_reversed_is_never_plain_tracking() -> None:
    line = status_sentence(facts(status="reversed", reversed_at=3.14))
    assert line.startswith("reversed at 3.1 s: drove backwards")


def test_slide_and_tip_come_first() -> None:
    slide = status_sentence(facts(feasible=False, contact_lines=("front wheel exceeds friction",)))
    assert slide.startswith("wheel would slide: front wheel exceeds friction;")
    tip = status_sentence(facts(feasible=False, tips_at=2.31, contact_lines=("tips at t = 2.31 s: right rear lifts",)))
    assert tip.startswith("robot would tip at 2.3 s: right rear lifts;")


def test_what_the_plant_did_is_said_last() -> None:
    line = status_sentence(facts(plant_lines=("tau_f saturated for 2.30 s",)))
    assert line.endswith("; in the plant: τ_f saturated for 2.30 s")


def test_format_length() -> None:
    assert format_length(8.2) == "8.2 m"
    assert format_length(18.4) == "18 m"
    assert format_length(0.0123) == "12 mm"
    assert format_length(0.0056) == "5.6 mm"
    assert format_length(3e-13) == "≈ 0 m"
    assert format_length(6.5e-4) == "0.65 mm"  # not "6.5e+02 µm"
    assert format_length(4.2e-5) == "42 µm" and format_length(5e-7) == "500 nm" and format_length(2e-9) == "2 nm"


def test_approx_zero_prints_round_off_as_zero_with_the_exact_value_as_hint() -> None:
    text = approx_zero(2.2e-13, "m")
    assert "≈ 0 m" in text and 'title="exactly 2.2e-13 m (round-off)"' in text
    assert approx_zero(0.3, "m") == "0.3 m"
    assert approx_zero(float("nan"), "m") == "not finite"
    assert approx_zero(None, "m") == "–"


def test_settled_after() -> None:
    t = np.linspace(0, 1, 11)
    e = np.array([1, 1, 1e-2, 1e-4, 2e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4])
    assert settled_after(t, e) == pytest.approx(0.5)
    assert settled_after(t, np.full(11, 1e-5)) == 0.0
    assert settled_after(t, np.r_[np.zeros(10), 1.0]) is None
    assert settled_after(t, np.r_[np.zeros(10), np.nan]) is None


def test_status_markdown_escapes_and_warns() -> None:
    good = RunReport("tracking: |e| < 1 mm after 3.9 s", 2.9, 2.9)
    assert (
        status_markdown(good)
        == '<p style="font-size:1em;margin:0"><b>Status:</b> tracking: |e| &lt; 1 mm after 3.9 s</p>'
    )
    bad = RunReport("stopped at 0.9 s: steering limit", math.nan, 2.9, ok=False)
    assert "⚠ stopped at 0.9 s" in status_markdown(bad, large=True) and "1.35em" in status_markdown(bad, large=True)


def test_settling_row_beside_the_ideal() -> None:
    row = settling_row(RunReport("x", 2.95, 2.915, e0=0.3))
    assert row == ("2 % settling time", "2.95 s (ideal 5.83/λ = 2.92 s)")
    assert settling_row(RunReport("x", math.nan, None, e0=0.3)) == ("2 % settling time", "not settled")
    assert settling_row(RunReport("x", math.nan, 2.9, e0=0.0))[1].startswith("no initial error")


@pytest.fixture(scope="module")
def default_run():  # type: ignore[no-untyped-def]
    return simulate(Scenario())  # 20 s: the final error is round-off, about 1e-13 m


def test_default_run_tracks_and_settles_near_the_ideal(default_run) -> None:  # type: ignore[no-untyped-def]
    report = run_report(default_run)
    assert report.headline.startswith("tracking: |e| < 1 mm after ")
    ideal = float(ideal_settling_time(2.0))
    assert report.ideal_settling == pytest.approx(ideal)
    assert abs(report.settling - ideal) < 0.25  # the real law is close to the ideal one (docs/physics.md §6.2)


def test_numbers_show_round_off_as_approx_zero_and_the_settling_row(default_run) -> None:  # type: ignore[no-untyped-def]
    report = numbers_report(default_run)
    md = report.numbers
    final = next(line for line in md.splitlines() if line.startswith("| Final error"))
    assert "≈ 0 m" in final and "title=" in final  # the final error is ~1e-13 m
    assert "| 2 % settling time | 2.95 s (ideal 5.83/λ = 2.92 s) |" in md
    assert "0.3 m" in md  # the peak error is a real number and prints as one


def test_open_loop_preset_drifts_in_plain_words() -> None:
    result = simulate(PRESETS.get("open-loop-drift").scenario)
    line = run_report(result).headline
    assert line.startswith("open loop drifted: |e| = ") and line.endswith(" m at 20 s")


def test_early_stop_from_a_real_run() -> None:
    # a tiny steering limit stops the run almost at once
    result = simulate(Scenario(duration=3.0, steering_limit=0.05))
    assert result.ended_early
    report = run_report(result)
    assert report.headline.startswith("stopped at ") and "steering limit" in report.headline and not report.ok


def test_tip_from_a_real_run_is_not_a_success() -> None:
    result = simulate(PRESETS.get("tips-over").scenario.model_copy(update={"duration": 2.0}))
    line = run_report(result).headline
    assert line.startswith("robot would tip at ")


def test_existing_markdown_still_renders_without_extra_rows(default_run) -> None:  # type: ignore[no-untyped-def]
    assert "settling" not in numbers_markdown(default_run.summary())


def test_paper_example_2_reads_as_zero_not_as_round_off() -> None:
    """The paper's example (b) needs zero torques and keeps zero error (docs/physics.md §5b): the
    numbers say "≈ 0" (the exact 1e-13-ish value in the hint), the status line says it tracks."""
    result = simulate(PRESETS.get("paper-example-2").scenario.model_copy(update={"duration": 5.0}))
    report = numbers_report(result)
    assert report.headline == "tracking: |e| < 1 mm throughout"
    rows = {line.split(" | ")[0].lstrip("| "): line for line in report.numbers.splitlines() if line.startswith("| ")}
    for name in ("Final error \\|e\\|", "Peak error \\|e\\|", "Peak drive torque τ_f", "Peak steering torque τ_α"):
        assert "≈ 0" in rows[name] and "round-off" in rows[name], rows[name]


def test_a_friction_run_says_rolling_would_need_more_grip():
    """A friction plant slid where it had to (docs/physics.md §11): its report's demand is what rolling
    would have needed, and the plant's own line says how much of the grip it used."""
    line = "front wheel exceeds friction for 184 ms from t = 0.00 s (peak 4.5: needs μ ≥ 3.1, has 0.7)"
    plant = ("front wheel slides for 328 ms from t = 0.00 s (friction used up to 1.00 of μN)",)
    sliding = status_sentence(facts(feasible=False, contact_lines=(line,), plant_slides=True, plant_lines=plant))
    # the slide the wheels made leads; what rolling would have needed follows
    assert sliding.startswith("in the plant: front wheel slides for 328 ms")
    assert "; rolling would need more grip: front wheel exceeds friction" in sliding
    assert status_sentence(facts(feasible=False, contact_lines=(line,))).startswith("wheel would slide: ")
    r = simulate(Scenario(plant={"kind": "friction"}, controller={"lam": 10.0}, duration=0.5))
    assert facts_from_result(r).plant_slides and not facts_from_result(simulate(Scenario(duration=0.5))).plant_slides


def test_a_disturbed_run_is_measured_by_its_floor_not_a_threshold():
    """Noise or a payload the controller cannot see leaves an error floor: the status says where |e|
    hovers (the median of the run's last quarter) and why, never "< 1 mm after" a chance crossing."""
    floor = ErrorFloor(median=6.5e-4, peak=1.4e-3, seconds=5.0, cause="sensor noise")
    line = status_sentence(facts(floor=floor, settled_at=17.1, final_error=7e-4))
    assert (
        line
        == "tracking: |e| hovers at a floor of 0.65 mm (median of the last 5 s, peaks 1.4 mm), not zero: sensor noise"
    )
    noisy = simulate(Scenario(robustness={"noise_position": 0.005, "seed": 1}, duration=8.0))
    got = error_floor(noisy)
    assert got is not None and got.cause == "sensor noise" and got.seconds == pytest.approx(2.0)
    late = noisy.error_norm[noisy.t >= 6.0]
    assert got.median == pytest.approx(np.median(late)) and got.peak == pytest.approx(late.max())
    assert "hovers at a floor of" in run_report(noisy).headline
    payload = error_floor(simulate(Scenario(payload=5.0, duration=2.0)))
    assert payload is not None and payload.cause == "a 5 kg payload the controller does not know"
    assert error_floor(simulate(Scenario(duration=2.0))) is None  # nothing the controller cannot see
