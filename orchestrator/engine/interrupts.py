"""Ctrl-C and SIGTERM during a run, including a run whose unit never returns from a call.

The first SIGINT or SIGTERM asks for a stop: the run ends after the current step (a batched
run after its cycle) with everything on disk. A unit that hangs inside a call never gives the
master that chance, so a second SIGINT or SIGTERM, or a SIGTERM whose stop has not come
``SIGTERM_GRACE_S`` later while the run has not advanced and a unit is in its call, ends the
run from the signal handler: the whole rows recorded so far are written, ``summary.json`` says which instance was
in which call, unit processes are killed, and the process exits with 130. See
docs/architecture.md (ending a run).

Python runs signal handlers between bytecodes of the main thread, which is where PythonFMU
units and the wait for an isolated unit's answer run; a native FMU that loops in C without
returning cannot be interrupted this way (only SIGKILL ends it, and its rows since the last
flush, at most one second's worth, are lost).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from types import FrameType
from typing import Any

SIGNAL_NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}
EXIT_INTERRUPTED = 130
# a supervisor's SIGTERM gets a stop at the end of the step; a run still inside one unit call
# this much later is stuck there (a step of a real-time model takes milliseconds)
SIGTERM_GRACE_S = 1.0

_FMI_NAMES = {"do_step": "doStep", "step": "doStep", "step_with_io": "doStep", "enter_initialization_mode":
              "enterInitializationMode", "exit_initialization_mode": "exitInitializationMode",
              "setup_experiment": "setupExperiment", "instantiate": "instantiate", "terminate": "terminate",
              "free": "freeInstance", "__init__": "instantiate"}


def unit_in_call(frame: FrameType | None) -> tuple[str, str] | None:
    """(instance, FMI call) of the unit whose code, or whose process's answer, ``frame`` is in;
    None when the master is in its own code."""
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
        frame = frame.f_back
    return found


class StopHandlers:
    """SIGINT/SIGTERM handlers for one run (install, then restore)."""

    def __init__(self, request_stop: Callable[[str], None], emergency: Callable[[str, tuple[str, str] | None], Any],
                 progress: Callable[[], float] | None = None) -> None:
        self.request_stop = request_stop
        self.emergency = emergency  # flushes, writes the summary and leaves the process
        # the run's simulated time: a run still advancing is slow, not stuck (it stops on its own)
        self.progress = progress or (lambda: 0.0)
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
        self._end(name, unit_in_call(frame), "a second stop request")

    def _end(self, name: str, in_call: tuple[str, str] | None, why: str) -> None:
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
        in_call = unit_in_call(frame)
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
