"""The slave of a system FMU: a whole cranesim system behind one FMI 2.0 co-simulation interface.

``cranesim export --system-fmu SYSTEM`` copies this file into the FMU as its slave script,
with the class renamed after the system (``OffshoreCrane_hydraulic``), and puts beside it
in ``resources/``: the system file with its unit FMUs (``system/``), ``interface.json``
(which inner variables the FMU shows, chosen at export), and the ``orchestrator`` and
``units`` packages, the cranesim master included. A host imports those from the FMU
unless it already has them (cranesim itself loading the FMU).

Each ``doStep`` runs the inner co-simulation over the outer step at the inner units' own
step sizes, with the same Jacobi master as ``cranesim run``; the project's own units run on
the in-process fast path (they share the host's interpreter anyway), third-party FMUs as
FMUs. Semantics (docs/architecture.md):

* The outer step must be a whole number of inner base steps: otherwise ``fmi2Discard``
  with a logged message, and nothing is stepped.
* Parameters take effect at ``fmi2ExitInitializationMode``, where the inner system is
  loaded with them and the actuators' holding efforts are computed for the start attitude
  and payload, so the crane starts at rest whatever the host.
* Inputs are held over an outer step (the value set before ``fmi2DoStep``); outputs are the
  inner values at the end of the step.
* An inner failure (a unit's error, a NaN) fails the step with the reason logged at error
  level, and every later step is refused the same way. PythonFMU 0.7.0 maps a ``do_step``
  that returns False to ``fmi2Discard`` and an exception to ``fmi2Fatal``; it has no way to
  return ``fmi2Error``, so a host sees ``fmi2Discard`` plus the error in the log.
* ``fmi2GetFMUstate``/``fmi2SetFMUstate`` save and restore the whole inner system.
"""

from __future__ import annotations

import json
import math
import traceback
from pathlib import Path
from typing import Any

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from units.common.fmu_base import CranesimSlave, attribute_name
from units.common.si_units import UNIT_EXPONENTS

INTERFACE_FILE = "interface.json"


class OffshoreCrane(CranesimSlave):
    """A cranesim system as one co-simulation FMU (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._interface = json.loads((Path(self.resources) / INTERFACE_FILE).read_text(encoding="utf-8"))
        self.description = self._interface["description"]
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=self._interface["stop_time"],
                                                    step_size=self._interface["default_step"])
        self._inputs: list[tuple[str, str, str]] = []  # (attribute, instance, variable)
        self._outputs: list[tuple[str, str, str]] = []
        self._parameters: list[tuple[str, str, Any]] = []  # (attribute, instance.variable, start)
        for var in self._interface["variables"]:
            unit = var.get("unit")
            self.declare(var["name"], var["causality"], var["start"], type_name=var["type"],
                         unit=unit if unit in UNIT_EXPONENTS else None, description=var.get("description", ""),
                         minimum=var.get("min"), maximum=var.get("max"))
            attr = attribute_name(var["name"])
            if var["causality"] == "input":
                self._inputs.append((attr, var["instance"], var["variable"]))
            elif var["causality"] == "output":
                self._outputs.append((attr, var["instance"], var["variable"]))
            else:
                self._parameters.append((attr, f"{var['instance']}.{var['variable']}", var["start"]))
        self._base_step = float(self._interface["base_step"])
        self._start_time = 0.0
        self._execution: Any = None
        self._output_attrs: list[str] | None = None
        self._sent: dict[str, Any] = {}
        self._failed: str | None = None

    # ------------------------------------------------------------------ FMI calls
    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._start_time = float(start_time)

    def initialize(self) -> None:
        from orchestrator.crane.holding import HOLDING_EFFORTS, apply_holding_efforts
        from orchestrator.engine.master import Execution, JacobiAlgorithm
        from orchestrator.model.system import load_system

        # Only what the host changed: a model description's start value may be rounded (PythonFMU
        # writes 16 digits), and passing it back would move the inner value by a bit or two.
        parameters = {name: getattr(self, attr) for attr, name, start in self._parameters
                      if getattr(self, attr) != start}
        system = load_system(Path(self.resources) / self._interface["system"], parameters,
                             override_source=f"{type(self).__name__} parameters")
        # An effort exposed as a parameter is the host's to set; the others hold the start attitude.
        apply_holding_efforts(system, {name for name in parameters if name.split(".", 1)[1] in HOLDING_EFFORTS})
        execution = Execution(system, JacobiAlgorithm(), start_time=self._start_time, direct=True)
        execution.instantiate()
        for attr, instance, variable in self._inputs:
            value = getattr(self, attr)
            execution.override_input(instance, variable, value)
            self._sent[attr] = value
        for _attr, instance, variable in self._outputs:
            execution.expose(instance, variable)
        self._latch = _OutputLatch([(instance, variable) for _attr, instance, variable in self._outputs])
        execution.observers.append(self._latch)
        execution.initialize()
        self._execution = execution
        self._read_outputs()

    def step(self, current_time: float, step_size: float) -> bool:
        if self._failed is not None:
            self.log(f"the inner system failed earlier: {self._failed}", Fmi2Status.error)
            return False
        execution = self._execution
        steps = step_size / self._base_step
        whole = round(steps)
        if whole < 1 or abs(steps - whole) > 1e-9 * max(1.0, steps):
            self.log(f"step size {step_size!r} s is not a whole number of inner base steps "
                     f"({self._base_step!r} s)", Fmi2Status.discard)
            return False
        expected = execution.start_time + execution.step_index * self._base_step
        if abs(current_time - expected) > 1e-9 * max(1.0, abs(expected)):
            self.log(f"doStep at t={current_time!r} s, but the inner system is at t={expected!r} s",
                     Fmi2Status.discard)
            return False
        for attr, instance, variable in self._inputs:
            value = getattr(self, attr)
            if self._sent.get(attr) != value:
                execution.override_input(instance, variable, value)
                self._sent[attr] = value
        from orchestrator.errors import SimulationError

        stop_index = execution.step_index + whole
        try:
            execution.simulate_until(execution.start_time + stop_index * self._base_step)
        except SimulationError as exc:
            self._failed = f"{exc.instance or 'system'}: {exc.message}"
            self.log(f"inner co-simulation failed at t={exc.time}: {self._failed}", Fmi2Status.error)
            return False
        self._read_outputs()
        return True

    def terminate(self) -> None:
        super().terminate()
        if self._execution is not None:
            try:
                self._execution.terminate()
            except Exception as exc:  # noqa: BLE001 - a failing inner unit must not hide the outer terminate
                self.log(f"terminating the inner system: {exc}\n{traceback.format_exc()}", Fmi2Status.warning)
            self._execution = None

    def _read_outputs(self) -> None:
        # each output as of its inner unit's last completed step (a slower unit's between its
        # steps too), as a results row holds it; the latch reads the master's buffers through
        # slots resolved once. Outputs are plain instance attributes (declare() sets them): one
        # dict update sets them all.
        attrs = self._output_attrs
        if attrs is None:
            attrs = self._output_attrs = [attr for attr, _instance, _variable in self._outputs]
        self.__dict__.update(zip(attrs, self._latch.read(), strict=True))

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        from orchestrator.engine.execution_state import save_execution

        state = super()._get_fmu_state()
        state["sent"] = dict(self._sent)
        state["failed"] = self._failed
        state["execution"] = None if self._execution is None else save_execution(self._execution)
        state["latched"] = None if self._execution is None else self._latch.saved()
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        from orchestrator.engine.execution_state import restore_execution

        super()._set_fmu_state(state)
        self._sent = dict(state["sent"])
        self._failed = state["failed"]
        if state["execution"] is not None and self._execution is not None:
            restore_execution(self._execution, state["execution"])
            self._latch.restore(state["latched"])


class _OutputLatch:
    """An inner observer keeping the exposed outputs as of their units' last completed steps
    (see :mod:`orchestrator.engine.aligned`); called only at the steps where a slower unit completes."""

    def __init__(self, names: list[tuple[str, str]]) -> None:
        self.names = names
        self.every = 1
        self._aligned: Any = None

    def start(self, execution: Any) -> None:
        from orchestrator.engine.aligned import AlignedValues

        slots = []
        for instance, variable in self.names:
            rt = execution.by_name[instance]
            buf, index = rt.out_index[variable] if variable in rt.out_index else rt.in_index[variable]
            slots.append((instance, buf.values, index))
        self._aligned = AlignedValues(execution, slots)
        # called at the slower units' step boundaries only (the reads come from the outer steps);
        # with nothing to latch, never
        slow = [d for d, latched in zip(self._aligned.periods, self._aligned.latched, strict=True) if latched]
        self.every = math.gcd(*slow) if slow else 1 << 30

    def observe(self, execution: Any, step_index: int, time: float) -> None:
        self._aligned.latch(step_index)

    def finish(self, execution: Any) -> None:
        pass

    def read(self) -> list[Any]:
        return self._aligned.read()

    def saved(self) -> list[Any]:
        return self._aligned.saved()

    def restore(self, values: list[Any]) -> None:
        self._aligned.restore(values)
