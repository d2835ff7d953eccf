"""Resolved-rate kinematics of the knuckle-boom crane: tip velocity -> joint rates -> actuator rates.

Everything comes from :class:`units.common.crane_geometry.CraneGeometry`, the definition
CraneMultibody builds its bodies from, so the controller inverts the crane it drives.

* Joint rates from a tip velocity (frame 0, which is parallel to the ship frame) by the
  paper's eq. (2), ``dtheta = J^-1 v``, defined through the singular value decomposition
  ``J = U S V^T``: ``dtheta = V diag(s_i / (s_i^2 + lambda^2)) U^T v`` (evaluated in closed
  form, see :class:`TipKinematics`; :func:`damped_inverse` is the matrix). Away from singular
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
  held at the bound and the others are re-solved for what is left of the tip velocity
  with the vertical first: when the free joints can give the vertical tip velocity with
  bounded rates (their vertical row has a norm of at least ``sigma_threshold``), they
  give it exactly, and what freedom is left fits the horizontal velocity by (damped)
  least squares; the tip keeps its height and gives up horizontal speed first (a payload
  hanging in heave compensation must not sink because the boom reached its stop). Only
  where they cannot (the free joints move the tip sideways alone) do they fall back to
  least squares weighted ``vertical_weight`` : 1.
* Rate limits (slew rate, cylinder speeds): the whole joint-rate vector is scaled down by
  one factor, which keeps the tip's direction of motion.
* Cylinder velocities from joint rates (eqs. 3-4): ``v_cyl = (dl/dtheta) dtheta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry, arm_jacobian_rows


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
    a stop and the free joints cannot give the vertical velocity exactly (their vertical
    row is shorter than ``sigma_threshold``); where they can, the vertical comes first."""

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
    """The crane's resolved-rate map, with limits; stateless apart from its parameters.

    :meth:`solve` is the per-sample path: plain floats and the math module, because numpy
    on 3-vectors and a LAPACK SVD of a 3 x 3 matrix cost more in call overhead than the
    arithmetic itself. It uses the structure of the D-H chain (slew axis vertical, boom
    and jib luffing about parallel horizontal axes): ``J = Rz(theta1) B`` with the slew
    column ``reach * e_tangential`` orthogonal to the luffing plane that holds the other
    two columns, so the singular values are ``|reach|`` and those of the 2 x 2 luffing
    block ``A``, and the damped inverse splits the same way, in closed form.
    """

    def __init__(self, geometry: CraneGeometry = DEFAULT_GEOMETRY,
                 limits: KinematicLimits | None = None) -> None:
        self.geometry = geometry
        self.limits = limits or KinematicLimits()
        self._boom_stroke = geometry.boom_cylinder.stroke
        self._jib_stroke = geometry.jib_cylinder.stroke
        self._boom_tri = geometry.boom_triangle
        self._jib_tri = geometry.jib_triangle
        self._l2 = geometry.boom_length
        self._l3 = geometry.jib_length
        self._l2l3 = geometry.boom_length * geometry.jib_length
        self._sqrt_vertical_weight = math.sqrt(self.limits.vertical_weight)
        # The closed form is that of CraneGeometry's D-H chain: refuse a geometry whose
        # Jacobian is another one rather than invert it wrongly.
        probe = (0.3, 0.5, -0.9)
        if not np.allclose(self._jacobian_rows(*probe), geometry.jacobian(probe), rtol=1e-12, atol=1e-12):
            raise ValueError(f"{type(geometry).__name__}.jacobian() is not the knuckle-boom D-H chain "
                             "TipKinematics inverts")

    # ------------------------------------------------------------------ maps
    def _jacobian_rows(self, t1: float, t2: float, t3: float) -> tuple[tuple[float, float, float], ...]:
        """:meth:`CraneGeometry.jacobian` as nested tuples: the same function (same rounding)."""
        return arm_jacobian_rows(t1, t2, t3, self._l2, self._l3)

    def jacobian(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """The paper's eq. (1) at joint angles theta (the geometry's own definition)."""
        return self.geometry.jacobian(theta)

    def inverse(self, theta: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """``J^-1`` (damped near singularities): the matrix of eq. (2)."""
        lim = self.limits
        return damped_inverse(self.jacobian(theta), lim.sigma_threshold, lim.damping_max)[0]

    def lever_arms(self, theta: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """(dl/dtheta2, dl/dtheta3) of the boom and jib cylinders (m/rad)."""
        return self._boom_tri.dl_dtheta(float(theta[1])), self._jib_tri.dl_dtheta(float(theta[2]))

    def cylinder_velocities(self, theta: np.ndarray | tuple[float, float, float],
                            rates: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """Boom and jib cylinder velocities (m/s) from joint rates: eqs. (3) and (4)."""
        arm_b, arm_j = self.lever_arms(theta)
        return arm_b * float(rates[1]), arm_j * float(rates[2])

    # ------------------------------------------------------------------ limits
    def _bounds(self, t1: float, stroke_b: float, stroke_j: float, arm_b: float,
                arm_j: float) -> tuple[list[float], list[float]]:
        lo = [-math.inf, -math.inf, -math.inf]
        hi = [math.inf, math.inf, math.inf]
        g, lim = self.geometry, self.limits
        tc, margin = lim.stop_time_constant, lim.stroke_margin
        if g.slew_range is not None:
            s0, s1 = g.slew_range
            hi[0] = max(0.0, (s1 - lim.slew_margin - t1) / tc)
            lo[0] = min(0.0, (s0 + lim.slew_margin - t1) / tc)
        for i, stroke, full, arm in ((1, stroke_b, self._boom_stroke, arm_b), (2, stroke_j, self._jib_stroke, arm_j)):
            v_lo = min(0.0, -(stroke - margin) / tc)
            v_hi = max(0.0, (full - margin - stroke) / tc)
            if abs(arm) < 1e-9:
                continue  # a cylinder without lever arm cannot move its joint anyway
            a, b = v_lo / arm, v_hi / arm
            lo[i], hi[i] = (a, b) if arm > 0.0 else (b, a)
        return lo, hi

    def rate_bounds(self, theta: np.ndarray | tuple[float, float, float], strokes: tuple[float, float],
                    arms: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint-rate bounds (lower, upper) in rad/s that keep every joint off its stops.

        Only the position limits: the rate limits scale the whole vector afterwards.
        ``arms``: the lever arms at theta, when the caller has them already.
        """
        if arms is None:
            arms = self.lever_arms(theta)
        lo, hi = self._bounds(float(theta[0]), strokes[0], strokes[1], arms[0], arms[1])
        return np.array(lo), np.array(hi)

    def joint_rates(self, theta: np.ndarray | tuple[float, float, float], v_tip: np.ndarray,
                    strokes: tuple[float, float] | None = None) -> JointRateSolution:
        """Joint rates for a tip velocity in frame 0 (m/s), inside every limit.

        ``strokes`` (boom, jib) in m enable the end-stop bounds; without them only the
        damped inverse and the rate limits apply.
        """
        t1, t2, t3 = (float(t) for t in theta)
        vx, vy, vz = (float(v) for v in v_tip)
        r0, r1, r2, s_min, lam, clamped, scale, arm_b, arm_j = self.solve(t1, t2, t3, vx, vy, vz, strokes)
        return JointRateSolution(np.array([r0, r1, r2]), s_min, lam, clamped, scale, (arm_b, arm_j))

    def solve(self, t1: float, t2: float, t3: float, vx: float, vy: float, vz: float,
              strokes: tuple[float, float] | None = None,
              ) -> tuple[float, float, float, float, float, tuple[bool, bool, bool], float, float, float]:
        """:meth:`joint_rates` on plain floats: ``(rate1, rate2, rate3, sigma_min, damping,
        clamped, scale, arm_boom, arm_jib)``."""
        lim = self.limits
        l3 = self._l3
        s1, c1 = math.sin(t1), math.cos(t1)
        t23 = t2 + t3
        s23, c23 = math.sin(t23), math.cos(t23)
        reach = self._l2 * math.cos(t2) + l3 * c23
        rise = self._l2 * math.sin(t2) + l3 * s23
        # Luffing block A (rows radial, vertical; columns boom, jib) and its singular values;
        # det A = L2 L3 sin(theta3) exactly, which keeps sigma accurate near the singularity.
        a11, a12, a21, a22 = -rise, -l3 * s23, reach, l3 * c23
        det = self._l2l3 * math.sin(t3)
        aa = a11 * a11 + a21 * a21
        bb = a12 * a12 + a22 * a22
        ab = a11 * a12 + a21 * a22
        diff = aa - bb
        s_big = math.sqrt(0.5 * (aa + bb + math.sqrt(diff * diff + 4.0 * ab * ab)))
        s_min = abs(det) / s_big
        if abs(reach) < s_min:
            s_min = abs(reach)
        thr = lim.sigma_threshold
        # Tip velocity in the rotated base frame: radial, tangential, vertical.
        wr = c1 * vx + s1 * vy
        wt = c1 * vy - s1 * vx
        if s_min >= thr:
            lam2 = 0.0
        elif s_min >= 0.0:
            lam2 = (1.0 - (s_min / thr) ** 2) * lim.damping_max * lim.damping_max
        else:  # NaN: an SVD would not converge either; fail the sample rather than output NaN
            raise ValueError(f"no Jacobian at joint angles {(t1, t2, t3)!r}")
        if lam2 == 0.0:
            r0 = wt / reach
            r1 = (a22 * wr - a12 * vz) / det
            r2 = (a11 * vz - a21 * wr) / det
        else:
            # (A^T A + lam^2 I)^-1 A^T w, with adj(A^T A) A^T = det * adj(A) (no cancellation)
            d = det * det + lam2 * (aa + bb) + lam2 * lam2
            r0 = reach * wt / (reach * reach + lam2)
            r1 = (det * (a22 * wr - a12 * vz) + lam2 * (a11 * wr + a21 * vz)) / d
            r2 = (det * (a11 * vz - a21 * wr) + lam2 * (a12 * wr + a22 * vz)) / d
        arm_b = self._boom_tri.dl_dtheta(t2)
        arm_j = self._jib_tri.dl_dtheta(t3)
        clamped = (False, False, False)
        if strokes is not None:
            lo, hi = self._bounds(t1, strokes[0], strokes[1], arm_b, arm_j)
            if not (lo[0] <= r0 <= hi[0] and lo[1] <= r1 <= hi[1] and lo[2] <= r2 <= hi[2]):
                (r0, r1, r2), clamped = self._clamp([r0, r1, r2], lo, hi, self._jacobian_rows(t1, t2, t3),
                                                    (vx, vy, vz))
        need = (abs(r0) / lim.slew_max_rate, abs(arm_b * r1) / lim.boom_max_velocity,
                abs(arm_j * r2) / lim.jib_max_velocity)
        worst = max(need)
        scale = 1.0 / worst if worst > 1.0 else 1.0
        if scale != 1.0:
            r0, r1, r2 = r0 * scale, r1 * scale, r2 * scale
        return r0, r1, r2, s_min, math.sqrt(lam2), clamped, scale, arm_b, arm_j

    def horizontal_speed_limits(self, theta: np.ndarray | tuple[float, float, float]) -> tuple[float, float]:
        """The largest radial and tangential tip speeds the rate limits allow at theta (m/s).

        Radial speed takes the luffing joints, tangential speed the slew: the rate limits cap
        each, and the smaller cap is what a command in any horizontal direction can count on
        (an anti-sway ``v_max`` above it saturates before it acts).
        """
        t1, t2, t3 = (float(t) for t in theta)
        probe = 1.0e3  # far above any limit: solve() scales it down onto the limits
        speeds = []
        for dx, dy in ((math.cos(t1), math.sin(t1)), (-math.sin(t1), math.cos(t1))):
            *_, scale, _, _ = self.solve(t1, t2, t3, probe * dx, probe * dy, 0.0)
            speeds.append(probe * scale)
        return speeds[0], speeds[1]

    def _clamp(self, rates: list[float], lo: list[float], hi: list[float], jac: tuple, v: tuple[float, float, float],
               ) -> tuple[list[float], tuple[bool, bool, bool]]:
        """Active set: hold each violating joint at its bound, re-solve the others for the rest
        of the tip velocity, weighted ``vertical_weight`` : 1; at most one pass per joint."""
        lim = self.limits
        wz = self._sqrt_vertical_weight
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = jac
        clamped = [False, False, False]
        for _ in range(3):
            newly = False
            for i in range(3):
                if not clamped[i] and not (lo[i] <= rates[i] <= hi[i]):
                    clamped[i] = newly = True
            if not newly:
                break
            f0 = min(max(rates[0], lo[0]), hi[0]) if clamped[0] else 0.0
            f1 = min(max(rates[1], lo[1]), hi[1]) if clamped[1] else 0.0
            f2 = min(max(rates[2], lo[2]), hi[2]) if clamped[2] else 0.0
            rates = [f0, f1, f2]
            free = [i for i in range(3) if not clamped[i]]
            if free:
                y = (v[0] - (j00 * f0 + j01 * f1 + j02 * f2), v[1] - (j10 * f0 + j11 * f1 + j12 * f2),
                     v[2] - (j20 * f0 + j21 * f1 + j22 * f2))
                solution = _vertical_first(jac, free, y, lim.sigma_threshold, lim.damping_max)
                if solution is None:
                    cols = [(jac[0][j], jac[1][j], wz * jac[2][j]) for j in free]
                    solution = _damped_lstsq(cols, (y[0], y[1], wz * y[2]), lim.sigma_threshold, lim.damping_max)
                for j, x in zip(free, solution, strict=True):
                    rates[j] = x
        return [min(max(rates[0], lo[0]), hi[0]), min(max(rates[1], lo[1]), hi[1]),
                min(max(rates[2], lo[2]), hi[2])], (clamped[0], clamped[1], clamped[2])


def _vertical_first(jac: tuple, free: list[int], y: tuple[float, float, float], sigma_threshold: float,
                    damping_max: float) -> list[float] | None:
    """Rates of the ``free`` joints (one or two) that give the vertical tip velocity ``y[2]``
    exactly and fit the horizontal ``y[0], y[1]`` in what freedom is left (damped like
    :func:`damped_inverse`); None when the free joints' vertical row is shorter than
    ``sigma_threshold`` (the height would need unbounded rates)."""
    vertical = [jac[2][j] for j in free]
    vv = sum(c * c for c in vertical)
    if vv < sigma_threshold * sigma_threshold:
        return None
    # the smallest rates that give the vertical velocity
    rates = [c * y[2] / vv for c in vertical]
    if len(free) == 1:
        return rates
    # one direction in joint space leaves the height alone: n = (-V1, V0) / |V|
    norm = math.sqrt(vv)
    n0, n1 = -vertical[1] / norm, vertical[0] / norm
    a, b = free
    h0 = jac[0][a] * n0 + jac[0][b] * n1
    h1 = jac[1][a] * n0 + jac[1][b] * n1
    r0 = y[0] - (jac[0][a] * rates[0] + jac[0][b] * rates[1])
    r1 = y[1] - (jac[1][a] * rates[0] + jac[1][b] * rates[1])
    hh = h0 * h0 + h1 * h1
    s = math.sqrt(hh)
    lam2 = 0.0 if s >= sigma_threshold else (1.0 - (s / sigma_threshold) ** 2) * damping_max * damping_max
    if hh + lam2 == 0.0:
        return rates
    z = (h0 * r0 + h1 * r1) / (hh + lam2)
    return [rates[0] + z * n0, rates[1] + z * n1]


def _damped_lstsq(cols: list[tuple[float, float, float]], y: tuple[float, float, float], sigma_threshold: float,
                  damping_max: float) -> list[float]:
    """``damped_inverse([cols]) @ y`` in closed form for one or two columns (3-vectors)."""
    a0, a1, a2 = cols[0]
    y0, y1, y2 = y
    aa = a0 * a0 + a1 * a1 + a2 * a2
    ay = a0 * y0 + a1 * y1 + a2 * y2
    if len(cols) == 1:
        s_min = math.sqrt(aa)
        lam2 = 0.0 if s_min >= sigma_threshold else (1.0 - (s_min / sigma_threshold) ** 2) * damping_max * damping_max
        return [ay / (aa + lam2)]
    b0, b1, b2 = cols[1]
    bb = b0 * b0 + b1 * b1 + b2 * b2
    ab = a0 * b0 + a1 * b1 + a2 * b2
    by = b0 * y0 + b1 * y1 + b2 * y2
    # n = a x b: |n|^2 = aa bb - ab^2 without the cancellation, and the pseudo-inverse's rows
    # are (b x n, n x a) / |n|^2.
    n0, n1, n2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    nn = n0 * n0 + n1 * n1 + n2 * n2
    diff = aa - bb
    s_big = math.sqrt(0.5 * (aa + bb + math.sqrt(diff * diff + 4.0 * ab * ab)))
    s_min = math.sqrt(nn) / s_big if s_big > 0.0 else 0.0
    lam2 = 0.0 if s_min >= sigma_threshold else (1.0 - (s_min / sigma_threshold) ** 2) * damping_max * damping_max
    p = (b1 * n2 - b2 * n1) * y0 + (b2 * n0 - b0 * n2) * y1 + (b0 * n1 - b1 * n0) * y2
    q = (n1 * a2 - n2 * a1) * y0 + (n2 * a0 - n0 * a2) * y1 + (n0 * a1 - n1 * a0) * y2
    if lam2 == 0.0:
        return [p / nn, q / nn]
    d = nn + lam2 * (aa + bb) + lam2 * lam2
    return [(p + lam2 * ay) / d, (q + lam2 * by) / d]
