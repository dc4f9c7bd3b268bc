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
SKIP_PARTS = {"__pycache__", "_static"}  # app/server/_static is a link to static/, not code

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


# -- the app's layers: pure view-models, no import circles -------------------------------------
#: The app's view-models: pure functions from a run (or a comparison, a sweep) to what is drawn, and
#: the screen's geometry; every module of app/views/. Panels import them, never the reverse; none
#: of them needs viser.
VIEW_MODELS = tuple(
    "app.views" if p.name == "__init__.py" else f"app.views.{p.stem}"
    for p in sorted((REPO / "app" / "views").glob("*.py"))
)


def test_importing_the_view_models_loads_no_viser():
    """In a fresh interpreter, import every view-model and look at what got loaded (``sys.modules``):
    an import of viser anywhere below them (a panel, the layout) shows up there."""
    import subprocess
    import sys

    assert "app.views.run" in VIEW_MODELS and "app.views.charts" in VIEW_MODELS
    code = (
        "import importlib, json, sys\n"
        f"for name in {list(VIEW_MODELS)!r}:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m == 'viser' or m.startswith('viser.'))))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import json

    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert loaded == [], f"importing {', '.join(VIEW_MODELS)} loaded {', '.join(loaded[:5])}"


def _module_name(path: Path, root: Path = REPO) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: object) -> bool:
    import ast

    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def runtime_imports(path: Path, root: Path = REPO) -> set[str]:
    """Every module an import statement of ``path`` names, at any depth (inside functions too),
    relative ones resolved, ``from a import b`` as ``a`` and ``a.b``; not those under an
    ``if TYPE_CHECKING:`` (annotations only: they never run). ``root``: where module names start."""
    import ast

    name = _module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for other in child.orelse:
                    visit_node(other)
            else:
                visit_node(child)

    def visit_node(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
        else:
            visit(node)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return found


def import_graph(root: str = "app") -> dict[str, set[str]]:
    """Module -> the modules of ``root`` it imports when run. Importing ``a.b.c`` runs the packages
    ``a`` and ``a.b`` first, so it counts as an import of each; a module's own packages are not
    counted (they are always initialised before it, the usual package layout)."""
    paths = [p for p in sorted((REPO / root).rglob("*.py")) if "__pycache__" not in p.parts]
    modules = {_module_name(p) for p in paths}
    graph: dict[str, set[str]] = {}
    for path in paths:
        name = _module_name(path)
        edges = set()
        for imported in runtime_imports(path):
            parts = imported.split(".")
            for i in range(1, len(parts) + 1):
                prefix = ".".join(parts[:i])
                if prefix in modules and prefix != name and not name.startswith(prefix + "."):
                    edges.add(prefix)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return found


def test_the_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_runtime_imports_skip_type_checking_blocks_and_read_functions(tmp_path):
    (tmp_path / "pkg").mkdir()
    source = (
        "from typing import TYPE_CHECKING\n"
        "from . import sibling\n"
        "if TYPE_CHECKING:\n"
        "    from .annotations_only import Thing\n"
        "def f():\n"
        "    from ..other import g\n"
    )
    path = tmp_path / "pkg" / "mod.py"
    path.write_text(source, encoding="utf-8")
    found = runtime_imports(path, tmp_path)
    assert "pkg.sibling" in found and "other.g" in found and not any("annotations_only" in m for m in found)


def test_the_app_has_no_import_circles():
    """Outside ``if TYPE_CHECKING:`` no module of app/ imports, directly or through others, a module
    that imports it: the layers (view-models, panels, the session, the server) stay one-way."""
    found = cycles(import_graph("app"))
    assert found == [], "import circles in app/:\n" + "\n".join(" <-> ".join(c) for c in found)
