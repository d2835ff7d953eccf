"""The co-simulation master: execution, algorithms, observers and manipulators apart.

As in libcosim, the :class:`Execution` owns the unit instances and the clock; an
:class:`Algorithm` decides which unit steps when and how values move; observers
(recording) and manipulators (scenario events) plug in without touching either.

Time is an integer count of base steps, so a unit's step boundaries are exact.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from orchestrator.engine.capabilities import (
    Algorithm,
    Batched,
    BondResiduals,
    ChecksFinite,
    InlineObserver,
    InlineStep,
    Manipulator,
    Observer,
    Recompiles,
    Scheduled,
    periodic,
    steps_combined,
    steps_variably,
)
from orchestrator.engine.codegen import (
    GET_FAILED,
    NON_FINITE,
    SET_FAILED,
    GeneratedCode,
    failure_text,
    identifier,
    step_failed,
)
from orchestrator.errors import SimulationError
from orchestrator.model.system import LoadedSystem, ResolvedConnection, UnitInstance
from orchestrator.slaves.fmi import C_TYPES, FMI_WARNING, Buffer, FmiCallError, LogRecord, SlaveInstance

_FMI_TYPES = ("Real", "Integer", "Boolean")


@dataclass
class UnitStats:
    steps: int = 0
    seconds: float = 0.0
    max_step_seconds: float = 0.0


class UnitRuntime:
    """One unit in a running execution: its slave, value buffers and bound FMI calls."""

    def __init__(self, unit: UnitInstance, slave: SlaveInstance, input_periods: dict[str, int] | None = None,
                 output_periods: dict[str, set[int]] | None = None) -> None:
        """``input_periods``: how often (in base steps) the master writes each input, 0 for never
        (unconnected: only start values and scenario actions). Inputs are grouped by it into
        one buffer each, so that a group written less often than the unit steps can be left
        unsent while it holds what the unit already has.

        ``output_periods``: how often (in base steps) each output is read, one period per reader
        (absent: nothing reads it); connections are known here, observers and events add
        theirs through :meth:`Execution.expose`. An output buffer is ordered by it, so that the
        outputs read after every step are one contiguous slice, fetched alone when nothing
        reads the others (every value fetched costs a PythonFMU unit about 0.05 us).

        The outputs read after every step come last in their buffer, and the inputs written
        at every step follow them in the same block of memory: what an observer samples after
        every step (the energy monitor's bond values) is then one contiguous run per unit."""
        self.unit = unit
        self.name = unit.name
        self.slave = slave
        self.decimation = unit.decimation
        self.stats = UnitStats()
        self.outputs: dict[str, Buffer] = {}
        self.inputs: dict[tuple[str, int], Buffer] = {}
        self.out_index: dict[str, tuple[Buffer, int]] = {}
        self.in_index: dict[str, tuple[Buffer, int]] = {}
        self._out_names: dict[str, list[str]] = {}
        if steps_combined(slave):
            # a unit in another process moves whole buffers, one per type, in each round trip
            input_periods = output_periods = None
        in_periods = input_periods or {}
        self.read_periods: dict[str, set[int]] = {k: set(v) for k, v in (output_periods or {}).items()}
        dec = self.decimation

        def output_order(v: Any) -> tuple[int, int]:
            period = min(self.read_periods.get(v.name) or {0})
            return (2, 0) if 0 < period <= dec else (1, period) if period else (0, 0)

        for type_name in _FMI_TYPES:
            outs = sorted((v for v in unit.variables.values() if v.causality == "output" and v.type_name == type_name),
                          key=output_order)
            groups: dict[int, list] = {}
            for v in unit.variables.values():
                if v.causality == "input" and v.type_name == type_name:
                    groups.setdefault(in_periods.get(v.name, dec), []).append(v)
            # the outputs and the inputs written every step in one block (see above)
            block = (C_TYPES[type_name] * (len(outs) + len(groups.get(dec, []))))()
            kind = type_name.lower()
            if outs:
                buf = Buffer(type_name, [v.vr for v in outs], storage=block, label=f"{self.name}_outputs_{kind}")
                self.outputs[type_name] = buf
                self._out_names[type_name] = [v.name for v in outs]
                for i, v in enumerate(outs):
                    self.out_index[v.name] = (buf, i)
            for period, ins in sorted(groups.items(), key=lambda item: (item[0] != dec, item[0])):
                storage = dict(storage=block, offset=len(outs)) if period == dec else {}
                written = "" if period == dec else "_unconnected" if period == 0 else f"_every_{period}_steps"
                buf = Buffer(type_name, [v.vr for v in ins], label=f"{self.name}_inputs_{kind}{written}", **storage)
                self.inputs[(type_name, period)] = buf
                for i, v in enumerate(ins):
                    self.in_index[v.name] = (buf, i)
                    value = unit.start_values.get(v.name, v.start)
                    buf.values[i] = _as_c_value(type_name, value)
        # An input buffer written less often than the unit steps changes only at its transfers
        # (known from the schedule) or by a scenario action (counted by the execution): the
        # count of actions at this unit's last send, None when its inputs are unknown (an
        # FMU-state restore, initialisation).
        self.sent_at_manipulation: list[int | None] = [None]
        self.real_out = self.outputs.get("Real")
        self.slow_periods: list[int] = []
        self._get_calls: list = []
        self._get_calls_frequent: list = []
        self._set_calls: list = []
        self._get_buffers: list = []
        self._get_slices: list[tuple[Buffer, int, int]] = []
        self._get_slices_frequent: list[tuple[Buffer, int, int]] = []
        self._do_step = None
        # generated code's names of the buffers' values, for transfers that hold only those
        self.labels = {id(b.values): b.label for b in (*self.outputs.values(), *self.inputs.values())}

    def _slices(self, every_step: bool) -> list[tuple[Buffer, int, int]]:
        """Per output buffer, the smallest contiguous slice holding what is read (after every
        step of this unit: a reader at most one step apart)."""
        out = []
        for type_name, buf in self.outputs.items():
            read = [i for i, name in enumerate(self._out_names[type_name]) if self.read_periods.get(name)
                    and (not every_step or min(self.read_periods[name]) <= self.decimation)]
            if read:
                out.append((buf, min(read), max(read) + 1))
        return out

    def reads_after_step_at(self, phase: int) -> bool:
        """Whether a slower reader reads before this unit's step starting at ``phase`` ends."""
        end = phase + self.decimation
        return any(end // p * p > phase for p in self.slow_periods)

    def bind(self, everything: bool = False) -> None:
        """Bind the hot-path FMI calls (after instantiation, when the component pointer exists).

        ``everything`` fetches every output (initialisation); otherwise only what a connection,
        an observer or an event reads: every batched get costs a PythonFMU call.
        """
        self.slow_periods = sorted({p for periods in self.read_periods.values() for p in periods
                                    if p > self.decimation})
        if everything or steps_combined(self.slave):
            self._get_slices = [(b, 0, len(b.vrs)) for b in self.outputs.values()]
            self._get_slices_frequent = self._get_slices
        else:
            self._get_slices = self._slices(every_step=False)
            self._get_slices_frequent = self._slices(every_step=True)
        self._get_buffers = [b for b, _, _ in self._get_slices]
        self._get_calls = [self.slave.bind_get(*piece) for piece in self._get_slices]
        self._get_calls_frequent = [self.slave.bind_get(*piece) for piece in self._get_slices_frequent]
        self._set_calls = [self.slave.bind_set(b) for b in self.inputs.values()]
        if steps_combined(self.slave):
            # A unit in another process: inputs, doStep and outputs travel in one round trip.
            slave, ins, outs = self.slave, list(self.inputs.values()), self._get_buffers
            self._do_step = lambda t, h: slave.step_with_io(t, h, ins, outs)
            self._set_calls_in_step: list = []
            self._get_calls_in_step: list = []
        else:
            self._do_step = self.slave.bind_do_step()
            self._set_calls_in_step = self._set_calls
            self._get_calls_in_step = self._get_calls

    def forget_sent_inputs(self) -> None:
        """The unit's inputs may differ from what was last sent (its FMU state was restored)."""
        self.sent_at_manipulation[0] = None

    def set_inputs(self) -> None:
        self.forget_sent_inputs()
        for call in self._set_calls:
            status = call()
            if status > FMI_WARNING or status < 0:
                raise FmiCallError("fmi2Set*", status)

    def get_outputs(self) -> None:
        for call in self._get_calls:
            status = call()
            if status > FMI_WARNING or status < 0:
                raise FmiCallError("fmi2Get*", status)

    def step(self, t: float, h: float) -> int:
        """Set inputs, step, get outputs; returns the doStep status."""
        start = _time.perf_counter()
        for call in self._set_calls_in_step:
            if call() > FMI_WARNING:
                return SET_FAILED
        status = self._do_step(t, h)
        if 0 <= status <= FMI_WARNING:
            for call in self._get_calls_in_step:
                if call() > FMI_WARNING:
                    return GET_FAILED
        spent = _time.perf_counter() - start
        stats = self.stats
        stats.steps += 1
        stats.seconds += spent
        if spent > stats.max_step_seconds:
            stats.max_step_seconds = spent
        return status

    def first_non_finite_output(self) -> str | None:
        buf = self.real_out
        if buf is None:
            return None
        total = sum(buf.view)
        if total - total == 0.0:
            return None
        names = [v.name for v in self.unit.variables.values() if v.causality == "output" and v.type_name == "Real"]
        for name, value in zip(names, buf.values, strict=True):
            if not math.isfinite(value):
                return name
        return None


def _unknown(message: str, name: str, known: Iterable[str], expected: str, prefix: str = "") -> Exception:
    """An :class:`InputError` for an unknown ``name``, with the known names closest to it."""
    import difflib

    from orchestrator.errors import InputError

    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
    hint = f" (closest: {', '.join(prefix + c for c in close)})" if close else ""
    return InputError(message + hint, expected=expected)


def _as_c_value(type_name: str, value: Any) -> Any:
    if value is None:
        return 0
    if type_name == "Real":
        return float(value)
    if type_name == "Boolean":
        return 1 if value in (True, 1, "true", "1") else 0
    out = int(value)
    if not -(2**31) <= out < 2**31:
        # a C int would keep the low 32 bits: the unit would see another value than was asked
        raise SimulationError(f"value {value!r} is beyond the 32-bit range of an Integer input")
    return out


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
                         f"  # {tr.target.name}.{total.target_variable} = a sum of outputs")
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
    return f"{c.source}.{c.source_variable} -> {c.target}.{c.target_variable}"


def _view(values: Any) -> memoryview:
    return memoryview(values).cast("B").cast(values._type_._type_)


def compile_transfers(transfers: list, dump: Callable[[str, str, dict[str, Any]], None] | None = None,
                      ) -> Callable[[int], None]:
    """A function ``transfer(k)`` doing ``transfer.apply(k)`` for each transfer, as generated
    straight-line code with the buffers bound as default arguments (locals)."""
    code = GeneratedCode("transfer", dump)
    return code.function("transfer", ["k"], _transfer_lines(transfers, code.bind))


def _return_failure(index: int, status: str) -> str:
    return f"return ({index}, {status})"


def _apply_each(transfers: list) -> Callable[[int], None]:
    """The transfers one after the other through :meth:`Transfer.apply` (no generated code)."""
    def transfer(k: int) -> None:
        for tr in transfers:
            tr.apply(k)

    return transfer


class JacobiAlgorithm:
    """libcosim's fixed-step algorithm: every due unit steps from the same held inputs; a unit's
    outputs pass on when source and target have both completed a step (lcm of their decimations).

    With ``extrapolate`` the held value is replaced by a linear extrapolation of the last two
    transferred samples to the midpoint of the target's coming step.

    Without extrapolation the base steps repeat with the period L (lcm of all decimations):
    each distinct phase of that cycle runs as one generated straight-line function (the due
    units' set/doStep/get calls, their timing, the finite check of what was fetched, the due
    transfers).
    ``compiled=False``, or an execution made with ``codegen=False``, keeps the plain loop, the
    reference the generated code is tested against (``cranesim run --no-codegen``).
    """

    name = "jacobi"
    max_cycle = 10_000  # longer cycles (odd decimations) run the plain loop
    max_batch_cycle = 100  # the most base steps unrolled into one function of a batched run

    def __init__(self, extrapolate: bool = False, compiled: bool = True) -> None:
        self.extrapolate = extrapolate
        self.compiled = compiled and not extrapolate
        self.checks_finite = False
        if extrapolate:
            self.name = "jacobi-extrapolated"

    def prepare(self, execution: Execution) -> None:
        self._by_period: dict[int, list[Transfer]] = {}
        for tr in execution.transfers:
            self._by_period.setdefault(tr.period, []).append(tr)
        self._periods = sorted(self._by_period)
        self._extrapolated = [tr for tr in execution.transfers
                              if isinstance(tr, Transfer) and tr.connection.type_name == "Real"] \
            if self.extrapolate else []
        self._execution = execution
        self.recompile()

    def recompile(self) -> None:
        """Regenerate after transfers or bound calls changed (biases, resets, newly exposed outputs)."""
        execution = self._execution
        generate = self.compiled and execution.codegen
        # One generated function per period: straight-line assignments between the buffers
        # cost a third of calling Transfer.apply per connection.
        self._compiled = {period: compile_transfers(trs, execution.dump_generated) if execution.codegen
                          else _apply_each(trs) for period, trs in self._by_period.items()}
        self._phases: list[Callable[[float], Any]] | None = None
        self._cycle = 0
        if generate:
            cycle = 1
            for rt in self._execution.runtimes:
                for n in [rt.decimation] + rt.slow_periods:
                    cycle = math.lcm(cycle, n)
            for n in self._periods:
                cycle = math.lcm(cycle, n)
            self._cycle = cycle if cycle <= self.max_cycle else 0
        self.checks_finite = self._cycle > 0

    def _phase_plan(self, j: int) -> tuple[tuple[int, ...], tuple[int, ...], tuple, tuple]:
        """What phase ``j`` of the cycle does: (due units, transfer periods, units whose slower
        readers read after this step, held input groups the schedule sends)."""
        runtimes = self._execution.runtimes
        due = tuple(i for i, u in enumerate(runtimes) if j % u.decimation == 0)
        periods = tuple(p for p in self._periods if (j + 1) % p == 0)
        slow_reads = tuple(i for i in due if runtimes[i].reads_after_step_at(j))
        # the held input groups that the schedule sends in this phase (see _unit_step_parts)
        held_sends = tuple((i, key) for i in due for key in runtimes[i].inputs if key[1] and j % key[1] == 0)
        return due, periods, slow_reads, held_sends

    def _build_phases(self) -> list[Callable[[float], Any]]:
        by_signature: dict[tuple, Callable[[float], Any]] = {}
        phases = []
        for j in range(self._cycle):
            signature = self._phase_plan(j)
            if signature not in by_signature:
                # one base step: returns None, or (unit index, status) for a failed FMI call
                # (SET_FAILED, GET_FAILED, else the doStep status) or a non-finite output (NON_FINITE)
                code = GeneratedCode("phase", self._execution.dump_generated, perf=_time.perf_counter)
                by_signature[signature] = code.function("phase", ["t", "k"],
                                                        self.phase_lines(self._execution, j, code.bind))
            phases.append(by_signature[signature])
        return phases

    def batch_cycle(self) -> int:
        """Base steps in the cycle that :meth:`phase_lines` generates one by one (0: none; the
        execution then steps one base step at a time)."""
        return self._cycle if self._cycle <= self.max_batch_cycle else 0

    def phase_lines(self, execution: Execution, j: int, bind: Callable[[Any, str], str],
                    fail: Callable[[int, str], str] = _return_failure,
                    local_stats: list[tuple[str, str, str]] | None = None, batched: bool = False) -> list[str]:
        """Phase ``j`` of the cycle as lines of a generated function (with ``t`` its start time):
        the body of a per-step phase function, or with ``batched`` one phase of an execution's
        batch; see :func:`_due_units_code` for the arguments.

        No scenario action happens while a batch runs: the held inputs that one may have
        changed are sent in the cycle's first phase (where every unit is due), and left alone
        in the others."""
        due, periods = self._phase_plan(j)[:2]
        held_checks = not batched or j == 0
        # the phase's first base step: ``k`` of a per-step phase function, k + j in a batch
        first = f"k + {j}" if batched and j else "k"
        lines = _due_units_code(execution, due, bind, j, fail, local_stats, held_checks, first) if due else []
        transfers = _transfer_lines([tr for p in periods for tr in self._by_period[p]], bind, f"k + {j + 1}"
                                    if batched else "k + 1")
        if transfers:
            lines.append(f"    # the transfers due after this step (periods {', '.join(map(str, periods))})")
        return lines + transfers

    def step(self, execution: Execution) -> int:
        """One base step from ``execution.step_index``; returns 1, the base steps taken."""
        k = execution.step_index
        t = execution.time_at(k)
        if self._cycle:
            phases = self._phases
            if phases is None:
                phases = self._phases = self._build_phases()
            failed = phases[k % self._cycle](t, k)
            if failed is not None:
                self.step_failed(execution, k, *failed)
            return 1
        for unit in execution.runtimes:
            if k % unit.decimation == 0:
                if self._extrapolated:
                    self._extrapolate_into(unit, k, unit.decimation)
                status = unit.step(t, execution.time_at(k + unit.decimation) - t)
                if step_failed(status):
                    execution.fail_step(unit, status, t)
        k += 1
        for period in self._periods:
            if k % period == 0:
                if not self._extrapolated:
                    self._compiled[period](k)
                    continue
                for tr in self._by_period[period]:
                    tr.apply(k)
                    tr.history.append((k, tr.target_buffer[tr.target_index]))
                    if len(tr.history) > 2:
                        del tr.history[0]
        return 1

    def step_failed(self, execution: Execution, k: int, index: int, status: int | None) -> None:
        """Raise for what a generated phase reported at base step ``k`` (the execution's step
        index is k): ``status`` NON_FINITE for a non-finite output, else the failed call's (see
        :meth:`_build_phases`)."""
        rt = execution.runtimes[index]
        t = execution.time_at(k)
        if status is NON_FINITE:
            execution.reached(k + 1)  # the step completed, with outputs that are not finite
            end = execution.time_at(k + rt.decimation)
            execution.raise_non_finite(rt, end)
            # finite values whose sum overflows: near 1e308, no physical quantity in SI
            raise SimulationError(f"outputs beyond the floating-point range at t={end:g} s", instance=rt.name,
                                  time=end)
        execution.reached(k)  # the step did not complete
        execution.fail_step(rt, status, t)

    def _extrapolate_into(self, unit: UnitRuntime, k: int, decimation: int) -> None:
        for tr in self._extrapolated:
            if tr.target is not unit or len(tr.history) < 2:
                continue
            (k0, v0), (k1, v1) = tr.history
            midpoint = k + 0.5 * decimation
            tr.target_buffer[tr.target_index] = v1 + (v1 - v0) * (midpoint - k1) / (k1 - k0)


def _unit_step_parts(rt: UnitRuntime, i: int, h: str, bind: Callable[[Any, str], str], phase: int,
                     execution: Execution, fail: Callable[[int, str], str],
                     held_checks: bool = True) -> tuple[list[str], list[str], list[str]]:
    """A unit's step as (what the master decides before, the unit's calls, what the master
    checks after): see :func:`_due_units_code`. Without ``held_checks`` the held input groups
    are not sent at all (a batched run's phases after its first: no action can have changed
    them since)."""
    slave = rt.slave
    name = rt.name
    inline = isinstance(slave, InlineStep) and rt._set_calls_in_step is rt._set_calls
    before: list[str] = []
    calls: list[str] = [f"    # {name}: " + ("set inputs, doStep, get outputs, inlined (the Python slave object)"
                                             if inline else "set inputs, doStep, get outputs")]
    after: list[str] = []
    finite = f"    if total - total != 0.0: {fail(i, 'NON_FINITE')}"  # NaN or Inf anywhere makes the sum so
    # an isolated unit moves its values inside its step call: no separate set/get calls then
    set_buffers = list(rt.inputs.values()) if rt._set_calls_in_step else []
    # Outputs read only by slower connections are fetched only when one of them reads next,
    # at the end of this unit step.
    get_slices, get_calls = (rt._get_slices, rt._get_calls) if rt.reads_after_step_at(phase) else \
        (rt._get_slices_frequent, rt._get_calls_frequent)
    if not rt._get_calls_in_step:
        get_slices, get_calls = [], []
        if steps_combined(slave) and rt.real_out is not None:
            # an isolated unit's outputs came back with its step call: checked all the same
            fetched = bind(rt.real_out.view, f"{rt.real_out.label}_view")
            after += [f"    # {name}: are its outputs finite?", f"    total = sum({fetched})", finite]
    keys = list(rt.inputs) if set_buffers else []
    acted = f"{identifier(name)}_acted"
    for (_type, period), buffer, call in zip(keys, set_buffers, rt._set_calls_in_step, strict=True):
        code = slave.inline_set(buffer, bind) if inline else None
        code = code if code is not None else \
            [f"    if {bind(call, f'{name}_set_{buffer.label[len(name) + 8:]}')}() > FMI_WARNING: "
             f"{fail(i, 'SET_FAILED')}"]
        if period != rt.decimation and not (period and phase % period == 0):
            # Held since this unit's last step (a slower source between its transfers, or no
            # connection): sent only if a scenario action may have changed it since.
            if not held_checks:
                continue
            if not before:
                count, seen = bind(execution, "execution"), bind(rt.sent_at_manipulation, f"{name}_sent_at")
                before += [f"    # {name}: has a scenario action come since its held inputs were last sent?",
                           f"    {acted} = {count}.manipulations != {seen}[0]",
                           f"    if {acted}: {seen}[0] = {count}.manipulations"]
            code = [f"    if {acted}:"] + ["    " + line for line in code]
        calls += code
    if inline:
        calls += slave.inline_step(bind, h, i, fail)
    else:
        calls += [f"    st = {bind(rt._do_step, f'{name}_do_step')}(t, {h})",
                  f"    if st > FMI_WARNING or st < 0: {fail(i, 'st')}"]
    for n, (piece, call) in enumerate(zip(get_slices, get_calls, strict=True)):
        buffer, start, stop = piece
        kept = f"{identifier(name)}_got_{n}" if buffer.type_name == "Real" else None
        code = slave.inline_get(*piece, bind, kept) if inline else None
        if code is not None and kept is not None:
            # the values the slave handed over, still as Python floats: summing them costs
            # 2/3 of summing the buffer
            total = kept if stop - start == 1 else f"sum({kept})"
            after += [f"    # {name}: are its outputs finite?", f"    total = {total}", finite]
            calls += code
            continue
        got = bind(call, f"{name}_get_{buffer.label[len(name) + 9:]}_{start}_to_{stop}")
        calls += code if code is not None else [f"    if {got}() > FMI_WARNING: {fail(i, 'GET_FAILED')}"]
        if buffer.type_name == "Real":
            fetched = bind(buffer.view[start:stop], f"{buffer.label}_{start}_to_{stop}")
            after += [f"    # {name}: are its outputs finite?", f"    total = sum({fetched})", finite]
    return before, calls, after


def _due_units_code(execution: Execution, due: list[int] | tuple[int, ...], bind: Callable[[Any, str], str],
                    phase: int, fail: Callable[[int, str], str] = _return_failure,
                    local_stats: list[tuple[str, str, str]] | None = None, held_checks: bool = True,
                    first: str = "k") -> list[str]:
    """The steps of the units due in a phase: the master decides what to send, then the
    units' calls (set inputs, doStep, get outputs; inlined where the slave can) run back to
    back, each timed as its unit's between two clock readings, then the master checks what
    came back. Only a unit's own calls lie inside its window; the time outside the windows
    is the master's, as in :meth:`UnitRuntime.step`. Jacobi units step from held inputs, so
    one unit's outputs are checked after the others have stepped; the step that produced a
    non-finite output is still the one reported (a failed call ends the step at once, and
    the units timed before it in that step go uncounted).

    ``fail(unit index, status)`` is the statement ending the step on a failure; with
    ``local_stats`` (per unit, names of the step count, seconds and longest step) the
    statistics accumulate in locals of the generated function instead of the unit's
    :class:`UnitStats`; ``held_checks``: see :func:`_unit_step_parts`; ``first``: the expression of
    the phase's base step index (a unit's step is the difference of the clock's readings at
    its ends, see :meth:`Execution.time_at`)."""
    runtimes = execution.runtimes
    ends = [execution.clock_expression(f"{first} + {runtimes[i].decimation}") for i in due]
    parts = [_unit_step_parts(runtimes[i], i, f"{end} - t", bind, phase, execution, fail, held_checks)
             for i, end in zip(due, ends, strict=True)]
    lines = [line for before, _calls, _after in parts for line in before]
    lines.append("    p0 = perf()  # each unit's calls lie between two clock readings")
    for n, (_before, calls, _after) in enumerate(parts):
        lines += calls + [f"    p{n + 1} = perf()"]
    lines.append("    # the units' statistics: steps, seconds, longest step")
    for n, i in enumerate(due):
        if local_stats is None:
            stats = bind(runtimes[i].stats, f"{runtimes[i].name}_stats")
            steps, seconds, longest = f"{stats}.steps", f"{stats}.seconds", f"{stats}.max_step_seconds"
        else:
            steps, seconds, longest = local_stats[i]
        lines += [f"    spent = p{n + 1} - p{n}", f"    {steps} += 1", f"    {seconds} += spent",
                  f"    if spent > {longest}: {longest} = spent"]
    for _before, _calls, after in parts:
        lines += after
    return lines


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


@dataclass
class EccoParameters:
    """Step-size control on the power-bond energy residual (libcosim's ECCO parameters)."""

    initial_step: float
    min_step: float
    max_step: float
    abs_tolerance: float = 1e-4
    rel_tolerance: float = 1e-4
    safety_factor: float = 0.8
    p_gain: float = 0.2
    i_gain: float = 0.15
    min_change_rate: float = 0.2
    max_change_rate: float = 1.5
    rollback: bool = False  # a step that misses the tolerance is undone (FMU state) and retaken smaller
    max_retries: int = 8  # retakes of one step at most

    def __post_init__(self) -> None:
        # a YAML or Python 0/1 is a yes/no; anything else that is no bool is a mistake
        if not isinstance(self.rollback, bool):
            if not (isinstance(self.rollback, (int, float)) and self.rollback in (0, 1)):
                raise TypeError(f"rollback is {self.rollback!r}, not true or false")
            self.rollback = bool(self.rollback)
        retries = self.max_retries
        if isinstance(retries, bool) or not isinstance(retries, (int, float)) or retries != int(retries) \
                or retries < 0:
            raise TypeError(f"max_retries is {retries!r}, not a whole number >= 0")
        self.max_retries = int(retries)


class EccoAlgorithm:
    """Energy-conservation-based co-simulation (Sadjina et al. 2017): every unit takes the same
    macro step, whose size a PI controller sets from the energy residual of the power bonds in
    the step just taken. Transfers happen after every step (Jacobi).

    The bonds are handed to it, as libcosim's ``add_power_bond`` does: :meth:`add_power_bonds`
    with the run's :class:`orchestrator.observers.energy.EnergyMonitor`, which samples them. Each step
    counts as one step of the execution; ``end_time`` is where it ended (the execution's clock,
    :class:`orchestrator.engine.capabilities.VariableStep`)."""

    name = "ecco"
    variable_step = True

    def __init__(self, params: EccoParameters) -> None:
        if not 0 < params.min_step <= params.initial_step <= params.max_step:
            from orchestrator.errors import InputError

            raise InputError(f"ECCO step limits {params.min_step} <= {params.initial_step} <= {params.max_step} "
                             "do not hold", expected="0 < min_step <= initial_step <= max_step")
        self.params = params
        self.monitor: BondResiduals | None = None
        self.end_time = 0.0
        self.step_size = params.initial_step
        self._previous_error = 0.0
        self.steps = 0
        self.step_sizes: list[float] = []
        self.over_tolerance = 0
        self.over_tolerance_above_min = 0
        self.rejected = 0

    def add_power_bonds(self, monitor: BondResiduals) -> None:
        """The power bonds whose energy residual sets the step, sampled by ``monitor`` (an
        observer of the same execution: it must have seen the step before the one just taken)."""
        self.monitor = monitor

    def prepare(self, execution: Execution) -> None:
        if self.monitor is None or not self.monitor.bonds:
            from orchestrator.errors import InputError

            raise InputError("the ECCO algorithm needs power bonds declared in the system",
                             file=execution.system.file, expected="cs:PowerBond annotations")
        self.end_time = execution.start_time

    def step(self, execution: Execution) -> int:
        """One macro step from ``execution.clock``, retaken smaller with ``rollback`` while it
        misses the tolerance; returns 1 and leaves its end in :attr:`end_time`."""
        t = execution.clock
        p = self.params
        h = min(self.step_size, (execution.stop_time or math.inf) - t)
        retries = 0
        while True:
            saved = [rt.slave.get_state() for rt in execution.runtimes] if p.rollback else None
            for unit in execution.runtimes:
                status = unit.step(t, h)
                if step_failed(status):
                    execution.fail_step(unit, status, t)
            error = self._error(h)
            if saved is None or error <= 1.0 or h <= p.min_step * (1 + 1e-9) or retries >= p.max_retries:
                break
            # Undo the step in every unit and retake it with the step the error asks for.
            for rt, state in zip(execution.runtimes, saved, strict=True):
                rt.slave.set_state(state)
                rt.slave.free_state(state)
                rt.forget_sent_inputs()
                rt.get_outputs()
            retries += 1
            self.rejected += 1
            shrink = max(p.min_change_rate, p.safety_factor * error ** -0.5)
            h = max(p.min_step, h * shrink)
        if saved is not None:
            for rt, state in zip(execution.runtimes, saved, strict=True):
                rt.slave.free_state(state)
        self.end_time = t + h
        after = execution.step_index + 1
        for tr in execution.transfers:
            tr.apply(after)
        self.steps += 1
        self.step_sizes.append(h)
        self.step_size = self._next_step(h, error)
        return 1

    def _error(self, h: float) -> float:
        """RMS over the bonds of the step's energy residual relative to abs + rel * level."""
        p = self.params
        monitor = self.monitor
        # The monitor (an observer) has not seen this step yet: estimate the residual from its latch.
        residuals = monitor.step_residuals(h)
        if not residuals:
            return 0.0
        level = max(residuals)
        scale = p.abs_tolerance + p.rel_tolerance * level
        return math.sqrt(sum((r / scale) ** 2 for r in residuals) / len(residuals))

    def _next_step(self, h: float, error: float) -> float:
        p = self.params
        if error > 1.0:
            # The step just taken missed the tolerance; at the minimum step nothing smaller is allowed.
            self.over_tolerance += 1
            if h > p.min_step * (1 + 1e-9):
                self.over_tolerance_above_min += 1
        if error == 0.0 or self._previous_error == 0.0:
            self._previous_error = error
            return min(max(h, p.min_step), p.max_step)
        gain = p.safety_factor * error ** (-p.i_gain - p.p_gain) * self._previous_error ** p.p_gain
        gain = min(max(gain, p.min_change_rate), p.max_change_rate)
        self._previous_error = error
        return min(max(gain * h, p.min_step), p.max_step)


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


def _clock_of(start: float, base: float) -> tuple[Any, Any, float]:
    """(origin, step, scale) of the clock t(k) = (origin + k * step) / scale: integer
    nanoseconds as in libcosim where start and base step are whole nanoseconds (up to the
    rounding of the product; libcosim truncates the base step, cranesim rounds it: 3e-4 s is
    299999.99999999994 ns as a double), else the plain start + k * base."""
    ns = [x * 1e9 for x in (start, base)]
    whole = [round(x) for x in ns]
    if whole[1] >= 1 and all(abs(x - n) <= max(1e-6, 1e-12 * abs(x)) for x, n in zip(ns, whole, strict=True)):
        return whole[0], whole[1], 1e9
    return start, base, 1.0


@dataclass
class InitReport:
    iterations: int
    converged: bool
    max_change: float
    worst: str | None


class Execution:
    """A running system: instances, clock, algorithm, observers, manipulators."""

    def __init__(self, system: LoadedSystem, algorithm: Algorithm | None = None,
                 observers: Iterable[Observer] = (), manipulators: Iterable[Manipulator] = (),
                 start_time: float | None = None, stop_time: float | None = None,
                 init_max_iterations: int = 50, init_tolerance: float = 1e-12, isolate: bool = False,
                 direct: bool = False, step_timeout: float | None = None, codegen: bool = True,
                 dump_generated: Callable[[str, str, dict[str, Any]], None] | None = None) -> None:
        """``codegen`` False runs the plain interpreted path: no generated phases, batches or
        transfers (``cranesim run --no-codegen``; results are the same bit for bit, tested).
        ``dump_generated`` receives every function the engine generates
        (:class:`orchestrator.engine.codegen.GeneratedDump`, ``--dump-generated DIR``)."""
        if isolate and direct:
            from orchestrator.errors import InputError

            raise InputError("units cannot be both isolated in processes and stepped directly",
                             expected="--isolate or --direct")
        self.system = system
        self.isolate = isolate
        self.direct = direct
        self.step_timeout = step_timeout  # isolated units: see orchestrator.slaves.isolation
        self.codegen = codegen
        self.dump_generated = dump_generated
        self.batches = 0  # batches run (see simulate_until)
        self.algorithm = algorithm or JacobiAlgorithm()
        self.observers = list(observers)
        self.manipulators = list(manipulators)
        self.base_step = system.base_step
        self.start_time = system.structure.start_time if start_time is None else start_time
        self.clock_origin, self.clock_step, self.clock_scale = _clock_of(self.start_time, self.base_step)
        self.stop_time = stop_time if stop_time is not None else system.structure.stop_time
        self.step_index = 0
        self.clock: float | None = None
        self.init_max_iterations = init_max_iterations
        self.init_tolerance = init_tolerance
        self.runtimes: list[UnitRuntime] = []
        self.by_name: dict[str, UnitRuntime] = {}
        self.transfers: list[Transfer] = []
        self.init_report: InitReport | None = None
        # Overrides per unit: (instance, variable) -> [buffer, index, value]; re-applied before every step.
        self.overrides: dict[int, dict[tuple[str, str], list]] = {}
        # counts the scenario actions on inputs: a manipulator can tell whether others acted
        self.manipulations = 0
        self.wall_seconds = 0.0
        self.stop_reason: str | None = None
        self.close_problems: list[str] = []  # what failed while terminate() closed the observers
        self._finite_checks: list = []
        self.algorithm_checks_finite = False
        self._initialized = False
        self._batch: Callable[[int, int], Any] | None = None  # built anew when what it holds changes
        from orchestrator.slaves.unit_log import UnitLog

        self.unit_log = UnitLog(lambda: self.time)  # the units' warnings and errors, with their time

    @property
    def time(self) -> float:
        if self.clock is not None:  # a variable-step algorithm keeps its own clock
            return self.clock
        return (self.clock_origin + self.step_index * self.clock_step) / self.clock_scale

    def time_at(self, k: int) -> float:
        """The time of base step ``k``, read as libcosim reads its clock: integer nanoseconds
        divided by 1e9 (k * 1e-4 and k * 100000 / 1e9 differ in the last bit, which a chaotic
        model such as libcosim's 20-sim crane turns into 1e-7 within two seconds). A unit's step
        is the difference of the readings at its ends. Start and base step that are no whole
        number of nanoseconds keep start + k * base."""
        return (self.clock_origin + k * self.clock_step) / self.clock_scale

    def clock_expression(self, k: str) -> str:
        """:meth:`time_at` as an expression of generated code, ``k`` the step index's expression."""
        return f"(({self.clock_origin!r} + ({k}) * {self.clock_step!r}) / {self.clock_scale!r})"

    # ------------------------------------------------------------------ set-up
    def instantiate(self) -> None:
        from orchestrator.slaves.fmi1 import open_slave

        slave_type: Any = open_slave
        if self.isolate:
            from functools import partial

            from orchestrator.slaves.isolation import RemoteSlave

            slave_type = partial(RemoteSlave, step_timeout=self.step_timeout)
        periods, read_periods = self._connection_periods()
        for unit in self.system.units.values():
            kind = slave_type
            if self.direct:
                from orchestrator.slaves.direct import DirectSlave, is_python_fmu

                if is_python_fmu(unit.unzip_dir):
                    kind = DirectSlave
            slave = kind(unit.model_description, unit.unzip_dir, unit.name, log_sink=self.unit_log)
            runtime = UnitRuntime(unit, slave, periods.get(unit.name), read_periods.get(unit.name))
            self.runtimes.append(runtime)
            self.by_name[unit.name] = runtime
        for unit_rt in self.runtimes:
            try:
                unit_rt.slave.instantiate()
            except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception, a remote one its own
                raise SimulationError(f"could not instantiate: {exc}", instance=unit_rt.name, time=self.start_time,
                                      ) from None
            unit_rt.bind(everything=True)
            self._apply_start_values(unit_rt)
        for conn in self.system.connections:
            src, dst = self.by_name[conn.source], self.by_name[conn.target]
            sbuf, si = src.out_index[conn.source_variable]
            dbuf, di = dst.in_index[conn.target_variable]
            period = math.lcm(src.decimation, dst.decimation)
            linear = conn.factor != 1.0 or conn.offset != 0.0
            self.transfers.append(Transfer(src, sbuf.values, si, dst, dbuf.values, di, conn.factor, conn.offset,
                                           period, linear, conn))
        for total in self.system.sums:
            dst = self.by_name[total.target]
            dbuf, di = dst.in_index[total.target_variable]
            sources = []
            for inst, var, factor, offset in total.sources:
                src = self.by_name[inst]
                sbuf, si = src.out_index[var]
                sources.append((src, sbuf.values, si, factor, offset))
            self.transfers.append(SumTransfer(self, sources, dst, dbuf.values, di, total))

    def _connection_periods(self) -> tuple[dict[str, dict[str, int]], dict[str, dict[str, set[int]]]]:
        """Per unit, how often (base steps, libcosim's transfer rule) the master writes each input
        (0: never, unconnected) and the periods at which connections read each output."""
        units = self.system.units
        writes: dict[str, dict[str, int]] = {name: {} for name in units}
        reads: dict[str, dict[str, set[int]]] = {name: {} for name in units}
        links = [(c.source, c.source_variable, c.target, c.target_variable, None) for c in self.system.connections]
        links += [(inst, var, total.target, total.target_variable, units[total.target].decimation)
                  for total in self.system.sums for inst, var, _factor, _offset in total.sources]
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

    def _apply_start_values(self, rt: UnitRuntime) -> None:
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        strings: tuple[list[int], list[str]] = ([], [])
        for name, value in rt.unit.start_values.items():
            var = rt.unit.variables[name]
            if var.type_name == "String":
                strings[0].append(var.vr)
                strings[1].append(str(value))
                continue
            vrs, vals = by_type.setdefault(var.type_name, ([], []))
            vrs.append(var.vr)
            vals.append(_as_c_value(var.type_name, value))
        try:
            for type_name, (vrs, vals) in by_type.items():
                rt.slave.set_values(type_name, vrs, vals)
            if strings[0]:
                rt.slave.set_string(*strings)
        except FmiCallError as exc:
            raise SimulationError(f"setting start values failed: {exc}; {rt.slave.last_error_message()}",
                                  instance=rt.name, time=self.start_time) from None

    def initialize(self) -> None:
        """Instantiate, set start values, propagate outputs to inputs until consistent, exit init."""
        if not self.runtimes:
            self.instantiate()
        for rt in self.runtimes:
            self._guard(rt, lambda rt=rt: rt.slave.setup_experiment(self.start_time, self.stop_time))
            self._guard(rt, rt.slave.enter_initialization_mode)
            # Sent again, as libcosim does: FMUs such as 20-sim's honour parameters only when
            # they are set in initialization mode (KnuckleBoomCrane's mt0_init, Spring_Joint.k).
            self._apply_start_values(rt)
        self.init_report = self._propagate_initial_values()
        for rt in self.runtimes:
            self._guard(rt, rt.set_inputs)
            self._guard(rt, rt.slave.exit_initialization_mode)
            self._guard(rt, rt.get_outputs)
        for tr in self.transfers:
            tr.apply()
            tr.history.append((0, tr.target_buffer[tr.target_index]))
        self.algorithm.prepare(self)
        if steps_variably(self.algorithm):
            self.clock = self.algorithm.end_time  # a variable-step algorithm's time: the execution keeps it
        self._initialized = True
        for obs in self.observers:
            obs.start(self)
        for rt in self.runtimes:
            rt.bind()
        self._finite_checks = [(rt, rt.decimation, rt.real_out.view) for rt in self.runtimes
                               if rt.real_out is not None]
        self._transfers_changed()  # the calls were bound anew
        for obs in self.observers:
            obs.observe(self, 0, self.start_time)

    def _propagate_initial_values(self) -> InitReport:
        previous: dict[tuple[str, int], float] = {}
        max_change, worst = 0.0, None
        for iteration in range(1, self.init_max_iterations + 1):
            for rt in self.runtimes:
                self._guard(rt, rt.set_inputs)
            for rt in self.runtimes:
                self._guard(rt, rt.get_outputs)
            for tr in self.transfers:
                tr.apply()
            max_change, worst = 0.0, None
            for tr in self.transfers:
                key = (tr.target.name, tr.target_index, id(tr.target_buffer))
                value = float(tr.target_buffer[tr.target_index])
                old = previous.get(key)
                change = math.inf if old is None else abs(value - old)
                if change > max_change and (old is not None or iteration > 1):
                    max_change, worst = change, f"{tr.target.name}.{tr.connection.target_variable}"
                previous[key] = value
            if iteration > 1 and max_change <= self.init_tolerance:
                return InitReport(iteration, True, max_change, None)
            if not self.transfers:
                return InitReport(iteration, True, 0.0, None)
        return InitReport(self.init_max_iterations, False, max_change, worst)

    def _guard(self, rt: UnitRuntime, call) -> None:  # noqa: ANN001
        try:
            call()
        except FmiCallError as exc:
            raise SimulationError(f"{exc}: {rt.slave.last_error_message()}".rstrip(": "), instance=rt.name,
                                  time=self.time) from None
        except Exception as exc:  # noqa: BLE001 - e.g. the process of an isolated unit died
            raise SimulationError(str(exc).splitlines()[0], instance=rt.name, time=self.time,
                                  detail=str(exc)) from None

    # ------------------------------------------------------------------ stepping
    def fail_step(self, rt: UnitRuntime, status: int, t: float) -> None:
        what = failure_text(status)
        detail = rt.slave.last_error_message()
        first_line = detail.strip().splitlines()[0] if detail.strip() else ""
        raise SimulationError(f"{what} at t={t:g} s" + (f": {first_line}" if first_line else ""), instance=rt.name,
                              time=t, detail=detail or None)

    def apply_manipulations_for(self, unit: UnitRuntime) -> None:
        """Re-apply overrides after transfers (used by algorithms that transfer lazily)."""
        for buffer, index, value in self.overrides.get(id(unit), {}).values():
            buffer[index] = value

    def _runtime(self, instance: str, variable: str, what: str) -> UnitRuntime:
        """The unit ``instance``, or an error naming ``instance.variable`` and the closest names."""
        rt = self.by_name.get(instance)
        if rt is None:
            raise _unknown(f"{instance}.{variable}: the system has no instance {instance!r}", instance,
                           self.by_name, f"an instance.variable with causality {what}")
        return rt

    def _input_slot(self, instance: str, variable: str) -> tuple[UnitRuntime, Buffer, int]:
        rt = self._runtime(instance, variable, "input")
        if variable not in rt.in_index:
            raise _unknown(f"{instance}.{variable} is not an input of the system", variable, rt.in_index,
                           "an instance.variable with causality input", f"{instance}.")
        buf, index = rt.in_index[variable]
        return rt, buf, index

    def override_input(self, instance: str, variable: str, value: Any | None) -> None:
        """Hold an input at ``value`` regardless of its connection (None releases it)."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        per_unit = self.overrides.setdefault(id(rt), {})
        if value is None:
            if per_unit.pop((instance, variable), None) is not None:
                self._batch = None  # the batch code holds one line per override in force
            return
        value = _as_c_value(buf.type_name, value)
        slot = per_unit.get((instance, variable))
        if slot is None:
            per_unit[(instance, variable)] = [buf.values, index, value]
            self._batch = None
        else:
            slot[2] = value
        buf.values[index] = value

    def bias_input(self, instance: str, variable: str, bias: float) -> None:
        """Add ``bias`` to an input on top of what its connection (or its start value) gives."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        for tr in self.transfers:
            if isinstance(tr, Transfer) and tr.target is rt and tr.target_index == index \
                    and tr.target_buffer is buf.values:
                tr.set_bias(float(bias))
                tr.apply()
                self._transfers_changed()
                return
        start = rt.unit.start_values.get(variable, rt.unit.variables[variable].start) or 0.0
        buf.values[index] = _as_c_value(buf.type_name, float(start) + float(bias))

    def _transfers_changed(self) -> None:
        self._batch = None
        if isinstance(self.algorithm, Recompiles):
            self.algorithm.recompile()
        self.algorithm_checks_finite = isinstance(self.algorithm, ChecksFinite) and bool(self.algorithm.checks_finite)

    def reset_input(self, instance: str, variable: str) -> None:
        """Undo overrides and biases on an input (libcosim's "reset")."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        self.override_input(instance, variable, None)
        for tr in self.transfers:
            if isinstance(tr, Transfer) and tr.target is rt and tr.target_index == index \
                    and tr.target_buffer is buf.values:
                tr.set_bias(0.0)
                tr.apply()
                self._transfers_changed()
                return
        start = rt.unit.start_values.get(variable, rt.unit.variables[variable].start)
        buf.values[index] = _as_c_value(buf.type_name, start)

    def set_input(self, instance: str, variable: str, value: Any) -> None:
        """Write an input once; the next transfer on its connection replaces it."""
        _rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        buf.values[index] = _as_c_value(buf.type_name, value)

    def expose(self, instance: str, variable: str, every: int = 1) -> None:
        """Make sure an output is fetched for reading after every ``every``-th base step
        (observers and events call this before they read a buffer)."""
        rt = self._runtime(instance, variable, "output")
        every = max(1, int(every))
        if variable not in rt.out_index:
            return  # inputs live in the master's own buffers
        periods = rt.read_periods.setdefault(variable, set())
        if every not in periods:
            periods.add(every)
            if self._initialized:
                rt.bind()
                self._transfers_changed()

    def value(self, instance: str, variable: str) -> Any:
        rt = self._runtime(instance, variable, "output or input")
        if variable in rt.out_index:
            buf, index = rt.out_index[variable]
        elif variable in rt.in_index:
            buf, index = rt.in_index[variable]
        else:
            raise _unknown(f"{instance}.{variable} is no output or input of the system", variable,
                           {**rt.out_index, **rt.in_index}, "an output or input of the instance", f"{instance}.")
        return buf.values[index]

    def step(self) -> None:
        # Runs once per base step: each part is skipped when it has nothing to do.
        if self.manipulators:
            k, t = self.step_index, self.time
            for manipulator in self.manipulators:
                manipulator.before_step(self, k, t)
        k = self.step_index
        self.step_index = k + self.algorithm.step(self)
        if self.clock is not None:
            self.clock = self.algorithm.end_time
        # Overrides win over the transfers just made, so recorders see what the units will see.
        if self.overrides:
            for per_unit in self.overrides.values():
                for buffer, index, value in per_unit.values():
                    buffer[index] = value
        if not self.algorithm_checks_finite:
            k = self.step_index
            for rt, decimation, view in self._finite_checks:
                if k % decimation == 0:
                    total = sum(view)  # NaN or Inf anywhere makes the sum non-finite
                    if total - total != 0.0:
                        self.raise_non_finite(rt)
        if self.observers:
            k = self.step_index
            t_now = self.clock if self.clock is not None else self.time_at(k)
            for obs in self.observers:
                obs.observe(self, k, t_now)

    def reached(self, step_index: int) -> None:
        """Where a run ends that fails inside an algorithm's step (or a batch): the algorithm
        says how far the step got, the execution keeps the clock."""
        self.step_index = step_index

    def raise_non_finite(self, rt: UnitRuntime, time: float | None = None) -> None:
        """Raise for the unit's first non-finite output, if it has one (at ``time``, default now)."""
        bad = rt.first_non_finite_output()
        if bad is not None:
            time = self.time if time is None else time
            raise SimulationError(f"output {bad} is not finite at t={time:g} s", instance=rt.name,
                                  variable=bad, time=time)

    def simulate_until(self, stop_time: float) -> None:
        """Step to ``stop_time``.

        A fixed-step run whose observers all say when they need to be called (an ``every``
        in base steps) or offer their update as generated code (``inline_observe``), and
        whose manipulators all say when they next act (``next_action_step``), runs in
        batches between those actions: whole cycles of the algorithm's phases unrolled into
        one generated function, observers included, so the per-step Python calls of
        :meth:`step` and the unit statistics' attribute traffic are spent once per batch.
        A stop request is then honoured at the end of the cycle it arrives in. Results are
        identical either way (tested)."""
        if not self._initialized:
            self.initialize()
        n_total = int(round((stop_time - self.start_time) / self.base_step))
        variable_step = steps_variably(self.algorithm)
        margin = 1e-9 * max(1.0, abs(stop_time))
        started = _time.perf_counter()
        try:
            if variable_step:
                while self.time < stop_time - margin and self.stop_reason is None:
                    self.step()
                return
            cycle = self._batch_cycle()
            if not cycle:
                while self.step_index < n_total and self.stop_reason is None:
                    self.step()
                return
            while self.step_index < n_total and self.stop_reason is None:
                k = self.step_index
                if k % cycle == 0:
                    end = n_total
                    for manipulator in self.manipulators:
                        quiet = manipulator.next_action_step(self)
                        if quiet is not None and quiet < end:
                            end = quiet
                    end = k + (end - k) // cycle * cycle
                    if end > k:
                        self._run_batch(end)
                        continue
                self.step()
        finally:
            self.wall_seconds += _time.perf_counter() - started

    def _batch_cycle(self) -> int:
        """Base steps per cycle of a batched run; 0 when this run must go step by step."""
        algorithm = self.algorithm
        if not isinstance(algorithm, Batched) or not self.codegen or self.clock is not None \
                or not self.algorithm_checks_finite:
            return 0
        if not all(isinstance(m, Scheduled) for m in self.manipulators):
            return 0
        if not all(isinstance(obs, InlineObserver) or periodic(obs) for obs in self.observers):
            return 0
        return algorithm.batch_cycle()

    def _run_batch(self, end: int) -> None:
        """Whole cycles from the current step (at a cycle boundary) to step ``end``."""
        batch = self._batch
        if batch is None:
            batch = self._batch = self._build_batch()
        self.batches += 1
        failed = batch(self.step_index, end)
        if failed is not None:
            self.algorithm.step_failed(self, *failed)

    def _build_batch(self) -> Callable[[int, int], Any]:
        """One cycle's phases, overrides and observers unrolled in the loop of one generated
        function ``batch(k, end)``, returning None or (step, unit index, status) of a failure."""
        algorithm = self.algorithm
        cycle = algorithm.batch_cycle()
        code = GeneratedCode("batch", self.dump_generated, execution=self, start=self.clock_origin,
                             base=self.clock_step, scale=self.clock_scale, perf=_time.perf_counter)
        bind = code.bind
        before: list[str] = ["    # the units' statistics live in locals while the batch runs"]
        after: list[str] = ["    # the units' statistics back into their objects"]
        local_stats = []
        for rt in self.runtimes:
            unit = identifier(rt.name)
            names = (f"{unit}_steps", f"{unit}_seconds", f"{unit}_longest")
            local_stats.append(names)
            stats = bind(rt.stats, f"{rt.name}_stats")
            fields = f"{stats}.steps, {stats}.seconds, {stats}.max_step_seconds"
            before.append(f"    {', '.join(names)} = {fields}")
            after.append(f"    {fields} = {', '.join(names)}")
        # the overrides in force (making or releasing one drops the batch), each read from its
        # slot: a scenario may change its value between batches
        overrides = [f"    {_values(self.by_name[inst], slot[0], bind)}[{slot[1]}] = "
                     f"{bind(slot, f'{inst}_{var}_override')}[2]  # the override of {inst}.{var}"
                     for per_unit in self.overrides.values() for (inst, var), slot in per_unit.items()]
        inline = []
        for obs in self.observers:
            if isinstance(obs, InlineObserver):
                first, each, last = obs.inline_observe(self, bind)
                before += first
                after += last
                inline.append((None, each))
            else:
                observe = bind(obs.observe, f"{type(obs).__name__}_observe")
                inline.append((obs.every, f"{observe}(execution, k + {{j}}, t)"))
        body: list[str] = []
        for j in range(cycle):
            body += [f"    # base step k + {j}: phase {j} of the cycle", f"    execution.step_index = k + {j + 1}"]
            body += algorithm.phase_lines(self, j, bind,
                                          lambda i, status, j=j: f"fail = (k + {j}, {i}, {status}); break",
                                          local_stats, batched=True)
            body += overrides
            body.append(f"    t = (start + (k + {j + 1}) * base) / scale")
            if inline:
                body.append("    # the observers")
            for every, each in inline:
                if every is None:
                    body += each
                elif cycle % every:  # its steps fall at other phases in each cycle
                    body.append(f"    if (k + {j + 1}) % {every} == 0: " + each.format(j=j + 1))
                elif (j + 1) % every == 0:  # a batch starts at a cycle boundary
                    body.append("    " + each.format(j=j + 1))
        body += [f"    k += {cycle}", "    if execution.stop_reason is not None: break  # honoured once a cycle"]
        lines = before + ["    fail = None", "    t = (start + k * base) / scale", "    try:",
                          f"        while k < end:  # whole cycles of {cycle} base steps"]
        lines += ["        " + line for line in body]
        lines += ["    finally:"] + ["    " + line for line in after]
        lines += ["    return fail"]
        return code.function("batch", ["k", "end"], lines)

    def request_stop(self, reason: str) -> None:
        """Stop after the current step, in a batched run after the current cycle (safe to call
        from a signal handler)."""
        self.stop_reason = reason

    def terminate(self) -> None:
        """Finish the observers, terminate and free the units. A failure of one does not stop
        the others from closing: an observer's goes to :attr:`close_problems` (the summary's
        warnings), a unit's to its messages (``unit_messages`` in ``summary.json``)."""
        for obs in self.observers:
            try:
                obs.finish(self)
            except Exception as exc:  # noqa: BLE001 - one observer must not stop the others from closing
                self.close_problems.append(f"{type(obs).__name__} could not finish: {type(exc).__name__}: {exc}")
        for rt in self.runtimes:
            # the slave may be in an error state (the step that ended the run), or its process gone
            if self._initialized:
                self._close(rt, "fmi2Terminate", rt.slave.terminate)
            self._close(rt, "fmi2FreeInstance", rt.slave.free)

    def _close(self, rt: UnitRuntime, call: str, function: Callable[[], Any]) -> None:
        try:
            function()
        except Exception as exc:  # noqa: BLE001 - reported, and the other units still close
            detail = rt.slave.last_error_message() if isinstance(exc, FmiCallError) else ""
            message = f"{call} failed after the run: {type(exc).__name__}: {exc}" + (f"; {detail}" if detail else "")
            self.unit_log(LogRecord(rt.name, FMI_WARNING, "cranesim", message))

    def unit_statistics(self) -> dict[str, dict[str, Any]]:
        out = {}
        for rt in self.runtimes:
            s = rt.stats
            out[rt.name] = {
                "model": rt.unit.model_name,
                "step_size": rt.unit.step_size,
                "steps": s.steps,
                "seconds": s.seconds,
                "mean_step_us": 1e6 * s.seconds / s.steps if s.steps else 0.0,
                "max_step_us": 1e6 * s.max_step_seconds,
            }
        return out
