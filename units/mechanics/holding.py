"""Closed-valve crane actuators: a stand-in that holds the crane still without hydraulics.

With its valves closed a hydraulic cylinder is an oil spring (stiffness about
``beta A^2 / V``) with some damping; a slew drive with a closed valve and a brake is a stiff
torsion spring. :class:`HoldingActuators` computes those efforts from CraneMultibody
outputs, so tests, benchmarks and scenarios can hold the crane at an attitude while the
ship, wire and payload move. With zero damping its forces derive from the potential
:meth:`HoldingActuators.energy`, which energy-conservation checks add to the total.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class HoldingActuators:
    """Efforts ``F = preload - K (stroke - stroke_hold) - C velocity`` and the slew analogue."""

    slew_hold: float
    """Slew angle held (rad)."""
    boom_stroke_hold: float
    """Boom cylinder stroke held (m)."""
    jib_stroke_hold: float
    """Jib cylinder stroke held (m)."""
    boom_preload: float = 0.0
    """Boom cylinder force at the held stroke (N): the static force makes the hold sag-free."""
    jib_preload: float = 0.0
    cylinder_stiffness: float = 1.0e8
    """Oil-column stiffness (N/m): 1 GPa, 0.1 m2 piston, 0.1 m3 of oil under it."""
    cylinder_damping: float = 1.0e7
    """(N.s/m) about half of critical for the luffing modes of the default crane."""
    slew_stiffness: float = 1.0e9
    """(N.m/rad)"""
    slew_damping: float = 1.0e8
    """(N.m.s/rad)"""

    def efforts(self, out: object) -> tuple[float, float, float]:
        """(slew torque N.m, boom force N, jib force N) from an object with the model's outputs."""
        torque = -self.slew_stiffness * (out.slew_angle - self.slew_hold) - self.slew_damping * out.slew_rate
        boom = (self.boom_preload - self.cylinder_stiffness * (out.boom_cyl_stroke - self.boom_stroke_hold)
                - self.cylinder_damping * out.boom_cyl_velocity)
        jib = (self.jib_preload - self.cylinder_stiffness * (out.jib_cyl_stroke - self.jib_stroke_hold)
               - self.cylinder_damping * out.jib_cyl_velocity)
        return torque, boom, jib

    def energy(self, out: object) -> float:
        """Potential of the spring and preload forces (J), zero at the held attitude."""
        ds = out.slew_angle - self.slew_hold
        db = out.boom_cyl_stroke - self.boom_stroke_hold
        dj = out.jib_cyl_stroke - self.jib_stroke_hold
        return (0.5 * self.slew_stiffness * ds * ds
                + 0.5 * self.cylinder_stiffness * (db * db + dj * dj)
                - self.boom_preload * db - self.jib_preload * dj)

    def apply(self, model: object) -> None:
        """Write the efforts into a :class:`CraneMultibodyModel`'s inputs."""
        inp = model.inputs
        inp.slew_torque, inp.boom_cyl_force, inp.jib_cyl_force = self.efforts(model.outputs)
