"""The layer contract of ``orchestrator/`` and ``units/`` (docs/architecture.md, "Layers").

The import graph is read from the AST of every module, counting every import: at module level,
inside functions (resolved when the function first runs, which an import-time check never sees)
and under ``if TYPE_CHECKING:``. On it: no module circle, no circle between sub-packages, and
every import between sub-packages allowed by :data:`LAYERS`.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# Which layer may import which, lowest first. ``base`` is ``orchestrator/__init__.py`` and
# ``orchestrator/errors.py``; ``units`` is the physics package, which never imports the
# orchestrator. docs/architecture.md#layers shows this table; a test keeps the two equal.
GENERIC = ("formats", "model", "slaves", "engine", "observers", "manipulators")
LAYERS: dict[str, frozenset[str]] = {
    "base": frozenset(),
    "formats": frozenset({"base"}),
    "model": frozenset({"base", "formats"}),
    "slaves": frozenset({"base", "formats"}),
    "engine": frozenset({"base", "formats", "model", "slaves"}),
    "observers": frozenset({"base", "formats", "model", "slaves", "engine"}),
    "manipulators": frozenset({"base", "formats", "model", "slaves", "engine"}),
    "crane": frozenset({"base", *GENERIC, "units"}),
    "realtime": frozenset({"base", *GENERIC, "units"}),
    "reports": frozenset({"base", *GENERIC, "units"}),
    "scenario": frozenset({"base", *GENERIC, "crane", "realtime", "reports"}),
    "sweeps": frozenset({"base", *GENERIC, "crane", "scenario"}),
    "verify": frozenset({"base", *GENERIC}),
    "cli": frozenset({"base", *GENERIC, "crane", "realtime", "reports", "scenario", "sweeps", "verify", "units"}),
    "units": frozenset(),
}

# Imports that break the contract today, each with the work that removes it. A test fails
# when one of them is gone, so this list cannot keep an exception nobody needs.
KNOWN_EDGES: dict[tuple[str, str], str] = {}
KNOWN_PACKAGE_CIRCLES: set[frozenset[str]] = set()


def module_graph(root: Path, packages: tuple[str, ...] = ("orchestrator", "units")) -> dict[str, set[str]]:
    """Module -> the modules of ``packages`` it imports anywhere in its body."""
    files: dict[str, Path] = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            files[".".join(parts)] = path

    def known(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        targets: set[str] = set()
        here = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets |= {t for a in node.names if (t := known(a.name))}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(here[:len(here) - node.level + 1] + ([node.module] if node.module else []))
                for alias in node.names:  # ``from pkg import module`` imports the module
                    target = f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else known(base)
                    if target:
                        targets.add(target)
        graph[module] = targets - {module}
    return graph


def layer_of(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "units":
        return "units"
    if len(parts) == 1 or parts[1] == "errors":
        return "base"
    return parts[1]


def circles(graph: dict[str, set[str]]) -> set[frozenset[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: set[frozenset[str]] = set()

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.add(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def without(graph: dict[str, set[str]], edges: dict[tuple[str, str], str]) -> dict[str, set[str]]:
    return {m: {t for t in ts if (m, t) not in edges} for m, ts in graph.items()}


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Sub-package -> the sub-packages it imports (``orchestrator.engine``, ``units.wave``, ...)."""
    def package(module: str) -> str:
        return ".".join(module.split(".")[:2]) if layer_of(module) != "base" else "orchestrator"

    out: dict[str, set[str]] = {}
    for module, targets in graph.items():
        out.setdefault(package(module), set()).update(package(t) for t in targets if package(t) != package(module))
    return out


def layer_violations(graph: dict[str, set[str]], layers: dict[str, frozenset[str]]) -> list[str]:
    """Every import from one layer into another that ``layers`` does not allow."""
    out = []
    for module, targets in sorted(graph.items()):
        for target in sorted(targets):
            a, b = layer_of(module), layer_of(target)
            if a != b and b not in layers.get(a, frozenset()):
                out.append(f"{module} ({a}) imports {target} ({b})")
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return module_graph(REPO)


def test_the_import_walk_sees_the_imports_it_should(graph):
    # a function-level import (the execution's slaves) and a typing-only one (energy's Execution)
    assert {"orchestrator.slaves.direct", "orchestrator.slaves.isolation"} <= graph["orchestrator.engine.execution"]
    assert "orchestrator.engine.master" in graph["orchestrator.observers.energy"]
    assert "orchestrator.scenario.outdir" in graph["orchestrator.scenario.simulation"]  # from pkg import module


def test_every_sub_package_has_a_row_in_the_layer_table(graph):
    assert {layer_of(m) for m in graph} == set(LAYERS), "declare the new package in LAYERS and docs/architecture.md"


def test_no_module_import_circle_in_the_orchestrator_or_the_units(graph):
    assert circles(without(graph, KNOWN_EDGES)) == set()


def test_no_import_circle_between_sub_packages(graph):
    assert circles(package_graph(without(graph, KNOWN_EDGES))) <= KNOWN_PACKAGE_CIRCLES


def test_every_import_between_layers_is_one_the_layer_table_allows(graph):
    assert layer_violations(without(graph, KNOWN_EDGES), LAYERS) == []


def test_the_generic_engine_never_imports_crane_units_or_cli(graph):
    for module, targets in without(graph, KNOWN_EDGES).items():
        if layer_of(module) in GENERIC:
            assert not {layer_of(t) for t in targets} & {"crane", "units", "cli"}, module


def test_units_never_import_the_orchestrator(graph):
    assert [m for m, ts in graph.items() if layer_of(m) == "units" and any(t.startswith("orchestrator") for t in ts)] \
        == []


def test_every_known_exception_is_still_needed(graph):
    for (module, target), reason in KNOWN_EDGES.items():
        assert target in graph[module], f"{module} -> {target} is gone ({reason}): remove it from KNOWN_EDGES"
    assert circles(package_graph(graph)) >= KNOWN_PACKAGE_CIRCLES


def _plant(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_a_planted_layer_violation_and_circle_on_a_synthetic_tree_are_found(tmp_path):
    _plant(tmp_path, {
        "orchestrator/__init__.py": "",
        "orchestrator/errors.py": "",
        "orchestrator/formats/__init__.py": "",
        "orchestrator/formats/ssp.py": "def read():\n    from orchestrator.crane import catalog\n",
        "orchestrator/crane/__init__.py": "",
        "orchestrator/crane/catalog.py": "from ..formats.ssp import read\n",
        "orchestrator/engine/__init__.py": "",
        "orchestrator/engine/master.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                         "    from orchestrator.observers.energy import Monitor\n",
        "orchestrator/observers/__init__.py": "",
        "orchestrator/observers/energy.py": "import orchestrator.engine.master\nimport units.common\n",
        "units/__init__.py": "",
        "units/common.py": "import orchestrator.errors\n",
    })
    g = module_graph(tmp_path)
    assert g["orchestrator.formats.ssp"] == {"orchestrator.crane.catalog"}  # lazy, in a function
    assert g["orchestrator.crane.catalog"] == {"orchestrator.formats.ssp"}  # relative
    assert circles(g) == {frozenset({"orchestrator.formats.ssp", "orchestrator.crane.catalog"}),
                          frozenset({"orchestrator.engine.master", "orchestrator.observers.energy"})}
    assert frozenset({"orchestrator.engine", "orchestrator.observers"}) in circles(package_graph(g))
    assert layer_violations(g, LAYERS) == [
        "orchestrator.engine.master (engine) imports orchestrator.observers.energy (observers)",
        "orchestrator.formats.ssp (formats) imports orchestrator.crane.catalog (crane)",
        "orchestrator.observers.energy (observers) imports units.common (units)",
        "units.common (units) imports orchestrator.errors (base)",
    ]
    # the same tree without the planted imports is clean
    _plant(tmp_path, {"orchestrator/formats/ssp.py": "def read():\n    pass\n",
                      "orchestrator/engine/master.py": "", "units/common.py": "",
                      "orchestrator/observers/energy.py": "import orchestrator.engine.master\n"})
    g = module_graph(tmp_path)
    assert circles(g) == set() and layer_violations(g, LAYERS) == []


def test_the_layer_table_of_the_architecture_is_the_declared_contract():
    text = (REPO / "docs" / "architecture.md").read_text()
    section = text.split("\n## Layers\n", 1)[1].split("\n## ", 1)[0]
    shown = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) >= 3:
            layer = re.findall(r"`(\w+)`", cells[0])[0]
            shown[layer] = frozenset(re.findall(r"`(\w+)`", cells[2]))
    assert shown == LAYERS, "update the table in docs/architecture.md#layers"
