"""Units one after another in dependency order (docs/architecture.md#one-base-step)."""

from __future__ import annotations

from typing import Any

from orchestrator.engine.codegen import step_failed
from orchestrator.engine.runtime import UnitRuntime
from orchestrator.engine.transfers import SumTransfer, Transfer

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


class GaussSeidelAlgorithm:
    """Units step one after another in dependency order; each takes the newest outputs of the
    units before it (already at the end of this macro step)."""

    name = "gauss-seidel"

    def prepare(self, execution: Execution) -> None:
        order = _dependency_order(execution.runtimes, execution.transfers)
        execution.runtimes = order
        self._incoming = {id(u): [tr for tr in execution.transfers if tr.target is u] for u in order}

    def step(self, execution: Execution) -> int:
        """One base step from ``execution.step_index``; returns 1, the base steps taken."""
        k = execution.step_index
        t = execution.time_at(k)
        for unit in execution.runtimes:
            if k % unit.decimation == 0:
                for tr in self._incoming[id(unit)]:
                    tr.apply()
                execution.apply_manipulations_for(unit)
                status = unit.step(t, execution.time_at(k + unit.decimation) - t)
                if step_failed(status):
                    execution.fail_step(unit, status, t)
        return 1


def _dependency_order(runtimes: list[UnitRuntime], transfers: list[Transfer]) -> list[UnitRuntime]:
    """Topological order of the connection graph; cycles are broken in declaration order."""
    remaining = list(runtimes)
    feeds: dict[int, set[int]] = {id(u): set() for u in runtimes}
    for tr in transfers:
        sources = [src for src, *_ in tr.sources] if isinstance(tr, SumTransfer) else [tr.source]
        for source in sources:
            if source is not tr.target:
                feeds[id(tr.target)].add(id(source))
    order: list[UnitRuntime] = []
    placed: set[int] = set()
    while remaining:
        ready = [u for u in remaining if feeds[id(u)] <= placed]
        pick = ready[0] if ready else remaining[0]
        order.append(pick)
        placed.add(id(pick))
        remaining.remove(pick)
    return order
