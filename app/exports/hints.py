"""What to install for the exports of the ``media`` extra, for the install at hand.

``wmr-lab`` is not on a package index, so asking pip for the extra by the package's name finds
nothing. What works depends on where the lab runs from:

* a clone (the source tree with its ``pyproject.toml``, as ``make run`` installs it):
  ``cd CLONE && .venv/bin/pip install -e ".[media]"`` (``pip`` of another environment);
* an installed wheel (the Docker image, a wheel built from the clone): the extra's own
  requirements, read from the installed package's metadata.
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

__all__ = ["media_hint"]

#: The distribution and its extra.
DISTRIBUTION = "wmr-lab"
EXTRA = "media"


def _source_tree() -> Path | None:
    """The clone this package runs from, or None for an installed wheel."""
    root = Path(__file__).resolve().parents[2]
    project = root / "pyproject.toml"
    try:
        if project.is_file() and f'name = "{DISTRIBUTION}"' in project.read_text(encoding="utf-8"):
            return root
    except OSError:
        pass
    return None


def _extra_requirements() -> list[str]:
    """The ``media`` extra's requirements of the installed distribution (``[]`` when unknown)."""
    try:
        requires = metadata.requires(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        return []
    out = []
    for line in requires:
        spec, _, marker = line.partition(";")
        if f'extra == "{EXTRA}"' in marker.replace("'", '"'):
            out.append(spec.strip().replace(" ", ""))
    return out


def media_hint() -> str:
    """One line: the command that installs the ``media`` extra here."""
    root = _source_tree()
    if root is not None:
        pip = ".venv/bin/pip" if Path(sys.prefix).resolve() == (root / ".venv").resolve() else "pip"
        return f'cd {root} && {pip} install -e ".[{EXTRA}]"'
    requirements = _extra_requirements() or ["matplotlib", "imageio-ffmpeg"]
    return "pip install " + " ".join(f"'{r}'" for r in requirements) + " (or use the Docker image, which has them)"
