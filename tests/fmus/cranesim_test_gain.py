"""Test-only unit with direct feedthrough: y = gain * u + bias, recomputed whenever u is set.

Used to check the master's initialization propagation (chains settle, loops are reported)
and Gauss-Seidel ordering.
"""

from units.common.fmu_base import CranesimSlave


class TestGain(CranesimSlave):
    description = "Static gain with direct feedthrough (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("gain", "parameter", 1.0, description="Gain")
        self.declare("bias", "parameter", 0.0, description="Bias")
        self.declare("u", "input", 0.0, description="Input")
        self.declare("y", "output", 0.0, description="gain * u + bias", depends_on=("u",))

    def set_real(self, vrs, values):
        super().set_real(vrs, values)
        self.y = self.gain * self.u + self.bias

    def exit_initialization_mode(self):
        self.y = self.gain * self.u + self.bias

    def step(self, current_time, step_size):
        self.y = self.gain * self.u + self.bias
        return True
