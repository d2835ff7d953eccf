"""Resolved-rate kinematics of the knuckle-boom crane: tip velocity -> joint rates -> actuator rates.

Everything comes from :class:`units.common.crane_geometry.CraneGeometry`, the definition
CraneMultibody builds its bodies from, so the controller inverts the crane it drives.

* Joint rates from a tip velocity (frame 0, which is parallel to the ship frame) by the
  paper's eq. (2), ``dtheta = J^-1 v``, computed through the singular value decomposition
  ``J = U S V^T``: ``dtheta = V diag(s_i / (s_i^2 + lambda^2)) U^T v``. Away from singular
  configurations ``lambda = 0`` and this *is* ``J^-1``; when the smallest singular value
  ``s_min`` drops below ``sigma_threshold`` the damping grows as
  ``lambda^2 = (1 - (s_min / sigma_threshold)^2) * damping_max^2`` (damped least squares
  with variable damping, Nakamura and Hanafusa 1986; Chiaverini 1997), so the gain of
  every singular direction stays below
  ``1 / (2 * damping_max * sqrt(1 - (damping_max / sigma_threshold)^2))`` and joint rates stay
  bounded however close the crane gets to a singularity (jib in line with the boom, tip
  over the slewing axis).
* Joint limits. The luffing joints' limits are the cylinders' end stops; each cylinder
  gets a soft stop ``stroke_margin`` inside its end stop and may approach it no faster
  than ``distance / stop_time_constant``. A joint whose rate would break that bound is
  held at the bound and the others are re-solved for what is left of the tip velocity,
  by least squares weighted ``vertical_weight`` : 1 for the vertical against each
  horizontal direction, so the tip keeps moving as close to the command as the crane
  allows and gives up horizontal speed before height.
* Rate limits (slew rate, cylinder speeds): the whole joint-rate vector is scaled down by
  one factor, which keeps the tip's direction of motion.
* Cylinder velocities from joint rates (eqs. 3-4): ``v_cyl = (dl/dtheta) dtheta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry


@dataclass(frozen=True)
class KinematicLimits:
    """Damped least squares settings and the actuator limits the controller respects."""

    sigma_threshold: float = 0.4
    """Smallest singular value of J (m/rad) below which damping starts. The default crane's
    smallest value inside its joint range is 0.52 m/rad (jib at its extended stop), so the
    inverse is exact everywhere the crane can go."""
    damping_max: float = 0.2
    """Damping at an exact singularity (m/rad); must be below ``sigma_threshold``."""
    slew_max_rate: float = 0.2
    """Largest slew rate demanded (rad/s)."""
    boom_max_velocity: float = 0.3
    """Largest boom cylinder velocity demanded (m/s)."""
    jib_max_velocity: float = 0.3
    """Largest jib cylinder velocity demanded (m/s)."""
    stroke_margin: float = 0.05
    """Soft stop inside each cylinder end stop (m)."""
    stop_time_constant: float = 0.5
    """A cylinder approaches its soft stop no faster than distance / this (s)."""
    slew_margin: float = 0.02
    """Soft stop inside the slew limits, when the geometry has any (rad)."""
    vertical_weight: float = 10.0
    """Weight of the vertical tip velocity against the horizontal ones when a joint is held at
    a stop and the others cannot give the whole command: the tip keeps its height (heave
    compensation, a hanging payload) and gives up horizontal speed first."""

    def __post_init__(self) -> None:
        for name in ("sigma_threshold", "damping_max", "slew_max_rate", "boom_max_velocity",
                     "jib_max_velocity", "stop_time_constant"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (math.isfinite(self.vertical_weight) and self.vertical_weight > 0.0):
            raise ValueError(f"vertical_weight must be positive and finite, got {self.vertical_weight!r}")
        for name in ("stroke_margin", "slew_margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if self.damping_max >= self.sigma_threshold:
            raise ValueError("damping_max must be smaller than sigma_threshold")

    @property
    def max_gain(self) -> float:
        """Upper bound of |dtheta| / |v| (rad/m) below the damping threshold."""
        a = 1.0 - (self.damping_max / self.sigma_threshold) ** 2
        return 1.0 / (2.0 * self.damping_max * math.sqrt(a))


@dataclass(frozen=True)
class JointRateSolution:
    """What :meth:`TipKinematics.joint_rates` decided, for logging and tests."""

    rates: np.ndarray
    """Joint rates (slew, boom, jib) in rad/s."""
    sigma_min: float
    """Smallest singular value of J at this configuration (m/rad)."""
    damping: float
    """Damping lambda used (m/rad); 0 away from singularities."""
    clamped: tuple[bool, bool, bool]
    """Joints held at a position-limit bound."""
    scale: float
    """Factor applied to respect the rate limits (1: none)."""
    lever_arms: tuple[float, float] = (0.0, 0.0)
    """dl/dtheta of the boom and jib cylinders at this configuration (m/rad)."""

    @property
    def cylinder_velocities(self) -> tuple[float, float]:
        """Boom and jib cylinder velocities (m/s) of these joint rates: eqs. (3) and (4)."""
        return self.lever_arms[0] * float(self.rates[1]), self.lever_arms[1] * float(self.rates[2])


def damped_inverse(jac: np.ndarray, sigma_threshold: float, damping_max: float) -> tuple[np.ndarray, float, float]:
    """``(J^+, sigma_min, lambda)``: the (damped) pseudo-inverse of a 3 x n Jacobian."""
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    s_min = float(s[-1])
    if s_min >= sigma_threshold:
        lam2 = 0.0
        gains = 1.0 / s
    else:
        lam2 = (1.0 - (s_min / sigma_threshold) ** 2) * damping_max * damping_max
        gains = s / (s * s + lam2)
    return (vt.T * gains) @ u.T, s_min, math.sqrt(lam2)


class TipKinematics:
    """The crane's resolved-rate map, with limits; stateless apart from its parameters."""

    def __init__(self, geometry: CraneGeometry = DEFAULT_GEOMETRY,
                 limits: KinematicLimits | None = None) -> None:
        self.geometry = geometry
        self.limits = limits or KinematicLimits()
        self._boom_stroke = geometry.boom_cylinder.stroke
        self._jib_stroke = geometry.jib_cylinder.stroke

    # ------------------------------------------------------------------ maps
    def jacobian(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """The paper's eq. (1) at joint angles theta (the geometry's own definition)."""
        return self.geometry.jacobian(theta)

    def inverse(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """``J^-1`` (damped near singularities): the matrix of eq. (2)."""
        lim = self.limits
        return damped_inverse(self.jacobian(theta), lim.sigma_threshold, lim.damping_max)[0]

    def lever_arms(self, theta: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """(dl/dtheta2, dl/dtheta3) of the boom and jib cylinders (m/rad)."""
        g = self.geometry
        return g.boom_cylinder_dl_dtheta(float(theta[1])), g.jib_cylinder_dl_dtheta(float(theta[2]))

    def cylinder_velocities(self, theta: np.ndarray | tuple[float, float, float],
                            rates: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """Boom and jib cylinder velocities (m/s) from joint rates: eqs. (3) and (4)."""
        arm_b, arm_j = self.lever_arms(theta)
        return arm_b * float(rates[1]), arm_j * float(rates[2])

    # ------------------------------------------------------------------ limits
    def rate_bounds(self, theta: np.ndarray | tuple[float, float, float], strokes: tuple[float, float],
                    arms: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint-rate bounds (lower, upper) in rad/s that keep every joint off its stops.

        Only the position limits: the rate limits scale the whole vector afterwards.
        ``arms``: the lever arms at theta, when the caller has them already.
        """
        lo = np.full(3, -math.inf)
        hi = np.full(3, math.inf)
        g, lim = self.geometry, self.limits
        if g.slew_range is not None:
            s0, s1 = g.slew_range
            t1 = float(theta[0])
            hi[0] = max(0.0, (s1 - lim.slew_margin - t1) / lim.stop_time_constant)
            lo[0] = min(0.0, (s0 + lim.slew_margin - t1) / lim.stop_time_constant)
        if arms is None:
            arms = self.lever_arms(theta)
        for i, (stroke, full, arm) in enumerate(((strokes[0], self._boom_stroke, arms[0]),
                                                 (strokes[1], self._jib_stroke, arms[1])), start=1):
            v_lo = min(0.0, -(stroke - lim.stroke_margin) / lim.stop_time_constant)
            v_hi = max(0.0, (full - lim.stroke_margin - stroke) / lim.stop_time_constant)
            if abs(arm) < 1e-9:
                continue  # a cylinder without lever arm cannot move its joint anyway
            a, b = v_lo / arm, v_hi / arm
            lo[i], hi[i] = (a, b) if arm > 0.0 else (b, a)
        return lo, hi

    def joint_rates(self, theta: np.ndarray | tuple[float, float, float], v_tip: np.ndarray,
                    strokes: tuple[float, float] | None = None) -> JointRateSolution:
        """Joint rates for a tip velocity in frame 0 (m/s), inside every limit.

        ``strokes`` (boom, jib) in m enable the end-stop bounds; without them only the
        damped inverse and the rate limits apply.
        """
        lim = self.limits
        theta = np.asarray(theta, dtype=float)
        v_tip = np.asarray(v_tip, dtype=float)
        jac = self.jacobian(theta)
        pinv, s_min, lam = damped_inverse(jac, lim.sigma_threshold, lim.damping_max)
        rates = pinv @ v_tip
        arm_b, arm_j = self.lever_arms(theta)
        clamped = [False, False, False]
        if strokes is not None:
            lo, hi = self.rate_bounds(theta, strokes, (arm_b, arm_j))
            weights = np.array([1.0, 1.0, math.sqrt(lim.vertical_weight)])
            # Active set: hold each violating joint at its bound, re-solve the others for the
            # rest of the tip velocity; at most one pass per joint.
            for _ in range(3):
                over = [i for i in range(3) if not clamped[i] and not (lo[i] <= rates[i] <= hi[i])]
                if not over:
                    break
                for i in over:
                    clamped[i] = True
                fixed = np.array([min(max(rates[i], lo[i]), hi[i]) if clamped[i] else 0.0 for i in range(3)])
                free = [i for i in range(3) if not clamped[i]]
                rates = fixed.copy()
                if free:
                    sub = jac[:, free] * weights[:, None]
                    sub_pinv = damped_inverse(sub, lim.sigma_threshold, lim.damping_max)[0]
                    rates[free] = sub_pinv @ (weights * (v_tip - jac @ fixed))
            rates = np.minimum(np.maximum(rates, lo), hi)
        need = (abs(rates[0]) / lim.slew_max_rate, abs(arm_b * rates[1]) / lim.boom_max_velocity,
                abs(arm_j * rates[2]) / lim.jib_max_velocity)
        worst = max(need)
        scale = 1.0 / worst if worst > 1.0 else 1.0
        if scale != 1.0:
            rates = rates * scale
        return JointRateSolution(rates, s_min, lam, (clamped[0], clamped[1], clamped[2]), scale, (arm_b, arm_j))
