"""Row masks and bounds of narrow point arrays (N, k), a column at a time.

numpy reduces an (N, 2) or (N, 3) array across its rows (``np.all(..., axis=1)``,
``min(axis=0)``) with an inner loop as long as a row: a call per row, where a column at a time
is one call per column. The results are the same values (a minimum is exact, and so is a
conjunction); the runs' points (paths, the playback track, the camera's box) go through here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["column_bounds", "finite_rows"]


def finite_rows(a: np.ndarray) -> np.ndarray:
    """``np.all(np.isfinite(a), axis=1)`` of a 2-D array: which rows are finite in every column."""
    a = np.asarray(a)
    ok = np.isfinite(a[:, 0]) if a.shape[1] else np.ones(a.shape[0], dtype=bool)
    for j in range(1, a.shape[1]):
        ok &= np.isfinite(a[:, j])
    return ok


def column_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(a.min(axis=0), a.max(axis=0))`` of a 2-D array with at least one row."""
    a = np.asarray(a)
    lo = np.array([a[:, j].min() for j in range(a.shape[1])], dtype=a.dtype)
    hi = np.array([a[:, j].max() for j in range(a.shape[1])], dtype=a.dtype)
    return lo, hi
