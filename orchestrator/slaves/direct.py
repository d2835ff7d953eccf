"""The in-process fast path: the master steps a PythonFMU unit's Python slave object directly.

A PythonFMU FMU runs its slave class in the host's interpreter anyway; calling that object
without the C wrapper skips the FMI marshalling (lists built per call, the GIL dance) and
leaves only attribute reads and writes. :class:`DirectSlave` has the interface of
:class:`orchestrator.slaves.fmi.SlaveInstance`; the code it runs is the FMU's own (imported from
the unpacked ``resources`` folder), so results are identical to FMU mode (tested). FMU mode
stays the default and the reference.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import keyword
import operator
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription

from orchestrator.slaves.fmi import FMI_DISCARD, FMI_ERROR, FMI_FATAL, FMI_OK, Buffer, FmiCallError, LogRecord


def is_python_fmu(unzip_dir: Path) -> bool:
    return (Path(unzip_dir) / "resources" / "slavemodule.txt").is_file()


class DirectSlave:
    """A PythonFMU slave object stepped without FMI."""

    def __init__(self, model_description: ModelDescription, unzip_dir: Path, instance_name: str,
                 log_sink: Callable[[LogRecord], None] | None = None) -> None:
        self.md = model_description
        self.name = instance_name
        self.log: list[LogRecord] = []
        self._log_sink = log_sink
        self._resources = Path(unzip_dir) / "resources"
        module_name = (self._resources / "slavemodule.txt").read_text().strip()
        if str(self._resources) not in sys.path:
            sys.path.insert(0, str(self._resources))
        module = importlib.import_module(module_name)
        from pythonfmu import Fmi2Slave

        identifier = model_description.coSimulation.modelIdentifier
        classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
                   if issubclass(c, Fmi2Slave) and c.__name__ == identifier]
        if not classes:
            raise FmiCallError(f"no slave class {identifier} in {module_name}", FMI_FATAL)
        self._cls = classes[0]
        self.slave: Any = None
        self._by_vr: dict[int, str] = {}

    def _drain_log(self) -> None:
        queue = getattr(self.slave, "log_queue", None)
        if queue:
            for msg in queue:
                record = LogRecord(self.name, int(msg.status), msg.category, msg.msg)
                self.log.append(record)
                if self._log_sink is not None:
                    self._log_sink(record)
            queue.clear()

    def _guard(self, function: str, call: Callable[[], Any]) -> Any:
        try:
            return call()
        except Exception as exc:  # noqa: BLE001 - as the C wrapper would, but without ending the process
            self.log.append(LogRecord(self.name, FMI_ERROR, "logStatusError",
                                      f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
            raise FmiCallError(function, FMI_ERROR) from None
        finally:
            self._drain_log()

    def last_error_message(self) -> str:
        for record in reversed(self.log):
            if record.status >= 1:
                return record.message
        return ""

    # lifecycle
    def instantiate(self) -> None:
        self.slave = self._guard("fmi2Instantiate", lambda: self._cls(instance_name=self.name,
                                                                        resources=str(self._resources)))
        # The fast path is declared by the slave (units.common.fmu_base.CranesimSlave.direct_attributes);
        # any other PythonFMU slave is called through its own getters and setters.
        declared = getattr(self.slave, "direct_attributes", None)
        self._attr, self._plain_get, self._plain_set = declared() if callable(declared) else ({}, False, False)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._guard("fmi2SetupExperiment", lambda: self.slave.setup_experiment(start_time, stop_time, None))

    def enter_initialization_mode(self) -> None:
        self._guard("fmi2EnterInitializationMode", self.slave.enter_initialization_mode)

    def exit_initialization_mode(self) -> None:
        self._guard("fmi2ExitInitializationMode", self.slave.exit_initialization_mode)

    def terminate(self) -> None:
        self._guard("fmi2Terminate", self.slave.terminate)

    def free(self) -> None:
        self.slave = None

    def get_state(self) -> object:
        return copy.deepcopy(self.slave._get_fmu_state())

    def set_state(self, state: object) -> None:
        self.slave._set_fmu_state(copy.deepcopy(state))

    def free_state(self, state: object) -> None:
        pass

    _SETTERS = {"Real": "set_real", "Integer": "set_integer", "Boolean": "set_boolean"}
    _GETTERS = {"Real": "get_real", "Integer": "get_integer", "Boolean": "get_boolean"}

    def set_values(self, type_name: str, vrs: list[int], values: list) -> None:
        setter = getattr(self.slave, self._SETTERS[type_name])
        self._guard(f"fmi2Set{type_name}", lambda: setter(list(vrs), list(values)))

    def get_values(self, type_name: str, vrs: list[int]) -> list:
        getter = getattr(self.slave, self._GETTERS[type_name])
        return self._guard(f"fmi2Get{type_name}", lambda: getter(list(vrs)))

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._guard("fmi2SetString", lambda: self.slave.set_string(list(vrs), list(values)))

    # hot path: attribute reads and writes on the slave object
    def _attrs(self, buffer: Buffer) -> list[str] | None:
        attrs = [self._attr.get(vr) for vr in buffer.vrs]
        return None if any(a is None for a in attrs) else attrs

    def bind_get(self, buffer: Buffer, start: int = 0, stop: int | None = None) -> Callable[[], int]:
        stop = len(buffer.vrs) if stop is None else stop
        attrs = self._attrs(buffer)
        values = buffer.values
        if attrs is None or not self._plain_get:
            getter = getattr(self.slave, self._GETTERS[buffer.type_name])
            vrs = list(buffer.vrs[start:stop])

            def get_generic() -> int:
                values[start:stop] = getter(vrs)
                return FMI_OK

            return get_generic
        attrs = attrs[start:stop]
        fetch = operator.attrgetter(*attrs)
        slave = self.slave
        if len(attrs) == 1:
            def get_one() -> int:
                values[start] = fetch(slave)
                return FMI_OK

            return get_one

        def get_many() -> int:
            values[start:stop] = fetch(slave)
            return FMI_OK

        return get_many

    def bind_set(self, buffer: Buffer) -> Callable[[], int]:
        attrs = self._attrs(buffer)
        values = buffer.values
        if attrs is None or not self._plain_set:
            # The unit does work when an input is set (direct feedthrough): keep its own setter.
            setter = getattr(self.slave, self._SETTERS[buffer.type_name])
            vrs = list(buffer.vrs)

            def put_generic() -> int:
                setter(vrs, list(values))
                return FMI_OK

            return put_generic
        slave = self.slave
        pairs = list(enumerate(attrs))
        if buffer.type_name == "Real":  # a ctypes double array already yields Python floats
            def put_real() -> int:
                for i, attr in pairs:
                    setattr(slave, attr, values[i])
                return FMI_OK

            return put_real
        convert = int if buffer.type_name == "Integer" else bool

        def put() -> int:
            for i, attr in pairs:
                setattr(slave, attr, convert(values[i]))
            return FMI_OK

        return put

    def bind_do_step(self) -> Callable[[float, float], int]:
        slave = self.slave
        step = slave.do_step

        def do_step(t: float, h: float) -> int:
            ok = step(t, h)
            if slave.log_queue:
                self._drain_log()
            return FMI_OK if ok else FMI_DISCARD

        return do_step


    # Inlined into the master's generated phase code (orchestrator.engine.master.JacobiAlgorithm.phase_lines): the same
    # attribute traffic as the bound calls above, without a Python call per unit and buffer.
    def inline_set(self, buffer: Buffer, bind: Callable[[Any, str], str]) -> list[str] | None:
        attrs = self._attrs(buffer)
        if attrs is None or not all(map(_plain_name, attrs)) or not self._plain_set:
            return None
        slave, values = bind(self.slave, f"{self.name}_slave"), bind(buffer.view, f"{buffer.label}_view")
        convert = _CONVERT[buffer.type_name]
        return [f"    {slave}.{attr} = {convert}({values}[{i}])" for i, attr in enumerate(attrs)]

    def inline_get(self, buffer: Buffer, start: int, stop: int, bind: Callable[[Any, str], str],
                   keep: str | None = None) -> list[str] | None:
        """With ``keep``, the fetched value (one) or tuple of values (several) also stays in
        that local of the generated code."""
        attrs = self._attrs(buffer)
        if attrs is None or not self._plain_get:
            return None
        attrs = attrs[start:stop]
        values, slave = bind(buffer.values, buffer.label), bind(self.slave, f"{self.name}_slave")
        if len(attrs) == 1:
            # one name: the value itself (attrgetter of one name gives the value, not a tuple)
            target = f"{values}[{start}]"
            fetch = f"{slave}.{attrs[0]}" if _plain_name(attrs[0]) else \
                f"{bind(operator.attrgetter(attrs[0]), f'{self.name}_read_{attrs[0]}')}({slave})"
        else:
            reader = bind(operator.attrgetter(*attrs), f"{self.name}_read_{buffer.type_name.lower()}_{start}_to_{stop}")
            fetch, target = f"{reader}({slave})", f"{values}[{start}:{stop}]"
        if keep is None:
            return [f"    {target} = {fetch}"]
        return [f"    {keep} = {fetch}", f"    {target} = {keep}"]

    def inline_step(self, bind: Callable[[Any, str], str], h: str, index: int,
                    fail: Callable[[int, str], str] | None = None) -> list[str]:
        """``h``: the expression of the step size; ``fail(index, status)``: the statement ending the
        generated step (default: return the pair)."""
        slave = bind(self.slave, f"{self.name}_slave")
        # a False from do_step is what PythonFMU reports as fmi2Discard
        failure = fail(index, "FMI_DISCARD") if fail is not None else f"return ({index}, FMI_DISCARD)"
        return [f"    ok = {bind(self.slave.do_step, f'{self.name}_do_step')}(t, {h})",
                f"    if {slave}.log_queue: {bind(self._drain_log, f'{self.name}_drain_log')}()",
                f"    if not ok: {failure}"]


# Real values need no conversion (a double view yields floats); Integer and Boolean inputs are
# held as C ints and converted as the FMI wrapper would.
_CONVERT = {"Real": "", "Integer": "int", "Boolean": "bool"}


def _plain_name(attr: str) -> bool:
    return attr.isidentifier() and not keyword.iskeyword(attr)
