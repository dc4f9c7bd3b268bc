"""Import and export: scenarios as JSON (with a JSON Schema), results as CSV and JSON.

Reading is strict: a file that is not valid JSON, names an unknown field or holds an impossible
value raises :class:`ScenarioFileError` (a ``ValueError``) whose message says what and where.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .contact import contact_samples
from .errors import ScenarioError, describe_error
from .results import SimulationResult
from .scenario import Scenario

__all__ = [
    "ScenarioFileError",
    "MAX_SCENARIO_BYTES",
    "scenario_to_json",
    "scenario_from_json",
    "load_scenario",
    "read_limited",
    "parse_json_int",
    "save_scenario",
    "scenario_json_schema",
    "RESULT_COLUMNS",
    "result_table",
    "RESULT_UNITS",
    "csv_header",
    "decimation_step",
    "result_to_csv",
    "result_to_json",
]

#: Largest scenario file accepted [bytes]; the default scenario is about 1 kB.
MAX_SCENARIO_BYTES = 1_000_000


class ScenarioFileError(ValueError):
    """A scenario file or text that cannot be read; the message says why."""


def scenario_to_json(scenario: Scenario, indent: int | None = 2) -> str:
    """The scenario as JSON text (every field written, so the file documents itself)."""
    return scenario.model_dump_json(indent=indent)


def scenario_from_json(text: str | bytes) -> Scenario:
    """Parse and validate a scenario from JSON text.

    Raises
    ------
    ScenarioFileError
        Too large, not JSON, not an object, or invalid values (the message lists the fields).
    """
    if len(text) > MAX_SCENARIO_BYTES:
        raise ScenarioFileError(
            f"scenario file is {len(text)} bytes, more than the limit of {MAX_SCENARIO_BYTES} bytes"
        )
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioFileError(f"scenario file is not UTF-8 text: {exc}") from None
    try:
        data = json.loads(text, parse_int=parse_json_int)
    except json.JSONDecodeError as exc:
        raise ScenarioFileError(f"scenario file is not valid JSON: {exc}") from None
    except RecursionError:
        raise ScenarioFileError("scenario file is nested too deeply") from None
    if not isinstance(data, dict):
        raise ScenarioFileError(f"a scenario must be a JSON object, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except (ValidationError, ScenarioError) as exc:  # one line: field: reason (wmr_core.errors)
        raise ScenarioFileError(f"invalid scenario: {describe_error(exc, limit=8)}") from None


def parse_json_int(digits: str) -> int | float:
    """A JSON integer: an ``int``, or for one too long for Python's int conversion (4300 digits),
    the ``float`` it rounds to (infinite), which the field it sits in refuses by name."""
    try:
        return int(digits)
    except ValueError:  # "Exceeds the limit (4300 digits) for integer string conversion"
        return float(digits)


def read_limited(path: str | Path, limit: int) -> bytes:
    """The bytes of the file ``path``, reading at most ``limit + 1`` of them.

    A longer file is refused without being read to its end, so a device (``/dev/zero``, whose
    ``st_size`` is 0) or a huge file costs at most ``limit`` bytes. Raises :class:`ScenarioFileError`
    for a file that is too large (the caller names the file), :class:`OSError` for one that cannot
    be read (a directory, ...).
    """
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ScenarioFileError(f"more than the limit of {limit} bytes")
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (see :func:`scenario_from_json`); at most :data:`MAX_SCENARIO_BYTES` are read."""
    path = Path(path)
    try:
        data = read_limited(path, MAX_SCENARIO_BYTES)
    except OSError as exc:
        raise ScenarioFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    except ScenarioFileError as exc:
        raise ScenarioFileError(f"{path}: {exc}") from None
    try:
        return scenario_from_json(data)
    except ScenarioFileError as exc:
        raise ScenarioFileError(f"{path}: {exc}") from None


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write the scenario as JSON."""
    Path(path).write_text(scenario_to_json(scenario) + "\n", encoding="utf-8")


def scenario_json_schema() -> dict:
    """JSON Schema of a scenario file (from pydantic)."""
    return Scenario.model_json_schema()


#: Columns of the CSV export, in order (SI units, angles in radians).
RESULT_COLUMNS = (
    "t",
    "x",
    "y",
    "theta",
    "alpha",
    "phi_f",
    "phi_r",
    "phi_l",
    "u",
    "alpha_dot",
    "x_d",
    "y_d",
    "e_x",
    "e_y",
    "e_norm",
    "e_ideal",
    "tau_f",
    "tau_alpha",
    "lambda_1",
    "lambda_2",
    "lambda_3",
    "lambda_4",
    "lambda_5",
    "kinetic_energy",
    "power",
    # friction demand |F|/(μN) per wheel (docs/physics.md §10): above 1 it would slide, inf: off the ground
    "demand_front",
    "demand_rear_right",
    "demand_rear_left",
    # the friction plant's share of its grip each wheel used, |F|/(μN) <= 1 (docs/physics.md §11); empty
    # (nan) for a rolling run
    "used_front",
    "used_rear_right",
    "used_rear_left",
)


#: Each CSV column's unit, in the order of :data:`RESULT_COLUMNS` (the ``# units:`` header line).
RESULT_UNITS = (
    "s", "m", "m", "rad", "rad", "rad", "rad", "rad", "m/s", "rad/s", "m", "m", "m", "m", "m", "m",
    "N m", "N m", "N", "N", "N", "N", "N", "J", "W", "1", "1", "1", "1", "1", "1",
)  # fmt: skip


def _lab_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("wmr-lab")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown"


def csv_header(result: SimulationResult, step: int = 1) -> str:
    """The ``#`` comment lines heading a CSV export: the lab's version, the scenario as one line of
    JSON, each column's unit, and the decimation (``step``: every k-th sample)."""
    units = ",".join(f"{c} [{u}]" for c, u in zip(RESULT_COLUMNS, RESULT_UNITS))
    lines = [
        f"# wmr-lab {_lab_version()}",
        f"# scenario: {result.scenario.model_dump_json()}",
        f"# units: {units}",
        f"# samples: every {step} of {len(result.t)} (status {result.status})",
    ]
    return "\n".join(lines) + "\n"


def decimation_step(result: SimulationResult, every: int | None = None, rate_hz: float | None = None) -> int:
    """The CSV's sample step: ``every`` k-th sample, or the step that gives about ``rate_hz``
    samples per second (never below 1); neither: every sample.

    Raises
    ------
    ScenarioError
        ``every`` below 1, ``rate_hz`` not positive, or both given.
    """
    if every is not None and rate_hz is not None:
        raise ScenarioError("--every", "give --every or --rate-out, not both")
    if every is not None:
        if every < 1:
            raise ScenarioError("--every", f"must be an integer >= 1, got {every}")
        return int(every)
    if rate_hz is not None:
        if not (rate_hz > 0 and np.isfinite(rate_hz)):
            raise ScenarioError("--rate-out", f"must be a positive rate in Hz, got {rate_hz:g}")
        t = np.asarray(result.t)
        if len(t) < 2:
            return 1
        dt = (float(t[-1]) - float(t[0])) / (len(t) - 1)
        return max(1, int(round(1.0 / (rate_hz * dt)))) if dt > 0 else 1
    return 1


def result_table(result: SimulationResult) -> np.ndarray:
    """The result's time series as one (N, len(RESULT_COLUMNS)) array."""
    return np.column_stack(
        [
            result.t,
            result.q,
            result.nu,
            result.r_d,
            result.error,
            result.error_norm,
            result.ideal_error_norm,
            result.tau,
            result.multipliers,
            result.kinetic_energy,
            result.power,
            contact_samples(result).demand.T,  # compiled, so a long run's CSV stays cheap
            np.full((result.t.size, 3), np.nan) if result.friction_used is None else result.friction_used,
        ]
    )


def result_to_csv(result: SimulationResult, step: int = 1, *, header_block: bool = True) -> str:
    """The run as CSV: the ``#`` header block (:func:`csv_header`, unless ``header_block`` is False),
    a row of :data:`RESULT_COLUMNS`, then one row per ``step``-th sample (the last one always kept).

    Readers skip the block as comments: ``np.loadtxt(..., comments="#")``, ``pandas.read_csv(...,
    comment="#")``. The column names are the same as without it.
    """
    table = result_table(result)
    if step > 1 and len(table):
        idx = np.arange(0, len(table), step)
        if idx[-1] != len(table) - 1:
            idx = np.append(idx, len(table) - 1)
        table = table[idx]
    buffer = io.StringIO()
    if header_block:
        buffer.write(csv_header(result, step))
    np.savetxt(buffer, table, delimiter=",", header=",".join(RESULT_COLUMNS), comments="", fmt="%.12g")
    return buffer.getvalue()


def result_to_json(result: SimulationResult) -> str:
    """The run as JSON: the scenario, the summary and every column of the CSV as a list."""
    table = result_table(result)
    document = {
        "scenario": json.loads(result.scenario.model_dump_json()),
        "summary": result.summary().as_dict(),
        "series": {name: _finite_or_null(table[:, i]) for i, name in enumerate(RESULT_COLUMNS)},
    }
    return json.dumps(document, allow_nan=False)


def _finite_or_null(column: np.ndarray) -> list:
    """Strict JSON has no NaN: a missing value (a run that failed at its first step) is null."""
    return (
        [v if np.isfinite(v) else None for v in column.tolist()] if not np.isfinite(column).all() else column.tolist()
    )
