"""The MuJoCo crane against the shared D-H geometry: tip, frames, Jacobian, cylinders, drawing."""

import math

import mujoco
import numpy as np
import pytest

from units.common.crane_geometry import DEFAULT_GEOMETRY as G
from units.common.crane_geometry import ship_rotation
from units.mechanics import drawing
from units.mechanics.model import CraneMultibodyModel
from units.mechanics.params import MultibodyParams

# Kinematics is exact arithmetic on both sides (MuJoCo's tree vs the closed form): 1e-9 m
# over 40 m lengths leaves 5 orders of magnitude above double rounding.
ATOL = 1e-9


@pytest.fixture(scope="module")
def model() -> CraneMultibodyModel:
    return CraneMultibodyModel(MultibodyParams())


def _poses(n: int, seed: int):
    rng = np.random.default_rng(seed)
    (b0, b1), (j0, j1) = G.boom_range, G.jib_range
    for _ in range(n):
        theta = (rng.uniform(-math.pi, math.pi), rng.uniform(b0, b1), rng.uniform(j0, j1))
        ship = (rng.uniform(-2, 2), rng.uniform(-0.15, 0.15), rng.uniform(-0.08, 0.08))
        yield theta, ship


def _place(model: CraneMultibodyModel, theta, ship) -> None:
    inp = model.inputs
    inp.heave, inp.roll, inp.pitch = ship
    inp.wire_length = 8.0
    model.reset(*theta)


def test_mujoco_tip_equals_dh_forward_kinematics_on_a_moving_ship(model):
    for theta, ship in _poses(25, seed=3):
        _place(model, theta, ship)
        out = model.outputs
        assert (out.slew_angle, out.boom_angle, out.jib_angle) == pytest.approx(theta, abs=1e-12)
        expected = G.tip_position_world(theta, *ship)
        assert np.allclose([out.tip_x, out.tip_y, out.tip_z], expected, rtol=0.0, atol=ATOL)
        assert out.base_z == pytest.approx(G.base_position_world(*ship)[2], abs=ATOL)


def test_dh_sites_carry_the_papers_frames(model):
    m, d = model.model, model.data
    for theta, ship in _poses(10, seed=4):
        _place(model, theta, ship)
        r_ship = ship_rotation(ship[1], ship[2])
        base = G.base_position_world(*ship)
        for i, frame in enumerate(G.dh_frames(theta)):
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"dh{i}")
            assert np.allclose(d.site_xpos[site], base + r_ship @ frame[:3, 3], atol=ATOL)
            assert np.allclose(d.site_xmat[site].reshape(3, 3), r_ship @ frame[:3, :3], atol=1e-12)


def test_mujoco_site_jacobian_equals_the_papers_eq1(model):
    m, d = model.model, model.data
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for theta, ship in _poses(10, seed=5):
        _place(model, theta, ship)
        mujoco.mj_jacSite(m, d, jacp, jacr, tip)
        in_base = ship_rotation(ship[1], ship[2]).T @ jacp[:, 6:9]  # the crane's joint columns, frame 0
        assert np.allclose(in_base, G.jacobian(theta), rtol=0.0, atol=ATOL)


def test_cylinders_are_the_geometry_triangles_and_push_with_f_dl_dtheta(model):
    m, d = model.model, model.data
    for theta, ship in _poses(8, seed=6):
        _place(model, theta, ship)
        out = model.outputs
        assert out.boom_cyl_stroke == pytest.approx(G.boom_stroke(theta[1]), abs=ATOL)
        assert out.jib_cyl_stroke == pytest.approx(G.jib_stroke(theta[2]), abs=ATOL)
        # the wire is an actuator too: its tension's torque cancels in the difference
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        tau0 = d.qfrc_actuator[6:9].copy()
        d.ctrl[:] = [0.0, 2.0e6, -1.0e6, 0.0]  # slew, boom cylinder, jib cylinder, wire (bias only)
        mujoco.mj_forward(m, d)
        tau = d.qfrc_actuator[6:9] - tau0
        assert tau[0] == pytest.approx(0.0, abs=1e-6)
        # rel 1e-9: MuJoCo's tendon Jacobian and the law-of-cosines derivative are both exact
        assert tau[1] == pytest.approx(2.0e6 * G.boom_cylinder_dl_dtheta(theta[1]), rel=1e-9)
        assert tau[2] == pytest.approx(-1.0e6 * G.jib_cylinder_dl_dtheta(theta[2]), rel=1e-9)
        d.ctrl[:] = 0.0


def test_stroke_velocities_follow_eqs_3_and_4_while_moving():
    model = CraneMultibodyModel(MultibodyParams())
    model.inputs.wire_length = 8.0
    model.reset(0.3, 0.4, -1.2)
    model.inputs.boom_cyl_force, model.inputs.jib_cyl_force, model.inputs.slew_torque = 3.0e6, 0.0, 2.0e5
    for _ in range(300):
        model.step(0.001)
    out = model.outputs
    assert abs(out.boom_rate) > 1e-3 and abs(out.jib_rate) > 1e-3 and abs(out.slew_rate) > 1e-4
    v1, v2 = G.cylinder_velocities((out.slew_angle, out.boom_angle, out.jib_angle),
                                   (out.slew_rate, out.boom_rate, out.jib_rate))
    assert out.boom_cyl_velocity == pytest.approx(v1, rel=1e-9)
    assert out.jib_cyl_velocity == pytest.approx(v2, rel=1e-9)
    # tip velocity is the Jacobian times the joint rates (fixed base), rotated nowhere
    tip_v = G.jacobian((out.slew_angle, out.boom_angle, out.jib_angle)) @ [out.slew_rate, out.boom_rate,
                                                                            out.jib_rate]
    assert np.allclose([out.tip_vx, out.tip_vy, out.tip_vz], tip_v, atol=1e-9)


def test_end_stops_hold_the_cylinders_within_their_stroke():
    model = CraneMultibodyModel(MultibodyParams())
    model.inputs.wire_length = 8.0
    model.reset(-math.pi / 2, 1.2, -0.3)  # over the side: nothing to land on
    model.inputs.boom_cyl_force, model.inputs.jib_cyl_force = 3.5e6, 2.8e6  # full pressure, pushing out
    strokes = []
    for _ in range(4000):
        model.step(0.001)
        strokes.append((model.outputs.boom_cyl_stroke, model.outputs.jib_cyl_stroke))
    strokes = np.array(strokes)
    # MuJoCo's limit is a soft constraint (5 ms time constant): measured overshoot 1.4 mm
    # driven into the stop at full force, 6.9 mm for the boom falling onto it (5.8 mm before the
    # ship had its surge, sway and yaw joints: the fall's overshoot follows the constraint
    # solver's round-off, where smooth motion agrees to 1e-10); 6 mm and 8 mm bound them
    assert strokes[:, 0].max() < G.boom_cylinder.stroke + 0.006
    assert strokes[:, 1].max() < G.jib_cylinder.stroke + 0.006
    assert strokes[-1, 0] == pytest.approx(G.boom_cylinder.stroke, abs=0.001)  # resting on the stop
    assert strokes[-1, 1] == pytest.approx(G.jib_cylinder.stroke, abs=0.001)
    model.inputs.boom_cyl_force = model.inputs.jib_cyl_force = 0.0  # the boom falls onto its retracted stop
    for _ in range(6000):
        model.step(0.001)
        assert model.outputs.boom_cyl_stroke > -0.008 and model.outputs.jib_cyl_stroke > -0.008
    assert model.outputs.boom_cyl_stroke == pytest.approx(0.0, abs=0.001)
    assert 0.0 < model.outputs.jib_cyl_stroke < G.jib_cylinder.stroke  # the jib hangs between its stops


def test_drawing_poses_from_recorded_signals_equal_mujocos(model):
    params = model.params
    names = {s.body for s in drawing.shapes(params)}
    assert {"ship", "column", "boom", "jib", "load"} <= names
    for theta, ship in _poses(5, seed=7):
        inp = model.inputs
        inp.heave, inp.roll, inp.pitch = ship
        inp.wire_length = 8.0
        model.reset(*theta, 0.2, -0.1)
        for _ in range(50):
            model.step(0.001)
        out = model.outputs
        rebuilt = drawing.body_poses(params, *ship, out.slew_angle, out.boom_angle, out.jib_angle,
                                     (out.load_x, out.load_y, out.load_z),
                                     (out.load_qw, out.load_qx, out.load_qy, out.load_qz))
        live = model.body_poses()
        for body, (pos, rot) in rebuilt.items():
            live_pos, live_quat = live[body]
            assert np.allclose(pos, live_pos, atol=1e-9), body
            assert np.allclose(rot, drawing.quat_to_matrix(live_quat), atol=1e-9), body
        tip, hook = model.wire_segment()
        assert np.allclose(hook, drawing.hook_position(params, (out.load_x, out.load_y, out.load_z),
                                                       (out.load_qw, out.load_qx, out.load_qy, out.load_qz)),
                           atol=1e-9)
        assert np.allclose(tip, [out.tip_x, out.tip_y, out.tip_z], atol=1e-9)


def test_the_crane_base_and_tip_follow_all_six_ship_motions_with_the_exact_rotation():
    from units.common.crane_geometry import ship_to_world

    model = CraneMultibodyModel(MultibodyParams(locked=True))
    inp = model.inputs
    pose = {"surge": 0.7, "sway": -0.4, "heave": 0.3, "roll": 0.04, "pitch": -0.03, "yaw": 0.05}
    for name, value in pose.items():
        setattr(inp, name, value)
    model.reset(0.3, 0.6, -0.9)
    model.step(0.001)
    out, m, d = model.outputs, model.model, model.data
    args = (pose["heave"], pose["roll"], pose["pitch"], pose["surge"], pose["sway"], pose["yaw"])
    base = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "crane_base")]
    # 1e-12 m: MuJoCo's joint chain and Rz Ry Rx are the same exact rotation (round-off only)
    assert np.allclose(base, ship_to_world(G.base_position, *args), atol=1e-12)
    tip_ship = np.asarray(G.base_position) + G.tip_position((0.3, 0.6, -0.9))
    assert np.allclose([out.tip_x, out.tip_y, out.tip_z], ship_to_world(tip_ship, *args), atol=1e-9)
