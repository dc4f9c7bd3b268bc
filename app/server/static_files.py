"""Locate the ``static/`` directory (teaching notes, screenshot).

Works from a source checkout (``<repo>/static``) and from an installed package, where the files
ship as package data in ``app/server/_static`` (a symlink to ``../../static`` in the repository, copied as
real files into the wheel). ``WMR_LAB_STATIC`` overrides both.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["static_dir", "read_static_text"]

_HERE = Path(__file__).resolve().parent


def static_dir() -> Path:
    """The first existing candidate of: $WMR_LAB_STATIC, app/server/_static, <repo>/static."""
    candidates = []
    env = os.environ.get("WMR_LAB_STATIC")
    if env:
        candidates.append(Path(env))
    candidates += [_HERE / "_static", _HERE.parents[1] / "static"]
    for path in candidates:
        if (path / "teaching.md").is_file():
            return path
    raise FileNotFoundError(
        "static files not found (looked in: " + ", ".join(str(p) for p in candidates) + "); "
        "set WMR_LAB_STATIC to the directory holding teaching.md"
    )


def read_static_text(name: str) -> str:
    """Read a text file shipped in ``static/`` (no path separators allowed)."""
    if "/" in name or "\\" in name or name.startswith("."):
        raise ValueError(f"not a plain static file name: {name!r}")
    return (static_dir() / name).read_text(encoding="utf-8")
