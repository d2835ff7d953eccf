"""The project's design documents, docs/architecture.md and docs/physics.md, against the code.

Docstrings and comments point readers to those documents, so every path and section anchor
they name must exist, and the first contract's names (which lived outside the repository)
must be gone. The documents in turn name tests, parameter defaults, import circles and a
generated phase of the master: each is compared with the code, so a document that no longer
says what the code does fails here instead of misleading its reader.
"""

from __future__ import annotations

import ast
import importlib.util
import math
import re
import sys
import tokenize
from pathlib import Path

import pytest
from conftest import REPO, gain_chain

DOCS = REPO / "docs"
SCANNED = ("orchestrator", "units", "tests", "benchmarks")
# Built by concatenation so that this file does not name them itself.
OLD_NAMES = ("ARCHITECTURE" + ".md", "PHYSICS" + ".md", "shared" + "/design")
DOC_REFERENCE = re.compile(r"docs/([\w./-]+?\.md)(#[\w-]+)?")
TEST_REFERENCE = re.compile(r"(tests/[\w/]+\.py)?::(test_\w+)")
MARKDOWN_LINK = re.compile(r"\]\(([^)\s]*)\)")


# ---------------------------------------------------------------------- helpers
def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(markdown: str) -> set[str]:
    """Every heading anchor of a markdown text (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    in_code = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("#"):
            continue
        base = slug(line.lstrip("#"))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def comments_and_strings(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every comment and string literal of a Python file: docstrings included."""
    out = []
    with path.open("rb") as handle:
        for token in tokenize.tokenize(handle.readline):
            if token.type in (tokenize.COMMENT, tokenize.STRING):
                out.append((token.start[0], token.string))
    return out


def broken_doc_references(files: list[Path], root: Path = REPO) -> list[str]:
    """Each reference ``docs/<name>.md`` or ``docs/<name>.md#<section>`` in a comment or string of ``files``
    whose document or section does not exist under ``root``, as ``file:line: reference``."""
    problems = []
    cache: dict[Path, set[str] | None] = {}
    for path in files:
        for line, text in comments_and_strings(path):
            for match in DOC_REFERENCE.finditer(text):
                document = root / "docs" / match.group(1)
                if document not in cache:
                    cache[document] = anchors(document.read_text()) if document.is_file() else None
                known = cache[document]
                where = f"{path.relative_to(root) if path.is_relative_to(root) else path}:{line}: {match.group(0)}"
                if known is None:
                    problems.append(f"{where} (no such document)")
                elif match.group(2) and match.group(2)[1:] not in known:
                    problems.append(f"{where} (no such section; sections: {sorted(known)})")
    return problems


def old_name_uses(files: list[Path], root: Path = REPO) -> list[str]:
    out = []
    for path in files:
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
            for name in OLD_NAMES:
                if name in line:
                    out.append(f"{path.relative_to(root) if path.is_relative_to(root) else path}:{number}: {name}")
    return out


def defined_tests(path: Path) -> set[str]:
    """Names of the test functions (module level and in classes) a test file defines."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name.startswith("test_"):
            names.add(node.name)
    return names


def named_tests(markdown: str) -> list[tuple[str, str]]:
    """(file, test) for every ``tests/x.py::test_y`` in a text; ``::test_z`` after it on the same
    line means the same file."""
    out = []
    for line in markdown.splitlines():
        current = None
        for match in TEST_REFERENCE.finditer(line):
            current = match.group(1) or current
            if current is None:
                out.append(("?", match.group(2)))
            else:
                out.append((current, match.group(2)))
    return out


def missing_tests(markdown: str, root: Path = REPO) -> list[str]:
    problems = []
    for file, name in named_tests(markdown):
        path = root / file
        if file == "?" or not path.is_file():
            problems.append(f"{file}::{name} (no such file)")
        elif name not in defined_tests(path):
            problems.append(f"{file}::{name} (no such test)")
    return problems


def python_files() -> list[Path]:
    return sorted(p for folder in SCANNED for p in (REPO / folder).rglob("*.py"))


def text_files() -> list[Path]:
    suffixes = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".c", ".xml", ".js", ".html"}
    return sorted(p for folder in SCANNED for p in (REPO / folder).rglob("*")
                  if p.is_file() and p.suffix in suffixes)


# ---------------------------------------------------------------------- references
def test_every_document_and_section_a_docstring_or_comment_names_exists():
    files = python_files()
    referring = [p for p in files if any(DOC_REFERENCE.search(t) for _, t in comments_and_strings(p))]
    # the sweep over docstrings found what it should: 51 references were rewritten in 25 files
    assert len(referring) >= 20, referring
    assert broken_doc_references(files) == []


def test_a_wrong_document_or_section_reference_is_reported_with_its_file_and_line(tmp_path):
    d = "docs" + "/"  # split, so that the scan of this file does not take the examples for references
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "physics.md").write_text("# Physics\n\n## Hydraulics\n\n## Wave `spectra`, JONSWAP\n")
    good = tmp_path / "good.py"
    good.write_text(f'"""See {d}physics.md#hydraulics and {d}physics.md#wave-spectra-jonswap."""\n'
                    f"# {d}physics.md\n")
    bad = tmp_path / "bad.py"
    bad.write_text(f'"""Fine: {d}physics.md."""\n\n'
                   f"X = 1  # see {d}physics.md#hydraulic\n"
                   f"Y = '{d}nowhere.md'\n")
    assert broken_doc_references([good], root=tmp_path) == []
    problems = broken_doc_references([good, bad], root=tmp_path)
    assert len(problems) == 2, problems
    assert problems[0].startswith(f"bad.py:3: {d}physics.md#hydraulic (no such section")
    assert problems[1] == f"bad.py:4: {d}nowhere.md (no such document)"


def test_no_reference_to_the_old_design_documents_remains():
    assert old_name_uses(text_files()) == []


def test_an_old_design_document_name_is_found(tmp_path):
    path = tmp_path / "module.py"
    path.write_text("x = 1\n# wired as " + OLD_NAMES[0] + " says\n")
    assert old_name_uses([path], root=tmp_path) == [f"module.py:2: {OLD_NAMES[0]}"]


def test_links_inside_the_documents_and_the_readme_resolve():
    problems = []
    for document in sorted(DOCS.glob("*.md")) + [REPO / "README.md"]:
        text = document.read_text()
        for target in MARKDOWN_LINK.findall(text):
            if "://" in target:
                continue
            file, _, anchor = target.partition("#")
            linked = (document.parent / file).resolve() if file else document
            if not linked.exists():
                problems.append(f"{document.name}: {target} (no such file)")
            elif anchor and linked.suffix == ".md" and anchor not in anchors(linked.read_text()):
                problems.append(f"{document.name}: {target} (no such section)")
    assert problems == []


def test_the_readme_layout_links_both_documents():
    layout = REPO.joinpath("README.md").read_text().split("## Layout", 1)[1].split("\n## ", 1)[0]
    assert "docs/architecture.md" in layout and "docs/physics.md" in layout


# ---------------------------------------------------------------------- what the documents say
def test_every_test_function_the_documents_name_exists():
    physics = (DOCS / "physics.md").read_text()
    # physics.md names the checks of every unit: far more than a handful
    assert len(named_tests(physics)) >= 100
    assert missing_tests(physics) == []
    assert missing_tests((DOCS / "architecture.md").read_text()) == []


def test_a_test_the_documents_name_that_does_not_exist_is_reported(tmp_path):
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_x.py").write_text("def test_real():\n    assert 1\n")
    text = "- `tests/test_x.py::test_real` and `::test_gone`; `tests/test_y.py::test_real`\n"
    assert missing_tests(text, root=tmp_path) == ["tests/test_x.py::test_gone (no such test)",
                                                  "tests/test_y.py::test_real (no such file)"]


def _slave_specs(unit: str) -> tuple[dict, object]:
    from orchestrator.crane.catalog import project_units

    script = project_units()[unit].script
    spec = importlib.util.spec_from_file_location(f"_docs_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    slave = getattr(module, unit)(instance_name="docs", resources=None, visible=False)
    return slave.specs(), slave


def _parameter_table(markdown: str, unit: str) -> dict[str, tuple[str, str]]:
    section = markdown.split(f"### {unit} parameters\n", 1)[1].split("\n#", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = (cells[1], cells[2])
    return rows


@pytest.mark.parametrize("unit", ["ShipMotion", "CraneMultibody", "CraneHydraulics", "WinchHydraulics",
                                  "IdealActuators", "CraneController"])
def test_the_parameter_tables_of_physics_are_the_slaves_declared_defaults(unit):
    table = _parameter_table((DOCS / "physics.md").read_text(), unit)
    specs, slave = _slave_specs(unit)
    parameters = {name: s for name, s in specs.items() if s.causality == "parameter"}
    assert set(table) == set(parameters)
    for name, s in parameters.items():
        shown, unit_shown = table[name]
        value = getattr(slave, s.attribute)
        if s.type_name == "Real":
            # the table shows 6 significant digits
            assert math.isclose(float(shown), value, rel_tol=1e-5, abs_tol=1e-300), (name, shown, value)
            assert unit_shown == (s.unit or ""), name
        elif s.type_name == "Boolean":
            assert shown == ("true" if value else "false"), name
        elif s.type_name == "String":
            assert shown == f'"{value}"', name
        else:
            assert int(shown) == value, name


def test_the_generated_phases_shown_in_the_architecture_are_what_the_master_generates(system_builder):
    from orchestrator.engine.master import Execution
    from orchestrator.model.system import load_system

    text = (DOCS / "architecture.md").read_text()
    section = text.split("## A generated phase\n", 1)[1].split("\n## ", 1)[0]
    shown = [block.strip() for block in re.findall(r"```python\n(.*?)```", section, re.S)
             if block.startswith("def phase(")]
    assert len(shown) == 2
    ex = Execution(load_system(gain_chain(system_builder, stop=1.0, step_h=0.02)))
    try:
        ex.initialize()
        ex.step()
        generated = [phase.source.strip() for phase in dict.fromkeys(ex.algorithm._phases)]
    finally:
        ex.terminate()
    assert shown == generated, "update the excerpt in docs/architecture.md#a-generated-phase"


def test_anchors_follow_githubs_rules():
    assert slug("Every unit's inputs and outputs") == "every-units-inputs-and-outputs"
    assert slug("SSP and OSP") == "ssp-and-osp"
    assert anchors("# A\n```\n# not a heading\n```\n## A\n") == {"a", "a-1"}


def test_comments_and_strings_include_docstrings_and_comments_only(tmp_path):
    path = tmp_path / "m.py"
    path.write_text('"""doc"""\nx = 1  # note\n')
    assert comments_and_strings(path) == [(1, '"""doc"""'), (2, "# note")]


def test_the_wiring_table_of_the_architecture_is_the_slaves_variables():
    text = (DOCS / "architecture.md").read_text()
    section = text.split("### Every unit's inputs and outputs\n", 1)[1].split("\n### ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0] not in ("unit", "---"):
            rows[cells[0]] = cells[1:]
    assert set(rows) == {"ShipMotion", "CraneMultibody", "CraneHydraulics", "WinchHydraulics", "IdealActuators",
                         "CraneController"}
    for unit, (inputs, outputs) in rows.items():
        specs, _ = _slave_specs(unit)
        for causality, cell in (("input", inputs), ("output", outputs)):
            shown = dict(re.findall(r"`([\w.]+)`(?: \(([^)]*)\))?", cell))
            declared = {name: s.unit or ("" if s.type_name == "Real" else s.type_name)
                        for name, s in specs.items() if s.causality == causality}
            assert shown == declared, (unit, causality)


@pytest.mark.parametrize(("system", "side"), [("ideal", 0), ("hydraulic", 1)])
def test_the_connection_table_of_the_architecture_is_the_shipped_systems(system, side):
    """A row ``actuators / hydraulics → crane`` names the ideal system's instance first."""
    from orchestrator.formats.ssp import read_ssd

    text = (DOCS / "architecture.md").read_text()
    section = text.split("### Connections (both shipped systems)\n", 1)[1].split("\n### ", 1)[0]
    shown = set()
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 2 or "→" not in cells[0]:
            continue
        ends = []
        for end in cells[0].split("→"):
            names = [n.strip() for n in end.split("/")]
            ends.append(names[side] if len(names) > 1 else names[0])
        shown |= {(ends[0], ends[1], variable) for variable in re.findall(r"`([\w.]+)`", cells[1])}
    structure = read_ssd(REPO / "scenarios" / "systems" / system / "SystemStructure.ssd")
    assert all(c.start_connector == c.end_connector for c in structure.connections)  # the naming contract
    assert shown == {(c.start_element, c.end_element, c.start_connector) for c in structure.connections}
