"""The bond graph container: named elements and named bonds.

Build a graph by adding elements and connecting them; a bond goes from ``tail`` to
``head`` (the half-arrow, the positive power direction)::

    g = BondGraph("MassSpringDamper")
    g.add(Se("F", 1.0), Junction1("v"), I("mass", m=2.0), C("spring", c=1e-3), R("damper", r=5.0))
    g.connect("F", "v"); g.connect("v", "mass"); g.connect("v", "spring"); g.connect("v", "damper")
    model = g.compile()          # causality (SCAP) + generated state equations
    print(model.source)          # the generated Python
    print(g.to_dot())            # Graphviz text with causal strokes
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import TYPE_CHECKING

from units.bondgraph.elements import EffortPort, Element, FlowPort
from units.bondgraph.errors import StructureError
from units.bondgraph.structure import Bond

if TYPE_CHECKING:
    from units.bondgraph.causality import Causality
    from units.bondgraph.codegen import CompiledModel

__all__ = ["Bond", "BondGraph"]
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-\[\]]*$")


class BondGraph:
    """Named elements connected by named bonds."""

    def __init__(self, name: str = "BondGraph", description: str = "") -> None:
        self.name = name
        self.description = description
        self._elements: dict[str, Element] = {}
        self._bonds: dict[str, Bond] = {}

    # ------------------------------------------------------------------ building
    def add(self, *elements: Element) -> Element:
        """Add elements; returns the last one (handy for ``j = g.add(Junction0("p"))``)."""
        if not elements:
            raise StructureError("add() needs at least one element")
        for el in elements:
            if not isinstance(el, Element):
                raise StructureError(f"{el!r} is not a bond graph element")
            if not _NAME.match(el.name):
                raise StructureError(f"element name {el.name!r} must start with a letter or '_' "
                                     "and contain only letters, digits, '_', '.', '-', '[', ']'")
            if el.name in self._elements:
                raise StructureError(f"duplicate element name {el.name!r}")
            self._elements[el.name] = el
        return elements[-1]

    def connect(self, tail: str | Element, head: str | Element, name: str | None = None) -> Bond:
        """Bond from ``tail`` to ``head``; the bond name defaults to ``tail->head``."""
        t = tail.name if isinstance(tail, Element) else tail
        h = head.name if isinstance(head, Element) else head
        for end in (t, h):
            if end not in self._elements:
                raise StructureError(f"bond {name or f'{t}->{h}'!r}: no element named {end!r}")
        if t == h:
            raise StructureError(f"bond {name or f'{t}->{h}'!r} connects {t!r} to itself")
        if name is None:
            name = f"{t}->{h}"
            n = 2
            while name in self._bonds:
                name = f"{t}->{h}#{n}"
                n += 1
        if name in self._bonds:
            raise StructureError(f"duplicate bond name {name!r}")
        bond = Bond(name, t, h)
        self._bonds[name] = bond
        return bond

    def chain(self, *nodes: str | Element, names: Iterable[str | None] | None = None) -> list[Bond]:
        """Connect ``nodes[0] -> nodes[1] -> ...``; returns the bonds."""
        names_list = list(names) if names is not None else [None] * (len(nodes) - 1)
        if len(names_list) != len(nodes) - 1:
            raise StructureError("chain(): need one bond name per consecutive pair")
        return [self.connect(a, b, n) for a, b, n in zip(nodes[:-1], nodes[1:], names_list, strict=True)]

    # ------------------------------------------------------------------ queries
    @property
    def elements(self) -> dict[str, Element]:
        return dict(self._elements)

    @property
    def bonds(self) -> tuple[Bond, ...]:
        return tuple(self._bonds.values())

    def element(self, name: str) -> Element:
        try:
            return self._elements[name]
        except KeyError:
            raise StructureError(f"no element named {name!r}") from None

    def bond(self, name: str) -> Bond:
        try:
            return self._bonds[name]
        except KeyError:
            raise StructureError(f"no bond named {name!r}") from None

    def bonds_of(self, element: str) -> list[Bond]:
        """Bonds attached to ``element``, in the order they were connected."""
        return [b for b in self._bonds.values() if element in (b.tail, b.head)]

    @property
    def outputs(self) -> tuple[str, ...]:
        """Graph outputs: sensor and port outputs, in element order."""
        out: list[str] = []
        for el in self._elements.values():
            out.extend(el.outputs())
        return tuple(out)

    @property
    def inputs(self) -> tuple[str, ...]:
        """Graph inputs: every signal that no sensor produces, in order of first use."""
        produced = set(self.outputs)
        seen: dict[str, None] = {}
        for el in self._elements.values():
            for s in el.input_signals():
                if s not in produced:
                    seen.setdefault(s, None)
        return tuple(seen)

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Check the structure; raise :class:`StructureError` naming what is wrong."""
        problems: list[str] = []
        outputs: dict[str, str] = {}
        for el in self._elements.values():
            bonds = self.bonds_of(el.name)
            if el.ports == 1 and len(bonds) != 1:
                problems.append(f"{el.kind} {el.name!r} needs exactly 1 bond, has {len(bonds)}")
            elif el.ports == 2:
                ins = [b.name for b in bonds if b.head == el.name]
                outs = [b.name for b in bonds if b.tail == el.name]
                if len(ins) != 1 or len(outs) != 1:
                    problems.append(f"{el.kind} {el.name!r} needs one bond in (port 1) and one out (port 2), "
                                    f"has in {ins} and out {outs}")
            elif el.ports is None and len(bonds) < 2:
                problems.append(f"{el.kind}-junction {el.name!r} needs at least 2 bonds, has {len(bonds)}")
            for s in el.input_signals():
                if not s:
                    problems.append(f"{el.kind} {el.name!r} has an empty signal name")
            if isinstance(el, (EffortPort, FlowPort)) and (not el.input or not el.output):
                problems.append(f"{el.kind} {el.name!r} needs both input= and output= names")
            for o in el.outputs():
                if o in outputs:
                    problems.append(f"output {o!r} is defined by both {outputs[o]!r} and {el.name!r}")
                outputs[o] = el.name
        for el in self._elements.values():
            # A port's own input may not be a sensor output: that would be a loop through nothing.
            if isinstance(el, (EffortPort, FlowPort)) and el.input in outputs:
                problems.append(f"{el.kind} {el.name!r}: input {el.input!r} is also an output")
        if problems:
            raise StructureError(f"bond graph {self.name!r}: " + "; ".join(problems))

    # ------------------------------------------------------------------ services
    def assign_causality(self, strict: bool = True) -> Causality:
        """Run the Sequential Causality Assignment Procedure (see :mod:`units.bondgraph.causality`)."""
        from units.bondgraph.causality import assign_causality

        return assign_causality(self, strict=strict)

    def compile(self, *, solve_algebraic_loops: bool = False, energy_states: bool = False) -> CompiledModel:
        """Assign causality and generate the state equations as compiled Python.

        ``solve_algebraic_loops``: solve algebraic loops numerically (Newton on torn
        variables) instead of raising :class:`AlgebraicLoopError`. Off by default: a loop
        usually means a modelling choice (a missing small C or I) worth making explicitly.
        ``energy_states``: append two states integrating the source power and the
        dissipated power, for energy bookkeeping over a run.
        """
        from units.bondgraph.codegen import generate

        return generate(self, solve_algebraic_loops=solve_algebraic_loops, energy_states=energy_states)

    def to_dot(self, causal: bool = True) -> str:
        """Graphviz DOT text of the graph, with causal strokes when causality can be assigned."""
        from units.bondgraph.dot import to_dot

        return to_dot(self, causal=causal)

    def __repr__(self) -> str:
        return f"BondGraph({self.name!r}, {len(self._elements)} elements, {len(self._bonds)} bonds)"
