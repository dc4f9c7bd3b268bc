"""The one error type of a scenario that cannot be run, and the one way to print any input error.

Everything a user types or a file holds is checked at the edge: by pydantic's own field checks, or
by a validator of this library that raises :class:`ScenarioError` naming the field and the allowed
range. Anything else escaping validation is a bug, not a message (the fuzz tests hold to this).

:func:`describe_error` turns either kind into one line, ``field: reason``, for the lab's
notifications, both command lines and the tests.
"""

from __future__ import annotations

from pydantic import ValidationError

__all__ = ["ScenarioError", "describe_error", "error_fields", "MAX_MESSAGE"]

#: Longest message shown to a user; longer ones are cut with an ellipsis.
MAX_MESSAGE = 600


class ScenarioError(ValueError):
    """A scenario value that cannot be run: names the field and says what is allowed.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, for example ``"trajectory.omega"``; ``""`` when the
        problem is the combination of fields as a whole.
    reason : str
        What is wrong and what is allowed, for example ``"must be within ±100 rad/s, got 1e+200"``.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)


def error_fields(exc: BaseException) -> list[tuple[str, str]]:
    """``(field, message)`` pairs of a pydantic ``ValidationError`` or a :class:`ScenarioError`.

    A :class:`ScenarioError` raised inside a pydantic validator arrives wrapped in a
    ``ValidationError``; its own field is appended to the location pydantic reports.
    """
    if isinstance(exc, ScenarioError):
        return [(exc.field, exc.reason)]
    if isinstance(exc, ValidationError):
        pairs = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err.get("loc", ()))
            inner = (err.get("ctx") or {}).get("error")
            if isinstance(inner, ScenarioError):
                pairs.append((_join_field(loc, inner.field), inner.reason))
            else:
                msg = str(err.get("msg", ""))
                pairs.append((loc, msg.removeprefix("Value error, ")))
        return pairs
    return [("", str(exc) or type(exc).__name__)]


def _join_field(loc: str, field: str) -> str:
    """``loc.field``, without repeating ``field`` when pydantic's location already ends with it.

    A field validator's location names its field already (``trajectory.circle.omega``); a model
    validator's names only the model (``trajectory.spline``), so its error's field is appended.
    """
    if not field:
        return loc
    if not loc or loc == field or loc.endswith("." + field):
        return loc or field
    return f"{loc}.{field}"


def describe_error(exc: BaseException, limit: int = 4) -> str:
    """One line for a user: ``field: reason; field: reason`` (at most ``limit`` errors)."""
    pairs = error_fields(exc)
    parts = [f"{field}: {msg}" if field else msg for field, msg in pairs[:limit]]
    if len(pairs) > limit:
        parts.append(f"(+{len(pairs) - limit} more)")
    text = "; ".join(parts).replace("\n", " ")
    return text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE] + " …"
