"""One unit in a running execution: its slave, value buffers and bound FMI calls
(docs/architecture.md#one-base-step)."""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass
from typing import Any

from orchestrator.engine.capabilities import steps_combined
from orchestrator.engine.codegen import GET_FAILED, SET_FAILED
from orchestrator.errors import SimulationError
from orchestrator.model.system import UnitInstance
from orchestrator.slaves.fmi import C_TYPES, FMI_WARNING, Buffer, FmiCallError, SlaveInstance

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
