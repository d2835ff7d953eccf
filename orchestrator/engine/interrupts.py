"""Ctrl-C and SIGTERM during a run, including a run whose unit never returns from a call.

The first SIGINT or SIGTERM asks for a stop: the run ends after the current step (a batched
run after its cycle) with everything on disk. A unit that hangs inside a call never gives the
master that chance, so a second SIGINT or SIGTERM, or a SIGTERM whose stop has not come
``SIGTERM_GRACE_S`` later while the run has not advanced and a unit is in its call, ends the
run from the signal handler: the whole rows recorded so far are written, ``summary.json`` says which instance was
in which call, unit processes are killed, and the process exits with 130. See
docs/architecture.md (ending a run).

Python runs signal handlers between bytecodes of the main thread, which is where PythonFMU
units and the wait for an isolated unit's answer run. A unit stuck inside a C call (a native
FMU's doStep, a PythonFMU unit in a ctypes call) never lets them run: the run's
:class:`orchestrator.engine.watchdog.Watchdog` thread sees the signals there and gives the same end
(:meth:`StopHandlers.end_from_watchdog`), reading the instance and call from the main thread's
frames. Only a C call that keeps the GIL while it loops is out of reach (SIGKILL ends it; the
rows recorded until it began are on disk, see the watchdog).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

from orchestrator.engine.watchdog import SIGNAL_NAMES, SIGTERM_GRACE_S, main_thread_frame

EXIT_INTERRUPTED = 130

_FMI_NAMES = {"do_step": "doStep", "step": "doStep", "step_with_io": "doStep", "enter_initialization_mode":
              "enterInitializationMode", "exit_initialization_mode": "exitInitializationMode",
              "setup_experiment": "setupExperiment", "instantiate": "instantiate", "terminate": "terminate",
              "free": "freeInstance", "__init__": "instantiate"}


def unit_in_call(frame: FrameType | None, runtimes: list | None = None) -> tuple[str, str] | None:
    """(instance, FMI call) of the unit whose code, or whose process's answer, ``frame`` is in;
    None when the master is in its own code.

    The frames tell: an isolated unit's wait for its process (:class:`RemoteSlave`), a
    PythonFMU slave's own code (in process or ``--direct``), :class:`orchestrator.slaves.fmi.SlaveInstance`
    and ``UnitRuntime`` methods, and the master's generated code, whose line at the call
    names a bound call that ``runtimes`` (the execution's units) tell apart: a native FMU's C
    code has no Python frame of its own, so that line is the only record of whose call it is,
    and it costs the hot loop nothing."""
    from orchestrator.slaves.fmi import SlaveInstance
    from orchestrator.slaves.isolation import RemoteSlave

    found: tuple[str, str] | None = None
    while frame is not None:
        owner = frame.f_locals.get("self")
        name = frame.f_code.co_name
        if isinstance(owner, RemoteSlave):
            message = frame.f_locals.get("message") or ()
            op = message[0] if message else name
            call = message[1] if op == "call" and len(message) > 1 else op
            return owner.name, _FMI_NAMES.get(call, _FMI_NAMES.get(name, str(call)))
        instance = getattr(owner, "instance_name", None)  # a PythonFMU slave, in process or direct
        if isinstance(instance, str):
            # the outermost frame of the slave names the FMI call it serves
            found = (instance, _FMI_NAMES.get(name, name))
        elif found is None:
            master = _master_frame_call(frame, owner, name, runtimes, SlaveInstance)
            if master is not None:
                return master
        frame = frame.f_back
    return found


def _master_frame_call(frame: FrameType, owner: Any, name: str, runtimes: list | None,
                       slave_type: type) -> tuple[str, str] | None:
    if isinstance(owner, slave_type):
        return owner.name, _FMI_NAMES.get(name, name)
    if type(owner).__name__ == "UnitRuntime":
        return owner.name, _RUNTIME_CALLS.get(name, name)
    if runtimes and frame.f_code.co_filename.startswith("<cranesim-generated "):  # orchestrator.engine.codegen
        return _generated_call(frame, runtimes)
    return None


_RUNTIME_CALLS = {"step": "doStep", "set_inputs": "fmi2Set*", "get_outputs": "fmi2Get*"}


def _generated_call(frame: FrameType, runtimes: list) -> tuple[str, str] | None:
    """The unit call on the generated function's current line (see GeneratedCode: its source
    is kept on the function, and the bound calls are its locals)."""
    import re

    function = frame.f_globals.get(frame.f_code.co_name)
    source = getattr(function, "source", None)
    if source is None:
        return None
    lines = source.splitlines()
    if not 0 < frame.f_lineno <= len(lines):
        return None
    local = frame.f_locals
    called = [local[n] for n in re.findall(r"\b([A-Za-z_]\w*)\(", lines[frame.f_lineno - 1]) if n in local]
    for rt in runtimes:
        for fn in called:
            if fn is rt._do_step:
                return rt.name, "doStep"
            for calls, buffers in ((rt._set_calls, list(rt.inputs.values())),
                                   (rt._get_calls, [b for b, _, _ in rt._get_slices]),
                                   (rt._get_calls_frequent, [b for b, _, _ in rt._get_slices_frequent])):
                for call, buffer in zip(calls, buffers):  # noqa: B905 - bound together in UnitRuntime.bind
                    if fn is call:
                        verb = "Set" if calls is rt._set_calls else "Get"
                        return rt.name, f"fmi2{verb}{buffer.type_name}"
    return None


class StopHandlers:
    """SIGINT/SIGTERM handlers for one run (install, then restore)."""

    def __init__(self, request_stop: Callable[[str], None], emergency: Callable[[str, tuple[str, str] | None], Any],
                 progress: Callable[[], float] | None = None, runtimes: Callable[[], list] | None = None) -> None:
        self.request_stop = request_stop
        self.emergency = emergency  # flushes, writes the summary and leaves the process
        # the run's simulated time: a run still advancing is slow, not stuck (it stops on its own)
        self.progress = progress or (lambda: 0.0)
        self.runtimes = runtimes or list  # the execution's units, to read the generated code's calls
        self._ending = threading.Lock()  # one end only: the handler's or the watchdog's
        self._seen = 0.0
        self.requests = 0
        self.previous: dict[int, Any] = {}
        self._first: str | None = None
        self._alarm: Any = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        name = SIGNAL_NAMES.get(signum, f"signal {signum}")
        self.requests += 1
        if self.requests == 1:
            self._first = name
            self.request_stop(name)
            if signum == signal.SIGTERM:
                self._arm()
            return
        self._end(name, unit_in_call(frame, self.runtimes()), "a second stop request")

    def end_from_watchdog(self, name: str, why: str, only_in_call: bool) -> None:
        """The end :meth:`_end` gives, for the main thread stuck where its handler cannot run (see
        :mod:`orchestrator.engine.watchdog`); with ``only_in_call`` only while a unit is in its call."""
        in_call = unit_in_call(main_thread_frame(), self.runtimes())
        if only_in_call and in_call is None:
            return
        self._end(name, in_call, why)

    def _end(self, name: str, in_call: tuple[str, str] | None, why: str) -> None:
        if not self._ending.acquire(blocking=False):
            return  # the other thread is ending the run already
        if in_call is None:
            message = f"interrupted by {name} ({why})"
        else:
            message = f"interrupted by {name} while instance {in_call[0]} was in {in_call[1]}"
        self.emergency(message, in_call)

    def _arm(self) -> None:
        self._seen = self.progress()
        try:
            self._alarm = signal.signal(signal.SIGALRM, self._grace_over)
            signal.setitimer(signal.ITIMER_REAL, SIGTERM_GRACE_S)
        except (ValueError, OSError):  # not the main thread, or no timers: the second signal still works
            self._alarm = None

    def _grace_over(self, signum: int, frame: FrameType | None) -> None:
        in_call = unit_in_call(frame, self.runtimes())
        now = self.progress()
        if in_call is None or now != self._seen:
            self._seen = now
            signal.setitimer(signal.ITIMER_REAL, SIGTERM_GRACE_S)  # busy, not stuck: it stops on its own
            return
        self._end(self._first or "SIGTERM", in_call, "the stop did not come")

    def install(self) -> StopHandlers:
        for sig in SIGNAL_NAMES:
            try:
                self.previous[sig] = signal.signal(sig, self)
            except ValueError:  # not the main thread: the caller handles signals
                pass
        return self

    def restore(self) -> None:
        if self._alarm is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._alarm)
            self._alarm = None
        for sig, handler in self.previous.items():
            try:
                signal.signal(sig, handler)
            except ValueError:
                pass
        self.previous.clear()
