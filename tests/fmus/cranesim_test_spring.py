"""Test-only unit: a linear spring-damper to ground (flow in, effort out of a power bond).

Its elongation integrates the held velocity exactly; the force is -k x - c v.
"""

from units.common.fmu_base import CranesimSlave


class TestSpring(CranesimSlave):
    description = "Spring-damper driven by a held velocity (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("stiffness", "parameter", 1.0, unit="N/m", description="Stiffness")
        self.declare("damping", "parameter", 0.0, unit="N.s/m", description="Damping")
        self.declare("x0", "parameter", 0.0, unit="m", description="Initial elongation")
        self.declare("velocity", "input", 0.0, unit="m/s", description="Velocity of the moving end")
        self.declare("force", "output", 0.0, unit="N", description="Force on the moving end")
        self.declare("elongation", "output", 0.0, unit="m", description="Elongation")

    def exit_initialization_mode(self):
        self.elongation = self.x0
        self.force = -self.stiffness * self.elongation - self.damping * self.velocity

    def step(self, current_time, step_size):
        self.elongation += self.velocity * step_size
        self.force = -self.stiffness * self.elongation - self.damping * self.velocity
        return True
