"""What the kernel's passes read of a bond graph: the bond, and the graph as a protocol.

Causality assignment, code generation and drawing (``causality``, ``codegen``, ``dot``) take a
:class:`GraphView`; :class:`units.bondgraph.graph.BondGraph` is one and calls them. Typing
their argument with this protocol instead of the class keeps the package free of import
circles (issue 24): the graph module imports the passes, none of them imports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from units.bondgraph.elements import Element


@dataclass(frozen=True)
class Bond:
    """A power bond: power ``e * f`` is positive from ``tail`` to ``head`` (element names)."""

    name: str
    tail: str
    head: str

    def other(self, element: str) -> str:
        return self.head if element == self.tail else self.tail


class GraphView(Protocol):
    """The part of a bond graph the passes use (units.bondgraph.graph.BondGraph has it all)."""

    name: str
    description: str

    @property
    def elements(self) -> dict[str, Element]: ...

    @property
    def bonds(self) -> tuple[Bond, ...]: ...

    def bonds_of(self, element: str) -> list[Bond]: ...

    @property
    def outputs(self) -> tuple[str, ...]: ...

    @property
    def inputs(self) -> tuple[str, ...]: ...

    def validate(self) -> None: ...

    def assign_causality(self, strict: bool = True) -> Any: ...
