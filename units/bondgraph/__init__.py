"""Bond graph kernel: elements, causality (SCAP), generated state equations, integration, DOT.

The paper's hydraulic and winch models are "basic bond graphs" in 20-sim; this package
lets the hydraulic units be assembled the same way and every graph be shown to an
engineer. Typical use::

    from units.bondgraph import BondGraph, Stepper
    from units.bondgraph.elements import MSe, Junction1, I, C, R

    model = graph.compile()            # SCAP causality, generated and compiled f(t, x, u)
    print(model.source)                # the generated Python
    stepper = Stepper(model)           # default integrator, kept alive between steps
    y = stepper.advance(1e-3, u)       # one co-simulation step, inputs held
"""

from units.bondgraph.causality import Causality, assign_causality
from units.bondgraph.codegen import CompiledModel, PowerBalance
from units.bondgraph.elements import (
    GY,
    MGY,
    MTF,
    TF,
    C,
    EffortPort,
    EffortSensor,
    Element,
    FlowPort,
    FlowSensor,
    I,
    Junction0,
    Junction1,
    MSe,
    MSf,
    One,
    R,
    Se,
    Sf,
    Zero,
)
from units.bondgraph.errors import (
    AlgebraicLoopError,
    BondGraphError,
    CausalConflictError,
    CausalityError,
    DerivativeCausalityError,
    IntegrationError,
    StructureError,
)
from units.bondgraph.graph import Bond, BondGraph
from units.bondgraph.integrate import DEFAULT_METHOD, METHODS, Stepper
from units.bondgraph.laws import Law

__all__ = [
    "GY", "MGY", "MSe", "MSf", "MTF", "TF", "C", "I", "R", "Se", "Sf", "EffortPort", "FlowPort",
    "EffortSensor", "FlowSensor", "Element", "Junction0", "Junction1", "Zero", "One",
    "Bond", "BondGraph", "Causality", "assign_causality", "CompiledModel", "PowerBalance", "Law",
    "Stepper", "DEFAULT_METHOD", "METHODS",
    "BondGraphError", "StructureError", "CausalityError", "CausalConflictError",
    "DerivativeCausalityError", "AlgebraicLoopError", "IntegrationError",
]
