"""Test-only unit that fails on purpose at ``fail_time``: how the master handles faults.

mode 0: never fails; 1: doStep returns error; 2: a Python exception inside doStep;
3: the output becomes NaN; 4: the output becomes +Inf; 5: the process dies (os._exit);
6: the step never returns (a hung unit: it sleeps in short naps, so it stays stoppable only by signals);
7: every step takes 0.3 s of wall time (slow, not stuck);
8: the step never returns from a C call (ctypes: a mutex locked twice by its thread; signals
   do not end that wait, and ctypes releases the GIL over it, as a native call does).
"""

import ctypes
import math
import os
import time

from units.common.fmu_base import CranesimSlave


class TestFaulty(CranesimSlave):
    description = "Unit that fails on purpose (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("mode", "parameter", 0,
                     description="0 none, 1 error, 2 exception, 3 NaN, 4 Inf, 5 die, 6 hang, 7 slow, "
                     "8 hang in C")
        self.declare("fail_time", "parameter", 1.0, unit="s", description="When to fail")
        self.declare("u", "input", 0.0, description="Input, passed through")
        self.declare("y", "output", 0.0, description="Input plus time")

    def step(self, current_time, step_size):
        t_end = current_time + step_size
        if t_end >= self.fail_time - 1e-12:
            if self.mode == 1:
                self.log("failing on purpose")
                return False
            if self.mode == 2:
                raise RuntimeError("exception on purpose")
            if self.mode == 3:
                self.y = math.nan
                return True
            if self.mode == 4:
                self.y = math.inf
                return True
            if self.mode == 5:
                os._exit(17)
            if self.mode == 6:
                while True:
                    time.sleep(0.05)
            if self.mode == 7:
                time.sleep(0.3)
            if self.mode == 8:
                libc = ctypes.CDLL(None)
                mutex = ctypes.create_string_buffer(64)  # zeros: PTHREAD_MUTEX_INITIALIZER in glibc
                libc.pthread_mutex_lock(mutex)
                libc.pthread_mutex_lock(mutex)  # a normal mutex relocked by its owner waits forever
        self.y = self.u + t_end
        return True
