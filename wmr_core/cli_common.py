"""What the command line's subcommands share (``simulate``, ``compare``, ``sweep``, ``schema``):
the scenario they start from, and writing their outputs.

A module of its own so that :mod:`wmr_core.cli` (which registers the subcommands) and the
subcommands' own modules (:mod:`wmr_core.compare`, :mod:`wmr_core.sweep.cli`) import it, not
each other.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import ScenarioError
from .io import load_scenario
from .presets import PRESETS
from .scenario import Scenario

__all__ = ["base_scenario", "check_output", "write_stdout"]


def base_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario file, the preset or the default scenario; a file and a preset together are an error."""
    preset = getattr(args, "preset", None)
    if args.scenario and preset:
        raise ScenarioError(
            "--preset", f"give a scenario file or --preset, not both (got {args.scenario} and {preset})"
        )
    if preset:
        return PRESETS.get(preset).scenario
    return load_scenario(args.scenario) if args.scenario else Scenario()


def check_output(path: str | Path, flag: str = "--out") -> None:
    """Raise :class:`ScenarioError` naming ``flag`` and ``path`` if ``path`` cannot be written.

    Checked before the work starts (a sweep may run for an hour), the way the output will be
    written: the file is opened for appending (an existing file keeps its bytes) and a file that
    did not exist is removed again. A full disk (``/dev/full``) still shows only when written.
    """
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(flag, f"cannot write {path}: it is a directory; give a file name")
    parent = path.parent
    if not parent.is_dir():
        raise ScenarioError(flag, f"cannot write {path}: the directory {parent} does not exist")
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        raise ScenarioError(flag, f"cannot write {path}: {exc.strerror or exc}") from None


def write_stdout(text: str) -> None:
    """Write ``text`` to standard output completely, or raise (``BrokenPipeError``, ``OSError``).

    With ``PYTHONUNBUFFERED=1`` standard output is an unbuffered file whose ``write`` may write
    only part of the text when the reader leaves (``... | head``) and say nothing; this loop
    writes the rest, so the closed pipe shows as ``BrokenPipeError`` (exit status 141).
    """
    stream = sys.stdout
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):  # a stream without a descriptor (tests' capture)
        stream.write(text)
        stream.flush()
        return
    stream.flush()
    view = memoryview(text.encode(stream.encoding or "utf-8"))
    while view:
        view = view[os.write(fd, view) :]
