"""The shared crane geometry: D-H kinematics, the paper's Jacobian, cylinder triangles."""

import math

import numpy as np
import pytest

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry, Cylinder, ship_rotation, ship_to_world

G = DEFAULT_GEOMETRY


def _random_angles(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    (b0, b1), (j0, j1) = G.boom_range, G.jib_range
    return [np.array([rng.uniform(-math.pi, math.pi), rng.uniform(b0, b1), rng.uniform(j0, j1)]) for _ in range(n)]


def test_closed_form_tip_is_the_product_of_the_dh_matrices():
    for theta in _random_angles(np.random.default_rng(1), 50):
        frames = G.dh_frames(theta)
        # 1e-12 m: both are a few double operations on lengths of ~30 m (eps * 30 = 7e-15)
        assert np.allclose(frames[3][:3, 3], G.tip_position(theta), rtol=0.0, atol=1e-12)


def test_dh_frames_follow_the_paper_convention():
    frames = G.dh_frames((0.0, 0.0, 0.0))
    assert np.allclose(frames[1][:3, 3], [0.0, 0.0, G.pedestal_height])
    assert np.allclose(frames[1][:3, 2], [0.0, -1.0, 0.0])  # z1 (the boom hinge) horizontal
    assert np.allclose(frames[1][:3, 1], [0.0, 0.0, 1.0])  # y1 up: positive theta2 lifts the boom
    assert np.allclose(frames[3][:3, 3], [G.boom_length + G.jib_length, 0.0, G.pedestal_height])
    up = G.tip_position((0.0, 0.1, 0.0))[2] - G.pedestal_height
    assert up > 0.0


def test_jacobian_eq1_equals_finite_differences_of_the_forward_kinematics():
    h = 1e-6
    for theta in _random_angles(np.random.default_rng(2), 50):
        numeric = np.column_stack([
            (G.tip_position(theta + h * e) - G.tip_position(theta - h * e)) / (2 * h) for e in np.eye(3)])
        # central differences: truncation L h^2 / 6 ~ 5e-12 m/rad, rounding eps * 30 m / h ~ 4e-9
        assert np.allclose(G.jacobian(theta), numeric, rtol=0.0, atol=1e-7)


def test_cylinder_length_is_the_pin_distance_and_its_derivative_the_lever_arm():
    def pin_distance(lower: tuple[float, float], upper: tuple[float, float], theta: float,
                     hinge: tuple[float, float]) -> float:
        c, s = math.cos(theta), math.sin(theta)
        ux, uz = hinge[0] + c * upper[0] - s * upper[1], hinge[1] + s * upper[0] + c * upper[1]
        return math.hypot(ux - lower[0], uz - lower[1])

    bc, jc = G.boom_cylinder, G.jib_cylinder
    for theta2 in np.linspace(*G.boom_range, 7):
        assert G.boom_cylinder_length(theta2) == pytest.approx(
            pin_distance(bc.lower_pin, bc.upper_pin, theta2, (0.0, 0.0)), abs=1e-12)
        numeric = (G.boom_cylinder_length(theta2 + 1e-6) - G.boom_cylinder_length(theta2 - 1e-6)) / 2e-6
        assert G.boom_cylinder_dl_dtheta(theta2) == pytest.approx(numeric, abs=1e-8)
    for theta3 in np.linspace(*G.jib_range, 7):
        assert G.jib_cylinder_length(theta3) == pytest.approx(
            pin_distance(jc.lower_pin, jc.upper_pin, theta3, (G.boom_length, 0.0)), abs=1e-12)
        numeric = (G.jib_cylinder_length(theta3 + 1e-6) - G.jib_cylinder_length(theta3 - 1e-6)) / 2e-6
        assert G.jib_cylinder_dl_dtheta(theta3) == pytest.approx(numeric, abs=1e-8)


def test_angle_from_stroke_inverts_stroke_and_the_end_stops_give_sensible_ranges():
    for s in np.linspace(0.0, G.boom_cylinder.stroke, 9):
        assert G.boom_stroke(G.boom_angle_from_stroke(s)) == pytest.approx(s, abs=1e-12)
    for s in np.linspace(0.0, G.jib_cylinder.stroke, 9):
        assert G.jib_stroke(G.jib_angle_from_stroke(s)) == pytest.approx(s, abs=1e-12)
    boom_deg = [math.degrees(a) for a in G.boom_range]
    jib_deg = [math.degrees(a) for a in G.jib_range]
    assert -22 < boom_deg[0] < -18 and 73 < boom_deg[1] < 78  # the "about -20 .. 75 deg" design target
    assert -135 < jib_deg[0] < -125 and -8 < jib_deg[1] < 0
    # extending a cylinder raises its link over the whole range (the hydraulics rely on the sign)
    for theta2 in np.linspace(*G.boom_range, 20):
        assert G.boom_cylinder_dl_dtheta(theta2) > 0.5
    for theta3 in np.linspace(*G.jib_range, 20):
        assert G.jib_cylinder_dl_dtheta(theta3) > 0.5


def test_cylinder_velocities_and_torques_are_eqs_3_4_and_virtual_work():
    theta, rates = (0.3, 0.5, -1.0), (0.1, 0.02, -0.03)
    v1, v2 = G.cylinder_velocities(theta, rates)
    assert v1 == pytest.approx(G.boom_cylinder_dl_dtheta(0.5) * 0.02)
    assert v2 == pytest.approx(G.jib_cylinder_dl_dtheta(-1.0) * -0.03)
    tau2, tau3 = G.joint_torques(theta, 2.0e6, 1.0e6)
    # power balance F v = tau theta_dot for any rate
    assert tau2 * 0.02 == pytest.approx(2.0e6 * v1) and tau3 * -0.03 == pytest.approx(1.0e6 * v2)


def test_ship_rotation_matches_the_small_angle_heave_formula():
    # docs/physics.md#reference-crane: z = heave + y roll - x pitch for small angles
    x, y, z = G.base_position
    for roll, pitch in [(1e-4, 0.0), (0.0, 1e-4), (-2e-4, 1e-4)]:
        world = ship_to_world(G.base_position, 0.5, roll, pitch)
        assert world[2] == pytest.approx(0.5 + z + y * roll - x * pitch, abs=1e-6)
    r = ship_rotation(0.2, -0.1)
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert np.allclose(G.tip_position_world((0.1, 0.4, -0.5), 1.0, 0.05, 0.02),
                       ship_to_world(G.tip_position_ship((0.1, 0.4, -0.5)), 1.0, 0.05, 0.02))


def test_cylinder_areas_and_impossible_geometries():
    assert G.boom_cylinder.area_piston == pytest.approx(math.pi / 4 * 0.36**2)
    assert G.jib_cylinder.area_annulus == pytest.approx(math.pi / 4 * (0.32**2 - 0.22**2))
    assert Cylinder(0.3, 0.2, 1.0, 2.0, (0, -1), (2, 0), count=2).area_piston == pytest.approx(
        2 * math.pi / 4 * 0.09)
    with pytest.raises(ValueError, match="boom cylinder"):
        CraneGeometry(boom_cylinder=Cylinder(0.36, 0.25, 3.0, 9.0, (0.1, -2.5), (4.8, -0.7)))
    with pytest.raises(ValueError):
        CraneGeometry(boom_length=-1.0)
    with pytest.raises(ValueError):
        G.boom_angle_from_stroke(10.0)
    assert G.within_limits((5.0, 0.5, -1.0)) and not G.within_limits((0.0, 1.5, -1.0))
