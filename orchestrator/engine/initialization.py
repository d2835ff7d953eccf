"""Initialization: outputs propagated to inputs until they settle (docs/architecture.md#one-base-step,
"Set-up")."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


@dataclass
class InitReport:
    iterations: int
    converged: bool
    max_change: float
    worst: str | None


def propagate_initial_values(execution: Execution) -> InitReport:
    previous: dict[tuple[str, int], float] = {}
    max_change, worst = 0.0, None
    for iteration in range(1, execution.init_max_iterations + 1):
        for rt in execution.runtimes:
            execution.guarded_call(rt, rt.set_inputs)
        for rt in execution.runtimes:
            execution.guarded_call(rt, rt.get_outputs)
        for tr in execution.transfers:
            tr.apply()
        max_change, worst = 0.0, None
        for tr in execution.transfers:
            key = (tr.target.name, tr.target_index, id(tr.target_buffer))
            value = float(tr.target_buffer[tr.target_index])
            old = previous.get(key)
            change = math.inf if old is None else abs(value - old)
            if change > max_change and (old is not None or iteration > 1):
                max_change, worst = change, f"{tr.target.name}.{tr.connection.target_variable}"
            previous[key] = value
        if iteration > 1 and max_change <= execution.init_tolerance:
            return InitReport(iteration, True, max_change, None)
        if not execution.transfers:
            return InitReport(iteration, True, 0.0, None)
    return InitReport(execution.init_max_iterations, False, max_change, worst)
