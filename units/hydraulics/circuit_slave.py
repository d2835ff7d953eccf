"""The FMI layer both hydraulic circuit units share: declare inputs, outputs and parameters
from tables, build the model when initialisation ends, step it, report cavitation once per
episode, and save/restore the whole model state for FMU get/set state.

A unit gives its model class, tables and two small hooks (``_parameters``, ``_inputs``; its
``_step_model`` may pass the inputs without building an inputs object); everything that
could raise during set-up is caught here, because an exception escaping an FMI call becomes
fmi2Fatal. The outputs are published as the model's outputs object's fields, by name.
"""

from __future__ import annotations

import traceback
from typing import Any, ClassVar

from pythonfmu.enums import Fmi2Status

from units.common.fmu_base import CranesimSlave


class CircuitSlave(CranesimSlave):
    """Base of CraneHydraulics and WinchHydraulics (not an FMU itself)."""

    model_class: ClassVar[type]
    unit_label: ClassVar[str]

    def _declare_tables(self, inputs: tuple, outputs: tuple, parameters: tuple,
                        output_starts: dict[str, float] | None = None) -> None:
        d = self.declare
        for name, unit, description in inputs:
            d(name, "input", 0.0, unit=unit, description=description)
        for name, unit, description in outputs:
            d(name, "output", (output_starts or {}).get(name, 0.0), unit=unit, description=description)
        d("cavitation", "output", False,
          description="A pressure is below cavitation.pressure (absolute): the oil cannot follow")
        for name, unit, description, minimum, default in parameters:
            d(name, "parameter", default, unit=unit, description=description, minimum=minimum)
        d("solver.kernel", "parameter", "c",
          description="Circuit kernel: c (generated C, Rodas3, one call per step) or python (the reference)")
        d("solver.restart", "parameter", False,
          description="Python kernel: restart the integrator at every input change (slower, the accurate reference)")
        d("solver.atol_scale", "parameter", 1.0, unit="1", minimum=0.0,
          description="Factor on the circuit's absolute tolerances (10 Pa for a pressure), for tight reference runs")
        self._model: Any = None
        self._state: Any = None
        self._error: str | None = None
        self._cavitating = False

    @classmethod
    def native_models(cls) -> list[Any]:
        """The C programs (kernel and unit logic) ``cranesim build`` puts into the FMU (default parameters)."""
        return [cls.model_class().c_program()]

    # hooks a unit provides
    def _parameters(self) -> Any:
        raise NotImplementedError

    def _inputs(self) -> Any:
        raise NotImplementedError

    def _publish(self) -> None:
        # the outputs object's fields are the output attributes' names (OUTPUT_NAMES is built from them)
        self.__dict__.update(self._state.outputs.__dict__)

    def _step_model(self, step_size: float) -> Any:
        """One model step with the current inputs; returns the outputs (a unit may add a faster path)."""
        return self._model.step(self._state, self._inputs(), step_size)

    def _on_setup_failure(self) -> None:
        """Outputs to show when the model could not be built (override)."""

    # ------------------------------------------------------------------ set-up
    def exit_initialization_mode(self) -> None:
        try:
            self._model = self.model_class(self._parameters())
            self._state = self._model.make_state(self._inputs())
            self._error = None
            for note in getattr(self._model, "kernel_notes", ()):
                self.log(note, Fmi2Status.warning)
            self._publish()
        except Exception as exc:  # noqa: BLE001 - an exception here would become fmi2Fatal
            self._model = self._state = None
            self._error = f"{self.unit_label} set-up failed: {exc}"
            self.log(f"{self._error}\n{traceback.format_exc()}", Fmi2Status.error)
            self._on_setup_failure()

    # ------------------------------------------------------------------ stepping
    def step(self, current_time: float, step_size: float) -> bool:
        if self._model is None or self._state is None:
            self.log(self._error or f"{self.unit_label} was not initialised", Fmi2Status.error)
            return False
        o = self._step_model(step_size)
        self.__dict__.update(o.__dict__)  # _publish, without the call
        if o.cavitation and not self._cavitating:
            self.log(f"cavitation at t={current_time + step_size:.4f} s: lowest pressure {o.pressure_min / 1e5:.3f} "
                     f"bar absolute (warning threshold {self._model.params.cavitation_pressure / 1e5:.3f} bar)",
                     Fmi2Status.warning)
        elif self._cavitating and not o.cavitation:
            self.log(f"cavitation over at t={current_time + step_size:.4f} s", Fmi2Status.ok)
        self._cavitating = o.cavitation
        return True

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        if self._model is None or self._state is None:
            return {"initialised": False, "error": self._error}
        return {"initialised": True, "state": self._model.checkpoint(self._state), "cavitating": self._cavitating}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        if not state.get("initialised"):
            self._model = self._state = None
            self._error = state.get("error")
            return
        self._model = self.model_class(self._parameters())
        self._state = self._model.restore(state["state"])
        self._cavitating = bool(state["cavitating"])
        self._error = None
