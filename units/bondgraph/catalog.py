"""Named bond graphs of the project: ``cranesim bondgraph NAME`` prints ``GRAPHS[NAME]().to_dot()``.

Each entry is a zero-argument factory (defaults from PHYSICS.md); the hydraulic units
register their graphs here too.
"""

from __future__ import annotations

from collections.abc import Callable

from units.bondgraph.examples import hydraulic_bench, mass_spring_damper, series_rlc, tf_gy_chain, winch_chain
from units.bondgraph.graph import BondGraph

GRAPHS: dict[str, Callable[[], BondGraph]] = {
    "WinchChain": winch_chain,
    "WinchChainFlowDriven": lambda: winch_chain(drive="flow"),
    "HydraulicBench": hydraulic_bench,
    "MassSpringDamper": mass_spring_damper,
    "SeriesRLC": series_rlc,
    "TFGYChain": tf_gy_chain,
}
