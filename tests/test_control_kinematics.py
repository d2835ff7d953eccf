"""CraneController kinematics against the shared crane geometry: Jacobian, its inverse, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry
from units.control.kinematics import KinematicLimits, TipKinematics, damped_inverse

GEOMETRY = DEFAULT_GEOMETRY
KIN = TipKinematics(GEOMETRY)
(B0, B1), (J0, J1) = GEOMETRY.boom_range, GEOMETRY.jib_range


def _workspace(n: int = 9) -> list[tuple[float, float, float]]:
    """Joint angles across the whole range of both luffing joints and a few slew angles."""
    return [(t1, t2, t3) for t1 in (-2.0, 0.0, 0.7, 3.0)
            for t2 in np.linspace(B0, B1, n) for t3 in np.linspace(J0, J1, n)]


def test_controller_jacobian_is_the_derivative_of_the_cranes_forward_kinematics():
    # The controller must invert the crane CraneMultibody builds: same geometry object, and
    # its eq. (1) must be the derivative of that geometry's tip position. Central differences
    # with h = 1e-6 rad have an error of order h^2 * L ~ 1e-11 m/rad; 1e-6 leaves room for
    # round-off (L * eps / h ~ 3e-9).
    assert KIN.geometry is GEOMETRY
    h = 1e-6
    for theta in _workspace(5):
        numeric = np.empty((3, 3))
        for j in range(3):
            dp, dm = np.array(theta), np.array(theta)
            dp[j] += h
            dm[j] -= h
            numeric[:, j] = (GEOMETRY.tip_position(dp) - GEOMETRY.tip_position(dm)) / (2 * h)
        assert np.allclose(KIN.jacobian(theta), numeric, atol=1e-6), theta


def test_jacobian_times_its_inverse_is_the_identity_away_from_singularities():
    # Inside the joint range the smallest singular value is 0.52 m/rad (jib at its extended
    # stop), above the damping threshold, so J^-1 is exact: J J^-1 = I to round-off (the
    # condition number is below 60, so 1e-12 relative is a generous bound on 1e-16 * cond).
    checked = 0
    for theta in _workspace():
        jac = KIN.jacobian(theta)
        assert np.linalg.svd(jac, compute_uv=False)[-1] > KIN.limits.sigma_threshold, theta
        assert np.allclose(jac @ KIN.inverse(theta), np.eye(3), atol=1e-12), theta
        checked += 1
    assert checked == 4 * 81


def test_joint_rates_solve_eq_2_exactly_inside_the_range():
    # small tip speeds (5 cm/s) so no rate limit scales the answer, even at the jib's stop
    rng = np.random.default_rng(7)
    for theta in _workspace(5):
        v = rng.normal(size=3) * 0.05
        sol = KIN.joint_rates(theta, v)  # no strokes given: no end-stop bounds
        assert sol.damping == 0.0 and sol.scale == 1.0
        assert np.allclose(KIN.jacobian(theta) @ sol.rates, v, atol=1e-12)


@pytest.mark.parametrize("theta", [
    (0.3, 0.6, -1e-3), (0.3, 0.6, -1e-5), (0.3, 0.6, 0.0),  # jib in line with the boom
    (0.3, math.pi / 2, 0.0),  # tip straight over the slewing axis, boom and jib vertical
    (0.3, math.pi / 2 - 1e-5, 1e-5),
])
def test_joint_rates_stay_bounded_near_a_singularity(theta):
    # Damped least squares bounds every singular direction's gain by max_gain (2.9 rad/m for
    # the defaults); an undamped inverse at these angles would ask for 50 .. 10^15 times
    # more, which is what the second assertion shows (the test would fail without damping).
    v = np.array([0.3, -0.2, 0.5])
    sol = KIN.joint_rates(theta, v)
    assert np.all(np.isfinite(sol.rates))
    assert np.linalg.norm(sol.rates) <= KIN.limits.max_gain * np.linalg.norm(v) * (1 + 1e-12)
    assert sol.damping > 0.0
    jac = GEOMETRY.jacobian(theta)
    s_min = np.linalg.svd(jac, compute_uv=False)[-1]
    undamped_gain = 1.0 / s_min if s_min > 0 else math.inf
    assert undamped_gain > 10 * KIN.limits.max_gain


def test_damping_fades_in_continuously_at_the_threshold():
    # The damping law must not switch on with a jump (a jump in lambda would jump the demands).
    jac = np.diag([5.0, 3.0, 0.4])
    lim = KIN.limits
    for s in (lim.sigma_threshold * (1 + 1e-9), lim.sigma_threshold * (1 - 1e-9)):
        jac[2, 2] = s
        pinv, _, lam = damped_inverse(jac, lim.sigma_threshold, lim.damping_max)
        assert lam < 1e-3 * lim.damping_max
        assert abs(pinv[2, 2] - 1.0 / s) < 1e-6 / s


def test_cylinder_velocities_are_the_stroke_rates_of_the_geometry():
    # eqs. (3)-(4): v_cyl = dl/dtheta * dtheta, checked against the stroke the geometry
    # gives after a small joint motion (central difference, error ~ h^2, h = 1e-6 s).
    h = 1e-6
    rates = np.array([0.05, 0.02, -0.03])
    for theta in _workspace(5):
        vb, vj = KIN.cylinder_velocities(theta, rates)
        t = np.array(theta)
        db = (GEOMETRY.boom_stroke(t[1] + rates[1] * h) - GEOMETRY.boom_stroke(t[1] - rates[1] * h)) / (2 * h)
        dj = (GEOMETRY.jib_stroke(t[2] + rates[2] * h) - GEOMETRY.jib_stroke(t[2] - rates[2] * h)) / (2 * h)
        assert vb == pytest.approx(db, abs=1e-8) and vj == pytest.approx(dj, abs=1e-8)


def _drive(theta0: tuple[float, float, float], v_tip: np.ndarray, seconds: float, kin: TipKinematics = KIN,
           dt: float = 0.01) -> np.ndarray:
    """Integrate the demanded joint rates on a kinematically ideal crane; strokes per sample."""
    theta = np.array(theta0, dtype=float)
    strokes = []
    for _ in range(int(round(seconds / dt))):
        s = (kin.geometry.boom_stroke(theta[1]), kin.geometry.jib_stroke(theta[2]))
        strokes.append(s)
        theta = theta + dt * kin.joint_rates(theta, v_tip, s).rates
    return np.array(strokes)


@pytest.mark.slow
@pytest.mark.parametrize("v_tip", [(0.5, 0.0, 0.0), (-0.5, 0.0, 0.0), (0.0, 0.0, 0.5), (0.0, 0.0, -0.5),
                                   (0.4, 0.3, -0.4)])
def test_end_stops_are_respected_when_the_tip_is_driven_into_them(v_tip):
    # 60 s at 0.5 m/s drives the tip far beyond the workspace; every stroke must stay
    # inside [0, full stroke] and stop at the soft stop (margin 0.05 m) to within the
    # distance one 10 ms sample can cover at the approach law (a fraction of a mm).
    strokes = _drive((0.0, math.pi / 4, -math.pi / 3), np.array(v_tip), 60.0)
    margin = KIN.limits.stroke_margin
    full = (GEOMETRY.boom_cylinder.stroke, GEOMETRY.jib_cylinder.stroke)
    for k in range(2):
        assert strokes[:, k].min() >= margin - 1e-3
        assert strokes[:, k].max() <= full[k] - margin + 1e-3
    # and at least one cylinder did reach its soft stop (the test drove into a stop)
    at_stop = [abs(strokes[-1, k] - margin) < 5e-3 or abs(strokes[-1, k] - (full[k] - margin)) < 5e-3
               for k in range(2)]
    assert any(at_stop)


def test_the_free_joints_keep_the_tip_moving_when_one_joint_is_at_its_stop():
    # Jib at its extended soft stop, command outward and up: the jib is held, and slew and
    # boom give the commanded vertical speed exactly (height first) and the best horizontal
    # fit the one direction left in joint space allows.
    stroke_j = GEOMETRY.jib_cylinder.stroke - KIN.limits.stroke_margin
    theta = (0.0, 0.4, GEOMETRY.jib_angle_from_stroke(stroke_j))
    strokes = (GEOMETRY.boom_stroke(theta[1]), stroke_j)
    v = np.array([0.3, 0.1, 0.3])
    sol = KIN.joint_rates(theta, v, strokes)
    assert sol.clamped == (False, False, True)
    assert abs(sol.rates[2]) < 1e-12
    achieved = GEOMETRY.jacobian(theta) @ sol.rates
    assert achieved[2] == pytest.approx(v[2], rel=1e-12)
    free = GEOMETRY.jacobian(theta)[:, :2]
    # among the rates that give v_z, the least-squares horizontal fit: a 1-D search says the same
    particular = free[2] * v[2] / (free[2] @ free[2])
    null = np.array([-free[2, 1], free[2, 0]])
    candidates = [particular + z * null for z in np.linspace(-5, 5, 20001)]
    errors = [np.linalg.norm((free @ c)[:2] - v[:2]) for c in candidates]
    assert np.linalg.norm(achieved[:2] - v[:2]) <= min(errors) + 1e-9
    assert achieved @ v > 0.0  # still moving with the command


def test_a_held_boom_keeps_the_tip_height_and_gives_up_horizontal_speed():
    # Boom at its extended soft stop, a horizontal inward command: the jib alone is left in
    # the luffing plane, and it holds the height (v_z = 0) rather than trading it for reach.
    stroke_b = GEOMETRY.boom_cylinder.stroke - KIN.limits.stroke_margin
    theta = (0.0, GEOMETRY.boom_angle_from_stroke(stroke_b), -math.pi / 3)
    strokes = (stroke_b, GEOMETRY.jib_stroke(theta[2]))
    v = np.array([-0.5, 0.0, 0.0])
    sol = KIN.joint_rates(theta, v, strokes)
    assert sol.clamped[1]
    achieved = GEOMETRY.jacobian(theta) @ sol.rates
    assert abs(achieved[2]) < 1e-12


def test_rate_limits_scale_the_whole_vector_and_keep_the_tip_direction():
    kin = TipKinematics(GEOMETRY, KinematicLimits(slew_max_rate=0.01))
    theta = (0.0, math.pi / 4, -math.pi / 3)
    v = np.array([0.2, 0.6, 0.1])  # 0.6 m/s sideways at 23 m reach needs 0.026 rad/s of slew
    sol = kin.joint_rates(theta, v)
    assert abs(sol.rates[0]) == pytest.approx(0.01, rel=1e-12)
    assert sol.scale < 1.0
    achieved = GEOMETRY.jacobian(theta) @ sol.rates
    assert np.allclose(achieved, sol.scale * v, atol=1e-12)


def test_slew_limits_are_respected_when_the_geometry_has_them():
    geometry = CraneGeometry(slew_range=(-0.2, 0.2))
    kin = TipKinematics(geometry)
    theta = np.array([0.0, math.pi / 4, -math.pi / 3])
    for _ in range(3000):  # 30 s of a sideways command
        s = (geometry.boom_stroke(theta[1]), geometry.jib_stroke(theta[2]))
        theta = theta + 0.01 * kin.joint_rates(theta, np.array([0.0, 0.5, 0.0]), s).rates
    assert 0.2 - kin.limits.slew_margin - 1e-3 <= theta[0] <= 0.2 - kin.limits.slew_margin + 1e-9


def test_limits_reject_damping_above_the_threshold():
    with pytest.raises(ValueError):
        KinematicLimits(sigma_threshold=0.2, damping_max=0.3)


def _svd_joint_rates(kin: TipKinematics, theta, v_tip, strokes):
    """The resolved-rate law as the module docstring states it, on numpy's SVD: the reference
    for the closed form TipKinematics evaluates (same active set, vertical first, same rate
    scaling)."""
    lim = kin.limits
    jac, v_tip = kin.jacobian(theta), np.asarray(v_tip, dtype=float)
    pinv, s_min, lam = damped_inverse(jac, lim.sigma_threshold, lim.damping_max)
    rates = pinv @ v_tip
    arms = kin.lever_arms(theta)
    clamped = [False, False, False]
    if strokes is not None:
        lo, hi = kin.rate_bounds(theta, strokes, arms)
        w = np.array([1.0, 1.0, math.sqrt(lim.vertical_weight)])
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
                rest = v_tip - jac @ fixed
                vertical = jac[2, free]
                if np.linalg.norm(vertical) >= lim.sigma_threshold:  # the height first, exactly
                    particular = np.linalg.pinv(vertical[None, :]) @ rest[2:]
                    x = particular
                    if len(free) == 2:
                        null = np.linalg.svd(vertical[None, :])[2][1:].T  # 2 x 1
                        fit = damped_inverse(jac[:2, free] @ null, lim.sigma_threshold, lim.damping_max)[0]
                        x = particular + null @ (fit @ (rest[:2] - jac[:2, free] @ particular))
                    rates[free] = x
                else:
                    sub = damped_inverse(jac[:, free] * w[:, None], lim.sigma_threshold, lim.damping_max)[0]
                    rates[free] = sub @ (w * rest)
        rates = np.minimum(np.maximum(rates, lo), hi)
    need = (abs(rates[0]) / lim.slew_max_rate, abs(arms[0] * rates[1]) / lim.boom_max_velocity,
            abs(arms[1] * rates[2]) / lim.jib_max_velocity)
    scale = 1.0 / max(need) if max(need) > 1.0 else 1.0
    return rates * scale, s_min, lam, tuple(clamped), scale


@pytest.mark.slow
@pytest.mark.parametrize("limits", [KinematicLimits(), KinematicLimits(sigma_threshold=3.0, damping_max=1.0)])
def test_closed_form_joint_rates_are_the_svd_damped_least_squares_to_round_off(limits):
    # The per-sample path avoids numpy (its overhead dwarfs a 3 x 3 problem); it must be the
    # SVD law to rounding, here and near singularities (the second limits damp far more
    # often), with and without end stops, clamping one joint or two.
    kin = TipKinematics(GEOMETRY, limits)
    rng = np.random.default_rng(3)
    damped = clamped = 0
    for k in range(3000):
        if k % 4 == 0:  # jib nearly in line with the boom, or the tip over the slewing axis
            theta = (rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.choice([0.0, -math.pi]) + rng.normal(0, 0.05))
        else:
            theta = (rng.uniform(-3, 3), rng.uniform(B0 - 0.1, B1 + 0.1), rng.uniform(J0 - 0.1, J1 + 0.1))
        v = rng.normal(size=3) * rng.choice([0.01, 0.3, 3.0])
        strokes = None if k % 5 == 0 else (rng.uniform(-0.1, 3.1), rng.uniform(-0.1, 2.6))
        ref_rates, ref_sigma, ref_lam, ref_clamped, ref_scale = _svd_joint_rates(kin, theta, v, strokes)
        sol = kin.joint_rates(theta, v, strokes)
        s_max = np.linalg.svd(kin.jacobian(theta), compute_uv=False)[0]
        assert abs(sol.sigma_min - ref_sigma) <= 1e-14 * s_max, theta
        assert sol.damping == pytest.approx(ref_lam, rel=1e-10, abs=1e-14)
        assert sol.clamped == ref_clamped and sol.scale == pytest.approx(ref_scale, rel=1e-12)
        assert np.max(np.abs(sol.rates - ref_rates)) <= 1e-10 * max(np.max(np.abs(ref_rates)), 1e-300), theta
        damped += sol.damping > 0.0
        clamped += any(sol.clamped)
    assert damped > 300 and clamped > 300  # both paths were exercised


def test_closed_form_jacobian_is_the_geometrys_bit_for_bit():
    for theta in _workspace(5):
        assert np.array_equal(np.array(KIN._jacobian_rows(*theta)), GEOMETRY.jacobian(theta)), theta


def test_a_geometry_with_other_kinematics_is_refused():
    class Offset(CraneGeometry):
        def jacobian(self, theta):
            return super().jacobian(theta) * 1.01

    with pytest.raises(ValueError, match="D-H chain"):
        TipKinematics(Offset())


def test_nan_joint_angles_fail_instead_of_giving_nan_demands():
    with pytest.raises(ValueError):
        KIN.joint_rates((0.0, math.nan, -1.0), np.array([0.1, 0.0, 0.0]))


def test_the_horizontal_speed_limits_are_the_fastest_tip_speeds_inside_the_rate_limits():
    theta = (0.3, math.pi / 4, -math.pi / 3)
    radial, tangential = KIN.horizontal_speed_limits(theta)
    c, s = math.cos(theta[0]), math.sin(theta[0])
    for speed, direction in ((radial, (c, s)), (tangential, (-s, c))):
        at_limit = KIN.joint_rates(theta, np.array([speed * direction[0], speed * direction[1], 0.0]))
        assert at_limit.scale == pytest.approx(1.0, abs=1e-9)  # just inside: nothing scaled
        over = KIN.joint_rates(theta, np.array([1.01 * speed * direction[0], 1.01 * speed * direction[1], 0.0]))
        assert over.scale < 1.0  # 1 % faster needs more than some actuator may give
    reach = GEOMETRY.boom_length * math.cos(theta[1]) + GEOMETRY.jib_length * math.cos(theta[1] + theta[2])
    assert tangential == pytest.approx(KIN.limits.slew_max_rate * reach, rel=1e-12)  # slew alone
