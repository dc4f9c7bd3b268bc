"""Import/export (scenario JSON + schema, result CSV/JSON) and the headless command line."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_core import InitialError, LineTrajectory, OpenLoopController, Scenario, SplineTrajectory, simulate
from wmr_core.io import (
    MAX_SCENARIO_BYTES,
    RESULT_COLUMNS,
    ScenarioFileError,
    load_scenario,
    result_to_csv,
    result_to_json,
    save_scenario,
    scenario_from_json,
    scenario_json_schema,
    scenario_to_json,
)


@pytest.fixture(scope="module")
def short_result():
    return simulate(Scenario(duration=2.0, trajectory=SplineTrajectory()))


def test_scenario_round_trips_through_json(tmp_path):
    s = Scenario(
        trajectory=SplineTrajectory(waypoints=[(0, 0), (2, 1), (4, 0)], times=None, speed=1.5),
        controller=OpenLoopController(lam=3.0),
        initial=InitialError(lateral=-0.1, heading=0.05, steering_rate=0.2),
        payload=4.0,
    )
    assert scenario_from_json(scenario_to_json(s)) == s
    path = tmp_path / "s.json"
    save_scenario(s, path)
    assert load_scenario(path) == s


def test_schema_describes_the_scenario():
    schema = scenario_json_schema()
    assert {"vehicle", "trajectory", "controller", "initial", "duration"} <= set(schema["properties"])
    text = json.dumps(schema)
    assert "spline" in text and "lam" in text


@pytest.mark.parametrize(
    "text, message",
    [
        ("{nope", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"duration": -1}', "duration"),
        ('{"controller": {"lam": "fast"}}', r"controller\.tracking\.lam"),  # the kind tags the location
        ('{"vehicle": {"m1": 0}}', "vehicle.m1"),
        ('{"unknown": 1}', "unknown"),
        ('{"trajectory": {"kind": "spline", "waypoints": [[0, 0]]}}', "waypoints"),
        ('{"trajectory": {"kind": "zigzag"}}', "trajectory"),
        ('{"duration": NaN}', "duration"),
        pytest.param("[" * 100000 + "]" * 100000, "nested too deeply|not valid JSON", id="deeply-nested"),
    ],
)
def test_bad_scenario_text_gives_a_clear_message(text, message):
    with pytest.raises(ScenarioFileError, match=message):
        scenario_from_json(text)


def test_oversized_scenario_is_refused_before_parsing():
    with pytest.raises(ScenarioFileError, match="limit"):
        scenario_from_json(" " * (MAX_SCENARIO_BYTES + 1))
    with pytest.raises(ScenarioFileError, match="UTF-8"):
        scenario_from_json(b"\xff\xfe{}")


@settings(max_examples=200, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
        max_leaves=20,
    )
)
def test_any_json_value_gives_a_scenario_or_a_clear_error(value):
    try:
        text = json.dumps({"trajectory": value}) if isinstance(value, dict) else json.dumps(value)
    except ValueError:
        return
    try:
        assert isinstance(scenario_from_json(text), Scenario)
    except ScenarioFileError as exc:
        assert str(exc)


def test_csv_rows_match_the_run(short_result):
    r = short_result
    rows = [row for row in csv.reader(io.StringIO(result_to_csv(r))) if not row[0].startswith("#")]
    assert tuple(rows[0]) == RESULT_COLUMNS
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (r.t.size, len(RESULT_COLUMNS))
    col = {name: table[:, i] for i, name in enumerate(RESULT_COLUMNS)}
    assert col["t"] == pytest.approx(r.t, abs=1e-12)
    assert col["x"] == pytest.approx(r.state[:, 0], rel=1e-11, abs=1e-12)
    assert col["tau_alpha"] == pytest.approx(r.tau[:, 1], rel=1e-11, abs=1e-12)
    assert col["lambda_5"] == pytest.approx(r.multipliers[:, 4], rel=1e-11, abs=1e-12)
    assert col["e_ideal"] == pytest.approx(r.ideal_error_norm, rel=1e-11, abs=1e-12)


def test_json_export_is_strict_json(short_result):
    doc = json.loads(result_to_json(short_result))
    assert doc["summary"]["status"] == "completed"
    assert Scenario.model_validate(doc["scenario"]) == short_result.scenario
    assert doc["series"]["power"] == pytest.approx(short_result.power.tolist())


# ---- command line ------------------------------------------------------------------------------
def wmr(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "wmr_core", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def assert_one_clear_line(proc: subprocess.CompletedProcess, status: int) -> str:
    """Exit ``status`` and exactly one line on stderr, without a traceback."""
    assert proc.returncode == status, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_cli_simulates_the_default_scenario_and_writes_csv(tmp_path):
    out = tmp_path / "r.csv"
    proc = wmr("simulate", "--out", str(out), "--duration", "3")
    assert proc.returncode == 0, proc.stderr
    assert "final |e|" in proc.stdout and "peak |tau_f|" in proc.stdout
    lines = [line for line in out.read_text().splitlines() if not line.startswith("#")]  # the header block
    assert lines[0].split(",")[0] == "t" and len(lines) == 3002


def test_cli_flags_and_scenario_file(tmp_path):
    path = tmp_path / "s.json"
    save_scenario(Scenario(trajectory=LineTrajectory(), duration=2.0), path)
    proc = wmr("simulate", str(path), "--lam", "5", "--json", "--save-scenario", str(tmp_path / "ran.json"))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["t_end"] == pytest.approx(2.0) and summary["status"] == "completed"
    ran = load_scenario(tmp_path / "ran.json")
    assert ran.controller.lam == 5.0 and ran.trajectory.kind == "line"


@pytest.mark.parametrize(
    "content, args, message",
    [
        ("{nope", (), "not valid JSON"),
        ('{"duration": -1}', (), "duration"),
        ('{"trajectory": {"kind": "circle", "radius": 0.2}}', (), "l_r"),
        ("{}", ("--lam", "-1"), "lam"),
    ],
)
def test_cli_rejects_bad_input_without_a_traceback(tmp_path, content, args, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    proc = wmr("simulate", str(path), *args)
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_cli_reports_a_run_that_ended_early(tmp_path):
    path = tmp_path / "rest.json"
    save_scenario(Scenario(trajectory=LineTrajectory(v0=0.0, accel=0.5), duration=3.0), path)
    proc = wmr("simulate", str(path))
    assert proc.returncode == 3, proc.stderr
    assert "steering limit" in proc.stdout or "non-finite" in proc.stdout


@pytest.mark.parametrize(
    "status, code", [("completed", 0), ("steering_limit", 3), ("reversed", 3), ("anything_new", 3)]
)
def test_cli_status_3_for_every_run_that_did_not_complete(monkeypatch, capsys, status, code):
    # Any status but "completed" is 3, including ones added later (a run that drove backwards).
    import dataclasses

    import wmr_core.cli as cli

    real = cli.simulate
    monkeypatch.setattr(cli, "simulate", lambda s: dataclasses.replace(real(s), status=status))
    assert cli.main(["simulate", "--duration", "0.5"]) == code
    assert status in capsys.readouterr().out


@pytest.mark.parametrize("name", ["run.txt", "run.htm", "run"])
def test_cli_rejects_an_unknown_output_extension(tmp_path, name):
    proc = wmr("simulate", "--duration", "0.5", "--out", name, cwd=tmp_path)
    line = assert_one_clear_line(proc, 2)
    assert line.startswith("wmr-lab: invalid value: --out:") and ".csv" in line and ".json" in line
    assert not list(tmp_path.iterdir()), "nothing is written"


def test_cli_out_dash_is_csv_on_stdout_and_the_summary_on_stderr(tmp_path):
    proc = wmr("simulate", "--duration", "2", "--out", "-", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = [row for row in csv.reader(io.StringIO(proc.stdout)) if not row[0].startswith("#")]
    assert tuple(rows[0]) == RESULT_COLUMNS
    table = np.array(rows[1:], dtype=float)
    assert table.shape[1] == len(RESULT_COLUMNS) and table[-1, 0] == pytest.approx(2.0)
    assert "final |e|" in proc.stderr and "final |e|" not in proc.stdout
    assert not list(tmp_path.iterdir()), "no file named '-'"


@pytest.mark.parametrize(
    "args", [("schema",), ("simulate", "--duration", "2", "--out", "-")], ids=["schema", "simulate"]
)
def test_cli_closed_stdout_exits_quietly(args):
    # The reader is gone before the child writes (it still imports numba): a sure broken pipe.
    proc = subprocess.Popen([sys.executable, "-m", "wmr_core", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_cli_help_lists_the_exit_statuses():
    text = " ".join((wmr("simulate", "--help").stdout + wmr("--help").stdout).split())  # as argparse wraps it
    assert all(f"{code} " in text for code in ("0", "2", "3", "130", "141"))


def test_cli_missing_file_and_schema(tmp_path):
    proc = wmr("simulate", str(tmp_path / "missing.json"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr and "Traceback" not in proc.stderr
    schema = wmr("schema")
    assert schema.returncode == 0 and json.loads(schema.stdout)["title"] == "Scenario"


def test_cli_preset_is_the_base_scenario_and_flags_change_it(tmp_path):
    from wmr_core import PRESETS

    ran_path = tmp_path / "ran.json"
    proc = wmr("simulate", "--preset", "lambda-fast", "--duration", "2", "--json", "--save-scenario", str(ran_path))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "completed"
    ran = load_scenario(ran_path)
    preset = PRESETS.get("lambda-fast").scenario
    assert ran == preset.model_copy(update={"duration": 2.0})  # the preset, with the one flag applied


def test_cli_preset_and_a_scenario_file_together_are_one_clear_error(tmp_path):
    path = tmp_path / "s.json"
    save_scenario(Scenario(duration=1.0), path)
    line = assert_one_clear_line(wmr("simulate", str(path), "--preset", "lambda-slow"), 2)
    assert line.startswith("wmr-lab: invalid value: --preset:") and "not both" in line


def test_cli_choices_come_from_the_registries(capsys):
    from wmr_core import PRESETS, TRAJECTORIES
    from wmr_core.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in PRESETS.names()) and all(p.title in text for p in PRESETS)
    assert "{" + ",".join(TRAJECTORIES.kinds()) + "}" in text
    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--trajectory", "ellipse"])
    assert "invalid choice: 'ellipse'" in capsys.readouterr().err


# ---- the plant, contact and robustness flags (docs/physics.md §10, §11) ----------------------------------

#: Every number flag, an in-range value that is not its default, and the scenario field it sets.
FIELD_FLAGS = {
    "--mu": (0.9, ("vehicle", "mu")),
    "--h": (0.25, ("vehicle", "h")),
    "--tau-f-max": (40.0, ("robustness", "tau_f_max")),
    "--tau-alpha-max": (4.0, ("robustness", "tau_alpha_max")),
    "--steering-rate-max": (8.0, ("robustness", "steering_rate_max")),
    "--noise-position": (0.001, ("robustness", "noise_position")),
    "--noise-heading": (0.002, ("robustness", "noise_heading")),
    "--noise-steering": (0.003, ("robustness", "noise_steering")),
    "--noise-speed": (0.004, ("robustness", "noise_speed")),
    "--noise-steering-rate": (0.005, ("robustness", "noise_steering_rate")),
}


def test_cli_every_robustness_flag_sets_its_scenario_field(tmp_path):
    ran_path = tmp_path / "ran.json"
    args = [arg for flag, (value, _) in FIELD_FLAGS.items() for arg in (flag, str(value))]
    proc = wmr(
        "simulate", "--duration", "0.5", "--plant", "friction", "--seed", "11", *args, "--save-scenario", str(ran_path)
    )
    assert proc.returncode == 0, proc.stderr
    ran = load_scenario(ran_path).model_dump()
    for value, (section, key) in FIELD_FLAGS.values():
        assert ran[section][key] == value, (section, key)
    assert ran["plant"]["kind"] == "friction" and ran["robustness"]["seed"] == 11


def test_cli_torque_limit_saturates_and_the_summary_says_so():
    free = json.loads(wmr("simulate", "--duration", "5", "--json").stdout)
    proc = wmr("simulate", "--duration", "5", "--json", "--tau-f-max", "0.3")
    assert proc.returncode == 0, proc.stderr
    limited = json.loads(proc.stdout)
    assert free["robustness"]["saturated_time"]["tau_f"] == 0.0 and free["peak_tau_f"] > 0.3
    assert limited["robustness"]["saturated_time"]["tau_f"] > 0.0
    assert limited["peak_tau_f"] <= 0.3 + 1e-12  # the plant got at most the limit
    assert limited["peak_error"] >= free["peak_error"]  # less drive: it does not catch up faster
    text = wmr("simulate", "--duration", "5", "--tau-f-max", "0.3").stdout
    assert "robustness" in text and "tau_f saturated for" in text


def test_cli_friction_plant_at_lambda_10_reports_the_front_wheel_sliding():
    proc = wmr("simulate", "--duration", "3", "--plant", "friction", "--lam", "10", "--json")
    assert proc.returncode in (0, 3), proc.stderr
    sliding = json.loads(proc.stdout)["robustness"]["sliding"]
    assert sliding["front"]["slides"] and sliding["front"]["time_sliding"] > 0.0
    rigid = json.loads(wmr("simulate", "--duration", "3", "--lam", "10", "--json").stdout)
    assert not rigid["robustness"]["sliding"]["front"]["slides"]  # the rigid plant cannot slide
    text = wmr("simulate", "--duration", "3", "--plant", "friction", "--lam", "10").stdout
    assert "front wheel slides for" in text


def test_cli_noise_seed_reproduces_the_run():
    def final(seed: str) -> float:
        proc = wmr("simulate", "--duration", "2", "--json", "--noise-position", "0.01", "--seed", seed)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)["final_error"]

    assert final("1") == final("1") != final("2")


@pytest.mark.parametrize(
    "flag, value, field",
    [
        ("--mu", "9", "vehicle.mu"),
        ("--h", "-0.1", "vehicle.h"),
        ("--tau-f-max", "-1", "robustness.tau_f_max"),
        ("--tau-alpha-max", "0", "robustness.tau_alpha_max"),
        ("--steering-rate-max", "1000", "robustness.steering_rate_max"),
        ("--noise-position", "-0.01", "robustness.noise_position"),
        ("--noise-speed", "nan", "robustness.noise_speed"),
        ("--seed", "-3", "robustness.seed"),
    ],
)
def test_cli_bad_robustness_value_is_one_line_naming_the_field(flag, value, field):
    line = assert_one_clear_line(wmr("simulate", "--duration", "0.5", flag, value), 2)
    assert line.startswith(f"wmr-lab: invalid value: {field}")
