"""Test-only unit: a point mass driven by a force (effort in, flow out of a power bond).

The step is exact for a force held over the step, so in a split mass-spring system the
only energy error is the master's sample-and-hold at the bond.
"""

from units.common.fmu_base import CranesimSlave


class TestMass(CranesimSlave):
    description = "Point mass under a held force (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("mass", "parameter", 1.0, unit="kg", description="Mass")
        self.declare("v0", "parameter", 0.0, unit="m/s", description="Initial velocity")
        self.declare("force", "input", 0.0, unit="N", description="Force on the mass")
        self.declare("velocity", "output", 0.0, unit="m/s", description="Velocity")
        self.declare("position", "output", 0.0, unit="m", description="Position")

    def exit_initialization_mode(self):
        self.velocity = self.v0

    def step(self, current_time, step_size):
        a = self.force / self.mass
        self.position += self.velocity * step_size + 0.5 * a * step_size * step_size
        self.velocity += a * step_size
        return True

    def internal_state(self):
        return {}
