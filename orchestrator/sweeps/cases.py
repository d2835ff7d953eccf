"""A sweep's cases as a lazy sequence: made when read, never all at once.

A sweep of 10^6 cases used to make every case (its id is a hash of its values), every task and
every future before the first one ran: minutes and a gigabyte. :class:`CaseList` has the
length at once and makes case ``i`` from ``i`` alone (the grid's mixed radix, seeds
innermost), so the runner can stream the cases to the workers and the table can be written
by iterating again. See docs/architecture.md (scenarios and results) and
:mod:`orchestrator.sweeps.run`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Sequence
from typing import Any, overload


class CaseList(Sequence):
    """Every case of ``spec`` (a ``SweepSpec``) in the order of its ``cases()``; ``make(index,
    parameters)`` makes one case (the spec's ``Case`` with its ``case_id``: passed in, so that this
    module imports nothing of the spec's)."""

    def __init__(self, spec: Any, make: Callable[[int, dict[str, Any]], Any]) -> None:
        self.spec = spec
        self.make = make
        self._axes = [axis.points for axis in spec.axes]
        self._seeds = spec.seeds.values if spec.seeds else (None,)
        self._count = spec.case_count()

    def __len__(self) -> int:
        return self._count

    def _case(self, index: int, combo: tuple[Any, ...], seed: Any) -> Any:
        params: dict[str, Any] = {}
        for axis, point in zip(self.spec.axes, combo, strict=True):
            params.update(zip(axis.parameters, point, strict=True))
        if self.spec.seeds is not None:
            params[self.spec.seeds.parameter] = seed
        return self.make(index, params)

    def _combo(self, k: int) -> tuple[Any, ...]:
        if self.spec.combination == "zip":
            return tuple(points[k] for points in self._axes)
        combo = []
        for points in reversed(self._axes):  # the last axis varies fastest, as in itertools.product
            k, i = divmod(k, len(points))
            combo.append(points[i])
        return tuple(reversed(combo))

    @overload
    def __getitem__(self, index: int) -> Any: ...
    @overload
    def __getitem__(self, index: slice) -> list[Any]: ...

    def __getitem__(self, index: int | slice) -> Any:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._count))]
        if index < 0:
            index += self._count
        if not 0 <= index < self._count:
            raise IndexError(index)
        combo_index, seed_index = divmod(index, len(self._seeds))
        return self._case(index, self._combo(combo_index), self._seeds[seed_index])

    def __iter__(self) -> Iterator[Any]:
        if not self._axes:
            combos: Any = iter([()])
        elif self.spec.combination == "zip":
            combos = zip(*self._axes, strict=True)
        else:
            combos = itertools.product(*self._axes)
        index = 0
        for combo in combos:
            for seed in self._seeds:
                yield self._case(index, combo, seed)
                index += 1
