"""What a run shows at a base step: each unit's values from its last step completed at or
before that step, as libcosim's last-value observer reports them (see docs/architecture.md).

A unit stepping every d base steps holds, between its step boundaries, the outputs of the
step it has already taken to its next boundary: read at base step k they would be up to d - 1
base steps early. A reader latches them at the unit's boundaries instead.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from orchestrator.master import Execution


def unit_period(execution: Execution, instance: str) -> int:
    """Base steps between the completed steps of a unit (1 under a variable-step algorithm,
    where every unit takes every macro step)."""
    if getattr(execution.algorithm, "variable_step", False):
        return 1
    return max(1, int(execution.by_name[instance].decimation))


class AlignedValues:
    """Values of ``(buffer, index)`` slots latched at their units' step boundaries.

    ``slots`` holds (instance, buffer, index); :meth:`latch` at base step k refreshes the slots
    of every unit whose step ends at k, and must be called at every multiple of
    :attr:`cadence` (:meth:`read_every` tells a sampler of every n steps how often that is).
    """

    def __init__(self, execution: Execution, slots: list[tuple[str, Any, int]]) -> None:
        self.values: list[Any] = [buf[i] for _, buf, i in slots]
        groups: dict[int, list[tuple[int, Any, int]]] = {}
        for pos, (instance, buf, i) in enumerate(slots):
            groups.setdefault(unit_period(execution, instance), []).append((pos, buf, i))
        self.periods = {pos: d for d, members in groups.items() for pos, _, _ in members}
        self._groups = sorted(groups.items())

    def latched_periods(self, every: int) -> list[int]:
        """The unit periods that a sampler reading every ``every`` base steps must latch between
        its reads (a period dividing ``every`` is at a boundary at each read)."""
        return [d for d, _ in self._groups if every % d]

    def cadence(self, every: int) -> int:
        """How often (base steps) :meth:`latch` must run for rows every ``every`` base steps."""
        return math.gcd(every, *self.latched_periods(every))

    def latch(self, k: int) -> list[Any]:
        values = self.values
        for d, members in self._groups:
            if k % d == 0:
                for pos, buf, i in members:
                    values[pos] = buf[i]
        return values
