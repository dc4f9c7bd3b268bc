"""Rules of the code base that ruff and mypy do not check themselves.

* A ``# noqa`` names its codes and says why after them (``# noqa: BLE001 - why``): a silenced
  check without a reason cannot be judged later.
* A ``# type: ignore`` names its error code (``# type: ignore[attr-defined]``), so it silences
  that one error only.
* The library, the app, the benchmarks and the scripts do not cite issue numbers ("issue 2",
  "(issue 4)"): a reader of the code does not have the tracker; the code says what and why.
"""

from __future__ import annotations

import io
import re
import tokenize
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: Where the Python sources are (the rules on silenced checks).
PYTHON_DIRS = ("wmr_core", "app", "bench", "scripts", "tests")
#: Where no issue number is cited: every text file of these folders.
NO_ISSUE_DIRS = ("wmr_core", "app", "bench", "scripts")
TEXT_SUFFIXES = {".py", ".c", ".h", ".md", ".txt", ".toml", ".json", ".sh", ".cfg", ".ini"}
SKIP_PARTS = {"__pycache__", "_static"}  # app/_static is a link to static/, not code

# The good form: the word, a colon, comma-separated codes, then a reason (after " - ", ": " or a space).
_NOQA = re.compile(r"#\s*noqa\b(?P<rest>.*)", re.IGNORECASE)
_NOQA_GOOD = re.compile(r"^:\s*[A-Z]+[0-9]+(?:\s*,\s*[A-Z]+[0-9]+)*\s*(?:[-–—:;]\s*)?(?P<reason>\S.*)$")
_TYPE_IGNORE = re.compile(r"#\s*type:\s*ignore(?P<codes>\[[^\]]+\])?")
_ISSUE = re.compile(r"\bissues?\s*(?:no\.?\s*)?#?\d+", re.IGNORECASE)


def noqa_problem(comment: str) -> str | None:
    """What is wrong with the ``noqa`` in ``comment``, or None (no ``noqa``, or one with codes and a reason)."""
    m = _NOQA.search(comment)
    if m is None:
        return None
    good = _NOQA_GOOD.match(m.group("rest").strip())
    if good is None:
        return "a noqa names its codes and then its reason: '# noqa: CODE - why'"
    if len(good.group("reason").strip(" -–—:;")) < 3:
        return "a noqa needs a reason after its codes"
    return None


def type_ignore_problem(comment: str) -> str | None:
    """What is wrong with the ``type: ignore`` in ``comment``, or None."""
    m = _TYPE_IGNORE.search(comment)
    if m is not None and not m.group("codes"):
        return "a type: ignore names its error code: '# type: ignore[code]'"
    return None


def _files(dirs: tuple[str, ...], suffixes: set[str]) -> list[Path]:
    out = []
    for d in dirs:
        for path in sorted((REPO / d).rglob("*")):
            if path.is_file() and path.suffix in suffixes and not SKIP_PARTS & set(path.relative_to(REPO).parts):
                out.append(path)
    return out


def _comments(path: Path) -> list[tuple[int, str]]:
    """``(line, text)`` of every comment of a Python file (strings that look like comments are not)."""
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline)
    return [(tok.start[0], tok.string) for tok in tokens if tok.type == tokenize.COMMENT]


def _violations(check) -> list[str]:
    found = []
    for path in _files(PYTHON_DIRS, {".py"}):
        for line, comment in _comments(path):
            problem = check(comment)
            if problem:
                found.append(f"{path.relative_to(REPO)}:{line}: {problem}: {comment.strip()}")
    return found


@pytest.mark.parametrize(
    "comment, ok",
    [
        ("# noqa: BLE001 - keep serving; the log says what failed", True),
        ("# noqa: E402, F401 - imported for its side effect", True),
        ("# noqa: F401: re-exported", True),
        ("# noqa: BLE001", False),
        ("# noqa: BLE001 -", False),
        ("# noqa", False),
        ("# noqa - no codes", False),
        ("# an ordinary comment", True),
    ],
)
def test_the_noqa_rule_itself(comment, ok):
    assert (noqa_problem(comment) is None) == ok


@pytest.mark.parametrize(
    "comment, ok",
    [
        ("# type: ignore[attr-defined]", True),
        ("# type: ignore[misc, arg-type]  # why", True),
        ("# type: ignore", False),
    ],
)
def test_the_type_ignore_rule_itself(comment, ok):
    assert (type_ignore_problem(comment) is None) == ok


def test_every_noqa_names_its_codes_and_a_reason():
    bad = _violations(noqa_problem)
    assert not bad, f"{len(bad)} noqa without codes and a reason:\n" + "\n".join(bad)


def test_every_type_ignore_names_its_error_code():
    bad = _violations(type_ignore_problem)
    assert not bad, f"{len(bad)} type: ignore without an error code:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "text, cites", [("see issue 2", True), ("(issue 4)", True), ("issue #12", True), ("issues with it", False)]
)
def test_the_issue_number_rule_itself(text, cites):
    assert bool(_ISSUE.search(text)) == cites


def test_the_code_cites_no_issue_numbers():
    bad = []
    for path in _files(NO_ISSUE_DIRS, TEXT_SUFFIXES):
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            m = _ISSUE.search(line)
            if m:
                bad.append(f"{path.relative_to(REPO)}:{n}: {m.group(0)!r}")
    assert not bad, "say what and why instead of citing the tracker:\n" + "\n".join(bad)


# -- the core never imports the app ------------------------------------------------------------
def _imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` of ``path`` names, at any depth (inside
    functions too); relative imports are left out (they stay in their package)."""
    import ast

    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_no_module_of_the_core_imports_the_app():
    offenders = {
        str(path.relative_to(REPO)): sorted(
            m for m in _imported_modules(path) if m.split(".")[0] in ("app", "bench", "scripts")
        )
        for path in sorted((REPO / "wmr_core").rglob("*.py"))
    }
    assert {k: v for k, v in offenders.items() if v} == {}
