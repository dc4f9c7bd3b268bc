"""wmr-lab compare and the metrics table (docs/physics.md §12)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

from wmr_core.compare import COLUMNS, COMPARED, compare, table_csv
from wmr_core.scenario import Scenario


def test_compare_runs_the_four_on_one_scenario() -> None:
    scenario = Scenario(duration=8.0)
    rows = compare(scenario)
    assert [c.kind for c in rows] == list(COMPARED)
    for c in rows:
        assert c.result.scenario.trajectory == scenario.trajectory
        assert c.result.scenario.initial == scenario.initial
        assert c.result.t.size == 8001
    by_kind = {c.kind: c.metrics for c in rows}
    # each regulated point ends near the path; c is off it for the geometric laws only
    assert abs(float(by_kind["tracking"]["xte_c final"])) < 0.1  # mm
    assert float(by_kind["pure_pursuit"]["xte_c final"]) > 15.0  # outside
    assert float(by_kind["stanley"]["xte_c final"]) < -80.0  # inside
    for c in rows:
        assert float(c.metrics["peak friction demand"]) == c.result.contact.peak_demand


def test_cli_prints_and_writes_the_table(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"duration": 3.0}))
    out = tmp_path / "table.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "compare", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    for kind in COMPARED:
        assert kind in proc.stdout
    rows = list(csv.reader(out.read_text().splitlines()))
    assert len(rows) == 1 + len(COMPARED) and len(rows[0]) == len(COLUMNS)
    assert [r[0] for r in rows[1:]] == list(COMPARED)


def test_cli_bad_file_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"duration": -1}))
    proc = subprocess.run(
        [sys.executable, "-m", "wmr_core", "compare", str(path)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "duration" in proc.stderr


def test_csv_header_has_units() -> None:
    assert table_csv([]).startswith("controller,status,regulated point,xte_reg rms [mm]")
