"""Exceptions of the bond graph kernel.

Every message names the elements and bonds involved, because the person reading it is
editing a graph by those names, not by internal indices.
"""

from __future__ import annotations


class BondGraphError(Exception):
    """Base class of every error the kernel raises on purpose."""


class StructureError(BondGraphError):
    """The graph is malformed: duplicate names, dangling ports, wrong bond counts."""


class CausalityError(BondGraphError):
    """Causality could not be assigned as the kernel requires.

    ``elements`` and ``bonds`` list the names involved, so callers (the DOT exporter, a
    GUI) can highlight them.
    """

    def __init__(self, message: str, elements: tuple[str, ...] = (), bonds: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.elements = tuple(elements)
        self.bonds = tuple(bonds)


class CausalConflictError(CausalityError):
    """Two causal requirements contradict each other (e.g. two effort sources on one 0-junction)."""


class DerivativeCausalityError(CausalityError):
    """A storage element ended up in derivative causality.

    The kernel generates explicit state equations only; derivative causality would need
    differentiating an input or a DAE solver. Usual fixes: merge rigidly connected
    inertias into one I, or add the small compliance (a C) that the model neglected,
    as the paper does with its "ControlVolume".
    """


class AlgebraicLoopError(CausalityError):
    """Zero-order causal paths form a loop, so the equations are implicit."""


class IntegrationError(BondGraphError):
    """The integrator failed to advance (too stiff for the method, non-finite state, ...)."""


class NoCFormError(BondGraphError):
    """An equation of the graph cannot be written in C (a law without a template, a loop, ...)."""
