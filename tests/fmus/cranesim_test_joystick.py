"""Test-only operator: a joystick whose tip-velocity and winch commands follow trapezoids.

Each command rests at 0, ramps to its level between ``start`` and ``start + ramp``, holds,
and ramps back to 0 between ``stop`` and ``stop + ramp`` (the same piecewise-linear
interpolation as a scenario timeline). The outputs hold the value at the end of each step,
as a joystick sampled at the step boundaries would. Drives the system FMU in libcosim.
"""

import bisect

from units.common.fmu_base import CranesimSlave

COMMANDS = ("cmd.vx", "cmd.vy", "cmd.winch_speed")


def trapezoid(t, start, ramp, stop, level):
    """Piecewise-linear through (start, 0), (start + ramp, level), (stop, level), (stop + ramp, 0)."""
    times = (start, start + ramp, stop, stop + ramp)
    values = (0.0, level, level, 0.0)
    i = bisect.bisect_right(times, t)
    if i == 0:
        return values[0]
    if i >= len(times):
        return values[-1]
    t0, t1 = times[i - 1], times[i]
    v0, v1 = values[i - 1], values[i]
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0) if t1 > t0 else v1


class TestJoystick(CranesimSlave):
    description = "Operator joystick with trapezoidal commands (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in COMMANDS:
            key = name.split(".", 1)[1]
            self.declare(f"{key}.start", "parameter", 1.0, unit="s", description=f"{name}: ramp up starts")
            self.declare(f"{key}.ramp", "parameter", 1.0, unit="s", description=f"{name}: ramp duration")
            self.declare(f"{key}.stop", "parameter", 5.0, unit="s", description=f"{name}: ramp down starts")
            self.declare(f"{key}.level", "parameter", 0.0, unit="m/s", description=f"{name}: held value")
            self.declare(name, "output", 0.0, unit="m/s", description=f"Joystick command {name}")
        self._t = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = float(start_time)

    def initialize(self):
        self._sample(self._t)

    def _sample(self, t):
        for name in COMMANDS:
            key = name.split(".", 1)[1]
            value = trapezoid(t, getattr(self, f"{key}_start"), getattr(self, f"{key}_ramp"),
                              getattr(self, f"{key}_stop"), getattr(self, f"{key}_level"))
            setattr(self, name.replace(".", "_"), value)

    def step(self, current_time, step_size):
        self._sample(current_time + step_size)
        return True

    def internal_state(self):
        return {"t": self._t}

    def restore_internal_state(self, state):
        self._t = state["t"]
