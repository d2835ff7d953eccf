"""FMI 1.0 co-simulation slaves behind the interface of :class:`orchestrator.slaves.fmi.SlaveInstance`
(libcosim's test systems use FMI 1.0 identity FMUs; see docs/architecture.md).

FMI 1.0 differs where the master meets it:
- its functions carry the model identifier as a prefix (``identity_fmiDoStep``);
- it has no initialization mode: start values are set after instantiation, and
  ``fmiInitializeSlave`` (called where FMI 2.0 exits initialization mode) starts the run;
- ``fmiBoolean`` is a C char, not an int: Boolean values pass through a char array;
- no FMU state can be saved (ECCO's rollback and a reset by state need FMI 2.0).
The hot calls keep FMI 2.0's argument layout (fmiGetReal/fmiSetReal/fmiDoStep take the same
arguments; doStep's last one, ``newStep``, is passed as 1).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path

from fmpy import calloc, free
from fmpy.fmi1 import (
    FMU1Slave,
    fmi1CallbackAllocateMemoryTYPE,
    fmi1CallbackFreeMemoryTYPE,
    fmi1CallbackFunctions,
    fmi1CallbackLoggerTYPE,
)
from fmpy.model_description import ModelDescription

from orchestrator.slaves.fmi import FMI_WARNING, Buffer, FmiCallError, LogRecord, SlaveInstance, _address

_HOT = ("DoStep", "GetReal", "GetInteger", "SetReal", "SetInteger")


class Fmi1SlaveInstance(SlaveInstance):
    """One instantiated FMI 1.0 co-simulation slave."""

    def __init__(self, model_description: ModelDescription, unzip_dir: Path, instance_name: str,
                 log_sink: Callable[[LogRecord], None] | None = None) -> None:
        self.md = model_description
        self.name = instance_name
        self.unzip_dir = unzip_dir
        self._log_sink = log_sink
        self.log: list[LogRecord] = []
        self._prefix = model_description.coSimulation.modelIdentifier
        self._fmu = FMU1Slave(guid=model_description.guid, unzipDirectory=str(unzip_dir),
                              modelIdentifier=self._prefix, instanceName=instance_name)
        self._callbacks = fmi1CallbackFunctions()
        self._callbacks.logger = fmi1CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
        self._callbacks.stepFinished = None
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(self._callbacks))
        except Exception:  # noqa: BLE001 - without the proxy messages arrive unformatted
            pass
        self._instantiated = False
        self._python_unit = False
        dll = self._fmu.dll
        # keyed by the FMI 2.0 names the base class binds by
        self._addresses = {f"fmi2{name}": _address(dll, f"{self._prefix}_fmi{name}") for name in _HOT}
        self._bool_get = self._raw("GetBoolean")
        self._bool_set = self._raw("SetBoolean")
        self.component: ctypes.c_void_p | None = None
        self._start_time, self._stop_time = 0.0, None

    def _raw(self, name: str) -> Callable[..., int]:
        function = getattr(self._fmu.dll, f"{self._prefix}_fmi{name}")
        function.restype = ctypes.c_int
        function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
        return function

    def instantiate(self) -> None:
        self._fmu.instantiate(functions=self._callbacks, loggingOn=True)
        if not self._fmu.component:
            raise RuntimeError("fmiInstantiateSlave returned no instance")
        self._instantiated = True
        self.component = ctypes.c_void_p(self._fmu.component)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._start_time, self._stop_time = start_time, stop_time

    def enter_initialization_mode(self) -> None:
        pass  # FMI 1.0 has none: values set before fmiInitializeSlave are its start values

    def _check(self, function: str, status: int | None) -> None:
        # fmpy's FMI 1.0 wrappers raise on an error status and may return None otherwise
        super()._check(function, status or 0)

    def exit_initialization_mode(self) -> None:
        self._check("fmiInitializeSlave", self._fmu.initialize(tStart=self._start_time, stopTime=self._stop_time))

    def terminate(self) -> None:
        self._fmu.terminate()

    def reset(self) -> None:
        self._check("fmiResetSlave", self._fmu.reset())

    def free(self) -> None:
        if self._instantiated:
            self._instantiated = False
            self._fmu.fmi1FreeSlaveInstance(self._fmu.component)
            self.component = None

    def get_state(self) -> object:
        raise FmiCallError("fmiGetFMUstate (FMI 1.0 has no FMU state)", 3)

    def set_state(self, state: object) -> None:
        raise FmiCallError("fmiSetFMUstate (FMI 1.0 has no FMU state)", 3)

    def free_state(self, state: object) -> None:
        pass

    def bind_get(self, buffer: Buffer, start: int = 0, stop: int | None = None) -> Callable[[], int]:
        if buffer.type_name != "Boolean":
            return super().bind_get(buffer, start, stop)
        stop = len(buffer.vrs) if stop is None else stop
        n, comp = stop - start, self._component_address()
        chars = (ctypes.c_ubyte * max(n, 1))()
        vrs = ctypes.addressof(buffer.vr_array) + start * ctypes.sizeof(ctypes.c_uint)
        values, fn = buffer.values, self._bool_get

        def get() -> int:
            status = fn(comp, vrs, n, chars)
            if status <= FMI_WARNING:
                for i in range(n):
                    values[start + i] = 1 if chars[i] else 0
            return status

        return get

    def bind_set(self, buffer: Buffer) -> Callable[[], int]:
        if buffer.type_name != "Boolean":
            return super().bind_set(buffer)
        n, comp = len(buffer.vrs), self._component_address()
        chars = (ctypes.c_ubyte * max(n, 1))()
        vrs, values, fn = ctypes.addressof(buffer.vr_array), buffer.values, self._bool_set

        def set_() -> int:
            for i in range(n):
                chars[i] = 1 if values[i] else 0
            return fn(comp, vrs, n, chars)

        return set_

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        encoded = [v.encode("utf-8") if isinstance(v, str) else bytes(v) for v in values]
        text = (ctypes.c_char_p * len(encoded))(*encoded)
        vr_array = (ctypes.c_uint * len(vrs))(*vrs)
        self._check("fmiSetString", self._raw("SetString")(self._component_address(), ctypes.addressof(vr_array),
                                                          len(vrs), ctypes.addressof(text)))

    def get_string(self, vrs: list[int]) -> list[str]:
        text = (ctypes.c_char_p * len(vrs))()
        vr_array = (ctypes.c_uint * len(vrs))(*vrs)
        self._check("fmiGetString", self._raw("GetString")(self._component_address(), ctypes.addressof(vr_array),
                                                          len(vrs), ctypes.addressof(text)))
        return [(v or b"").decode("utf-8", errors="replace") for v in text]


def open_slave(model_description: ModelDescription, unzip_dir: Path, instance_name: str,
               log_sink: Callable[[LogRecord], None] | None = None) -> SlaveInstance:
    """The slave for an FMU's FMI version: :class:`Fmi1SlaveInstance` for FMI 1.0, else
    :class:`orchestrator.slaves.fmi.SlaveInstance` (it lives here so that fmi.py needs no fmi1)."""
    if model_description.fmiVersion == "1.0":
        return Fmi1SlaveInstance(model_description, unzip_dir, instance_name, log_sink)
    return SlaveInstance(model_description, unzip_dir, instance_name, log_sink)
