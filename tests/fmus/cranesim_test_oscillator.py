"""Test-only unit: a mass on a spring to ground, coupled to a neighbour by a spring.

m x'' = -k x + k_c (x_other - x), with x_other held over the step. The step is solved
exactly (harmonic oscillator under a constant force), so the only error in a coupled run
is the master's coupling error.
"""

import math

from units.common.fmu_base import CranesimSlave


class TestOscillator(CranesimSlave):
    description = "Mass-spring oscillator coupled through a spring to another one (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("mass", "parameter", 1.0, unit="kg", description="Mass", minimum=0.0)
        self.declare("stiffness", "parameter", 1.0, unit="N/m", description="Spring to ground")
        self.declare("coupling_stiffness", "parameter", 0.0, unit="N/m", description="Spring to the neighbour")
        self.declare("x0", "parameter", 0.0, unit="m", description="Initial position")
        self.declare("v0", "parameter", 0.0, unit="m/s", description="Initial velocity")
        self.declare("x_other", "input", 0.0, unit="m", description="Neighbour's position")
        self.declare("x", "output", 0.0, unit="m", description="Position")
        self.declare("v", "output", 0.0, unit="m/s", description="Velocity")
        self.declare("steps", "output", 0, description="Steps taken")

    def exit_initialization_mode(self):
        self.x = self.x0
        self.v = self.v0

    def step(self, current_time, step_size):
        k_eff = self.stiffness + self.coupling_stiffness
        x_eq = self.coupling_stiffness * self.x_other / k_eff
        w = math.sqrt(k_eff / self.mass)
        c, s = math.cos(w * step_size), math.sin(w * step_size)
        dx = self.x - x_eq
        self.x = x_eq + dx * c + self.v / w * s
        self.v = -dx * w * s + self.v * c
        self.steps += 1
        return True
