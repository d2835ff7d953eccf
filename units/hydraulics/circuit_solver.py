"""The integrator settings both hydraulic circuits take, in one place (docs/physics.md#bond-graph-kernel).

CraneHydraulicsParams and WinchHydraulicsParams derive from :class:`CircuitSolver`; the FMU
slaves declare the matching ``solver.*`` parameters in ``circuit_slave.CircuitSlave``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from units.bondgraph.native import KERNELS, make_stepper


@dataclass(frozen=True)
class CircuitSolver:
    """Kernel and tolerances of a circuit (the fields come first in a subclass's field order)."""

    rtol: float = 1.0e-6
    """Integrator relative tolerance (pressures also have a 10 Pa absolute tolerance)."""
    kernel: str = "c"
    """The circuit's kernel: ``"c"`` (generated C with its Rodas3 integrator, one call per step)
    or ``"python"`` (the generated Python under VODE, the reference; units.bondgraph.native)."""
    restart: bool = False
    """Python kernel only: restart VODE whenever the inputs change. Slower; what makes the
    Python kernel a reference, since a multistep history carried across the input jumps of
    every step costs accuracy in a closed loop (units.bondgraph.integrate)."""
    atol_scale: float = 1.0
    """Factor on every absolute tolerance the circuit's elements declare (10 Pa for a pressure),
    for a reference run at tight tolerances; both kernels."""

    def check_solver(self) -> None:
        """Raise ValueError for a kernel or a tolerance a circuit cannot run with."""
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        for name in ("rtol", "atol_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")

    def stepper(self, compiled: object, notes: list[str]) -> object:
        """The Python-logic path's stepper of ``compiled`` on this kernel (units.bondgraph.native.make_stepper)."""
        return make_stepper(compiled, self.kernel, rtol=self.rtol, restart=self.restart,  # type: ignore[arg-type]
                            atol_scale=self.atol_scale, notes=notes)
