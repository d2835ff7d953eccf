"""Connections compiled onto buffers, and their generated straight-line code
(docs/architecture.md#a-generated-phase)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from orchestrator.engine.codegen import GeneratedCode, comment
from orchestrator.engine.runtime import UnitRuntime
from orchestrator.model.system import LoadedSystem, ResolvedConnection

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


@dataclass
class Transfer:
    """One connection compiled onto buffers: target[ti] = factor * source[si] + offset."""

    source: UnitRuntime
    source_buffer: Any
    source_index: int
    target: UnitRuntime
    target_buffer: Any
    target_index: int
    factor: float
    offset: float
    period: int  # transfer when the step counter is a multiple of this (libcosim: lcm of decimations)
    linear: bool
    connection: ResolvedConnection
    history: list[tuple[int, float]] = field(default_factory=list)
    bias: float = 0.0  # a scenario's "bias" action on the target input

    def apply(self, k: int | None = None) -> None:
        """Move the value (``k``, the step index the transfer happens at, matters to a sum only)."""
        value = self.source_buffer[self.source_index]
        if self.linear:
            # offset and bias added as one number, as the generated transfer does (_transfer_lines)
            value = value * self.factor + (self.offset + self.bias)
        self.target_buffer[self.target_index] = value

    def set_bias(self, bias: float) -> None:
        self.bias = bias
        self.linear = self.factor != 1.0 or self.offset != 0.0 or bias != 0.0


class SumTransfer:
    """An input fed by a sum of outputs (OSP ``Sum``), with libcosim's function timing: each
    source is latched when it and the target are both at a step boundary (lcm of their
    decimations); the sum reaches the target at the target's step boundaries."""

    linear = True

    def __init__(self, execution: Execution, sources: list[tuple[UnitRuntime, Any, int, float, float]],
                 target: UnitRuntime, target_buffer: Any, target_index: int, connection: Any) -> None:
        self.execution = execution
        self.sources = sources
        self.target = target
        self.target_buffer = target_buffer
        self.target_index = target_index
        self.connection = connection
        self.period = target.decimation
        self._periods = [math.lcm(src.decimation, target.decimation) for src, *_ in sources]
        self._latched = [0.0] * len(sources)
        self.history: list[tuple[int, float]] = []

    def apply(self, k: int | None = None) -> None:
        """Latch the due sources and pass the sum on; ``k`` the step index the transfer happens
        at (default: the execution's current one)."""
        if k is None:
            k = self.execution.step_index
        for i, ((_, buf, index, factor, offset), period) in enumerate(zip(self.sources, self._periods, strict=True)):
            if k % period == 0:
                self._latched[i] = buf[index] * factor + offset
        self.target_buffer[self.target_index] = sum(self._latched)


def _transfer_lines(transfers: list, bind: Callable[[Any, str], str], after: str = "k") -> list[str]:
    """Generated assignments doing ``transfer.apply(after)`` for each transfer (``after``: the
    expression of the step index the transfers happen at, which a sum's latching reads).

    Plain copies between consecutive slots of the same two buffers become one memoryview
    slice copy (a memcpy): outputs are ordered by how often they are read and inputs grouped
    by how often they are written, so a unit's outputs to another unit mostly lie in a row.
    """
    lines = []
    plain: dict[tuple[int, int], list[Transfer]] = {}
    for tr in transfers:
        if not isinstance(tr, Transfer):
            total = tr.connection
            lines.append(f"    {bind(tr, f'{tr.target.name}_{total.target_variable}_sum')}.apply({after})"
                         f"  # {comment(f'{tr.target.name}.{total.target_variable}')} = a sum of outputs")
        elif tr.linear:
            value = f"{_values(tr.source, tr.source_buffer, bind)}[{tr.source_index}] * {tr.factor!r} + " \
                    f"{tr.offset + tr.bias!r}"
            lines.append(f"    {_values(tr.target, tr.target_buffer, bind)}[{tr.target_index}] = {value}"
                         f"  # {_names(tr)}")
        else:
            plain.setdefault((id(tr.source_buffer), id(tr.target_buffer)), []).append(tr)
    for group in plain.values():
        group.sort(key=lambda tr: tr.source_index)
        runs: list[list[Transfer]] = []
        for tr in group:
            last = runs[-1][-1] if runs else None
            if last is not None and tr.source_index == last.source_index + 1 \
                    and tr.target_index == last.target_index + 1:
                runs[-1].append(tr)
            else:
                runs.append([tr])
        for run in runs:
            first = run[0]
            src, dst = first.source_buffer, first.target_buffer
            if len(run) > 1 and src._type_ is dst._type_:
                a, b = first.source_index, first.target_index
                n = len(run)
                # views of just the two runs, made once: copying between them costs 40 ns, where
                # slicing both views at each copy costs 110
                target = bind(_view(dst)[b:b + n], f"{first.target.labels[id(dst)]}_{b}_to_{b + n}")
                source = bind(_view(src)[a:a + n], f"{first.source.labels[id(src)]}_{a}_to_{a + n}")
                lines.append(f"    {target}[:] = {source}  # {_names(first)} .. {_names(run[-1])}")
                continue
            for tr in run:
                lines.append(f"    {_values(tr.target, tr.target_buffer, bind)}[{tr.target_index}] = "
                             f"{_values(tr.source, tr.source_buffer, bind)}[{tr.source_index}]  # {_names(tr)}")
    return lines


def _values(rt: UnitRuntime, values: Any, bind: Callable[[Any, str], str]) -> str:
    """The generated code's name of one of ``rt``'s buffers (given by its values)."""
    return bind(values, rt.labels.get(id(values), f"{rt.name}_values"))


def _names(tr: Transfer) -> str:
    c = tr.connection
    return comment(f"{c.source}.{c.source_variable} -> {c.target}.{c.target_variable}")


def _view(values: Any) -> memoryview:
    return memoryview(values).cast("B").cast(values._type_._type_)


def compile_transfers(transfers: list, dump: Callable[[str, str, dict[str, Any]], None] | None = None,
                      ) -> Callable[[int], None]:
    """A function ``transfer(k)`` doing ``transfer.apply(k)`` for each transfer, as generated
    straight-line code with the buffers bound as default arguments (locals)."""
    code = GeneratedCode("transfer", dump)
    return code.function("transfer", ["k"], _transfer_lines(transfers, code.bind))


def _apply_each(transfers: list) -> Callable[[int], None]:
    """The transfers one after the other through :meth:`Transfer.apply` (no generated code)."""
    def transfer(k: int) -> None:
        for tr in transfers:
            tr.apply(k)

    return transfer


def connection_periods(system: LoadedSystem) -> tuple[dict[str, dict[str, int]], dict[str, dict[str, set[int]]]]:
    """Per unit, how often (base steps, libcosim's transfer rule) the master writes each input
    (0: never, unconnected) and the periods at which connections read each output."""
    units = system.units
    writes: dict[str, dict[str, int]] = {name: {} for name in units}
    reads: dict[str, dict[str, set[int]]] = {name: {} for name in units}
    links = [(c.source, c.source_variable, c.target, c.target_variable, None) for c in system.connections]
    links += [(inst, var, total.target, total.target_variable, units[total.target].decimation)
              for total in system.sums for inst, var, _factor, _offset in total.sources]
    for source, output, target, input_, written_every in links:
        period = math.lcm(units[source].decimation, units[target].decimation)
        # a Sum reaches its target at every step of the target, whatever its sources' rates
        writes[target][input_] = period if written_every is None else written_every
        reads[source].setdefault(output, set()).add(period)
    for name, unit in units.items():
        for var in unit.variables.values():
            if var.causality == "input":
                writes[name].setdefault(var.name, 0)
    return writes, reads
