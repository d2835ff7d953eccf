"""A scripted slave for engine and algorithm tests that build no FMU.

:class:`MockSlave` has the calls the master makes on every slave kind
(:class:`orchestrator.slaves.protocol.SlaveWithState`: lifecycle, batched get/set of Real,
Integer and Boolean, String values, doStep, FMU state, terminate); its behaviour is Python
given by the test (:class:`MockModel`), with faults scheduled in simulated time
(:class:`Fault`). :class:`MockSystem` writes a real SSD whose components are "FMUs" holding
only a ``modelDescription.xml`` rendered from the mock's declared variables, so the system
goes through the ordinary loader and its checks; the master then gets its slaves from
:meth:`MockSystem.slave_factory` (the ``slave_factory`` of
:class:`orchestrator.engine.master.Execution` and
:class:`orchestrator.scenario.simulation.Simulation`).
See docs/architecture.md#testing.
"""

from __future__ import annotations

import copy
import math
import threading
import traceback
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from orchestrator.slaves.fmi import FMI_DISCARD, FMI_ERROR, FMI_OK, FMI_WARNING, Buffer, FmiCallError, LogRecord

TYPES = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("input", "output", "parameter", "local")
GENERATION_TOOL = "cranesim MockSlave"

StepFunction = Callable[["MockSlave", float, float], "int | bool | None"]
UpdateFunction = Callable[["MockSlave"], None]


@dataclass(frozen=True)
class MockVariable:
    """One declared variable: what the model description says about it."""

    name: str
    causality: str
    type_name: str = "Real"
    start: Any = 0.0
    unit: str | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if self.type_name not in TYPES:
            raise ValueError(f"type {self.type_name!r} of {self.name!r} is not one of {', '.join(TYPES)}")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"causality {self.causality!r} of {self.name!r} is not one of {', '.join(CAUSALITIES)}")


@dataclass(frozen=True)
class Fault:
    """Something going wrong in the first step that ends at or after ``time`` (s), and in every
    later one unless ``once``.

    ``kind``:

    - ``"status"``: doStep returns ``status`` (fmi2Discard, fmi2Error, ...);
    - ``"raise"``: an exception inside the step, reported as the project's slaves report one
      (logged with its traceback, fmi2Error);
    - ``"value"``: the step completes but ``variable`` takes ``value`` (NaN, Inf);
    - ``"set"`` / ``"get"``: the first batched set or get once the unit has completed a step
      ending at or after ``time`` returns ``status``;
    - ``"hang"``: the step blocks until :attr:`MockSlave.release` is set or ``seconds`` of wall
      time have passed, then completes normally."""

    time: float
    kind: str
    status: int = FMI_ERROR
    variable: str | None = None
    value: float = math.nan
    seconds: float = 10.0
    message: str = "failing on purpose"
    once: bool = True

    def __post_init__(self) -> None:
        if self.kind not in ("status", "raise", "value", "set", "get", "hang"):
            raise ValueError(f"fault kind {self.kind!r}")


def fail_at(time: float, status: int = FMI_ERROR, message: str = "failing on purpose") -> Fault:
    return Fault(time, "status", status=status, message=message)


def raise_at(time: float, message: str = "exception on purpose") -> Fault:
    return Fault(time, "raise", message=message)


def value_at(time: float, variable: str, value: float = math.nan) -> Fault:
    return Fault(time, "value", variable=variable, value=value)


def hang_at(time: float, seconds: float = 10.0) -> Fault:
    return Fault(time, "hang", seconds=seconds)


@dataclass
class MockModel:
    """A unit's declaration and behaviour.

    ``step(slave, t, h)`` advances the unit over [t, t + h], reading and writing values by name
    (``slave["y"] = ...``) and keeping anything else in ``slave.state`` (part of the FMU state);
    it returns None or True for fmi2OK, False for fmi2Discard or an FMI status. ``update(slave)``,
    when given, recomputes outputs from inputs whenever inputs are set and at the end of
    initialization (direct feedthrough). ``can_get_set_state`` False makes the FMU state calls
    fail, as on an FMI 1.0 unit."""

    name: str
    variables: tuple[MockVariable, ...]
    step: StepFunction
    update: UpdateFunction | None = None
    faults: tuple[Fault, ...] = ()
    can_get_set_state: bool = True
    _by_name: dict[str, MockVariable] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.variables = tuple(self.variables)
        self._by_name = {}
        for v in self.variables:
            if v.name in self._by_name:
                raise ValueError(f"{self.name}: variable {v.name!r} declared twice")
            self._by_name[v.name] = v

    def variable(self, name: str) -> MockVariable:
        return self._by_name[name]

    def value_reference(self, name: str) -> int:
        return self.variables.index(self._by_name[name])

    def model_description_xml(self) -> str:
        """An FMI 2.0 co-simulation model description of the declared variables."""
        rows = []
        outputs = []
        for vr, v in enumerate(self.variables):
            variability = "continuous" if v.type_name == "Real" and v.causality != "parameter" else (
                "fixed" if v.causality == "parameter" else "discrete")
            initial = "" if v.causality == "input" else ' initial="exact"'
            unit = f" unit={quoteattr(v.unit)}" if v.unit and v.type_name == "Real" else ""
            rows.append(f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{vr}" '
                        f'causality="{v.causality}" variability="{variability}"{initial} '
                        f'description={quoteattr(v.description)}>\n'
                        f'      <{v.type_name}{unit} start={quoteattr(_xml_value(v))}/>\n'
                        '    </ScalarVariable>')
            if v.causality == "output":
                outputs.append(vr + 1)
        unknowns = "".join(f'      <Unknown index="{i}"/>\n' for i in outputs)
        structure = f"    <Outputs>\n{unknowns}    </Outputs>\n" if outputs else ""
        units = sorted({v.unit for v in self.variables if v.unit and v.type_name == "Real"})
        unit_defs = ("  <UnitDefinitions>\n" + "".join(f"    <Unit name={quoteattr(u)}/>\n" for u in units)
                     + "  </UnitDefinitions>\n") if units else ""
        state = "true" if self.can_get_set_state else "false"
        return ('<?xml version="1.0" encoding="UTF-8"?>\n'
                f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(self.name)} '
                f'guid="{{mock-{self.name}}}" generationTool="{GENERATION_TOOL}" '
                'variableNamingConvention="flat">\n'
                f'  <CoSimulation modelIdentifier={quoteattr(self.name)} canHandleVariableCommunicationStepSize="true" '
                f'canGetAndSetFMUstate="{state}" canSerializeFMUstate="false"/>\n'
                f'{unit_defs}'
                '  <ModelVariables>\n' + "\n".join(rows) + '\n  </ModelVariables>\n'
                f'  <ModelStructure>\n{structure}  </ModelStructure>\n'
                '</fmiModelDescription>\n')

    def write_fmu(self, folder: Path) -> Path:
        """``<name>.fmu`` in ``folder``: a zip holding only the model description (no binary;
        nothing can load it but :meth:`MockSystem.slave_factory`)."""
        path = Path(folder) / f"{self.name}.fmu"
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("modelDescription.xml", self.model_description_xml())
        return path


def _xml_value(v: MockVariable) -> str:
    if v.type_name == "Boolean":
        return "true" if v.start else "false"
    if v.type_name == "Integer":
        return str(int(v.start))
    if v.type_name == "Real":
        return repr(float(v.start))
    return str(v.start)


_LIFECYCLE_NEXT = {
    "instantiate": ("new",),
    "setup_experiment": ("instantiated",),
    "enter_initialization_mode": ("instantiated", "set up"),
    "exit_initialization_mode": ("initialization",),
    "do_step": ("stepping",),
    "terminate": ("stepping", "initialization"),
}
_LIFECYCLE_STATE = {"instantiate": "instantiated", "setup_experiment": "set up",
                    "enter_initialization_mode": "initialization", "exit_initialization_mode": "stepping",
                    "terminate": "terminated"}


class MockSlave:
    """One instance of a :class:`MockModel`, called by the master as an FMU slave is.

    ``trace``, when given, receives one tuple per call the master makes, in call order (shared
    by the slaves of a :class:`MockSystem`, so the order across units shows): ``(instance,
    "set", {name: value})``, ``(instance, "do_step", t, h)``, ``(instance, "get", (names))``,
    ``(instance, "get_state")``, ``(instance, "set_state")``, and the lifecycle calls by name.
    A call out of the FMI lifecycle order (a step before initialization, a set of an output)
    fails as an FMU would: fmi2Error, with the reason in the log."""

    def __init__(self, model: MockModel, instance_name: str, log_sink: Callable[[LogRecord], None] | None = None,
                 trace: list[tuple] | None = None) -> None:
        self.model = model
        self.name = instance_name
        self.log: list[LogRecord] = []
        self._log_sink = log_sink
        self.trace = trace
        self.values: dict[str, Any] = {v.name: _typed(v.type_name, v.start) for v in model.variables}
        self.state: dict[str, Any] = {}  # a behaviour's own state beyond its variables
        self.lifecycle = "new"
        self.steps = 0  # completed doStep calls (rolled back with the FMU state)
        self.time: float | None = None  # the end of the last completed step
        self.release = threading.Event()  # ends a "hang" fault early
        self.hanging = threading.Event()  # set while a "hang" fault holds a step
        self._fired: set[int] = set()
        self._names = [v.name for v in model.variables]
        self._writable = {vr for vr, v in enumerate(model.variables) if v.causality in ("input", "parameter")}

    # values by name, for behaviours and tests
    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def __setitem__(self, name: str, value: Any) -> None:
        if name not in self.values:
            raise KeyError(f"{self.model.name} declares no variable {name!r}")
        self.values[name] = value

    def emit(self, message: str, status: int = FMI_WARNING, category: str = "logStatusWarning") -> None:
        """A message through the FMI logger (as a unit's ``log``)."""
        record = LogRecord(self.name, status, category, message)
        self.log.append(record)
        if self._log_sink is not None:
            self._log_sink(record)

    def _record(self, *entry: Any) -> None:
        if self.trace is not None:
            self.trace.append((self.name, *entry))

    def last_error_message(self) -> str:
        for record in reversed(self.log):
            if record.status >= FMI_WARNING:
                return record.message
        return ""

    # -------------------------------------------------------------- lifecycle
    def _enter(self, call: str) -> None:
        self._record(call)
        if self.lifecycle not in _LIFECYCLE_NEXT[call]:
            self.emit(f"{call} called in state {self.lifecycle!r}", FMI_ERROR, "logStatusError")
            raise FmiCallError(f"fmi2{call}", FMI_ERROR)
        self.lifecycle = _LIFECYCLE_STATE[call]

    def instantiate(self) -> None:
        self._enter("instantiate")

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._enter("setup_experiment")
        self.time = start_time

    def enter_initialization_mode(self) -> None:
        self._enter("enter_initialization_mode")

    def exit_initialization_mode(self) -> None:
        self._enter("exit_initialization_mode")
        if self.model.update is not None:
            self.model.update(self)

    def terminate(self) -> None:
        self._enter("terminate")

    def reset(self) -> None:
        self._record("reset")
        self.__init__(self.model, self.name, self._log_sink, self.trace)
        self.lifecycle = "instantiated"

    def free(self) -> None:
        self._record("free")
        self.lifecycle = "freed"

    # -------------------------------------------------------------- FMU state
    def get_state(self) -> object:
        self._record("get_state")
        if not self.model.can_get_set_state:
            raise FmiCallError("fmi2GetFMUstate", FMI_ERROR)
        return copy.deepcopy((self.values, self.state, self.steps, self.time, self._fired))

    def set_state(self, state: object) -> None:
        self._record("set_state")
        if not self.model.can_get_set_state:
            raise FmiCallError("fmi2SetFMUstate", FMI_ERROR)
        values, own, self.steps, self.time, fired = copy.deepcopy(state)
        self.values, self.state, self._fired = values, own, fired

    def free_state(self, state: object) -> None:
        pass

    # -------------------------------------------------------------- values
    def _set(self, type_name: str, vrs: Iterable[int], values: Iterable[Any]) -> int:
        changed = {}
        for vr, value in zip(vrs, values, strict=True):
            if vr not in self._writable or self.model.variables[vr].type_name != type_name:
                self.emit(f"fmi2Set{type_name}: value reference {vr} is not a {type_name} input or parameter",
                          FMI_ERROR, "logStatusError")
                return FMI_ERROR
            changed[self._names[vr]] = _typed(type_name, value)
        self._record("set", dict(changed))
        fault = self._due("set")
        if fault is not None:
            self.emit(fault.message, fault.status, "logStatusError")
            return fault.status
        self.values.update(changed)
        if self.model.update is not None and self.lifecycle in ("initialization", "stepping"):
            self.model.update(self)
        return FMI_OK

    def _get(self, type_name: str, vrs: list[int]) -> tuple[int, list[Any]]:
        for vr in vrs:
            if not 0 <= vr < len(self._names) or self.model.variables[vr].type_name != type_name:
                self.emit(f"fmi2Get{type_name}: value reference {vr} is no {type_name}", FMI_ERROR,
                          "logStatusError")
                return FMI_ERROR, []
        names = tuple(self._names[vr] for vr in vrs)
        self._record("get", names)
        fault = self._due("get")
        if fault is not None:
            self.emit(fault.message, fault.status, "logStatusError")
            return fault.status, []
        return FMI_OK, [self.values[n] for n in names]

    def set_values(self, type_name: str, vrs: list[int], values: list) -> None:
        status = self._set(type_name, vrs, values)
        if status > FMI_WARNING:
            raise FmiCallError(f"fmi2Set{type_name}", status)

    def get_values(self, type_name: str, vrs: list[int]) -> list:
        status, out = self._get(type_name, list(vrs))
        if status > FMI_WARNING:
            raise FmiCallError(f"fmi2Get{type_name}", status)
        return out

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self.set_values("String", vrs, [str(v) for v in values])

    def get_string(self, vrs: list[int]) -> list[str]:
        return self.get_values("String", vrs)

    # -------------------------------------------------------------- hot path, as bound calls
    def bind_get(self, buffer: Buffer, start: int = 0, stop: int | None = None) -> Callable[[], int]:
        stop = len(buffer.vrs) if stop is None else stop
        vrs, values, type_name = list(buffer.vrs[start:stop]), buffer.values, buffer.type_name
        as_c = float if type_name == "Real" else int

        def get() -> int:
            status, out = self._get(type_name, vrs)
            if status <= FMI_WARNING:
                values[start:stop] = [as_c(v) for v in out]
            return status

        return get

    def bind_set(self, buffer: Buffer) -> Callable[[], int]:
        vrs, values, type_name = list(buffer.vrs), buffer.values, buffer.type_name
        return lambda: self._set(type_name, vrs, list(values))

    def bind_do_step(self) -> Callable[[float, float], int]:
        return self.do_step

    def do_step(self, t: float, h: float) -> int:
        self._record("do_step", t, h)
        if self.lifecycle != "stepping":
            self.emit(f"doStep called in state {self.lifecycle!r}", FMI_ERROR, "logStatusError")
            return FMI_ERROR
        if not (h > 0 and math.isfinite(h)):
            self.emit(f"step size {h!r} is not positive and finite", FMI_ERROR, "logStatusError")
            return FMI_ERROR
        fault = self._due("step", t + h)
        if fault is not None and fault.kind == "hang":
            self.hanging.set()
            self.release.wait(fault.seconds)
            self.hanging.clear()
            fault = None
        if fault is not None and fault.kind == "status":
            self.emit(fault.message, fault.status, "logStatusError" if fault.status > FMI_DISCARD
                      else "logStatusDiscard")
            return fault.status
        try:
            if fault is not None and fault.kind == "raise":
                raise RuntimeError(fault.message)
            result = self.model.step(self, t, h)
        except Exception as exc:  # noqa: BLE001 - reported as the project's slaves report it (fmu_base)
            self.emit(f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}", FMI_ERROR, "logStatusError")
            return FMI_ERROR
        status = FMI_OK if result is None or result is True else FMI_DISCARD if result is False else int(result)
        if status <= FMI_WARNING:
            if fault is not None and fault.kind == "value":
                self.values[fault.variable] = fault.value
            self.steps += 1
            self.time = t + h
        return status

    def _due(self, where: str, end: float | None = None) -> Fault | None:
        """The fault that acts now: a step's by the step's end time, a set's or get's by the
        time the unit has reached (the start of its next step)."""
        reached = end if end is not None else self.time
        if reached is None:
            return None
        for i, fault in enumerate(self.model.faults):
            if i in self._fired and fault.once:
                continue
            kinds = ("set",) if where == "set" else ("get",) if where == "get" else \
                ("status", "raise", "value", "hang")
            if fault.kind in kinds and reached >= fault.time - 1e-12 and (where == "step" or self.steps > 0):
                self._fired.add(i)
                return fault
        return None


def _typed(type_name: str, value: Any) -> Any:
    if type_name == "Real":
        return float(value)
    if type_name == "Integer":
        return int(value)
    if type_name == "Boolean":
        return bool(value) and value not in ("false", "0")
    return str(value)


# ---------------------------------------------------------------------- behaviours
def first_order_lag(name: str, tau: float, gain: float = 1.0, y0: float = 0.0, unit: str | None = None,
                    faults: tuple[Fault, ...] = ()) -> MockModel:
    """tau y' + y = gain u, stepped exactly for an input held over the step (zero-order hold):
    y(t + h) = gain u + (y(t) - gain u) exp(-h / tau). Input ``u``, output ``y``."""

    def step(slave: MockSlave, t: float, h: float) -> None:
        target = gain * slave["u"]
        slave["y"] = target + (slave["y"] - target) * math.exp(-h / tau)

    return MockModel(name, (MockVariable("u", "input", unit=unit), MockVariable("y", "output", start=y0, unit=unit)),
                     step, faults=faults)


def static_gain(name: str, gain: float = 1.0, bias: float = 0.0, faults: tuple[Fault, ...] = ()) -> MockModel:
    """y = gain u + bias with direct feedthrough (recomputed whenever u is set)."""

    def update(slave: MockSlave) -> None:
        slave["y"] = gain * slave["u"] + bias

    return MockModel(name, (MockVariable("u", "input"), MockVariable("y", "output")),
                     lambda slave, t, h: update(slave), update=update, faults=faults)


def signal(name: str, function: Callable[[float], Any], outputs: tuple[str, ...] = ("y",),
           faults: tuple[Fault, ...] = ()) -> MockModel:
    """Outputs as functions of time: each step sets the outputs to ``function(t + h)`` (a tuple
    for several outputs); their start values are ``function(0)``."""

    def at(t: float) -> tuple:
        values = function(t)
        return values if isinstance(values, tuple) else (values,)

    def step(slave: MockSlave, t: float, h: float) -> None:
        for out, value in zip(outputs, at(t + h), strict=True):
            slave[out] = float(value)

    variables = tuple(MockVariable(o, "output", start=float(s)) for o, s in zip(outputs, at(0.0), strict=True))
    return MockModel(name, variables, step, faults=faults)


# ---------------------------------------------------------------------- systems
class MockSystem:
    """Writes an SSD of mock units into ``folder`` and makes their slaves for the master.

    >>> system = MockSystem(folder)                     # doctest: +SKIP
    >>> system.add("a", first_order_lag("Lag", tau=0.1))
    >>> system.connect("a.y", "b.u")
    >>> ssd = system.write(base_step=0.01, stop_time=1.0)
    >>> Simulation.from_ssd(ssd, slave_factory=system.slave_factory).run()
    """

    def __init__(self, folder: Path) -> None:
        from orchestrator.formats.ssp import SystemStructure

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.models: dict[str, MockModel] = {}
        self.structure = SystemStructure("mock", "mock")
        self.slaves: dict[str, MockSlave] = {}  # by instance, as the master made them
        self.trace: list[tuple] = []

    def add(self, instance: str, model: MockModel, step_size: float | None = None,
            parameters: dict[str, Any] | None = None) -> None:
        from orchestrator.formats.ssp import Component, Connector, Parameter, ParameterBinding, ParameterSet

        known = self.models.get(model.name)
        if known is not None and known is not model:
            raise ValueError(f"two different mock models are named {model.name!r}")
        if known is None:
            model.write_fmu(self.folder)
            self.models[model.name] = model
        comp = Component(instance, f"{model.name}.fmu", step_size=step_size)
        comp.connectors = [Connector(v.name, v.causality, v.type_name, v.unit) for v in model.variables
                           if v.causality in ("input", "output", "parameter")]
        if parameters:
            comp.bindings.append(ParameterBinding(ParameterSet(f"{instance}_parameters", [
                Parameter(k, model.variable(k).type_name, v) for k, v in parameters.items()])))
        self.structure.components.append(comp)

    def connect(self, source: str, target: str, factor: float = 1.0, offset: float = 0.0) -> None:
        from orchestrator.formats.ssp import Connection

        (a, va), (b, vb) = source.split(".", 1), target.split(".", 1)
        self.structure.connections.append(Connection(a, va, b, vb, factor, offset))

    def bond(self, name: str, effort: str, flow: str) -> None:
        """A power bond: ``effort`` and ``flow`` are ``instance.output`` (see
        docs/architecture.md#power-bonds)."""
        from orchestrator.formats.ssp import PowerBond

        (ea, ev), (fa, fv) = effort.split(".", 1), flow.split(".", 1)
        self.structure.power_bonds.append(PowerBond(name, (ea, ev), (fa, fv)))

    def write(self, base_step: float, stop_time: float, start_time: float = 0.0,
              name: str = "SystemStructure.ssd") -> Path:
        from orchestrator.formats.ssp import write_ssd

        self.structure.base_step, self.structure.stop_time = base_step, stop_time
        self.structure.start_time = start_time
        path = self.folder / name
        write_ssd(self.structure, path)
        return path

    def slave_factory(self, unit: Any, log_sink: Callable[[LogRecord], None] | None = None) -> MockSlave | None:
        """The slave of a unit whose FMU is one of this system's mocks; None for any other (the
        master then opens that FMU as usual)."""
        md = unit.model_description
        model = self.models.get(md.coSimulation.modelIdentifier)
        if model is None or md.generationTool != GENERATION_TOOL:
            return None
        slave = MockSlave(model, unit.name, log_sink, self.trace)
        self.slaves[unit.name] = slave
        return slave

    def calls(self, instance: str | None = None, kind: str | None = None) -> list[tuple]:
        """The trace, filtered by instance and by kind of call."""
        return [c for c in self.trace if (instance is None or c[0] == instance) and (kind is None or c[1] == kind)]
