"""cranesim's public Python API, re-exported from :mod:`orchestrator` (docs/architecture.md, "Python API").

    import cranesim

    result = cranesim.Scenario.load("scenarios/ahc_winch.yaml").run("out/ahc_winch")
    result.passed, result.kpis["heave_compensation_efficiency"], result.arrays["crane.load.z"]

    sim = cranesim.Simulation.from_ssd("scenarios/systems/ideal/SystemStructure.ssd",
                                       parameters={"crane.load.mass": 20000.0})
    result = sim.run(stop_time=5.0)

The names resolve on first use, so ``import cranesim`` stays as cheap as the part of the API
a program touches (the sweep machinery, for one, imports its pool and Dask support lazily).
"""

from __future__ import annotations

import importlib
from typing import Any

from orchestrator import __version__

# public name -> module that defines it
_EXPORTS = {
    "Simulation": "orchestrator.scenario.simulation",
    "RunResult": "orchestrator.scenario.simulation",
    "Scenario": "orchestrator.scenario.scenario",
    "load_system": "orchestrator.crane.resolver",
    "LoadedSystem": "orchestrator.model.system",
    "run_sweep": "orchestrator.sweeps.sweep",
    "load_sweep": "orchestrator.sweeps.spec",
    "SweepReport": "orchestrator.sweeps.run",
    "OperabilityTable": "orchestrator.sweeps.operability",
    "CranesimError": "orchestrator.errors",
    "InputError": "orchestrator.errors",
    "SimulationError": "orchestrator.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cranesim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
