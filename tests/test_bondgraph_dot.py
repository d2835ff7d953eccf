"""Graphviz DOT export: every element and bond, causal strokes where SCAP puts them, problems in red."""

from __future__ import annotations

import re

import pytest

from units.bondgraph import BondGraph
from units.bondgraph.elements import C, Junction0, Se
from units.catalog import GRAPHS

_STMT = re.compile(
    r'^\s*(//.*|[a-z]+=("[^"]*"|\w+);(\s*[a-z]+=("[^"]*"|\w+);)*'
    r'|(node|edge) \[.*\];'
    r'|"([^"\\]|\\.)*"( -> "([^"\\]|\\.)*")? \[[a-z]+=("([^"\\]|\\.)*"|[\w.]+)(, [a-z]+=("([^"\\]|\\.)*"|[\w.]+))*\];)$'
)


def _check_syntax(dot: str) -> None:
    """A small DOT grammar for what the exporter writes (no Graphviz binary in CI)."""
    lines = dot.strip().splitlines()
    assert re.match(r'^digraph "[^"]+" \{$', lines[0]) and lines[-1] == "}"
    for line in lines[1:-1]:
        assert _STMT.match(line), f"not a DOT statement: {line!r}"


@pytest.mark.parametrize("name", sorted(GRAPHS))
def test_every_catalog_graph_exports_valid_dot(name: str) -> None:
    graph = GRAPHS[name]()
    dot = graph.to_dot()
    _check_syntax(dot)
    for el in graph.elements:
        assert f'"{el}" [' in dot
    for b in graph.bonds:
        assert f'"{b.tail}" -> "{b.head}" [label="{b.name}"' in dot
    # one causal stroke per bond, none on signal arrows
    assert dot.count("tee") == len(graph.bonds)


def test_causal_strokes_sit_where_the_effort_is_received() -> None:
    dot = GRAPHS["WinchChain"]().to_dot()
    edges = {m.group(1): m.group(2) for m in re.finditer(r'-> "[^"]+" \[label="([^"]+)", ([^\]]*)\]', dot)}
    # I in integral causality receives the effort: stroke at the I (head) end
    assert edges["load_inertia"].startswith("arrowhead=teelvee")
    assert edges["drum_inertia"].startswith("arrowhead=teelvee")
    # C in integral causality gives the effort: stroke at the junction (tail) end
    assert "arrowtail=tee" in edges["wire_elastic"]
    # the effort source's bond: stroke at the far end
    assert edges["hydraulic_power"].startswith("arrowhead=teelvee")
    # signals are dashed full arrows from the length sensor to the wire C and R
    assert '"wire.length" -> "wire" [style=dashed' in dot


def test_causal_conflict_is_drawn_in_red_not_raised() -> None:
    g = BondGraph("two_pumps")
    g.add(Se("pump_a", 1e5), Se("pump_b", 2e5), Junction0("p"), C("volume", c=1e-12))
    g.connect("pump_a", "p", "a")
    g.connect("pump_b", "p", "b")
    g.connect("p", "volume")
    dot = g.to_dot()
    _check_syntax(dot)
    assert "// causality not assigned: CausalConflictError" in dot
    assert '"pump_b" [label="Se: pump_b", fontcolor=red]' in dot
    assert "tee" not in dot  # no strokes without a consistent assignment


def test_dot_without_causality() -> None:
    dot = GRAPHS["SeriesRLC"]().to_dot(causal=False)
    _check_syntax(dot)
    assert "tee" not in dot and "lvee" in dot


def test_derivative_causality_is_drawn_with_strokes_and_red() -> None:
    from units.bondgraph.elements import I, Junction1

    g = BondGraph("two_masses")
    g.add(Se("F", 1.0), Junction1("v"), I("m1", m=1.0), I("m2", m=2.0))
    g.connect("F", "v")
    g.connect("v", "m1")
    g.connect("v", "m2")
    dot = g.to_dot()
    _check_syntax(dot)
    assert "// derivative causality: m2" in dot
    assert '"m2" [label="I: m2", fontcolor=red]' in dot
    assert dot.count("tee") == 3  # the assignment is complete, only not all integral
