"""Child processes that die with their parent (isolated units, sweep workers).

A process that the master starts must not outlive it, even when the master is killed with
SIGKILL and runs no clean-up: Linux's ``PR_SET_PDEATHSIG`` has the kernel send the child
SIGKILL when its parent goes. See docs/architecture.md (processes).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> bool:
    """Ask the kernel to kill this process when its parent ends; True when that is in force.

    ``parent_pid``: the pid the parent had when it started us. If it has already gone (the
    parent died before this call), this process ends at once instead of running orphaned.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died between fork and prctl: nobody waits for this process
    return armed
