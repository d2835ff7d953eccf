"""Test-only unit with the signal names the KPIs look for (``*.base.z``, ``*.load.z``,
``*.wire.tension``, ``*.load.mass``), so sweeps over a sea state give real KPIs.

The deck heaves as a few seeded sinusoids around the peak period; the load follows the deck
through a resonant gain (a crane tip with natural period ``natural_period``), reduced by 90 %
when ``ahc`` is 1. Closed form in time: no state, so every step costs the same.
"""

import math
import random

from units.common.fmu_base import CranesimSlave

G = 9.81
N_COMPONENTS = 5


class TestHeave(CranesimSlave):
    description = "Toy deck heave and load response with KPI signal names (test unit)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare("sea.Hs", "parameter", 2.0, unit="m", description="Significant wave height")
        self.declare("sea.Tp", "parameter", 8.0, unit="s", description="Peak period")
        self.declare("sea.seed", "parameter", 1, description="Seed of the component phases")
        self.declare("ahc", "parameter", 0, description="1: heave compensation removes 90 % of the load motion")
        self.declare("load.mass", "parameter", 1000.0, unit="kg", description="Load mass")
        self.declare("natural_period", "parameter", 6.0, unit="s", description="Resonance of the crane tip")
        self.declare("base.z", "output", 0.0, unit="m", description="Deck heave")
        self.declare("load.z", "output", 0.0, unit="m", description="Load heave")
        self.declare("wire.tension", "output", 0.0, unit="N", description="Wire tension")
        self._components = None

    def _setup(self):
        rng = random.Random(int(self.sea_seed))
        w_p = 2.0 * math.pi / self.sea_Tp
        amplitude = self.sea_Hs / 4.0 * math.sqrt(2.0 / N_COMPONENTS)  # Hs = 4 sigma
        factor = 0.1 if self.ahc == 1 else 1.0
        out = []
        for k in range(N_COMPONENTS):
            w = w_p * (0.8 + 0.1 * k)
            r = w * self.natural_period / (2.0 * math.pi)
            gain = factor / math.sqrt((1.0 - r * r) ** 2 + (0.4 * r) ** 2)
            out.append((w, amplitude, gain, rng.uniform(0.0, 2.0 * math.pi)))
        return out

    def exit_initialization_mode(self):
        self._components = self._setup()
        self._evaluate(0.0)

    def _evaluate(self, t):
        base = load = acc = 0.0
        for w, a, gain, phase in self._components:
            s = math.sin(w * t + phase)
            base += a * s
            load += gain * a * s
            acc -= gain * a * w * w * s
        self.base_z, self.load_z = base, load
        self.wire_tension = self.load_mass * (G - acc)

    def step(self, current_time, step_size):
        self._evaluate(current_time + step_size)
        return True
