"""Ending a process that has loaded PythonFMU units.

PythonFMU 0.7.0 libraries corrupt the heap in their exit-time clean-up in some runs ("corrupted
double-linked list", an abort after every result is written: PythonFMU issue 228). A process
that has loaded one flushes its output and leaves without interpreter finalization, keeping
its exit status.
"""

from __future__ import annotations

import os
import sys
import threading
from typing import NoReturn

QUIET_THREAD = "cranesim-watchdog"  # the name of orchestrator.engine.watchdog's thread


def busy_threads() -> int:
    """Threads that compete for the GIL: every thread but a run's watchdog, which wakes five
    times a second (:meth:`orchestrator.slaves.fmi.SlaveInstance._hot` keeps the GIL over PythonFMU
    calls while the run is the only such thread)."""
    return sum(1 for t in threading.enumerate() if t.name != QUIET_THREAD)


def end_process(code: int | None = 0) -> NoReturn:
    """Remove this process's temporary extractions, flush stdout and stderr, then end the
    process with ``code`` (None counts as 0)."""
    archive = sys.modules.get("orchestrator.formats.archive")
    if archive is not None:
        try:
            archive.remove_temporary()
        except Exception:  # noqa: BLE001 - clean-up must not change the exit code
            pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe must not change the exit code
            pass
    os._exit(0 if code is None else int(code))


def process_wall_seconds() -> float | None:
    """Wall time since this process started (interpreter start-up and imports included), from
    /proc; None where there is no /proc. The completion line reports it beside the run's own
    times, so the three add up to what the user waited."""
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            # the command name (field 2) may hold spaces: the fields after it follow the last ')'
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime", encoding="ascii") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None
