"""The share link: a URL that opens the lab on a scenario and its run, and the run's fingerprint.

Pure functions (no viser, no browser); the ``Copy link`` control (app/panels/share.py), the page
script (app/server/page_assets/share.js) and the restore on connect (app/tab/store.py, app/tab/session.py) use
them. docs/share-link.md states the format and its limits:

* The link is the lab's page with one query key of its own: ``<page>?lab=<value>`` (viser's
  client reads other keys and builds its websocket URL from the address cut at ``?``, so the
  lab's state never goes into a fragment or one of viser's keys).
* ``<value>`` is ``<version>.<data>``: :data:`VERSION` in decimal digits, a dot, then the payload
  as compact JSON, raw-deflated (zlib, ``wbits=-15``, level 9) and base64url-encoded without
  padding. Every character is URL-safe: the value needs no percent-encoding.
* The payload (:class:`LinkPayload`): ``s`` the scenario as its difference from the library's
  default ``Scenario()`` (a group whose ``kind`` differs is written whole), ``p`` the preset it
  was loaded from (when unchanged), ``pins`` the pinned runs' scenarios as differences from ``s``
  (at most :data:`MAX_PINS`), ``f`` the run's :func:`fingerprint`.
* Limits: the value at most :data:`MAX_VALUE_CHARS` characters (so the whole URL stays under the
  2,083 characters that old browsers, chat and mail tools keep), the inflated JSON at most
  :data:`MAX_JSON_BYTES`, and the version exactly :data:`VERSION`. Anything else raises
  :class:`ShareLinkError` with one line that names what was wrong and the limit.

The fingerprint is eight hex digits of the SHA-256 of a few figures of the run, each rounded to
:data:`FINGERPRINT_DIGITS` significant digits (and magnitudes below :data:`FINGERPRINT_FLOOR`
written as 0): another CPU or numba build, whose floats differ in the last bits, gives the same
figures and so the same fingerprint. A figure that lands within such a difference of a rounding
boundary would flip it; at 4 digits and differences of 1e-12 that is a chance of about 1e-8 per
figure.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import math
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from wmr_core import Scenario, SimulationResult
from wmr_core.errors import ScenarioError, describe_error

__all__ = [
    "QUERY_KEY",
    "VERSION",
    "MAX_VALUE_CHARS",
    "MAX_JSON_BYTES",
    "MAX_PINS",
    "FINGERPRINT_DIGITS",
    "FINGERPRINT_FLOOR",
    "ShareLinkError",
    "LinkPayload",
    "SharedRun",
    "encode",
    "decode",
    "link_url",
    "fingerprint",
    "fingerprint_figures",
    "scenario_diff",
    "apply_diff",
]

#: The lab's query key (never one viser's client reads).
QUERY_KEY = "lab"
#: The link format's version: the digits before the value's first dot.
VERSION = 1
#: Longest ``lab=`` value accepted or made [characters].
MAX_VALUE_CHARS = 2000
#: Largest payload JSON accepted after inflating [bytes] (a default-ish scenario is ~100 bytes).
MAX_JSON_BYTES = 20_000
#: At most this many pinned runs travel with a link (app/scene/overlay.py's MAX_PINS).
MAX_PINS = 4
#: Significant digits of each fingerprint figure.
FINGERPRINT_DIGITS = 4
#: Magnitudes below this are written as 0 in the fingerprint (numerical noise, not a result).
FINGERPRINT_FLOOR = 1e-6

_VALUE = re.compile(r"^([0-9]{1,4})\.([A-Za-z0-9_-]*)$")
_FINGERPRINT = re.compile(r"^[0-9a-f]{8}$")


class ShareLinkError(ValueError):
    """A share link that cannot be opened; the message is the one line shown to the user."""


class LinkPayload(BaseModel):
    """What a link carries (compact keys: the link's length is its limit)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    s: dict[str, Any] = Field(default_factory=dict, description="the scenario's difference from Scenario()")
    p: str | None = Field(None, max_length=80, description="the preset the scenario was loaded from")
    pins: list[dict[str, Any]] = Field(default_factory=list, max_length=MAX_PINS, description="pins' diffs from s")
    f: str | None = Field(None, pattern=_FINGERPRINT.pattern, description="the run's fingerprint")


@dataclass(frozen=True)
class SharedRun:
    """A decoded link: the scenario, the preset's name, the pinned runs' scenarios (oldest first)
    and the sender's fingerprint of the run."""

    scenario: Scenario
    preset: str | None = None
    pins: tuple[Scenario, ...] = ()
    fingerprint: str | None = None


# -- the scenario as its difference from a base -----------------------------------------------
def _dump(scenario: Scenario) -> dict[str, Any]:
    return scenario.model_dump(mode="json")


def _diff(base: Any, other: Any) -> Any:
    if isinstance(base, dict) and isinstance(other, dict) and base.get("kind") == other.get("kind"):
        return {k: (_diff(base[k], v) if k in base else v) for k, v in other.items() if k not in base or base[k] != v}
    return other  # a value, a list, or a group of another kind: whole


def _merge(base: Any, diff: Any) -> Any:
    if isinstance(base, dict) and isinstance(diff, dict) and diff.get("kind", base.get("kind")) == base.get("kind"):
        out = dict(base)
        for k, v in diff.items():
            out[k] = _merge(base[k], v) if k in base else v
        return out
    return diff


def scenario_diff(base: Scenario, scenario: Scenario) -> dict[str, Any]:
    """``scenario``'s fields that differ from ``base`` (nested, JSON values); a group (controller,
    trajectory, plant, ...) whose ``kind`` differs is written whole."""
    return dict(_diff(_dump(base), _dump(scenario)))


def apply_diff(base: Scenario, diff: Mapping[str, Any]) -> Scenario:
    """The scenario :func:`scenario_diff` describes; raises ValueError for an invalid one."""
    return Scenario.model_validate(_merge(_dump(base), dict(diff)))


# -- encoding -----------------------------------------------------------------------------------
def _compact(data: Any) -> str:
    return json.dumps(data, separators=(",", ":"), ensure_ascii=False, allow_nan=False, sort_keys=False)


def encode(
    scenario: Scenario,
    *,
    preset: str | None = None,
    pins: Sequence[Scenario] = (),
    fingerprint: str | None = None,
) -> str:
    """The ``lab=`` value of a link to ``scenario`` (``<VERSION>.<base64url(deflate(JSON))>``).

    Pinned runs beyond the last :data:`MAX_PINS` are left out, and all of them when the value
    would be longer than :data:`MAX_VALUE_CHARS` with them. Raises :class:`ShareLinkError` when
    even the scenario alone does not fit."""
    default = Scenario()
    pins = list(pins)[-MAX_PINS:]
    payload: dict[str, Any] = {"s": scenario_diff(default, scenario)}
    if preset is not None:
        payload["p"] = preset
    if fingerprint is not None:
        payload["f"] = fingerprint
    if pins:
        payload["pins"] = [scenario_diff(scenario, pin) for pin in pins]
    value = _pack(payload)
    if len(value) > MAX_VALUE_CHARS and pins:
        del payload["pins"]
        value = _pack(payload)
    if len(value) > MAX_VALUE_CHARS:
        raise ShareLinkError(
            f"this scenario's link would be {len(value)} characters, more than the limit of {MAX_VALUE_CHARS}: "
            "share it with Save scenario JSON instead"
        )
    return value


def _pack(payload: dict[str, Any]) -> str:
    packer = zlib.compressobj(9, zlib.DEFLATED, -15)
    raw = packer.compress(_compact(payload).encode("utf-8")) + packer.flush()
    return f"{VERSION}." + base64.urlsafe_b64encode(raw).decode("ascii").rstrip("=")


def link_url(base: str, value: str) -> str:
    """The link: the page's address ``base`` (its query and fragment dropped) with ``?lab=value``."""
    base = base.split("#", 1)[0].split("?", 1)[0]
    return f"{base}?{QUERY_KEY}={value}"


# -- decoding -----------------------------------------------------------------------------------
def decode(value: str | None) -> SharedRun:
    """The run a ``lab=`` value describes. Raises :class:`ShareLinkError` (one line naming what
    is wrong and the limit) for a value that is too long, malformed, of another version, or
    whose scenario is invalid."""
    if value is None or not value.strip():
        raise ShareLinkError("the share link is empty (expected lab=<version>.<data>)")
    value = value.strip()
    if len(value) > MAX_VALUE_CHARS:
        raise ShareLinkError(
            f"the share link is {len(value)} characters long, more than the limit of {MAX_VALUE_CHARS}"
        )
    match = _VALUE.match(value)
    if match is None:
        raise ShareLinkError(
            "the share link is malformed: expected lab=<version>.<data> in the characters A-Z a-z 0-9 - _"
        )
    version = int(match.group(1))
    if version != VERSION:
        raise ShareLinkError(f"the share link is of format version {version}; this lab opens version {VERSION} only")
    data = match.group(2)
    try:
        raw = base64.urlsafe_b64decode(data + "=" * (-len(data) % 4))
        unpacker = zlib.decompressobj(-15)
        text = unpacker.decompress(raw, MAX_JSON_BYTES + 1)
        if len(text) > MAX_JSON_BYTES or unpacker.unconsumed_tail:
            raise ShareLinkError(f"the share link's data inflates to more than the limit of {MAX_JSON_BYTES} bytes")
        if not unpacker.eof:
            raise zlib.error("incomplete deflate stream")
        payload = LinkPayload.model_validate(json.loads(text.decode("utf-8")))
    except ShareLinkError:
        raise
    except (binascii.Error, zlib.error, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ShareLinkError(f"the share link is damaged (not deflated JSON in base64url: {exc})") from None
    except ValidationError as exc:
        raise ShareLinkError(f"the share link's data is malformed: {describe_error(exc, limit=3)}") from None
    try:
        scenario = apply_diff(Scenario(), payload.s)
        pins = tuple(apply_diff(scenario, pin) for pin in payload.pins)
    except (ValidationError, ScenarioError, ValueError) as exc:
        raise ShareLinkError(f"the share link's scenario is invalid: {describe_error(exc, limit=3)}") from None
    return SharedRun(scenario, payload.p, pins, payload.f)


# -- the run's fingerprint ----------------------------------------------------------------------
def _figure(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if abs(x) < FINGERPRINT_FLOOR:
        return "0"
    text = f"{x:.{FINGERPRINT_DIGITS}g}"
    return "0" if float(text) == 0 else text


def fingerprint_figures(result: SimulationResult, error: tuple[float, float] | None = None) -> str:
    """The rounded figures the fingerprint hashes, as one line (``name=value;...``): how the run
    ended, its samples and end time, the final pose, the final and peak tracking error and the
    peak torques. ``result`` keeps no derived cache of this (a lean run stays lean). ``error``: the
    final and peak |e| when the caller has them (:attr:`app.views.run.RunView.error_ends`)."""
    if error is None:
        e = np.asarray(result.lean().error_norm)  # on a copy: the derived series go with it
        error = (e[-1], np.max(e)) if len(e) else (math.nan, math.nan)
    tau = np.asarray(result.tau)
    state = np.asarray(result.state)  # the pose (x, y, θ, α) is its first four columns, as in q
    last = state[-1, :4] if len(state) else np.full(4, np.nan)
    figures = {
        "t_end": result.t[-1] if len(result.t) else math.nan,
        "x": last[0],
        "y": last[1],
        "theta": last[2],
        "alpha": last[3],
        "e_final": error[0],
        "e_peak": error[1],
        "tau_f_peak": np.max(np.abs(tau[:, 0])) if len(tau) else math.nan,
        "tau_alpha_peak": np.max(np.abs(tau[:, 1])) if len(tau) else math.nan,
    }
    head = f"status={result.status};samples={len(result.t)}"
    return ";".join([head] + [f"{name}={_figure(value)}" for name, value in figures.items()])


def fingerprint(result: SimulationResult, error: tuple[float, float] | None = None) -> str:
    """Eight hex digits that identify the run's result across CPUs and numba builds (see the
    module docstring); ``error``: as :func:`fingerprint_figures` takes it."""
    return hashlib.sha256(fingerprint_figures(result, error).encode("ascii")).hexdigest()[:8]
