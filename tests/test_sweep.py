"""Sweeps (wmr_core.sweep): rows equal single runs, bad points are rows, bad definitions are
refused before anything runs, samples are reproducible, the CLI writes its table and stops
cleanly on Ctrl+C."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import wait_for
from wmr_core import Scenario, describe_error, simulate
from wmr_core.errors import ScenarioError
from wmr_core.sweep import METRICS, Metric, SweepDefinition, engines, ideal_settling_lambda_t, start_sweep, sweep
from wmr_core.sweep.definition import point_data

SHORT = Scenario(duration=1.0)


def _refusal(exc: pytest.ExceptionInfo[BaseException]) -> str:
    return describe_error(exc.value)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize("engine", ["serial", "threads"])
def test_rows_equal_single_simulate_calls(engine: str) -> None:
    grid = {"controller.lam": [1.0, 3.0, 6.0], "payload": [0.0, 8.0]}
    table = sweep(SHORT, grid, engine=engine)
    assert len(table) == table.total == 6 and table.complete
    base = SHORT.model_dump()
    for row in table.rows:
        values = {path: row[path] for path in table.parameters}
        result = simulate(Scenario.model_validate(point_data(base, values)))
        assert row["status"] == result.status
        for name in table.metrics:
            assert _same(row[name], METRICS[name](result)), name
        summary = result.summary()
        for name in ("peak_error", "final_error", "peak_tau_f", "peak_tau_alpha"):
            assert row[name] == getattr(summary, name)
    # the grid is the cartesian product, the last axis fastest
    assert [(r["controller.lam"], r["payload"]) for r in table.rows] == [
        (lam, m) for lam in grid["controller.lam"] for m in grid["payload"]
    ]


def test_settling_time_follows_the_ideal_law() -> None:
    """From the consistent steering rate the loop follows the ideal curve (1 + λt)e^(-λt):
    its 2 % settling time is 5.83/λ (docs/physics.md §6.2)."""
    x = ideal_settling_lambda_t()
    assert (1 + x) * math.exp(-x) == pytest.approx(0.02, rel=1e-12)
    base = Scenario(duration=12.0, initial={"steering_rate": "consistent"})
    table = sweep(base, {"controller.lam": [1.0, 2.0, 4.0]}, metrics=["settling_time"])
    for row in table.rows:
        assert row["settling_time"] == pytest.approx(x / row["controller.lam"], rel=0.03)


def test_invalid_point_and_failed_run_are_rows_with_reasons() -> None:
    table = sweep(SHORT, {"controller.lam": [2.0, -1.0], "steering_limit": [1.55, 0.01]}, engine="threads")
    by_point = {(r["controller.lam"], r["steering_limit"]): r for r in table.rows}
    assert len(table) == 4
    assert by_point[(2.0, 1.55)]["status"] == "completed" and by_point[(2.0, 1.55)]["reason"] == ""
    for limit in (1.55, 0.01):
        invalid = by_point[(-1.0, limit)]
        assert invalid["status"] == "invalid" and "controller." in invalid["reason"] and "lam" in invalid["reason"]
        assert math.isnan(invalid["peak_error"])
    stopped = by_point[(2.0, 0.01)]  # the circle needs more steering than 0.01 rad
    assert stopped["status"] == "steering_limit" and "steering limit" in stopped["reason"]
    assert math.isnan(stopped["settling_time"]) and stopped["peak_error"] >= 0.3


@pytest.mark.parametrize(
    ("grid_or_samples", "field"),
    [
        ({"controller.lamda": [1.0]}, "grid.controller.lamda"),
        ({"payload": []}, "grid.payload"),
        ({"payload": {"start": 0, "stop": 1, "num": 0}}, "grid.payload.num"),
        ({"n": 0, "fields": {"payload": {"kind": "uniform", "low": 0, "high": 1}}}, "samples.n"),
        ({"n": 5, "fields": {"payload": {"kind": "gamma", "shape": 2}}}, "samples.fields.payload"),
        ({"n": 5, "fields": {"payload": {"kind": "uniform", "low": 1, "high": 1}}}, "high"),
        ({"n": 5, "fields": {"nothing": {"kind": "normal", "mean": 0, "std": 1}}}, "samples.fields.nothing"),
        ({"payload.mass": [1.0]}, "grid.payload.mass"),
        ({}, "grid"),
    ],
)
def test_malformed_definition_refused_before_running(grid_or_samples: dict, field: str, monkeypatch) -> None:
    ran = []
    monkeypatch.setattr(engines, "simulate", lambda s: ran.append(s))
    with pytest.raises((ScenarioError, ValueError)) as exc:
        sweep(SHORT, grid_or_samples)
    line = _refusal(exc)
    assert field in line and "\n" not in line
    assert ran == []


def test_unknown_metric_and_engine_refused() -> None:
    with pytest.raises(ScenarioError, match="metrics"):
        sweep(SHORT, {"payload": [0.0]}, metrics=["nope"])
    with pytest.raises(ScenarioError, match="engine"):
        sweep(SHORT, {"payload": [0.0]}, engine="gpu")


def test_seeded_samples_are_reproducible_and_follow_their_distributions() -> None:
    samples = {
        "n": 400,
        "seed": 7,
        "fields": {
            "payload": {"kind": "uniform", "low": 0.0, "high": 10.0},
            "initial.lateral": {"kind": "normal", "mean": 0.3, "std": 0.05},
            "initial.steering_rate": {"kind": "choice", "values": ["reference", "consistent"]},
        },
    }
    a = SweepDefinition(samples=samples)
    b = SweepDefinition(samples=samples)
    other = SweepDefinition(samples={**samples, "seed": 8})
    pa, pb = list(a.points()), list(b.points())
    assert pa == pb and pa != list(other.points())
    payload = np.array([v["payload"] for _, v in pa])
    lateral = np.array([v["initial.lateral"] for _, v in pa])
    assert payload.min() >= 0 and payload.max() < 10 and abs(payload.mean() - 5) < 0.6
    assert abs(lateral.mean() - 0.3) < 0.01 and abs(lateral.std() - 0.05) < 0.01
    assert {v["initial.steering_rate"] for _, v in pa} == {"reference", "consistent"}
    small = {**samples, "n": 6}
    t1 = sweep(SHORT, small, engine="threads")
    t2 = sweep(SHORT, small, engine="serial")
    assert t1.to_csv() == t2.to_csv()


def test_metric_registry_adds_a_column() -> None:
    def final_speed(result) -> float:
        return float(result.state[-1, 4])

    with METRICS.registered(Metric("final_speed", "final u", "m/s", final_speed)):
        table = sweep(SHORT, {"payload": [0.0]}, metrics=["final_speed", "peak_error"])
        assert table.metrics == ("final_speed", "peak_error")
        assert table.rows[0]["final_speed"] == simulate(SHORT).state[-1, 4]
    assert "final_speed" not in METRICS.names()


def test_series_cancel_and_background_run_for_a_gui() -> None:
    table = sweep(SHORT, {"controller.lam": [1.0, 2.0]}, series=50)
    for row, path in zip(table.rows, table.series):
        assert path is not None and 2 <= path["x"].size <= 50
        full = simulate(
            Scenario.model_validate(point_data(SHORT.model_dump(), {"controller.lam": row["controller.lam"]}))
        )
        assert path["x"][0] == full.state[0, 0] and path["y"][-1] == full.state[-1, 1]

    seen: list = []
    run = start_sweep(SHORT, {"payload": np.linspace(0, 10, 400).tolist()}, max_concurrency=1, on_row=seen.append)
    wait_for(lambda: len(seen) >= 3, timeout=60, what="three rows of the background sweep")
    run.cancel()
    result = run.wait(timeout=60)
    assert result is not None and not result.complete and 3 <= len(result) < 400
    assert [r["index"] for r in result.rows] == sorted(r["index"] for r in result.rows)


# ---- the command line ----------------------------------------------------------------------


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "wmr_core.sweep.cli", *args], stderr=subprocess.PIPE, text=True, env=env, **kw
    )


def test_cli_writes_the_csv(tmp_path: Path) -> None:
    spec = {
        "base": SHORT.model_dump(),
        "grid": {"controller.lam": {"start": 1, "stop": 4, "num": 4}, "payload": [0, -1]},
    }
    (tmp_path / "s.json").write_text(json.dumps(spec))
    proc = _cli(str(tmp_path / "s.json"), "--out", str(tmp_path / "t.csv"))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    assert len(rows) == 8
    assert [r["status"] for r in rows] == ["completed", "invalid"] * 4
    assert float(rows[2]["controller.lam"]) == 2.0 and "payload" in rows[1]["reason"]
    assert "wrote" in err


def test_cli_refuses_a_malformed_file_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "s.json").write_text(json.dumps({"grid": {"controller.lamda": [1]}}))
    proc = _cli(str(tmp_path / "s.json"), "--out", str(tmp_path / "t.csv"))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "grid.controller.lamda" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child is POSIX")
def test_cli_ctrl_c_keeps_what_finished(tmp_path: Path) -> None:
    total = 5000
    spec = {"base": SHORT.model_dump(), "grid": {"payload": np.linspace(0, 10, total).tolist()}}
    (tmp_path / "s.json").write_text(json.dumps(spec))
    out = tmp_path / "t.csv"
    proc = _cli(str(tmp_path / "s.json"), "--out", str(out), "--engine", "serial")
    assert proc.stderr is not None
    deadline = time.monotonic() + 120
    for line in proc.stderr:  # wait for the first progress line with rows done
        if line.startswith("progress:") and not line.split("]")[1].strip().startswith("0/"):
            break
        assert time.monotonic() < deadline, "no progress"
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, rest
    assert "Traceback" not in rest and "stopping" in rest
    rows = list(csv.DictReader(out.open()))
    assert 0 < len(rows) < total
    assert [int(r["index"]) for r in rows] == list(range(len(rows)))  # serial: a prefix, nothing lost
    assert all(r["status"] == "completed" and r["peak_error"] for r in rows)


def test_wmr_lab_sweep_is_a_subcommand(tmp_path: Path) -> None:
    from app.server.cli import build_parser

    args = build_parser().parse_args(["sweep", "s.json", "--out", "t.csv", "--engine", "serial"])
    assert args.command == "sweep" and args.engine == "serial"
    (tmp_path / "s.json").write_text(json.dumps({"base": SHORT.model_dump(), "grid": {"payload": [0, 1]}}))
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "sweep", str(tmp_path / "s.json"), "--out", str(tmp_path / "t.csv")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert len(list(csv.DictReader((tmp_path / "t.csv").open()))) == 2


def _lam(lam: float) -> Scenario:
    return Scenario.model_validate({"controller": {"lam": lam}})


def test_friction_demand_near_lift_off_stays_meaningful_per_wheel() -> None:
    """On the default circle the right rear wheel lifts from λ ≈ 3.9 (docs/sweeps.md): the old
    metric jumps from about 1 to tens as N -> 0 there, the per-wheel loaded demand stays smooth and
    the lift is reported as tipping by min_load_fraction and tips_at."""
    table = sweep(Scenario(), {"controller.lam": [3.5, 3.75, 4.0, 4.25]}, engine="serial")
    rows = {row["controller.lam"]: row for row in table.rows}
    # unchanged meaning: the largest |F|/(μN) on the ground, exploding just before the lift
    assert rows[3.75]["peak_friction_demand"] < 2.0 and rows[4.0]["peak_friction_demand"] > 10.0
    for lam, row in rows.items():
        alone = simulate(_lam(lam))
        assert row["peak_friction_demand"] == alone.contact.peak_demand
        for w, name in enumerate(("front", "right_rear", "left_rear")):
            wheel = alone.contact.wheels[w]
            assert row[f"peak_demand_{name}"] == wheel.peak_loaded_demand <= wheel.peak_demand
        # the rear wheels' loaded demand stays about half the grip, the front's grows smoothly
        assert 0.4 < row["peak_demand_right_rear"] < 0.6 and 0.4 < row["peak_demand_left_rear"] < 0.6
        assert row["min_load_fraction"] == alone.contact.min_load_fraction
    fronts = [rows[lam]["peak_demand_front"] for lam in sorted(rows)]
    assert np.all(np.diff(fronts) > 0) and np.max(np.diff(fronts)) < 0.2
    # the lift is tipping: no wheel lifts at λ = 3.5, the right rear one does at λ = 4
    assert rows[3.5]["min_load_fraction"] > 0 and math.isnan(rows[3.5]["tips_at"])
    assert rows[4.0]["min_load_fraction"] < 0 and rows[4.0]["tips_at"] > 0
    assert simulate(_lam(4.0)).contact.tipping_wheel == "right rear"


def test_the_loaded_demand_leaves_out_only_the_unloaded_samples() -> None:
    """Recomputed at every sample: the peak over the samples with N >= 10 % of the static load."""
    from wmr_core.contact import UNLOADED_FRACTION, contact_samples, static_loads

    result = simulate(_lam(4.0))
    samples = contact_samples(result)
    rest = static_loads(result.scenario.plant_vehicle())
    for w, wheel in enumerate(result.contact.wheels):
        loaded = samples.loads[w] >= UNLOADED_FRACTION * rest[w]
        assert wheel.peak_loaded_demand == pytest.approx(float(np.max(samples.demand[w][loaded])), rel=1e-12)
        assert wheel.static_load == pytest.approx(rest[w])
    assert result.contact.wheels[1].unloads and not result.contact.wheels[0].unloads
