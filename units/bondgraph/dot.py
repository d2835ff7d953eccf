"""Graphviz DOT export with causal strokes (text only: the Graphviz binary is not needed).

Drawing conventions (as in Karnopp and 20-sim): a bond is a half-arrow in the power
direction; the causal stroke sits at the end that *receives* the effort (``tee`` in DOT).
Signals (modulation inputs, sensor outputs) are dashed full arrows. Elements in
derivative causality or in a causal conflict are drawn red, so
``cranesim bondgraph NAME | dot -Tsvg`` shows the problem where it is.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from units.bondgraph.errors import CausalityError
from units.bondgraph.structure import GraphView

if TYPE_CHECKING:
    from units.bondgraph.causality import Causality


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(graph: GraphView, causal: bool = True) -> str:
    """DOT text of ``graph``; with ``causal``, strokes from the SCAP assignment when it succeeds."""
    causality: Causality | None = None
    problem: CausalityError | None = None
    if causal:
        try:
            causality = graph.assign_causality(strict=False)
        except CausalityError as exc:
            problem = exc
    bad = set(problem.elements if problem else ()) | set(causality.derivative if causality else ())
    lines = [f"digraph {_q(graph.name)} {{"]
    if graph.description:
        lines.append(f"  // {graph.description}")
    if problem is not None:
        lines.append(f"  // causality not assigned: {type(problem).__name__}: {problem}".replace("\n", " "))
    if causality is not None and causality.derivative:
        lines.append("  // derivative causality: " + ", ".join(causality.derivative))
    lines += [
        "  rankdir=LR;",
        f"  label={_q(graph.name)}; labelloc=t;",
        '  node [shape=plaintext, fontname="Helvetica"];',
        '  edge [fontname="Helvetica", fontsize=9];',
    ]
    for el in graph.elements.values():
        attrs = []
        if el.kind in ("0", "1"):
            attrs.append(f"label={_q(el.kind)}")
            attrs.append(f"xlabel={_q(el.name)}")
            attrs.append("fontsize=16")
        else:
            attrs.append(f"label={_q(f'{el.kind}: {el.name}')}")
        if el.name in bad:
            attrs.append("fontcolor=red")
        lines.append(f"  {_q(el.name)} [{', '.join(attrs)}];")
    for b in graph.bonds:
        attrs = [f"label={_q(b.name)}", "arrowhead=lvee"]
        if causality is not None:
            if causality.stroke_at_head(b):
                attrs[1] = "arrowhead=teelvee"  # stroke touching the head element, then the half-arrow
            else:
                attrs += ["dir=both", "arrowtail=tee"]
        if problem is not None and b.name in problem.bonds:
            attrs.append("color=red")
        lines.append(f"  {_q(b.tail)} -> {_q(b.head)} [{', '.join(attrs)}];")
    # signals: graph inputs as plain nodes, sensor outputs wired to their users
    producers = {o: el.name for el in graph.elements.values() for o in el.outputs()}
    for name in graph.inputs:
        lines.append(f"  {_q('in:' + name)} [label={_q(name)}, shape=cds, fontsize=10];")
    for el in graph.elements.values():
        for s in el.input_signals():
            src = producers.get(s, "in:" + s)
            lines.append(f"  {_q(src)} -> {_q(el.name)} [style=dashed, arrowhead=normal, label={_q(s)}];")
    for o, el_name in producers.items():
        lines.append(f"  {_q('out:' + o)} [label={_q(o)}, shape=cds, fontsize=10];")
        lines.append(f"  {_q(el_name)} -> {_q('out:' + o)} [style=dashed, arrowhead=normal];")
    lines.append("}")
    return "\n".join(lines) + "\n"
