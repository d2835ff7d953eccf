"""The total mechanical energy a unit reports, at the start and the end of a run.

A unit with a Real output named ``mechanical_energy`` (J) (CraneMultibody: kinetic and
gravitational energy of the crane and payload plus the wire's strain, see docs/physics.md)
gets a ``mechanical_energy`` entry in ``summary.json``: the value after initialization, the
last value the run reached and their difference, the drift. Without damping or input the
drift is the integrator's; a leak or a gain beyond that is a modelling error the power-bond
residuals (which see only the couplings) cannot show (docs/architecture.md, results).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution
    from orchestrator.model.system import LoadedSystem

VARIABLE = "mechanical_energy"
# Called only after initialization (step 0): the value is fetched at every step anyway (see start),
# and the end value is read when the summary is written, so no call in the loop is needed.
_NEVER_AGAIN = 2**62


def energy_instances(system: LoadedSystem) -> list[str]:
    """The instances with a Real output ``mechanical_energy``, in the system's order."""
    return [name for name, unit in system.units.items()
            if (var := unit.variables.get(VARIABLE)) is not None and var.causality == "output"
            and var.type_name == "Real"]


class MechanicalEnergyReport:
    """Observer: the start value of each instance's ``mechanical_energy``; :meth:`summary` adds the end."""

    every = _NEVER_AGAIN

    def __init__(self, instances: list[str]) -> None:
        self.instances = instances
        self.start_values: dict[str, float] = {}
        self._execution: Execution | None = None

    def start(self, execution: Execution) -> None:
        self._execution = execution
        for name in self.instances:
            # fetched after every step, so the buffer holds the last step's value whenever the run ends
            execution.expose(name, VARIABLE, every=1)

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        if step_index == 0:
            self.start_values = {name: float(execution.value(name, VARIABLE)) for name in self.instances}

    def finish(self, execution: Execution) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        ex = self._execution
        out: dict[str, Any] = {}
        for name in self.instances:
            start = self.start_values.get(name)
            end = None if ex is None or start is None else float(ex.value(name, VARIABLE))
            out[name] = {"variable": f"{name}.{VARIABLE}", "start_J": start, "end_J": end,
                         "end_time": None if ex is None else ex.time,
                         "drift_J": None if start is None or end is None else end - start}
        return {"mechanical_energy": out}
