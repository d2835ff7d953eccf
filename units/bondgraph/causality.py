"""Causality assignment: Karnopp's Sequential Causality Assignment Procedure (SCAP).

Causality decides, per bond, which end computes the effort (the other end computes the
flow). The causal stroke is drawn at the end that *receives* the effort.

Order of the procedure (Karnopp, Margolis & Rosenberg, *System Dynamics*, ch. 5; the
"fixed causality first" refinement is what 20-sim does as well):

1. elements with fixed causality, in graph order: sources, ports, sensors (zero sources)
   and resistors whose law is given in one direction only (an orifice ``Q = f(dp)``);
   after each, propagate the implications through junctions, TF and GY;
2. storage elements (C, I), each in its preferred integral causality, then propagate;
   a storage element whose bond was already forced the other way is in derivative
   causality;
3. resistors with free causality: resistance causality (effort out), then propagate; a
   resistor still open here means the graph has an algebraic loop (the code generator
   finds and names it);
4. any bond still open (a loop of junctions only): an arbitrary choice, then propagate.

Propagation rules: a 0-junction takes its effort from exactly one bond; a 1-junction
takes its flow from exactly one bond (it computes the effort on that one); a TF passes
causality through (it computes the effort on exactly one port); a GY inverts it (it
computes both efforts or neither).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from units.bondgraph.elements import C, Element, I, R
from units.bondgraph.errors import CausalConflictError, DerivativeCausalityError
from units.bondgraph.structure import Bond, GraphView


@dataclass(frozen=True)
class Causality:
    """Result of the assignment.

    ``effort_by[bond]`` is the name of the element that computes the bond's effort.
    ``derivative`` lists storage elements in derivative causality (empty unless the
    assignment ran with ``strict=False``). ``log`` records the procedure's decisions.
    """

    effort_by: dict[str, str]
    derivative: tuple[str, ...] = ()
    free_resistors: tuple[str, ...] = ()
    log: tuple[str, ...] = field(default=(), repr=False)

    def computes_effort(self, bond: Bond, element: str) -> bool:
        return self.effort_by[bond.name] == element

    def stroke_at_head(self, bond: Bond) -> bool:
        """True when the causal stroke is at the head end (the head receives the effort)."""
        return self.effort_by[bond.name] == bond.tail


_RULES = {
    "0": "a 0-junction takes its effort from exactly one bond",
    "1": "a 1-junction takes its flow from exactly one bond",
    "TF": "a TF computes the effort on exactly one of its ports",
    "GY": "a GY computes both efforts or both flows",
}


class _Assigner:
    def __init__(self, graph: GraphView) -> None:
        self.g = graph
        self.elements = graph.elements
        self.bonds = {b.name: b for b in graph.bonds}
        self.of = {name: graph.bonds_of(name) for name in self.elements}
        self.effort_by: dict[str, str] = {}
        self.origin: dict[str, str] = {}  # bond -> the element whose choice forced it
        self.via: dict[str, str] = {}  # bond -> the element whose rule assigned it
        self.queue: deque[str] = deque()
        self.log: list[str] = []

    # ------------------------------------------------------------------ primitives
    def _describe(self, bond: str) -> str:
        return f"{bond!r} (set by {self._el(self.origin[bond])})"

    def _el(self, name: str) -> str:
        el = self.elements[name]
        return f"{el.kind}-junction {name!r}" if el.kind in ("0", "1") else f"{el.kind} {name!r}"

    def set(self, bond: Bond, computer: str, origin: str, at: str) -> None:
        """Bond ``bond``'s effort is computed by ``computer``.

        ``origin``: the element whose own causal requirement started this chain of
        implications; ``at``: the element whose rule makes this assignment.
        """
        prev = self.effort_by.get(bond.name)
        if prev == computer:
            return
        if prev is not None:
            first, via = self.origin[bond.name], self.via[bond.name]
            where = via if via != first else at
            hint = _RULES.get(self.elements[where].causal_role, "")
            own = [b.name for b in self.of[first]] if self.elements[first].ports == 1 else []
            raise CausalConflictError(
                f"causal conflict at {self._el(where)} on bond {bond.name!r}: {self._el(first)} requires "
                f"{prev!r} to compute its effort, {self._el(origin)} requires {computer!r} to"
                + (f" ({hint})" if hint else ""),
                elements=tuple(dict.fromkeys((where, first, origin))),
                bonds=tuple(dict.fromkeys([*own, bond.name])))
        self.effort_by[bond.name] = computer
        self.origin[bond.name] = origin
        self.via[bond.name] = at
        self.queue.append(bond.tail)
        self.queue.append(bond.head)

    def propagate(self) -> None:
        while self.queue:
            self._apply(self.queue.popleft())

    def _apply(self, name: str) -> None:
        el = self.elements[name]
        role = el.causal_role
        bonds = self.of[name]
        if role in ("0", "1"):
            self._junction(el, bonds)
        elif role in ("TF", "GY"):
            self._two_port(el, bonds)

    def _junction(self, el: Element, bonds: list[Bond]) -> None:
        # "special" bond: the one that determines the junction's common variable. At a
        # 0-junction it brings the effort in; at a 1-junction it brings the flow in, so the
        # junction computes the effort on it.
        name = el.name

        def special(b: Bond) -> bool:
            by = self.effort_by[b.name]
            return by != name if el.causal_role == "0" else by == name

        assigned = [b for b in bonds if b.name in self.effort_by]
        open_ = [b for b in bonds if b.name not in self.effort_by]
        specials = [b for b in assigned if special(b)]
        what = "effort" if el.causal_role == "0" else "flow"
        if len(specials) > 1:
            raise CausalConflictError(
                f"causal conflict at {el.kind}-junction {name!r}: bonds "
                + " and ".join(self._describe(b.name) for b in specials)
                + f" both impose the {what}; a {el.kind}-junction takes its {what} from exactly one bond",
                elements=tuple(dict.fromkeys([name] + [self.origin[b.name] for b in specials])),
                bonds=tuple(b.name for b in specials))
        origin = self.origin[assigned[0].name] if assigned else name
        if specials:
            origin = self.origin[specials[0].name]
            for b in open_:
                # not special: 0-junction computes the effort, 1-junction receives it
                comp = name if el.causal_role == "0" else b.other(name)
                self.set(b, comp, origin, name)
        elif not open_:
            raise CausalConflictError(
                f"causal conflict at {el.kind}-junction {name!r}: no bond imposes its {what} "
                f"(bonds {', '.join(self._describe(b.name) for b in assigned)} all take it)",
                elements=tuple(dict.fromkeys([name] + [self.origin[b.name] for b in assigned])),
                bonds=tuple(b.name for b in assigned))
        elif len(open_) == 1:
            b = open_[0]
            comp = b.other(name) if el.causal_role == "0" else name
            self.set(b, comp, origin, name)

    def _two_port(self, el: Element, bonds: list[Bond]) -> None:
        name = el.name
        b1 = next(b for b in bonds if b.head == name)
        b2 = next(b for b in bonds if b.tail == name)
        same = el.causal_role == "GY"  # GY computes both efforts or neither; TF exactly one
        for known, other in ((b1, b2), (b2, b1)):
            if known.name in self.effort_by:
                mine = self.effort_by[known.name] == name
                want_mine = mine if same else not mine
                comp = name if want_mine else other.other(name)
                self.set(other, comp, self.origin[known.name], name)
                return

    # ------------------------------------------------------------------ procedure
    def run(self, strict: bool) -> Causality:
        order = list(self.elements.values())
        # 1. fixed causality
        for el in order:
            fixed = self._fixed(el)
            if fixed is None:
                continue
            (bond,) = self.of[el.name]
            comp = el.name if fixed == "effort" else bond.other(el.name)
            if bond.name not in self.effort_by:
                self.log.append(f"fixed: {el.kind} {el.name!r} computes the {fixed} on {bond.name!r}")
            self.set(bond, comp, el.name, el.name)
            self.propagate()
        # 2. storage, preferred integral causality (C gives effort, I gives flow)
        derivative: list[tuple[Element, Bond]] = []
        for el in order:
            if not isinstance(el, (C, I)):
                continue
            (bond,) = self.of[el.name]
            want = el.name if isinstance(el, C) else bond.other(el.name)
            if bond.name in self.effort_by:
                if self.effort_by[bond.name] != want:
                    derivative.append((el, bond))
                continue
            self.log.append(f"storage: {el.kind} {el.name!r} integral causality on {bond.name!r}")
            self.set(bond, want, el.name, el.name)
            self.propagate()
        # 3. free resistors
        free: list[str] = []
        for el in order:
            if not isinstance(el, R):
                continue
            (bond,) = self.of[el.name]
            if bond.name in self.effort_by:
                continue
            free.append(el.name)
            self.log.append(f"free resistor: {el.kind} {el.name!r} resistance causality on {bond.name!r} "
                            "(arbitrary: implies an algebraic loop)")
            self.set(bond, el.name, el.name, el.name)
            self.propagate()
        # 4. bonds between junctions/two-ports left open
        for bond in self.bonds.values():
            if bond.name not in self.effort_by:
                self.log.append(f"open bond {bond.name!r}: arbitrary choice")
                self.set(bond, bond.tail, bond.tail, bond.tail)
                self.propagate()
        # final consistency check of every constraint
        for el in order:
            self._apply(el.name)
        if derivative and strict:
            parts = [f"{el.kind} {el.name!r} on bond {b.name!r} (its {'effort' if isinstance(el, C) else 'flow'} "
                     f"is imposed via {self._describe(b.name)})" for el, b in derivative]
            raise DerivativeCausalityError(
                "derivative causality: " + "; ".join(parts)
                + ". Explicit state equations need integral causality: merge rigidly coupled storage "
                "elements into one, or add the compliance/inertia the model leaves out.",
                elements=tuple(el.name for el, _ in derivative), bonds=tuple(b.name for _, b in derivative))
        return Causality(dict(self.effort_by), tuple(el.name for el, _ in derivative), tuple(free),
                         tuple(self.log))

    @staticmethod
    def _fixed(el: Element) -> str | None:
        """'effort' / 'flow' for elements that always compute that variable, else None."""
        if el.causal_role in ("effort", "flow"):
            return el.causal_role
        if isinstance(el, R):
            e_law, f_law = el.laws()
            if e_law is None:
                return "flow"
            if f_law is None:
                return "effort"
        return None


def assign_causality(graph: GraphView, strict: bool = True) -> Causality:
    """Assign causality to every bond of ``graph`` (validated first).

    Raises :class:`CausalConflictError` or, with ``strict``, :class:`DerivativeCausalityError`.
    """
    graph.validate()
    return _Assigner(graph).run(strict)
