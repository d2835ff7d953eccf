"""Named bond graphs of the project: ``cranesim bondgraph NAME`` prints ``GRAPHS[NAME]().to_dot()``.

Each entry is a zero-argument factory (defaults from docs/physics.md#reference-crane): the kernel's
examples and the hydraulic units' circuits. It sits above both packages, so the kernel
(``units/bondgraph``) never imports the units built from it.
"""

from __future__ import annotations

from collections.abc import Callable

from units.bondgraph.examples import hydraulic_bench, mass_spring_damper, series_rlc, tf_gy_chain, winch_chain
from units.bondgraph.graph import BondGraph


def _crane_hydraulics() -> BondGraph:
    # imported when drawn: listing the names costs no circuit module
    from units.hydraulics.crane_circuit import crane_hydraulics_graph

    return crane_hydraulics_graph()


def _winch_hydraulics() -> BondGraph:
    from units.hydraulics.winch_circuit import winch_hydraulics_graph

    return winch_hydraulics_graph()


def _ideal_actuators() -> BondGraph:
    from units.hydraulics.ideal import bond_graph

    return bond_graph()


GRAPHS: dict[str, Callable[[], BondGraph]] = {
    "WinchChain": winch_chain,
    "WinchChainFlowDriven": lambda: winch_chain(drive="flow"),
    "HydraulicBench": hydraulic_bench,
    "MassSpringDamper": mass_spring_damper,
    "SeriesRLC": series_rlc,
    "TFGYChain": tf_gy_chain,
    "CraneHydraulics": _crane_hydraulics,
    "WinchHydraulics": _winch_hydraulics,
}

# Graphs drawn for engineers but not simulated from the graph (IdealActuators is PID loops
# on effort sources: its MSe elements are modulated by two signals each).
DRAWINGS: dict[str, Callable[[], BondGraph]] = {
    "IdealActuators": _ideal_actuators,
}
