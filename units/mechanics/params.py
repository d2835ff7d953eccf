"""Static parameters of the crane multibody model (MuJoCo's MjModel side, no state)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry

INTEGRATORS = ("euler", "rk4")
"""MuJoCo integrators the model offers; index = the FMU's ``solver.integrator``.

Semi-implicit Euler is the default: with efforts evaluated at the start of each step and
held over it (as co-simulation holds them) it is symplectic Euler, so a conservative crane
keeps its energy (drift 6e-4 of the swing's kinetic energy in 60 s,
``benchmarks/mechanics_physics.py``); RK4 drifted about 100 times more (5.9e-2 in 20 s),
held efforts breaking its order. MuJoCo's implicitfast is left out: with it a payload
resting on the deck kept rattling at centimetres per second.
"""


@dataclass(frozen=True)
class MultibodyParams:
    """Everything that defines the crane, wire, payload and ship hull, in SI units.

    Masses of the crane links are representative of a 50 t SWL knuckle-boom crane (not
    one vendor's); each link's centre of mass sits on its D-H axis at mid-length, so the
    static joint torques follow from the geometry alone.
    """

    geometry: CraneGeometry = field(default_factory=lambda: DEFAULT_GEOMETRY)

    # crane links
    column_mass: float = 15000.0
    """Slewing column (king) rotating with joint 1 (kg)."""
    column_radius: float = 1.4
    boom_mass: float = 12000.0
    boom_section: tuple[float, float] = (1.0, 1.2)
    """Boom box section (width, depth) for inertia and drawing (m)."""
    jib_mass: float = 6000.0
    jib_section: tuple[float, float] = (0.8, 0.9)
    slew_damping: float = 0.0
    """Viscous friction of the slewing ring (N.m.s/rad); the actuators bring their own."""
    boom_damping: float = 0.0
    jib_damping: float = 0.0
    locked: bool = False
    """Hold the crane joints at their initial angles (kinematic lock): a rigid crane."""

    # payload and water
    load_mass: float = 10000.0
    load_size: tuple[float, float, float] = (2.0, 2.0, 1.5)
    """Payload box edges in its own x, y, z (m); collision shape and drag areas."""
    load_volume: float = 1.3
    """Displaced volume when fully submerged (m3): a steel frame, not a closed box."""
    hook_height: float = 0.75
    """Wire attachment (hook) above the payload's centre of mass (m)."""
    drag_coefficient: float = 1.0
    added_mass_coefficient: float = 1.0
    """Added mass = coefficient * water density * displaced volume (submerged part)."""
    water_density: float = 1025.0
    gravity: float = 9.81

    # wire
    wire_EA: float = 1.1e8
    wire_damping_ratio: float = 0.05
    wire_min_length: float = 0.1
    """Shortest paid-out length the model accepts (m); k = EA/L needs L > 0."""

    # ship hull (collision box whose top is the deck)
    hull_length: float = 80.0
    hull_beam: float = 20.0
    hull_depth: float = 10.0
    deck_friction: float = 0.5
    contact_timeconst: float = 0.02
    """MuJoCo contact solref time constant (s) of payload contacts."""
    contact_dampratio: float = 1.0
    end_stop_timeconst: float = 0.005
    """MuJoCo solref time constant (s) of the cylinder end stops (joint limits); MuJoCo keeps it
    at least twice the step. Stiffer than MuJoCo's 0.02 s so a falling boom overshoots its stop
    by millimetres, not centimetres."""

    # solver
    max_step: float = 0.001
    """Largest MuJoCo time step (s); an FMU step is split into equal substeps."""
    integrator: str = "euler"
    prescribed_armature: float = 1.0e12
    """Armature on kinematically prescribed joints (ship DOFs, locked crane): see model.py."""

    def __post_init__(self) -> None:
        positive = {
            "column_mass": self.column_mass, "boom_mass": self.boom_mass, "jib_mass": self.jib_mass,
            "load_mass": self.load_mass, "wire_EA": self.wire_EA, "water_density": self.water_density,
            "gravity": self.gravity, "max_step": self.max_step, "wire_min_length": self.wire_min_length,
            "hull_length": self.hull_length, "hull_beam": self.hull_beam, "hull_depth": self.hull_depth,
            "contact_timeconst": self.contact_timeconst, "column_radius": self.column_radius,
            "end_stop_timeconst": self.end_stop_timeconst,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        nonnegative = {
            "load_volume": self.load_volume, "hook_height": self.hook_height,
            "drag_coefficient": self.drag_coefficient, "added_mass_coefficient": self.added_mass_coefficient,
            "wire_damping_ratio": self.wire_damping_ratio, "deck_friction": self.deck_friction,
            "slew_damping": self.slew_damping, "boom_damping": self.boom_damping,
            "jib_damping": self.jib_damping, "contact_dampratio": self.contact_dampratio,
        }
        for name, value in nonnegative.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if min(self.load_size) <= 0.0 or min(self.boom_section) <= 0.0 or min(self.jib_section) <= 0.0:
            raise ValueError("payload size and link sections must be positive")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")

    @property
    def deck_height(self) -> float:
        """Deck level in the ship frame (m): the crane base stands on it."""
        return float(self.geometry.base_position[2])

    def wire_stiffness(self, length: float) -> float:
        """k = EA / L for a paid-out length L (N/m)."""
        return self.wire_EA / max(length, self.wire_min_length)

    def wire_damping(self, length: float) -> float:
        """c = xi * 2 * sqrt(k m) (N.s/m), m the payload mass (docs/physics.md#cranemultibody)."""
        return self.wire_damping_ratio * 2.0 * math.sqrt(self.wire_stiffness(length) * self.load_mass)
