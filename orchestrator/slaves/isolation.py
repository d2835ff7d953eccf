"""Each FMU in its own process, so a unit that crashes cannot take the master down.

:class:`RemoteSlave` has the interface of :class:`orchestrator.slaves.fmi.SlaveInstance`; the FMU
itself lives in a child process (``multiprocessing`` spawn context) that owns a real
``SlaveInstance``. A step costs one round trip: the inputs go with the doStep request and
the outputs come back with its answer. When the child dies, the next call says so
(status ``DIED``) instead of hanging or crashing the master. A doStep that gets no answer
within ``step_timeout`` seconds (``--step-timeout``) kills the child (status ``TIMED_OUT``).
The child dies with the master, even when the master is killed (``orchestrator.slaves.lifeline``).
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription

from orchestrator.slaves.fmi import FMI_WARNING, PROCESS_DIED, STEP_TIMED_OUT, Buffer, FmiCallError, LogRecord

DIED = PROCESS_DIED
TIMED_OUT = STEP_TIMED_OUT
DEFAULT_STEP_TIMEOUT = 60.0  # s: no unit of a real-time crane model needs a minute for one step
OTHER_CALL_TIMEOUT = 300.0  # s


class UnitProcessDied(Exception):
    def __init__(self, name: str, exitcode: int | None) -> None:
        self.exitcode = exitcode
        super().__init__(f"the process of unit {name!r} died (exit code {exitcode})")


def _serve(conn, md_path: str, unzip_dir: str, instance_name: str,  # child entry point
           parent_pid: int | None = None) -> None:
    from orchestrator.slaves.lifeline import die_with_parent

    die_with_parent(parent_pid)
    from fmpy import read_model_description

    from orchestrator.slaves.fmi1 import open_slave

    md = read_model_description(md_path, validate=False)
    slave = open_slave(md, Path(unzip_dir), instance_name)
    get_buffers: dict[str, Buffer] = {}
    set_buffers: dict[str, Buffer] = {}
    sent_logs = 0
    while True:
        try:
            request = conn.recv()
        except EOFError:
            return
        op, args = request[0], request[1:]
        try:
            if op == "step":
                t, h, inputs = args
                status = 0
                for type_name, values in inputs.items():
                    buf = set_buffers[type_name]
                    for i, v in enumerate(values):
                        buf.values[i] = v
                    status = max(status, slave.bind_set(buf)())
                if status <= FMI_WARNING:
                    status = slave.bind_do_step()(t, h)
                outputs = {}
                if status <= FMI_WARNING:
                    for type_name, buf in get_buffers.items():
                        slave.bind_get(buf)()
                        outputs[type_name] = list(buf.values)
                reply: Any = (status, outputs)
            elif op == "buffers":
                gets, sets = args
                get_buffers = {t: Buffer(t, vrs) for t, vrs in gets.items()}
                set_buffers = {t: Buffer(t, vrs) for t, vrs in sets.items()}
                reply = None
            elif op == "call":
                name, call_args = args
                result = getattr(slave, name)(*call_args)
                reply = result if name in ("get_values", "last_error_message") else None
            elif op == "quit":
                conn.send(("ok", None, []))
                return
            else:
                raise ValueError(f"unknown request {op!r}")
            new_logs = slave.log[sent_logs:] if sent_logs <= len(slave.log) else slave.log
            sent_logs = len(slave.log)
            conn.send(("ok", reply, [(r.status, r.category, r.message) for r in new_logs]))
        except FmiCallError as exc:
            conn.send(("fmi", (exc.function, exc.status), []))
        except Exception:  # noqa: BLE001 - report to the master, keep serving
            conn.send(("error", traceback.format_exc(), []))


class RemoteSlave:
    """An FMU instance in a child process, behind SlaveInstance's interface."""

    combined_step = True

    def __init__(self, model_description: ModelDescription, unzip_dir: Path, instance_name: str,
                 log_sink: Callable[[LogRecord], None] | None = None, step_timeout: float | None = None) -> None:
        import os

        self.md = model_description
        self.name = instance_name
        self.log: list[LogRecord] = []
        self.step_timeout = DEFAULT_STEP_TIMEOUT if step_timeout is None else float(step_timeout)
        self._timed_out = False
        self._log_sink = log_sink
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve, args=(child, str(Path(unzip_dir) / "modelDescription.xml"),
                                                         str(unzip_dir), instance_name, os.getpid()), daemon=True)
        self._process.start()
        child.close()
        self._dead = False
        self._gets: dict[str, Buffer] = {}
        self._sets: dict[str, Buffer] = {}

    def _request(self, *message: Any) -> Any:
        if self._dead:
            raise UnitProcessDied(self.name, self._process.exitcode)
        try:
            self._conn.send(message)
            # other calls (instantiation imports the unit's libraries) get more time, never forever
            timeout = self.step_timeout if message[0] == "step" else max(self.step_timeout, OTHER_CALL_TIMEOUT)
            if not self._conn.poll(timeout):
                self._timed_out = True
                self.kill()
                raise UnitProcessDied(self.name, self._process.exitcode)
            kind, payload, logs = self._conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
            self._dead = True
            self._process.join(timeout=5)
            raise UnitProcessDied(self.name, self._process.exitcode) from None
        for status, category, text in logs:
            record = LogRecord(self.name, status, category, text)
            self.log.append(record)
            if self._log_sink is not None:
                self._log_sink(record)
        if kind == "fmi":
            raise FmiCallError(*payload)
        if kind == "error":
            raise RuntimeError(f"unit process of {self.name!r} failed: {payload}")
        return payload

    def kill(self) -> None:
        """End the unit's process at once (a hung step, or the master leaving in a hurry)."""
        self._dead = True
        if self._process.is_alive():
            self._process.kill()
        self._process.join(timeout=5)

    def last_error_message(self) -> str:
        if self._timed_out:
            return (f"no answer within the step timeout of {self.step_timeout:g} s (--step-timeout); "
                    "the unit's process was killed")
        if self._dead:
            return f"the unit's process died (exit code {self._process.exitcode})"
        for record in reversed(self.log):
            if record.status >= FMI_WARNING:
                return record.message
        return ""

    # lifecycle
    def _call(self, name: str, *args: Any) -> Any:
        return self._request("call", name, args)

    def instantiate(self) -> None:
        self._call("instantiate")

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._call("setup_experiment", start_time, stop_time)

    def enter_initialization_mode(self) -> None:
        self._call("enter_initialization_mode")

    def exit_initialization_mode(self) -> None:
        self._call("exit_initialization_mode")

    def terminate(self) -> None:
        self._call("terminate")

    def free(self) -> None:
        if not self._dead and self._process.is_alive():
            try:
                self._call("free")
                self._request("quit")
            except (UnitProcessDied, RuntimeError, FmiCallError):
                pass
        self._process.join(timeout=5)
        if self._process.is_alive():
            self._process.kill()
        self._conn.close()

    def set_values(self, type_name: str, vrs: list[int], values: list) -> None:
        self._call("set_values", type_name, vrs, list(values))

    def get_values(self, type_name: str, vrs: list[int]) -> list:
        return self._call("get_values", type_name, vrs)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._call("set_string", vrs, values)

    # hot path: buffers are registered once; a step sends inputs and receives outputs
    def bind_get(self, buffer: Buffer, start: int = 0, stop: int | None = None) -> Callable[[], int]:
        if start != 0 or stop not in (None, len(buffer.vrs)):
            raise ValueError("an isolated unit moves whole output buffers")
        self._gets[buffer.type_name] = buffer
        self._sync_buffers()

        def get() -> int:
            try:
                values = self._call("get_values", buffer.type_name, buffer.vrs)
            except UnitProcessDied:
                return DIED
            for i, v in enumerate(values):
                buffer.values[i] = v
            return 0

        return get

    def bind_set(self, buffer: Buffer) -> Callable[[], int]:
        self._sets[buffer.type_name] = buffer
        self._sync_buffers()

        def put() -> int:
            try:
                self._call("set_values", buffer.type_name, buffer.vrs, list(buffer.values))
            except UnitProcessDied:
                return DIED
            return 0

        return put

    def _sync_buffers(self) -> None:
        self._request("buffers", {t: b.vrs for t, b in self._gets.items()}, {t: b.vrs for t, b in self._sets.items()})

    def step_with_io(self, t: float, h: float, inputs: list[Buffer], outputs: list[Buffer]) -> int:
        try:
            status, values = self._request("step", t, h, {b.type_name: list(b.values) for b in inputs})
        except UnitProcessDied:
            return TIMED_OUT if self._timed_out else DIED
        except FmiCallError as exc:
            return exc.status
        for buf in outputs:
            got = values.get(buf.type_name)
            if got is not None:
                for i, v in enumerate(got):
                    buf.values[i] = v
        return status

    def bind_do_step(self) -> Callable[[float, float], int]:
        raise NotImplementedError("RemoteSlave steps through step_with_io")
