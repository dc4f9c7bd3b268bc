"""The tiers of tests/conftest.py: every file and test its tables name exists (a renamed slow test
would otherwise fall silently into the fast tier), and a test that uses the browser fixture is
marked ``browser`` whatever its file is called."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from tests.conftest import SLOW_FILES, SLOW_TESTS

TESTS = Path(__file__).resolve().parent


@functools.cache
def _test_functions(file: str) -> set[str]:
    tree = ast.parse((TESTS / file).read_text())
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}


def test_every_file_and_test_the_tables_name_exists():
    assert all((TESTS / file).is_file() for file in SLOW_FILES), sorted(
        f for f in SLOW_FILES if not (TESTS / f).is_file()
    )
    missing = [
        entry for entry in sorted(SLOW_TESTS) if entry.split("::")[1] not in _test_functions(entry.split("::")[0])
    ]
    assert missing == []
    assert not {entry.split("::")[0] for entry in SLOW_TESTS} & set(SLOW_FILES), "a whole slow file needs no entries"


def test_a_test_using_the_browser_is_marked_whatever_its_file(pytester):
    # The suite's conftest in a small suite of its own: one test asks for the browser's page
    # factory (overridden here, so no Chromium starts), one does not.
    pytester.makeconftest((TESTS / "conftest.py").read_text())
    pytester.makepyfile(
        test_elsewhere="""
        import pytest

        @pytest.fixture()
        def new_page():
            return None

        def test_with_a_page(new_page):
            pass

        def test_without():
            pass
        """
    )
    result = pytester.runpytest("--collect-only", "-q", "-m", "browser", "-p", "no:cacheprovider")
    assert [line for line in result.outlines if "::" in line] == ["test_elsewhere.py::test_with_a_page"]
