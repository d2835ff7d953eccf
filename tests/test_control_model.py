"""CraneController model without FMI: heave compensation, mode switching, anti-sway law, slave.

Closed-loop behaviour with CraneMultibody is in test_control_closed_loop.py; here the
crane is a kinematically ideal one (joint angles integrate the demanded rates), which
isolates the controller's own logic.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from units.common.crane_geometry import DEFAULT_GEOMETRY
from units.control.cranesim_crane_controller import CraneController
from units.control.model import (
    AHC_CRANE,
    AHC_OFF,
    AHC_WINCH,
    SWAY_BY_PAYLOAD_POSITION,
    WIRE_LAW_PAPER,
    WIRE_LAW_TENSION_PHASED,
    ControllerInputs,
    ControllerParams,
    CraneControllerModel,
    drum_speed_for_wire_speed,
)

THETA0 = (0.0, math.pi / 4, -math.pi / 3)
G = DEFAULT_GEOMETRY


def _inputs(**values: float) -> ControllerInputs:
    theta = values.pop("theta", THETA0)
    inp = ControllerInputs(slew_angle=theta[0], boom_angle=theta[1], jib_angle=theta[2],
                           boom_cyl_stroke=G.boom_stroke(theta[1]), jib_cyl_stroke=G.jib_stroke(theta[2]))
    tip = G.tip_position_ship(theta)
    inp.tip_x, inp.tip_y = tip[0], tip[1]
    inp.load_x, inp.load_y = tip[0], tip[1]
    for name, value in values.items():
        setattr(inp, name, value)
    return inp


@dataclass
class IdealCrane:
    """A kinematically perfect crane on a heaving ship: joints and winch do what is demanded."""

    theta: np.ndarray
    wire: float = 10.0

    def tip_world_z(self, heave: float) -> float:
        return heave + float(G.tip_position_ship(self.theta)[2])

    def inputs(self, heave: float, heave_rate: float, **values: float) -> ControllerInputs:
        inp = _inputs(theta=tuple(self.theta), wire_length=self.wire, mru_heave=heave, mru_heave_rate=heave_rate)
        for name, value in values.items():
            setattr(inp, name, value)
        return inp


def _run_ideal(model: CraneControllerModel, seconds: float, heave: Callable, modes: Callable,
               heave_rate_bias: float = 0.0, dt: float = 0.01) -> dict[str, np.ndarray]:
    """Closed loop with the ideal crane; records demands and the tip and payload heights (world)."""
    crane = IdealCrane(np.array(THETA0))
    state = model.make_state()
    rec: dict[str, list] = {k: [] for k in ("t", "heave", "slew", "boom", "jib", "wire", "tip_z", "load_z")}
    for k in range(int(round(seconds / dt))):
        t = k * dt
        z, vz = heave(t)
        mode, antisway = modes(t)
        inp = crane.inputs(z, vz + heave_rate_bias, mode_ahc=mode, mode_antisway=antisway)
        out = model.sample(state, inp, dt)
        rates = np.array([out.slew_rate_ref, out.boom_cyl_velocity_ref / G.boom_cylinder_dl_dtheta(crane.theta[1]),
                          out.jib_cyl_velocity_ref / G.jib_cylinder_dl_dtheta(crane.theta[2])])
        for name, value in (("t", t), ("heave", z), ("slew", out.slew_rate_ref), ("boom", out.boom_cyl_velocity_ref),
                            ("jib", out.jib_cyl_velocity_ref), ("wire", out.wire_speed_ref),
                            ("tip_z", crane.tip_world_z(z)), ("load_z", crane.tip_world_z(z) - crane.wire)):
            rec[name].append(value)
        crane.theta = crane.theta + dt * rates
        crane.wire += dt * out.wire_speed_ref
    return {k: np.array(v) for k, v in rec.items()}


def _sine(amplitude: float = 1.0, period: float = 10.0):
    w = 2 * math.pi / period
    return lambda t: (amplitude * math.sin(w * t), amplitude * w * math.cos(w * t))


# ---------------------------------------------------------------------- heave compensation
def test_winch_drum_speed_is_two_v_over_d_not_the_papers_eq_6():
    # eq. (14) v = d/2 omega; eq. (6) omega = -v/d would pay out half the heave speed
    assert drum_speed_for_wire_speed(0.6, 1.2) == pytest.approx(1.0)
    model = CraneControllerModel(ControllerParams(ahc_winch_gain=0.0, ahc_transition_time=0.0))
    state = model.make_state()
    model.sample(state, _inputs(mode_ahc=AHC_WINCH, mru_heave_rate=0.5), 0.01)
    assert state.outputs.wire_speed_ref == pytest.approx(0.5)  # pays out while the ship rises
    assert state.drum_speed_ref == pytest.approx(2 * 0.5 / 1.2)


def test_heave_compensation_by_crane_moves_the_tip_against_the_heave():
    model = CraneControllerModel(ControllerParams(ahc_crane_gain=0.0, ahc_transition_time=0.0))
    state = model.make_state()
    model.sample(state, _inputs(mode_ahc=AHC_CRANE, mru_heave_rate=0.4), 0.01)
    assert state.v_tip == pytest.approx([0.0, 0.0, -0.4])  # eq. (5): [0 0 -v_heave]
    out = state.outputs
    rates = [out.slew_rate_ref, out.boom_cyl_velocity_ref / G.boom_cylinder_dl_dtheta(THETA0[1]),
             out.jib_cyl_velocity_ref / G.jib_cylinder_dl_dtheta(THETA0[2])]
    assert G.jacobian(THETA0) @ np.array(rates) == pytest.approx([0.0, 0.0, -0.4], abs=1e-12)
    assert out.wire_speed_ref == 0.0


@pytest.mark.parametrize("mode", [AHC_CRANE, AHC_WINCH])
def test_ahc_with_the_ideal_crane_holds_the_payload(mode):
    # A kinematically perfect crane sampled at 10 ms: what is left is the sample-and-hold
    # error, about v_heave_max * dt / 2 = 3 mm, so >= 99 % efficiency is expected.
    rec = _run_ideal(CraneControllerModel(), 30.0, _sine(), lambda t: (mode, False))
    window = rec["t"] > 10.0
    eff = 1.0 - np.std(rec["load_z"][window]) / np.std(rec["heave"][window])
    assert eff > 0.99, eff


@pytest.mark.parametrize("mode", [AHC_CRANE, AHC_WINCH])
def test_ahc_position_feedback_stops_the_drift_of_a_biased_heave_rate(mode):
    # An MRU heave rate biased by 1 cm/s (its heave correct): integrated alone, the payload
    # drifts 0.6 m in 60 s; the position feedback (gain 0.5 1/s) holds it to bias / gain
    # = 2 cm. Both are checked, so the test fails if the feedback does nothing.
    calm = lambda t: (0.0, 0.0)  # noqa: E731
    drift = {}
    for gain in (0.0, 0.5):
        params = ControllerParams(ahc_crane_gain=gain, ahc_winch_gain=gain)
        rec = _run_ideal(CraneControllerModel(params), 60.0, calm, lambda t: (mode, False), heave_rate_bias=0.01)
        drift[gain] = abs(rec["load_z"][-1] - rec["load_z"][0])
    assert drift[0.0] > 0.5
    assert drift[0.5] < 0.025


def _largest_steps(rec: dict[str, np.ndarray], windows: list[tuple[float, float]]) -> float:
    """Largest change of any demand between samples inside the windows (m/s or rad/s)."""
    t = rec["t"][1:]
    mask = np.zeros_like(t, dtype=bool)
    for a, b in windows:
        mask |= (t >= a) & (t < b)
    return max(float(np.max(np.abs(np.diff(rec[k]))[mask])) for k in ("slew", "boom", "jib", "wire"))


@pytest.mark.parametrize("transition", [2.0, 0.0])
def test_mode_switches_do_not_jump_the_commands(transition):
    # Off -> crane at 20 s -> winch at 40 s -> off at 60 s under a 1 m / 10 s heave. With the
    # blend (2 s smoothstep) the largest change of any demand from one 10 ms sample to the
    # next around a switch stays within 3x the largest change in steady compensation (the
    # heave's own acceleration); switching at once (transition 0) jumps by the full
    # compensation speed, 30x and more: the second case shows the test can fail.
    params = ControllerParams(ahc_transition_time=transition)

    def modes(t: float) -> tuple[int, bool]:
        return (AHC_OFF if t < 20 else AHC_CRANE if t < 40 else AHC_WINCH if t < 60 else AHC_OFF), False

    rec = _run_ideal(CraneControllerModel(params), 70.0, _sine(), modes)
    switching = [(19.9, 23.0), (39.9, 43.0), (59.9, 63.0)]
    steady = [(30.0, 39.0), (50.0, 59.0)]
    ratio = _largest_steps(rec, switching) / _largest_steps(rec, steady)
    if transition > 0.0:
        assert ratio < 3.0, ratio
    else:
        assert ratio > 30.0, ratio


def test_switching_anti_sway_does_not_jump_the_commands():
    model = CraneControllerModel()
    state = model.make_state()
    inp = _inputs(sway_x=math.radians(20.0), mode_antisway=False)
    largest = 0.0
    previous = 0.0
    for k in range(200):
        inp.mode_antisway = k >= 50
        model.sample(state, inp, 0.01)
        value = state.outputs.boom_cyl_velocity_ref
        largest = max(largest, abs(value - previous))
        previous = value
    # 0.5 s smoothstep to a ~0.1 m/s cylinder demand: 1.5 * 0.1 / 0.5 * 0.01 = 3 mm/s per sample
    assert abs(previous) > 0.02
    assert largest < 0.1 * abs(previous)


def test_operator_commands_ramp_at_the_acceleration_limit():
    model = CraneControllerModel(ControllerParams(cmd_max_acc=1.0))
    state = model.make_state()
    inp = _inputs(cmd_vx=0.5, cmd_winch_speed=-0.4)
    for _ in range(10):
        model.sample(state, inp, 0.01)
    assert state.v_tip[0] == pytest.approx(0.1)  # 10 samples of 10 ms at 1 m/s2
    assert state.outputs.wire_speed_ref == pytest.approx(-0.1)
    for _ in range(100):
        model.sample(state, inp, 0.01)
    assert state.v_tip[0] == pytest.approx(0.5) and state.outputs.wire_speed_ref == pytest.approx(-0.4)


# ---------------------------------------------------------------------- anti-sway
def test_antisway_moves_the_tip_toward_the_payload_with_a_smooth_saturation():
    p = ControllerParams()
    model = CraneControllerModel(p)
    wire = 10.0
    k = 2 * p.antisway_damping_ratio * math.sqrt(p.gravity / (wire + p.antisway_length_offset))
    for sway in (1e-7, 1e-3, 0.02, 0.2, 0.8):
        for sign in (1.0, -1.0):
            vx, vy = model.antisway_tip_velocity(_inputs(sway_x=sign * sway, wire_length=wire))
            e = wire * math.sin(sway)
            assert vy == 0.0
            assert math.copysign(1.0, vx) == sign  # toward the payload (eq. 7's sign)
            assert abs(vx) <= min(p.antisway_vmax, k * e) * (1 + 1e-12)  # never beyond the limit
            if k * e < 1e-2 * p.antisway_vmax:
                assert abs(vx) == pytest.approx(k * e, rel=1e-3)  # linear, so no chatter at e = 0
    vx, _ = model.antisway_tip_velocity(_inputs(sway_x=0.8, wire_length=wire))
    assert abs(vx) > 0.99 * p.antisway_vmax


def test_antisway_acts_in_both_horizontal_directions_toward_the_payload():
    p = ControllerParams()
    model = CraneControllerModel(p)
    vx, vy = model.antisway_tip_velocity(_inputs(sway_x=0.5, sway_y=-0.5))
    assert vx > 0 and vy < 0 and vx == pytest.approx(-vy)
    # the magnitude is limited, not each axis: the tip heads straight for the payload
    assert math.hypot(vx, vy) <= p.antisway_vmax * (1 + 1e-12)
    vx, vy = model.antisway_tip_velocity(_inputs(sway_y=0.3))
    assert vx == 0.0 and vy > 0


def test_antisway_by_payload_position_uses_the_payload_centre():
    model = CraneControllerModel(ControllerParams(antisway_measure=SWAY_BY_PAYLOAD_POSITION))
    inp = _inputs(sway_x=0.5)  # ignored in this mode
    inp.load_y = inp.tip_y + 0.1
    vx, vy = model.antisway_tip_velocity(inp)
    assert vx == 0.0 and vy > 0.0


def test_papers_wire_rule_shortens_while_the_payload_swings_out_and_lengthens_while_it_swings_in():
    model = CraneControllerModel(ControllerParams(antisway_wire_law=WIRE_LAW_PAPER))
    out = model.antisway_wire_speed(_inputs(sway_x=0.3, load_vx=0.5))  # offset +x, moving further +x
    back = model.antisway_wire_speed(_inputs(sway_x=0.3, load_vx=-0.5))
    assert out < 0.0 < back  # paying in (shortening) while swinging out
    assert abs(out) <= model.params.antisway_wire_vmax


def test_tension_phased_wire_law_pays_out_at_the_bottom_and_in_at_the_ends():
    model = CraneControllerModel()
    assert model.params.antisway_wire_law == WIRE_LAW_TENSION_PHASED
    bottom = model.antisway_wire_speed(_inputs(sway_x=0.0, load_vx=1.0))  # fastest, tension highest
    end = model.antisway_wire_speed(_inputs(sway_x=0.3, load_vx=0.0))  # at rest, tension lowest
    assert bottom > 0.0 > end
    assert max(abs(bottom), abs(end)) <= model.params.antisway_wire_vmax

def _planar_swing(model: CraneControllerModel, flip: float, seconds: float = 30.0) -> float:
    """Largest swing (rad) over the last period of a simple pendulum whose wire speed is the
    controller's modulation times ``flip``, released at 20 deg; RK4 at 1 ms."""
    g = model.params.gravity
    dt = 1e-3
    y = np.array([math.radians(20.0), 0.0, 10.0])  # angle, angular rate, length

    def wire_speed(phi: float, omega: float, length: float) -> float:
        inp = _inputs(sway_x=phi, wire_length=length - model.params.antisway_length_offset)
        inp.load_vx = inp.tip_vx + length * math.cos(phi) * omega
        return flip * model.antisway_wire_speed(inp)

    def f(y: np.ndarray) -> np.ndarray:
        phi, omega, length = y
        rate = wire_speed(phi, omega, length)
        return np.array([omega, (-g * math.sin(phi) - 2 * rate * omega) / length, rate])

    swing = []
    n = int(seconds / dt)
    for i in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if i > n - 7000:
            swing.append(abs(y[0]))
    return max(swing)


def test_wire_length_modulation_alone_takes_energy_out_of_a_swing():
    # The second anti-sway mechanism alone on an ideal pendulum (no tip motion, no friction:
    # RK4 at 1 ms keeps a free swing's amplitude to 1e-9 over 30 s). The tension-phased law
    # brings 20 deg down by more than 10 % in 30 s; with the opposite sign it pumps the swing
    # up, which shows the check can fail.
    params = ControllerParams(antisway_wire_return_time=1e9)
    model = CraneControllerModel(params)
    start = math.radians(20.0)
    assert _planar_swing(model, +1.0) < 0.9 * start
    assert _planar_swing(model, -1.0) > 1.1 * start


def test_the_papers_wire_rule_alone_does_no_net_work_on_a_pendulum():
    # Shorten while swinging out, lengthen while swinging in: odd in the velocity, so the
    # motion stays time-reversible and the amplitude comes back every cycle (to 1e-6 here,
    # the integration's error); why the tension-phased law is the default.
    model = CraneControllerModel(ControllerParams(antisway_wire_law=WIRE_LAW_PAPER, antisway_wire_gain=2.0,
                                                  antisway_wire_return_time=1e9))
    start = math.radians(20.0)
    assert abs(_planar_swing(model, +1.0) - start) < 1e-6 * start


# ---------------------------------------------------------------------- the FMU slave
_CONTRACT_INPUTS = {"cmd.vx", "cmd.vy", "cmd.vz", "cmd.winch_speed", "mode.ahc", "mode.antisway",
                    "mru.heave", "mru.heave_rate", "mru.roll", "mru.roll_rate", "mru.pitch", "mru.pitch_rate",
                    "wire.length"}
_CRANE_OUTPUTS = {"slew.angle", "slew.rate", "boom.angle", "boom.rate", "jib.angle", "jib.rate",
                  "boom_cyl.stroke", "jib_cyl.stroke", "tip.x", "tip.y", "tip.z", "tip.vx", "tip.vy", "tip.vz",
                  "load.x", "load.y", "load.z", "load.vx", "load.vy", "load.vz", "base.z", "sway.x", "sway.y",
                  "wire.tension"}


def _slave(**values) -> CraneController:
    slave = CraneController(instance_name="control", resources=None, visible=False)
    for name, value in values.items():
        setattr(slave, name.replace(".", "_"), value)
    return slave


def test_slave_declares_the_contract_names_with_units_and_descriptions():
    specs = CraneController(instance_name="control").specs()
    inputs = {s.name for s in specs.values() if s.causality == "input"}
    outputs = {s.name for s in specs.values() if s.causality == "output"}
    assert _CONTRACT_INPUTS <= inputs
    assert inputs - _CONTRACT_INPUTS <= _CRANE_OUTPUTS  # every other input is a CraneMultibody output
    assert {"slew.rate_ref", "boom_cyl.velocity_ref", "jib_cyl.velocity_ref", "wire.speed_ref"} <= outputs
    assert specs["mode.ahc"].type_name == "Integer" and specs["mode.antisway"].type_name == "Boolean"
    assert specs["antisway.vmax"].causality == "parameter" and specs["antisway.vmax"].unit == "m/s"
    assert specs["sample_time"].unit == "s"
    for spec in specs.values():
        if spec.type_name == "Real":
            assert spec.unit, spec.name
        assert spec.description, spec.name


def test_slave_samples_every_sample_time_and_holds_in_between():
    slave = _slave(**{"boom.angle": THETA0[1], "jib.angle": THETA0[2], "boom_cyl.stroke": 1.5,
                      "jib_cyl.stroke": 1.2, "cmd.max_acc": 0.0})
    slave.exit_initialization_mode()
    values = []
    for k in range(30):
        slave.cmd_vx = 0.01 * k  # changes every 1 ms step
        assert slave.do_step(k * 0.001, 0.001)
        values.append(slave.tip_vx_ref)
    # new demands at t = 0, 10, 20 ms from the inputs at those instants, held for 10 steps
    assert values == [0.0] * 10 + [0.1] * 10 + [pytest.approx(0.2)] * 10


def test_fmu_state_round_trip_reproduces_the_continued_run():
    slave = _slave(**{"boom.angle": THETA0[1], "jib.angle": THETA0[2], "boom_cyl.stroke": 1.5,
                      "jib_cyl.stroke": 1.2, "mode.ahc": AHC_CRANE, "mode.antisway": True, "sway.x": 0.2})
    slave.exit_initialization_mode()

    def run(n: int, t0: float) -> list[float]:
        out = []
        for k in range(n):
            slave.mru_heave_rate = 0.3 * math.sin(t0 + k * 0.01)
            slave.do_step(t0 + k * 0.01, 0.01)
            out.append((slave.slew_rate_ref, slave.boom_cyl_velocity_ref, slave.wire_speed_ref))
        return out

    run(50, 0.0)
    saved = slave._get_fmu_state()
    saved = json.loads(json.dumps(saved))  # must survive serialisation
    first = run(80, 0.5)
    slave._set_fmu_state(saved)
    assert run(80, 0.5) == first


def test_bad_parameters_fail_the_first_step_and_are_logged_without_an_exception():
    slave = _slave(**{"dls.damping_max": 1.0, "dls.sigma_threshold": 0.5})
    slave.exit_initialization_mode()  # must not raise: an exception here becomes fmi2Fatal
    assert slave.do_step(0.0, 0.01) is False
    assert any("damping_max" in m.msg for m in slave.log_queue)


def test_unknown_ahc_mode_is_off_with_a_warning():
    slave = _slave(**{"mode.ahc": 7, "mru.heave_rate": 0.5, "boom.angle": THETA0[1], "jib.angle": THETA0[2]})
    slave.exit_initialization_mode()
    for k in range(300):
        assert slave.do_step(k * 0.01, 0.01)
    assert slave.wire_speed_ref == 0.0 and slave.tip_vz_ref == 0.0
    assert sum("mode.ahc" in m.msg for m in slave.log_queue) == 1


def test_tip_heave_is_the_geometrys_tip_height_bit_for_bit():
    # The model evaluates the tip height without the geometry's array: it must be the same double.
    model = CraneControllerModel()
    for theta in [(0.3, b, j) for b in np.linspace(*G.boom_range, 7) for j in np.linspace(*G.jib_range, 7)]:
        inp = _inputs(theta=theta, mru_heave=0.37)
        assert model.tip_heave(inp) == 0.37 + G.base_position[2] + float(G.tip_position(theta)[2]), theta


def test_slave_demands_are_the_models_from_the_same_inputs():
    # The slave hands itself to the model as the inputs: same numbers as a ControllerInputs copy.
    values = {"boom.angle": THETA0[1], "jib.angle": THETA0[2], "boom_cyl.stroke": 1.5, "jib_cyl.stroke": 1.2,
              "mode.ahc": AHC_WINCH, "mode.antisway": True, "sway.x": 0.1, "load.vx": 0.2, "cmd.vy": 0.3}
    slave = _slave(**values)
    slave.exit_initialization_mode()
    model = CraneControllerModel()
    state = model.make_state()
    inp = ControllerInputs(**{name.replace(".", "_"): value for name, value in values.items()})
    for k in range(50):
        inp.mru_heave = slave.mru_heave = 0.5 * math.sin(0.1 * k)
        assert slave.do_step(k * 0.01, 0.01)
        out = model.sample(state, inp, 0.01 if k == 0 else k * 0.01 - (k - 1) * 0.01)  # the slave's dt
        assert (slave.slew_rate_ref, slave.boom_cyl_velocity_ref, slave.jib_cyl_velocity_ref,
                slave.wire_speed_ref) == (out.slew_rate_ref, out.boom_cyl_velocity_ref, out.jib_cyl_velocity_ref,
                                          out.wire_speed_ref)


def test_the_lever_arm_is_the_tips_rise_through_roll_and_pitch_against_the_mrus_point():
    from units.common.crane_geometry import ship_to_world

    mru = (2.0, 1.0, -3.0)
    model = CraneControllerModel(ControllerParams(mru_position=mru))
    angles = (0.4, 0.7, -1.1)
    tip = np.asarray(DEFAULT_GEOMETRY.base_position) + DEFAULT_GEOMETRY.tip_position(angles)
    small = ControllerInputs(mru_roll=1e-6, mru_pitch=-2e-6, mru_roll_rate=0.03, mru_pitch_rate=-0.02)
    rise, rate = model.lever_arm(small, *angles)
    dy, dx = tip[1] - mru[1], tip[0] - mru[0]
    # small angles: y roll - x pitch of the lever arm, to the second-order term (1e-10 m)
    assert rise == pytest.approx(dy * 1e-6 - dx * -2e-6, abs=1e-10)
    # and y roll' - x pitch' to the terms in z angle rate (25 m x 2e-6 x 0.03 = 1.5e-6 m/s)
    assert rate == pytest.approx(dy * 0.03 - dx * -0.02, abs=5e-6)
    # large angles: exactly the height the full rotation gives the two points (1e-12 m)
    big = ControllerInputs(mru_roll=0.2, mru_pitch=-0.15)
    rise, _ = model.lever_arm(big, *angles)
    expected = (ship_to_world(tip, 0.0, 0.2, -0.15)[2] - tip[2]) - (ship_to_world(mru, 0.0, 0.2, -0.15)[2] - mru[2])
    assert rise == pytest.approx(expected, abs=1e-12)
    # switched off, the MRU's heave is the tip's: roll and pitch change nothing
    joints = {"slew_angle": angles[0], "boom_angle": angles[1], "jib_angle": angles[2], "mru_heave": 0.3}
    off = CraneControllerModel(ControllerParams(ahc_lever_arm=False))
    level = off.tip_heave(ControllerInputs(**joints))
    assert off.tip_heave(ControllerInputs(**joints, mru_roll=0.2, mru_pitch=-0.15)) == level
    assert model.tip_heave(ControllerInputs(**joints, mru_roll=0.2, mru_pitch=-0.15)) == pytest.approx(
        level + model.lever_arm(ControllerInputs(mru_roll=0.2, mru_pitch=-0.15), *angles)[0], abs=1e-12)
