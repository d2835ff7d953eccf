"""The one crane geometry shared by CraneMultibody and CraneController.

The controller inverts the crane's kinematics, so both units must use the same numbers:
the multibody model (``units.mechanics``) builds its MuJoCo bodies, joint axes, cylinder
attachment sites and end stops from a :class:`CraneGeometry`, and the controller's
Jacobian and cylinder-velocity maps come from the same object.

Frames (the paper's Fig. 3, Denavit-Hartenberg, standard convention):

* ship frame: x forward, y port, z up, origin at the ship's reference point on the mean
  waterline; the world frame is this frame at rest (no yaw: the ship's x-z plane stays the
  world x-z plane).
* frame 0, the crane base: origin on the deck at :attr:`CraneGeometry.base_position` (ship
  frame), axes parallel to the ship's. Slew angle 0 points the boom forward (+x); slewing
  is positive about +z (towards port).
* joint 1 (slew) about z0; D-H row (theta1, d=pedestal_height, a=0, alpha=+90 deg). Frame 1
  sits on the boom hinge: x1 horizontal along the boom's heading, y1 up, z1 the hinge axis.
* joint 2 (boom luffing) about z1; row (theta2, 0, L2, 0). theta2 is the boom's elevation
  above the deck plane, positive up.
* joint 3 (jib) about z2; row (theta3, 0, L3, 0). theta3 is the jib's angle *relative to
  the boom* (the paper's convention), negative when the jib knuckles down.
* frame 3 is the jib tip (the wire sheave).

Tip position in frame 0: ``x = c1 (L2 c2 + L3 c23)``, ``y = s1 (L2 c2 + L3 c23)``,
``z = h + L2 s2 + L3 s23``; its Jacobian is the paper's eq. (1).

Cylinders. Each luffing cylinder is a straight two-force member between a pin on the
lower link and a pin on the upper link. Pins are given as (x, z) in the luffing plane of
the link that carries them, with the origin on that link's own hinge (for the boom
cylinder's lower pin: the slewing column with the origin on the boom hinge; for the jib
cylinder's lower pin: the boom, origin on the boom hinge), x along the link, z
perpendicular to it (up when the link is horizontal). The pin-to-pin length follows from
the triangle the two pins make with the hinge between them (law of cosines), the stroke is
``length - min_length`` and the end stops at stroke 0 and full stroke are the joint
limits. By virtual work a cylinder force F gives the joint torque ``F * dl/dtheta``.

Default attachment points (chosen for this project like the defaults in docs/physics.md#reference-crane: a plausible
50 t SWL knuckle-boom crane, not one vendor's; the strokes set the joint ranges):

* boom cylinder: lower pin 2.5 m below and 0.1 m in front of the boom hinge on the
  slewing column, upper pin 4.8 m along the boom, 0.7 m under its axis; retracted length
  4.2 m (3.0 m stroke + 1.2 m dead length). Boom range -19.4 deg .. +75.9 deg; the lever
  arm dl/dtheta is 2.5 m at the lowest (heaviest) position and 0.70 m at the top.
* jib cylinder: lower pin under the boom, 4.75 m behind the knuckle, 0.7 m below the
  boom axis; upper pin on a lever under the jib, 1.3 m out and 0.55 m below the jib axis;
  retracted length 3.5 m (2.5 m stroke + 1.0 m dead length). Extending the cylinder
  unfolds the jib; relative range -129.4 deg (folded) .. -4.8 deg (almost in line), lever
  arm 0.64 m folded, 0.67 m extended and 1.36 m at -90 deg.

Pins are fixed on their links: a geometry with another ``boom_length`` needs its own
``jib_cylinder`` too (its lower pin is measured from the boom hinge).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Cylinder:
    """A luffing cylinder: hydraulic size and its two pins (see the module docstring)."""

    bore: float
    """Piston diameter (m)."""
    rod: float
    """Rod diameter (m)."""
    stroke: float
    """Full stroke (m)."""
    min_length: float
    """Pin-to-pin length fully retracted (m)."""
    lower_pin: Vec2
    """(x, z) on the lower link (m), origin on the boom hinge: the slewing column's frame for
    the boom cylinder, the boom's frame for the jib cylinder."""
    upper_pin: Vec2
    """(x, z) on the upper link (m), origin on the hinge the cylinder drives."""
    count: int = 1
    """Cylinders acting in parallel (areas scale with it; the geometry is one line)."""

    @property
    def max_length(self) -> float:
        """Pin-to-pin length fully extended (m)."""
        return self.min_length + self.stroke

    @property
    def area_piston(self) -> float:
        """Total piston-side area of all parallel cylinders (m2)."""
        return self.count * math.pi / 4.0 * self.bore**2

    @property
    def area_annulus(self) -> float:
        """Total rod-side (annulus) area of all parallel cylinders (m2)."""
        return self.count * math.pi / 4.0 * (self.bore**2 - self.rod**2)


def _polar(p: Vec2) -> tuple[float, float]:
    return math.hypot(p[0], p[1]), math.atan2(p[1], p[0])


@dataclass(frozen=True)
class CylinderTriangle:
    """A cylinder's hinge-pin-pin triangle: l(theta)^2 = r1^2 + r2^2 - 2 r1 r2 cos(theta + phi)."""

    r1: float
    r2: float
    phi: float  # psi = theta + phi is the angle at the hinge between the two pins

    def length(self, theta: float) -> float:
        psi = theta + self.phi
        return math.sqrt(self.r1**2 + self.r2**2 - 2.0 * self.r1 * self.r2 * math.cos(psi))

    def dl_dtheta(self, theta: float) -> float:
        psi = theta + self.phi
        return self.r1 * self.r2 * math.sin(psi) / self.length(theta)

    def angle(self, length: float) -> float:
        # psi in (0, pi): the branch the cylinder works on (the pins never cross the hinge)
        c = (self.r1**2 + self.r2**2 - length**2) / (2.0 * self.r1 * self.r2)
        if not -1.0 <= c <= 1.0:
            raise ValueError(f"cylinder length {length} m cannot be reached by this triangle")
        return math.acos(c) - self.phi


def _rot2(p: Vec2, theta: float) -> Vec2:
    c, s = math.cos(theta), math.sin(theta)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def ship_rotation(roll: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """Ship-to-world rotation ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (z-y-x Euler angles), exact.

    Right-handed: positive roll lowers the starboard side (-y), positive pitch lowers the
    bow (+x), positive yaw turns the bow to port, so a point's height changes by
    ``+y*roll - x*pitch`` for small angles (yaw does not move it vertically).
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    if yaw == 0.0:
        return ry @ rx
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def ship_to_world(point_ship: np.ndarray | Vec3, heave: float, roll: float, pitch: float, surge: float = 0.0,
                  sway: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """World position of a point given in the ship frame, for the ship pose (six degrees of freedom)."""
    return ship_rotation(roll, pitch, yaw) @ np.asarray(point_ship, dtype=float) + np.array([surge, sway, heave])


DEFAULT_ATTITUDE: tuple[float, float, float] = (0.0, math.pi / 4, -math.pi / 3)
"""Slew, boom and jib angles (rad) the crane starts at unless told otherwise: boom forward at
45 degrees, jib knuckled down 60 degrees (tip 22.9 m out, 14.2 m above the crane base). The
one definition: CraneMultibody's ``*.angle0`` defaults, its holding efforts' start values and
the shipped systems (``orchestrator/shipped.py``) take it from here."""


def arm_jacobian_rows(t1: float, t2: float, t3: float, a2: float,
                      a3: float) -> tuple[tuple[float, float, float], ...]:
    """The paper's eq. (1) for the point ``a2`` along the boom and then ``a3`` along the jib:
    ``d(point in frame 0) / d(theta1, theta2, theta3)``, rows x, y, z, as nested tuples.

    With ``(a2, a3) = (L2, L3)`` it is the tip's Jacobian (:meth:`CraneGeometry.jacobian`, the
    controller's resolved rates); with a link's centre of mass it is what the statics' virtual
    work needs. The one formula every unit evaluates, so all round alike.
    """
    s1, c1 = math.sin(t1), math.cos(t1)
    reach = a2 * math.cos(t2) + a3 * math.cos(t2 + t3)
    rise = a2 * math.sin(t2) + a3 * math.sin(t2 + t3)
    s23 = math.sin(t2 + t3)
    return ((-s1 * reach, -c1 * rise, -a3 * c1 * s23),
            (c1 * reach, -s1 * rise, -a3 * s1 * s23),
            (0.0, reach, a3 * math.cos(t2 + t3)))


def point_rise(point: np.ndarray | Vec3, roll: float, pitch: float, roll_rate: float = 0.0,
               pitch_rate: float = 0.0) -> tuple[float, float]:
    """How far a ship-fixed point rises through the ship's rotation, and how fast (m, m/s).

    The height of ``R r`` less the point's own ``z``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, whose
    bottom row does not depend on yaw: ``-sin(p) x + cos(p) sin(r) y + cos(p) cos(r) z - z``,
    ``y roll - x pitch`` for small angles; the rate by the chain rule. The lever-arm term of
    heave compensation (docs/physics.md, CraneController).
    """
    x, y, z = (float(c) for c in point)
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    rise = -sp * x + cp * sr * y + cp * cr * z - z
    rate = (cp * cr * y - cp * sr * z) * roll_rate - (cp * x + sp * sr * y + sp * cr * z) * pitch_rate
    return rise, rate


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def _default_boom_cylinder() -> Cylinder:
    return Cylinder(bore=0.360, rod=0.250, stroke=3.0, min_length=4.2,
                    lower_pin=(0.1, -2.5), upper_pin=(4.8, -0.7))


def _default_jib_cylinder() -> Cylinder:
    return Cylinder(bore=0.320, rod=0.220, stroke=2.5, min_length=3.5,
                    lower_pin=(16.0 - 4.75, -0.7), upper_pin=(1.3, -0.55))


@dataclass(frozen=True)
class CraneGeometry:
    """Knuckle-boom crane geometry: links, base position, cylinders, limits (SI units)."""

    pedestal_height: float = 6.0
    """Boom hinge (joint 2) above the crane base on the deck, D-H d1 (m)."""
    boom_length: float = 16.0
    """L2: boom hinge to jib hinge (m)."""
    jib_length: float = 12.0
    """L3: jib hinge to jib tip (m)."""
    base_position: Vec3 = (10.0, -8.0, 4.0)
    """Crane base (foot of the pedestal on the deck) in the ship frame (m)."""
    boom_cylinder: Cylinder = field(default_factory=_default_boom_cylinder)
    jib_cylinder: Cylinder = field(default_factory=_default_jib_cylinder)
    slew_range: tuple[float, float] | None = None
    """Slew limits (rad); None: unlimited slewing ring."""

    def __post_init__(self) -> None:
        if min(self.pedestal_height, self.boom_length, self.jib_length) <= 0.0:
            raise ValueError("pedestal height and link lengths must be positive")
        for name in ("boom", "jib"):
            cyl = getattr(self, f"{name}_cylinder")
            tri = getattr(self, f"{name}_triangle")
            lo, hi = abs(tri.r1 - tri.r2), tri.r1 + tri.r2
            if not (lo < cyl.min_length < cyl.max_length < hi):
                raise ValueError(f"{name} cylinder lengths {cyl.min_length}..{cyl.max_length} m are "
                                 f"outside what its pins allow ({lo:.3f}..{hi:.3f} m)")

    # ------------------------------------------------------------------ triangles
    @functools.cached_property
    def boom_triangle(self) -> CylinderTriangle:
        """The boom cylinder's triangle about the boom hinge (built once per geometry)."""
        # lower pin on the slewing column, upper pin on the boom, hinge at the origin of both
        r1, p1 = _polar(self.boom_cylinder.lower_pin)
        r2, p2 = _polar(self.boom_cylinder.upper_pin)
        return CylinderTriangle(r1, r2, p2 - p1)

    @functools.cached_property
    def jib_triangle(self) -> CylinderTriangle:
        """The jib cylinder's triangle about the jib hinge (built once per geometry)."""
        # lower pin on the boom, re-expressed about the jib hinge at (L2, 0)
        lx, lz = self.jib_cylinder.lower_pin
        r1, p1 = _polar((lx - self.boom_length, lz))
        r2, p2 = _polar(self.jib_cylinder.upper_pin)
        return CylinderTriangle(r1, r2, p2 - p1)

    # ------------------------------------------------------------------ D-H kinematics
    def dh_table(self, theta: np.ndarray | tuple[float, float, float]) -> list[tuple[float, float, float, float]]:
        """D-H rows (theta, d, a, alpha) of joints 1..3 (the paper's Fig. 3)."""
        t1, t2, t3 = (float(t) for t in theta)
        return [(t1, self.pedestal_height, 0.0, math.pi / 2.0),
                (t2, 0.0, self.boom_length, 0.0),
                (t3, 0.0, self.jib_length, 0.0)]

    def dh_frames(self, theta: np.ndarray | tuple[float, float, float]) -> list[np.ndarray]:
        """Homogeneous transforms of D-H frames 0..3 in the crane base frame (frame 0)."""
        frames = [np.eye(4)]
        for row in self.dh_table(theta):
            frames.append(frames[-1] @ _dh(*row))
        return frames

    def tip_position(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """Jib tip in the crane base frame (m), closed form of the D-H chain."""
        t1, t2, t3 = (float(t) for t in theta)
        reach = self.boom_length * math.cos(t2) + self.jib_length * math.cos(t2 + t3)
        return np.array([math.cos(t1) * reach, math.sin(t1) * reach,
                         self.pedestal_height + self.boom_length * math.sin(t2)
                         + self.jib_length * math.sin(t2 + t3)])

    def tip_position_ship(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """Jib tip in the ship frame (m)."""
        return self.tip_position(theta) + np.asarray(self.base_position, dtype=float)

    def tip_position_world(self, theta: np.ndarray | tuple[float, float, float],
                           heave: float = 0.0, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
        """Jib tip in the world frame for a ship pose (m)."""
        return ship_to_world(self.tip_position_ship(theta), heave, roll, pitch)

    def base_position_world(self, heave: float = 0.0, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
        """Crane base (frame 0 origin) in the world frame (m)."""
        return ship_to_world(self.base_position, heave, roll, pitch)

    def jacobian(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """The paper's eq. (1): d(tip in frame 0)/d(theta1, theta2, theta3) (:func:`arm_jacobian_rows`)."""
        t1, t2, t3 = (float(t) for t in theta)
        return np.array(arm_jacobian_rows(t1, t2, t3, self.boom_length, self.jib_length))

    # ------------------------------------------------------------------ cylinders
    def boom_cylinder_length(self, theta2: float) -> float:
        """Boom cylinder pin-to-pin length at boom angle theta2 (m)."""
        return self.boom_triangle.length(theta2)

    def jib_cylinder_length(self, theta3: float) -> float:
        """Jib cylinder pin-to-pin length at relative jib angle theta3 (m)."""
        return self.jib_triangle.length(theta3)

    def boom_cylinder_dl_dtheta(self, theta2: float) -> float:
        """Boom cylinder lever arm dl/dtheta2 (m/rad): v_cyl = dl/dtheta * dtheta (eq. 3)."""
        return self.boom_triangle.dl_dtheta(theta2)

    def jib_cylinder_dl_dtheta(self, theta3: float) -> float:
        """Jib cylinder lever arm dl/dtheta3 (m/rad): v_cyl = dl/dtheta * dtheta (eq. 4)."""
        return self.jib_triangle.dl_dtheta(theta3)

    def boom_stroke(self, theta2: float) -> float:
        """Boom cylinder stroke (m) at boom angle theta2; 0 fully retracted."""
        return self.boom_cylinder_length(theta2) - self.boom_cylinder.min_length

    def jib_stroke(self, theta3: float) -> float:
        """Jib cylinder stroke (m) at relative jib angle theta3; 0 fully retracted."""
        return self.jib_cylinder_length(theta3) - self.jib_cylinder.min_length

    def boom_angle_from_stroke(self, stroke: float) -> float:
        """Inverse of :meth:`boom_stroke` (rad)."""
        return self.boom_triangle.angle(stroke + self.boom_cylinder.min_length)

    def jib_angle_from_stroke(self, stroke: float) -> float:
        """Inverse of :meth:`jib_stroke` (rad)."""
        return self.jib_triangle.angle(stroke + self.jib_cylinder.min_length)

    def cylinder_velocities(self, theta: np.ndarray | tuple[float, float, float],
                            dtheta: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """Boom and jib cylinder velocities from joint rates (eqs. 3-4), m/s."""
        return (self.boom_cylinder_dl_dtheta(float(theta[1])) * float(dtheta[1]),
                self.jib_cylinder_dl_dtheta(float(theta[2])) * float(dtheta[2]))

    def joint_torques(self, theta: np.ndarray | tuple[float, float, float],
                      boom_force: float, jib_force: float) -> tuple[float, float]:
        """Joint torques (N.m) of cylinder forces (N, positive pushing): tau = F dl/dtheta."""
        return (boom_force * self.boom_cylinder_dl_dtheta(float(theta[1])),
                jib_force * self.jib_cylinder_dl_dtheta(float(theta[2])))

    # ------------------------------------------------------------------ limits
    @property
    def boom_range(self) -> tuple[float, float]:
        """Boom angle limits (rad) set by the boom cylinder's end stops."""
        return (self.boom_angle_from_stroke(0.0), self.boom_angle_from_stroke(self.boom_cylinder.stroke))

    @property
    def jib_range(self) -> tuple[float, float]:
        """Relative jib angle limits (rad) set by the jib cylinder's end stops."""
        return (self.jib_angle_from_stroke(0.0), self.jib_angle_from_stroke(self.jib_cylinder.stroke))

    def within_limits(self, theta: np.ndarray | tuple[float, float, float]) -> bool:
        """True when the joint angles are inside every end stop."""
        t1, t2, t3 = (float(t) for t in theta)
        (b0, b1), (j0, j1) = self.boom_range, self.jib_range
        slew_ok = self.slew_range is None or self.slew_range[0] <= t1 <= self.slew_range[1]
        return slew_ok and b0 <= t2 <= b1 and j0 <= t3 <= j1


DEFAULT_GEOMETRY = CraneGeometry()
