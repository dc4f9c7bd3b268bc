"""The result of a sweep: one row per point, the varied values and the metrics of its run."""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SweepTable", "BASE_COLUMNS"]

#: Columns every row has besides the varied fields and the metrics.
BASE_COLUMNS = ("index", "status", "reason")


def _cell(value: Any) -> Any:
    """A CSV cell: floats in their shortest exact form (``repr``), ``nan`` as an empty cell."""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return value


@dataclass
class SweepTable:
    """Rows in point order (``rows[i]["index"]`` is the point's index), plus what the sweep was.

    Attributes
    ----------
    parameters : tuple of str
        The varied field paths (dotted, e.g. ``"controller.lam"``).
    metrics : tuple of str
        The metric columns.
    rows : list of dict
        ``index``, each parameter, ``status``, ``reason`` and each metric. ``status`` is the run's
        (``completed``, ``reversed``, ``not_finite``, ``steering_limit``), ``invalid`` for a point
        whose scenario was refused, ``error`` for an unexpected failure; ``reason`` says why
        (``""`` for a completed run). A metric without a value is ``nan``.
    series : list of dict or None
        Per row, the decimated path (``t``, ``x``, ``y`` arrays) when asked for, else None.
    total : int
        Points in the sweep; fewer rows than that means it was cancelled.
    elapsed : float
        Wall seconds the sweep took.
    engine : str
    """

    parameters: tuple[str, ...]
    metrics: tuple[str, ...]
    rows: list[dict[str, Any]] = field(default_factory=list)
    series: list[dict[str, np.ndarray] | None] = field(default_factory=list)
    total: int = 0
    elapsed: float = 0.0
    engine: str = ""

    @property
    def columns(self) -> tuple[str, ...]:
        """``index``, the parameters, ``status``, ``reason``, the metrics (the CSV header)."""
        return ("index", *self.parameters, "status", "reason", *self.metrics)

    @property
    def complete(self) -> bool:
        """Whether every point has its row (False after a cancellation)."""
        return len(self.rows) == self.total

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> np.ndarray:
        """One column as an array (float where the values are numbers)."""
        values = [row[name] for row in self.rows]
        try:
            return np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            return np.asarray(values, dtype=object)

    def counts(self) -> dict[str, int]:
        """Rows per status."""
        return dict(Counter(row["status"] for row in self.rows))

    def to_csv(self, path: str | Path | None = None) -> str:
        """The table as CSV (header :attr:`columns`; floats exact, ``nan`` empty); also written to ``path``."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([_cell(row.get(name, "")) for name in self.columns])
        text = buffer.getvalue()
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text
