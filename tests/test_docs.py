"""Every citation of docs/physics.md names a section (and paragraph) that exists there.

Citation forms recognised, anywhere in code, tests, static notes and the README:

* ``docs/physics.md §6.2`` (also ``physics.md §6.2`` and the link form ``[docs/physics.md](…) §6.2``),
* lists after one anchor, up to the closing parenthesis, the line's end or the sentence's end:
  ``docs/physics.md §3, §9``, ``docs/physics.md §4; unequal rear wheels per §9``, ``§2-§5``,
* named paragraphs: ``docs/physics.md §9 "Trajectories"``; the name must be the start (case
  ignored) of a heading or bold paragraph title inside that section, so ``§9 "Offsets"`` finds
  "Offsets and initial state".

A section exists when docs/physics.md has a heading that starts with it (``## §6 …``,
``### §6.2 …``, ``### §5a …``). Nothing may still cite the old out-of-repo spec.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "physics.md"
SCANNED_DIRS = ("wmr_core", "app", "bench", "scripts", "tests", "static")
SCANNED_FILES = ("README.md",)
TEXT_SUFFIXES = {
    ".py",
    ".md",
    ".txt",
    ".toml",
    ".json",
    ".html",
    ".js",
    ".sh",
    ".c",
    ".h",
    ".cfg",
    ".ini",
    ".yml",
    ".yaml",
}
# This file holds deliberately broken citations in its own tests; it checks itself by other means.
SELF = Path(__file__).resolve()

_REF = r"§(\d+(?:\.\d+)*[a-z]?)(?:\(([a-z])\))?"  # §6.2, §5a, §5(b)
_HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*#*[ \t]*$", re.M)
_BOLD_TITLE = re.compile(r"^\*\*([^*\n]+?)\.?\*\*", re.M)
_ANCHOR = re.compile(r"physics\.md(?:\]\([^)\s]*\))?[ \t]*(?=§)")
_SPAN_END = re.compile(r"\)|\n|\.\s|$")
_CITED = re.compile(_REF + r'(?: "([^"\n]+)")?')
# Spelled in two pieces so that this file does not cite the old spec itself.
_STALE = re.compile("spec" + r"[ \t]+§|shared/docs")


def _norm(text: str) -> str:
    return " ".join(text.strip().rstrip(".:").split()).lower()


def doc_sections(doc: str) -> dict[str, list[str]]:
    """Section id (``"6.2"``, ``"5a"``) -> the titles of the named paragraphs inside it.

    A heading that starts with ``§id`` opens a section; a heading without one, or a bold paragraph
    title (``**Title.**`` at a line's start), is a named paragraph of every section enclosing it.
    """
    sections: dict[str, list[str]] = {}
    stack: list[tuple[int, str]] = []  # (heading level, section id) of the open sections
    events = [(m.start(), "h", m) for m in _HEADING.finditer(doc)] + [
        (m.start(), "b", m) for m in _BOLD_TITLE.finditer(doc)
    ]
    for _, kind, m in sorted(events, key=lambda e: e[0]):
        if kind == "h":
            level, title = len(m.group(1)), m.group(2)
            while stack and stack[-1][0] >= level:
                stack.pop()
            sid = re.match(r"§(\d+(?:\.\d+)*[a-z]?)\b", title)
            if sid:
                stack.append((level, sid.group(1)))
                sections.setdefault(sid.group(1), [])
                continue
        else:
            title = m.group(1)
        for _, open_id in stack:
            sections[open_id].append(_norm(title))
    return sections


def citations(text: str) -> list[tuple[int, str, str | None]]:
    """``(line, section, paragraph name or None)`` for every citation of docs/physics.md in ``text``."""
    found = []
    anchors = list(_ANCHOR.finditer(text))
    for i, anchor in enumerate(anchors):
        start = anchor.end()
        end = _SPAN_END.search(text, start).start()
        if i + 1 < len(anchors):  # a list stops where the next anchor starts its own
            end = min(end, anchors[i + 1].start())
        line = text.count("\n", 0, start) + 1
        for m in _CITED.finditer(text, start, end):
            section = m.group(1) + (m.group(2) or "")
            found.append((line, section, m.group(3)))
    return found


def unresolved(text: str, sections: dict[str, list[str]]) -> list[str]:
    """The citations in ``text`` that ``sections`` (from :func:`doc_sections`) cannot resolve."""
    bad = []
    for line, section, name in citations(text):
        if section not in sections:
            bad.append(f"line {line}: §{section} is not a section of docs/physics.md")
        elif name is not None and not any(t.startswith(_norm(name)) for t in sections[section]):
            bad.append(f'line {line}: §{section} has no paragraph "{name}"')
    return bad


def stale_references(text: str) -> list[str]:
    """Lines of ``text`` that still cite the out-of-repo spec."""
    return [f"line {text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}" for m in _STALE.finditer(text)]


def scanned_files(root: Path = ROOT) -> list[Path]:
    """The text files to check, each once (``app/server/_static`` is a symlink to ``static/``)."""
    files = [root / name for name in SCANNED_FILES if (root / name).is_file()]
    seen = {p.resolve() for p in files} | {SELF}
    for d in SCANNED_DIRS:
        for p in sorted((root / d).rglob("*")) if (root / d).is_dir() else ():
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts and p.resolve() not in seen:
                seen.add(p.resolve())
                files.append(p)
    return files


def problems_in_files(files: list[Path], check) -> list[str]:
    """``check(text)`` applied to each file, its findings prefixed with the file's path."""
    out = []
    for p in files:
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary data with a text suffix cites nothing
        out += [f"{p.relative_to(ROOT) if p.is_relative_to(ROOT) else p}: {msg}" for msg in check(text)]
    return out


@pytest.fixture(scope="module")
def sections() -> dict[str, list[str]]:
    return doc_sections(DOC.read_text(encoding="utf-8"))


def test_the_doc_has_the_sections_the_code_relies_on(sections):
    for sid in [str(n) for n in range(10)] + ["5a", "5b", "6.1", "6.2", "6.3"]:
        assert sid in sections, f"docs/physics.md has no heading starting with §{sid}"
    for name in (
        "Plant",
        "Offsets",
        "Reference pose",
        "Trajectories",
        "The paper's open-loop route",
        "Limits and aborts",
        "Payload",
        "What tests should compare",
    ):
        assert any(t.startswith(_norm(name)) for t in sections["9"]), f'§9 has no paragraph "{name}"'


def test_every_cited_section_exists(sections):
    files = scanned_files()
    n_cited = sum(len(citations(p.read_text(encoding="utf-8", errors="replace"))) for p in files)
    assert n_cited > 0, "no citation of docs/physics.md found: the citation pattern is broken"
    bad = problems_in_files(files, lambda text: unresolved(text, sections))
    assert not bad, "citations that docs/physics.md cannot resolve:\n" + "\n".join(bad)


def test_named_paragraphs_cited_inside_the_doc_exist(sections):
    # Inside the doc a bare §N may mean the paper's own sections (its §4.2), but a quoted
    # paragraph name is always one of ours.
    doc = DOC.read_text(encoding="utf-8")
    bad = []
    for m in re.finditer(_REF + r' "([^"\n]+)"', doc):
        section, name = m.group(1) + (m.group(2) or ""), m.group(3)
        if section not in sections or not any(t.startswith(_norm(name)) for t in sections[section]):
            bad.append(f'§{section} "{name}"')
    assert not bad, "docs/physics.md cites paragraphs it does not have: " + ", ".join(bad)


def test_nothing_cites_the_spec_outside_the_repo():
    bad = problems_in_files(scanned_files(), stale_references)
    assert not bad, "still citing the out-of-repo spec (point it at docs/physics.md):\n" + "\n".join(bad)


def test_the_checker_fails_on_missing_sections_and_paragraphs(sections, tmp_path):
    good = 'See docs/physics.md §6.2, §9 "Trajectories"; also physics.md §5b and §9 "offsets".'
    assert unresolved(good, sections) == []
    assert [c[1] for c in citations(good)] == ["6.2", "9", "5b", "9"]

    fake = tmp_path / "fake.py"
    fake.write_text(
        '"""One good and three broken citations."""\n'
        "# docs/physics.md §6.2 line 11\n"
        "# (docs/physics.md §4; unequal rear wheels per §42)\n"
        '# docs/physics.md §9 "No such paragraph"\n'
        "# [docs/physics.md](docs/physics.md) §7.7\n",
        encoding="utf-8",
    )
    bad = problems_in_files([fake], lambda text: unresolved(text, sections))
    assert len(bad) == 3, bad
    assert "line 3: §42" in bad[0] and 'line 4: §9 has no paragraph "No such paragraph"' in bad[1]
    assert "line 5: §7.7" in bad[2]


def test_the_checker_flags_stale_spec_references():
    old = "see " + "spec" + " §3 and ../shared/docs/physics-spec.md"
    assert len(stale_references(old)) == 2
    assert stale_references("see docs/physics.md §3; the paper's §4.2") == []


# -- the force chart shows the forces the doc derives (docs/physics.md §2 "Signs of the multipliers") --
def _forces_at(data, result, k):
    """The plotted force series at the k-th plotted sample, and that sample's index in ``result``."""
    i = int(np.searchsorted(result.t, data.multipliers[0][k]))
    return np.array([series[k] for series in data.multipliers[1:]]), i


def test_the_force_chart_shows_a_forward_traction_when_accelerating():
    """Example 1 (docs/physics.md §5a): from rest at 0.5 m/s² the ground pushes the front wheel forward
    with m a + 2 I a/r_w² = 29 N (λ1 = −29 N) and holds each idle rear wheel back by 0.5 N."""
    from app.views.charts import MULTIPLIER_LABELS, plot_data_from_result
    from wmr_core import simulate
    from wmr_core.presets import paper_example

    result = simulate(paper_example("Example 1"))
    data = plot_data_from_result(result)
    v = result.scenario.vehicle
    a = 0.5
    forces, _ = _forces_at(data, result, len(data.multipliers[0]) // 2)
    assert forces[0] == pytest.approx(v.m * a + 2 * v.I * a / v.r_w**2, rel=1e-6)
    assert forces[2] == pytest.approx(-v.I * a / v.r_w**2, rel=1e-6)
    assert forces[3] == pytest.approx(-v.I * a / v.r_w**2, rel=1e-6)
    assert (
        "traction" in MULTIPLIER_LABELS[0]
        and "−λ1" in MULTIPLIER_LABELS[0]
        and "−λ3" in MULTIPLIER_LABELS[2]
        and "−λ4" in MULTIPLIER_LABELS[3]
    )


def test_the_plotted_forces_add_up_to_mass_times_the_mass_centres_acceleration():
    """With the exact plant the five plotted forces, each along the direction its label names
    (e_w, e_wn, e_t, e_t, e_n), sum to m times the acceleration of the robot's mass centre
    ``c + (k/m) e_t`` (docs/physics.md §0, §3): the labels' signs and directions are the physical ones."""
    from app.views.charts import MULTIPLIER_LABELS, plot_data_from_result
    from wmr_core import Scenario, simulate

    scenario = Scenario.model_validate(
        {"trajectory": {"kind": "spline"}, "plant_model": "exact", "duration": 6.0, "controller": {"lam": 2.0}}
    )
    result = simulate(scenario)
    data = plot_data_from_result(result)
    v = scenario.vehicle
    for axis, label in zip(("e_w", "e_wn", "e_t", "e_t", "e_n"), MULTIPLIER_LABELS):
        assert f"along {axis} " in label or label.endswith(f"along {axis} [N]"), label
    q, q_dot, q_ddot = result.q, result.q_dot, result.q_ddot
    n_plotted = len(data.multipliers[0])
    checked = 0
    for k in range(1, n_plotted - 1, max(n_plotted // 40, 1)):
        f, i = _forces_at(data, result, k)
        th, al = q[i, 2], q[i, 3]
        e_t, e_n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        e_w, e_wn = np.cos(al) * e_t + np.sin(al) * e_n, -np.sin(al) * e_t + np.cos(al) * e_n
        resultant = f[0] * e_w + f[1] * e_wn + (f[2] + f[3]) * e_t + f[4] * e_n
        theta_dot, theta_ddot = q_dot[i, 2], q_ddot[i, 2]
        expected = v.m * q_ddot[i, :2] + v.k * (theta_ddot * e_n - theta_dot**2 * e_t)
        assert resultant == pytest.approx(expected, rel=1e-7, abs=1e-7 * (1.0 + np.abs(f).max()))
        checked += 1
    assert checked >= 20


# -- the README and docs/*.md: links, named paths and the figures they print -------------------------
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
#: Top-level folders of the repository: a backticked ``folder/...`` naming one of them is a path claim.
REPO_FOLDERS = ("wmr_core", "app", "tests", "bench", "scripts", "docs", "static", "examples", ".ci")
_LINK = re.compile(r"!?\[[^\]\n]*\]\(([^)\s]+)\)")
_CODE_SPAN = re.compile(r"`([^`\n]+)`")
_BARE_DOC = re.compile(r"(?<![\w/.`-])(docs/[\w-]+\.md)")
_PLACEHOLDER = re.compile(r"[<>*…{} ]")


def heading_anchor(title: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def anchors(markdown: str) -> set[str]:
    outside_code = re.sub(r"```.*?```", "", markdown, flags=re.S)
    return {heading_anchor(m.group(2)) for m in _HEADING.finditer(outside_code)}


def broken_links(doc: Path, text: str, root: Path = ROOT) -> list[str]:
    """Relative links of ``text`` (a document at ``doc``) to a file or heading that does not exist."""
    bad = []
    for m in _LINK.finditer(text):
        target = m.group(1)
        if re.match(r"[a-z][a-z+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, fragment = target.partition("#")
        linked = (doc.parent / path) if path else doc
        if not linked.exists():
            bad.append(f"link to {target}: no such file")
        elif fragment and linked.suffix == ".md" and fragment not in anchors(linked.read_text(encoding="utf-8")):
            bad.append(f"link to {target}: no such heading")
    return bad


def missing_paths(text: str, root: Path = ROOT) -> list[str]:
    """Backticked repository paths (``app/server/page.py``, ``tests/test_x.py::test_y``) and bare
    ``docs/*.md`` names in ``text`` that do not exist; ``<kind>``-style placeholders are skipped."""
    bad = []
    for m in _CODE_SPAN.finditer(text):
        path, _, test = m.group(1).strip().partition("::")
        if "/" not in path or path.split("/")[0] not in REPO_FOLDERS or _PLACEHOLDER.search(path):
            continue
        if not (root / path).exists():
            bad.append(f"`{m.group(1)}`: no such path")
        elif test and not re.search(rf"^\s*(async )?def {re.escape(test)}\(", (root / path).read_text(), re.M):
            bad.append(f"`{m.group(1)}`: no such test")
    for m in _BARE_DOC.finditer(text):
        if not (root / m.group(1)).exists():
            bad.append(f"{m.group(1)}: no such document")
    return bad


def test_the_docs_links_and_paths_exist():
    bad = []
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        bad += [f"{doc.relative_to(ROOT)}: {msg}" for msg in broken_links(doc, text) + missing_paths(text)]
    assert not bad, "the docs point at what does not exist:\n" + "\n".join(bad)


def test_the_docs_cite_sections_of_physics_md_that_exist(sections):
    others = [doc for doc in DOCS if doc != DOC]
    assert {"user-guide.md", "cli.md"} <= {doc.name for doc in others}
    bad = problems_in_files(others, lambda text: unresolved(text, sections))
    assert not bad, "citations that docs/physics.md cannot resolve:\n" + "\n".join(bad)


def test_the_link_and_path_checkers_fail_on_what_is_missing(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "app").mkdir()
    (tmp_path / "app" / "here.py").write_text("def test_there():\n    pass\n")
    doc = tmp_path / "docs" / "a.md"
    doc.write_text("# A\n\n## The `wmr-lab` server: options\n")
    text = (
        "[ok](a.md#the-wmr-lab-server-options) [web](https://example.org/x) [gone](b.md) [no heading](a.md#nope)\n"
        "`app/here.py` `app/here.py::test_there` `app/gone.py` `app/here.py::test_gone` `app/<kind>.py`\n"
        "`/usr/bin/chromium` `.venv/bin/wmr-lab` docs/a.md docs/gone.md\n"
    )
    assert broken_links(doc, text, tmp_path) == ["link to b.md: no such file", "link to a.md#nope: no such heading"]
    assert missing_paths(text, tmp_path) == [
        "`app/gone.py`: no such path",
        "`app/here.py::test_gone`: no such test",
        "docs/gone.md: no such document",
    ]


def test_the_readme_gives_the_suite_time_of_performance_md():
    """The README's "about N minutes" (Start here) is the fresh-clone CI time in docs/performance.md."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    start_here = " ".join(readme.split("## Start here", 1)[1].split("\n## ", 1)[0].split())
    said = int(re.search(r"about (\d+) minutes", start_here).group(1))
    performance = " ".join((ROOT / "docs" / "performance.md").read_text(encoding="utf-8").split())
    suite = re.search(r"The suite: .*? took (\d+) min (\d+) s", performance)
    assert suite, "docs/performance.md no longer gives the suite's time as 'The suite: ... took M min S s'"
    assert said == round(int(suite.group(1)) + int(suite.group(2)) / 60), (said, suite.group(0))


def test_the_user_guide_gives_the_limits_the_code_enforces():
    """The limits paragraph of docs/user-guide.md, rebuilt from the constants and the JSON Schema."""
    from wmr_core import Scenario
    from wmr_core.io import MAX_SCENARIO_BYTES
    from wmr_core.params import MAX_INERTIA
    from wmr_core.scenario import MAX_PLANT_STEPS, MAX_SAMPLES
    from wmr_core.trajectories import MAX_EXTENT, MAX_OMEGA, MAX_SPEED

    schema = Scenario.model_json_schema()
    vehicle = schema["$defs"]["VehicleParams"]["properties"]
    by_unit: dict[str, set[tuple[float, float]]] = {}
    for field in vehicle.values():
        if "maximum" in field:
            by_unit.setdefault(field.get("unit", ""), set()).add((field.get("minimum", 0.0), field["maximum"]))
    rates = {
        (d["properties"]["rate_hz"]["minimum"], d["properties"]["rate_hz"]["maximum"])
        for d in schema["$defs"].values()
        if "rate_hz" in d.get("properties", {})
    }
    masses, lengths, inertias = by_unit["kg"], by_unit["m"], by_unit["kg m²"]
    assert masses == {(1e-3, 1e4)} and rates == {(10.0, 1e4)}
    assert {hi for _, hi in lengths} == {10.0} and min(lo for lo, _ in lengths if lo > 0) == 1e-3
    assert {hi for _, hi in inertias} == {MAX_INERTIA}
    expected = [
        f"at most {MAX_SAMPLES:,} samples",
        f"{MAX_PLANT_STEPS:,} plant steps",
        f"at most {schema['properties']['duration']['maximum']:g} s",
        "10 Hz to 10 kHz",
        f"up to {MAX_SPEED:g} m/s",
        f"|ω| up to {MAX_OMEGA:g} rad/s",
        f"±{MAX_EXTENT / 1000:g} km",
        "1 g to 10 t",
        "1 mm to 10 m",
        f"up to 10{'⁴' if MAX_INERTIA == 1e4 else '?'} kg m²",
        f"limited to {MAX_SCENARIO_BYTES // 1_000_000} MB",
    ]
    guide = (ROOT / "docs" / "user-guide.md").read_text(encoding="utf-8")
    limits = " ".join(guide.split("## Limits", 1)[1].split("\n## ", 1)[0].split())
    missing = [phrase for phrase in expected if phrase not in limits]
    assert not missing, f"docs/user-guide.md's limits do not say: {missing}"
