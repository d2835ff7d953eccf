"""Low-level FMI 2.0 co-simulation calls for the master's hot loop.

fmpy loads the shared library and handles the rare lifecycle calls. The per-step calls
(doStep, batched get/set) go straight to the raw ctypes functions on preallocated
buffers: fmpy's convenience wrappers rebuild arrays on every call (8-11 us each here).
"""

from __future__ import annotations

import copy
import ctypes
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.model_description import ModelDescription

from orchestrator.slaves.process import busy_threads

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending", -3: "process died"}
FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 1, 2, 3, 4
# what a unit in another process returns for a step when there is no FMI status to return
# (orchestrator.isolation; the engine's other codes are in orchestrator.engine.codegen)
PROCESS_DIED, STEP_TIMED_OUT = -3, -4

C_TYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}


@dataclass
class LogRecord:
    instance: str
    status: int
    category: str
    message: str


@dataclass
class Buffer:
    """Value references and values of one type, passed to one batched FMI call."""

    type_name: str
    vrs: list[int]
    vr_array: ctypes.Array = field(init=False)
    values: ctypes.Array = field(init=False)
    view: memoryview = field(init=False)
    # The values may be carved from a larger block (at ``offset`` values into it), so that
    # buffers the master samples together lie next to each other in memory.
    storage: ctypes.Array | None = None
    offset: int = 0
    # what generated code calls it (``crane_outputs_real``; see orchestrator.engine.codegen)
    label: str = "buffer"

    def __post_init__(self) -> None:
        n = len(self.vrs)
        self.vr_array = (ctypes.c_uint * n)(*self.vrs)
        kind = C_TYPES[self.type_name]
        if self.storage is None:
            self.values = (kind * n)()
            self.storage = self.values
        else:
            self.values = (kind * n).from_buffer(self.storage, self.offset * ctypes.sizeof(kind))
        # Iterating a memoryview is several times faster than iterating the ctypes array.
        self.view = memoryview(self.values).cast("B").cast("d" if self.type_name == "Real" else "i")


_GET_SET_ARGS = (ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_DO_STEP_ARGS = (ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_HOT_NATIVE = (ctypes.CFUNCTYPE(*_GET_SET_ARGS), ctypes.CFUNCTYPE(*_DO_STEP_ARGS))
_HOT_PYTHON = (ctypes.PYFUNCTYPE(*_GET_SET_ARGS), ctypes.PYFUNCTYPE(*_DO_STEP_ARGS))


def _address(dll: ctypes.CDLL, symbol: str) -> int:
    return ctypes.cast(getattr(dll, symbol), ctypes.c_void_p).value


class FmiCallError(Exception):
    def __init__(self, function: str, status: int) -> None:
        self.function = function
        self.status = status
        super().__init__(f"{function} returned {STATUS_NAMES.get(status, status)}")


# (unzip folder, model identifier, guid) -> the first fmpy FMU2Slave made for it
_LOADED: dict[tuple[str, str, str], FMU2Slave] = {}


def _fmu2_slave(md: ModelDescription, unzip_dir: Path, instance_name: str) -> FMU2Slave:
    """An fmpy FMU2Slave for one more instance. fmpy looks every FMI function up again for each
    FMU2Slave, through ``inspect.signature`` (7 ms each here: 70 s for a system of 10,000
    instances); instances of one FMU share that table and the library (dlopen gives the same
    handle again anyway) and differ only in their name and component pointer."""
    key = (str(unzip_dir), md.coSimulation.modelIdentifier, md.guid)
    first = _LOADED.get(key)
    if first is None:
        first = _LOADED[key] = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir),
                                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        return first
    fmu = copy.copy(first)
    fmu.instanceName = instance_name
    fmu.component = None
    fmu.callbacks = None
    return fmu


# instance name -> the newest live SlaveInstance of that name (see SlaveInstance._on_log)
_LIVE: weakref.WeakValueDictionary[str, SlaveInstance] = weakref.WeakValueDictionary()


class SlaveInstance:
    """One instantiated FMI 2.0 co-simulation slave."""

    def __init__(self, model_description: ModelDescription, unzip_dir: Path, instance_name: str,
                 log_sink: Callable[[LogRecord], None] | None = None) -> None:
        self.md = model_description
        self.name = instance_name
        self.unzip_dir = unzip_dir
        self._log_sink = log_sink
        self.log: list[LogRecord] = []
        self._fmu = _fmu2_slave(model_description, unzip_dir, instance_name)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            # The C logger is variadic; fmpy's proxy formats the arguments into the message.
            addLoggerProxy(ctypes.byref(self._callbacks))
        except Exception:  # noqa: BLE001 - without the proxy messages arrive unformatted
            pass
        self._instantiated = False
        _LIVE[instance_name] = self
        # The hot calls get prototypes of plain addresses: converting ints costs ctypes less than
        # checking pointer objects against typed argtypes (0.15 us a call here).
        dll = self._fmu.dll
        self._python_unit = (model_description.generationTool or "").startswith("PythonFMU")
        hot = ["fmi2DoStep"] + [f"fmi2{op}{t}" for op in ("Get", "Set") for t in ("Real", "Integer", "Boolean")]
        self._addresses = {name: _address(dll, name) for name in hot}
        self.component: ctypes.c_void_p | None = None

    def _on_log(self, env, instance, status, category, message) -> None:  # C callback
        # fmpy's formatting proxy keeps one logger for the process: every FMU's messages arrive at
        # the instance that registered last, so the FMU's own instance name says whose they are.
        name = (instance or b"").decode(errors="replace")
        owner = _LIVE.get(name, self) if name != self.name else self
        record = LogRecord(owner.name, int(status), (category or b"").decode(errors="replace"),
                           (message or b"").decode(errors="replace"))
        owner.log.append(record)
        if len(owner.log) > 1000:
            del owner.log[:500]
        if owner._log_sink is not None:
            owner._log_sink(record)

    def last_error_message(self) -> str:
        for record in reversed(self.log):
            if record.status >= FMI_WARNING:
                return record.message
        return ""

    # -------------------------------------------------------------- lifecycle (rare calls)
    def instantiate(self) -> None:
        self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self._instantiated = True
        self.component = self._fmu.component

    def _check(self, function: str, status: int) -> None:
        if status > FMI_WARNING:
            raise FmiCallError(function, status)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._check("fmi2SetupExperiment", self._fmu.setupExperiment(startTime=start_time, stopTime=stop_time))

    def enter_initialization_mode(self) -> None:
        self._check("fmi2EnterInitializationMode", self._fmu.enterInitializationMode())

    def exit_initialization_mode(self) -> None:
        self._check("fmi2ExitInitializationMode", self._fmu.exitInitializationMode())

    def terminate(self) -> None:
        self._fmu.terminate()

    def reset(self) -> None:
        self._check("fmi2Reset", self._fmu.fmi2Reset(self._fmu.component))

    def free(self) -> None:
        if self._instantiated:
            self._instantiated = False
            # PythonFMU 0.7.0's fmi2FreeInstance corrupts the heap (the host aborts at exit with
            # "corrupted double-linked list" in a third of runs; PythonFMU issue 228): its
            # instances are left to the end of the process. Other FMUs are freed, libraries stay
            # loaded (unloading one whose objects the interpreter still holds is no better).
            if not (self.md.generationTool or "").startswith("PythonFMU"):
                self._fmu.fmi2FreeInstance(self._fmu.component)
            self.component = None

    def get_state(self) -> object:
        return self._fmu.getFMUstate()

    def set_state(self, state: object) -> None:
        self._fmu.setFMUstate(state)

    def free_state(self, state: object) -> None:
        self._fmu.freeFMUstate(state)

    # -------------------------------------------------------------- hot path
    def _hot(self, name: str) -> Callable[..., int]:
        """A prototype for one hot call. A PythonFMU unit runs in this interpreter and takes the
        GIL back at once, so while this is the only thread it is kept over the call (0.1 us a
        call); with other threads running (a live view's server) it is released, or they would
        wait for the interpreter's switch interval (a live page loads 3-10x slower). The run's
        watchdog does not count: it wakes five times a second."""
        get_set, do_step = _HOT_PYTHON if self._python_unit and busy_threads() == 1 else _HOT_NATIVE
        return (do_step if name == "fmi2DoStep" else get_set)(self._addresses[name])

    def _component_address(self) -> int:
        comp = self.component
        return comp.value if isinstance(comp, ctypes.c_void_p) else int(comp)

    def bind_get(self, buffer: Buffer, start: int = 0, stop: int | None = None) -> Callable[[], int]:
        """A zero-argument call filling ``buffer.values[start:stop]`` in one batched fmi2Get*."""
        stop = len(buffer.vrs) if stop is None else stop
        fn, comp, n = self._hot(f"fmi2Get{buffer.type_name}"), self._component_address(), stop - start
        vrs = ctypes.addressof(buffer.vr_array) + start * ctypes.sizeof(ctypes.c_uint)
        values = ctypes.addressof(buffer.values) + start * ctypes.sizeof(C_TYPES[buffer.type_name])
        return lambda: fn(comp, vrs, n, values)

    def bind_set(self, buffer: Buffer) -> Callable[[], int]:
        """A zero-argument call passing ``buffer.values`` in one batched fmi2Set*."""
        fn, comp, n = self._hot(f"fmi2Set{buffer.type_name}"), self._component_address(), len(buffer.vrs)
        vrs, values = ctypes.addressof(buffer.vr_array), ctypes.addressof(buffer.values)
        return lambda: fn(comp, vrs, n, values)

    def bind_do_step(self) -> Callable[[float, float], int]:
        fn, comp = self._hot("fmi2DoStep"), self._component_address()
        return lambda t, h: fn(comp, t, h, 1)

    def set_values(self, type_name: str, vrs: list[int], values: list) -> None:
        buffer = Buffer(type_name, vrs)
        for i, v in enumerate(values):
            buffer.values[i] = v
        self._check(f"fmi2Set{type_name}", self.bind_set(buffer)())

    def get_values(self, type_name: str, vrs: list[int]) -> list:
        buffer = Buffer(type_name, vrs)
        self._check(f"fmi2Get{type_name}", self.bind_get(buffer)())
        return list(buffer.values)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        """fmi2SetString; the text goes as UTF-8 (fmpy's own setString encodes what it is given,
        so it must not be handed bytes: passing it encoded text raised AttributeError)."""
        encoded = [v.encode("utf-8") if isinstance(v, str) else bytes(v) for v in values]
        vr_array = (ctypes.c_uint * len(vrs))(*vrs)
        text_array = (ctypes.c_char_p * len(encoded))(*encoded)
        self._check("fmi2SetString", self._fmu.dll.fmi2SetString(self.component, vr_array, len(vrs), text_array))

    def get_string(self, vrs: list[int]) -> list[str]:
        text_array = (ctypes.c_char_p * len(vrs))()
        vr_array = (ctypes.c_uint * len(vrs))(*vrs)
        self._check("fmi2GetString", self._fmu.dll.fmi2GetString(self.component, vr_array, len(vrs), text_array))
        return [(v or b"").decode("utf-8", errors="replace") for v in text_array]

