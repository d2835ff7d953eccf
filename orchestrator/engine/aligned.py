"""What a run shows at a base step: each unit's values from its last step completed at or
before that step, as libcosim's last-value observer reports them (see docs/architecture.md).

A unit stepping every d base steps holds, between its step boundaries, the outputs of the
step it has already taken to its next boundary: read at base step k they would be up to d - 1
base steps early. A reader latches them at the unit's boundaries instead.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from orchestrator.engine.capabilities import steps_variably

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution


def unit_period(execution: Execution, instance: str) -> int:
    """Base steps between the completed steps of a unit (1 under a variable-step algorithm,
    where every unit takes every macro step)."""
    if steps_variably(execution.algorithm):
        return 1
    return max(1, int(execution.by_name[instance].decimation))


class AlignedValues:
    """Values of ``(buffer, index)`` slots as of their units' last completed steps, for reads
    every ``every`` base steps.

    ``slots`` holds (instance, buffer, index). A slot whose unit is at a step boundary at every
    read is read from its buffer; the others are latched by :meth:`latch` at their units'
    boundaries, which must be called at every multiple of :attr:`cadence`.
    """

    def __init__(self, execution: Execution, slots: list[tuple[str, Any, int]], every: int = 1) -> None:
        self._latched: list[Any] = []
        self._slow: dict[int, list[tuple[int, Any, int]]] = {}
        self.sources: list[tuple[Any, int]] = []  # where read() takes each value from
        self.periods: list[int] = []
        for instance, buf, i in slots:
            d = unit_period(execution, instance)
            self.periods.append(d)
            if every % d == 0:
                self.sources.append((buf, i))
            else:
                j = len(self._latched)
                self._latched.append(buf[i])
                self._slow.setdefault(d, []).append((j, buf, i))
                self.sources.append((self._latched, j))
        self.cadence = math.gcd(every, *self._slow)
        self.latched = [every % d != 0 for d in self.periods]

    def latch(self, k: int) -> None:
        latched = self._latched
        for d, members in self._slow.items():
            if k % d == 0:
                for j, buf, i in members:
                    latched[j] = buf[i]

    def read(self) -> list[Any]:
        return [values[j] for values, j in self.sources]

    def saved(self) -> list[Any]:
        """The latched values (part of a saved FMU state: a restore must bring them back too)."""
        return list(self._latched)

    def restore(self, values: list[Any]) -> None:
        self._latched[:] = values
