"""WinchHydraulics model: rated line speed, SWL at reduced speed, controlled pay-out, brake.

The multibody unit gives the wire tension; here it is held constant (a quasi-static
payload), or a payload hangs on a wire spring where the dynamics matter.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from units.hydraulics.components import load_sense_pressure, pump_set_pressure
from units.hydraulics.winch_circuit import (
    BrakeState,
    WinchHydraulicsModel,
    WinchHydraulicsParams,
    WinchInputs,
    winch_hydraulics_graph,
)

H = 1e-3
G = 9.81
P_LIMIT = 350e5 * 1.02


def run(seconds: float, speed_ref: float, tension: float, model: WinchHydraulicsModel | None = None,
        state=None) -> tuple[WinchHydraulicsModel, object, list]:
    model = model or WinchHydraulicsModel()
    state = state or model.make_state(WinchInputs(0.0, tension))
    rows = []
    for _ in range(int(round(seconds / H))):
        o = model.step(state, WinchInputs(speed_ref, tension), H)
        rows.append(dataclasses.astuple(o))
    return model, state, rows


def col(rows: list, name: str, last: int | None = None) -> np.ndarray:
    from units.hydraulics.winch_circuit import OUTPUT_NAMES

    i = OUTPUT_NAMES.index(name)
    rows = rows[-last:] if last else rows
    return np.array([r[i] for r in rows], dtype=float)


def test_winch_winds_the_default_payload_in_at_the_rated_line_speed():
    _, _, rows = run(2.0, -2.0, 10e3 * G)
    v = col(rows, "wire_length_rate", last=500)
    # 1962 L/min at 2 m/s against a 2100 L/min, 320 kW pump: the power limit costs 0.6 %
    assert v.mean() == pytest.approx(-2.0, rel=0.01)
    assert col(rows, "pump_power").max() <= 320e3 * 1.001
    assert col(rows, "drum_speed", last=1)[0] == pytest.approx(2 * v[-1] / 1.2, rel=1e-9)  # eq. (14)
    assert col(rows, "pressure_max").max() <= P_LIMIT


def test_winch_lifts_the_full_swl_at_the_speed_its_power_allows():
    p = WinchHydraulicsParams()
    _, _, rows = run(2.0, -2.0, 50e3 * G)
    v = -col(rows, "wire_length_rate", last=500).mean()
    p_a = col(rows, "motor_p_a", last=1)[0]
    # holding 50 t needs 300 bar; 320 kW at ~330 bar pump pressure is 0.58-0.6 m/s
    assert p.holding_pressure(50e3 * G) == pytest.approx(300e5, rel=1e-3)
    assert 0.5 < v < 0.65
    assert 300e5 < p_a <= P_LIMIT


def test_winding_in_near_capacity_builds_pressure_until_the_pump_is_at_its_limit():
    # the paper's Fig. 11(b): 55 t needs 330 bar at the motor; the pump's pressure rises
    # until it is at its limit (here its 320 kW before its 350 bar), then gives what that allows
    _, _, rows = run(2.0, -2.0, 55e3 * G)
    assert col(rows, "pump_power", last=500).mean() == pytest.approx(320e3, rel=0.01)
    assert 330e5 < col(rows, "pump_pressure", last=500).mean() <= 350e5
    assert col(rows, "pressure_max").max() <= P_LIMIT
    v = -col(rows, "wire_length_rate", last=500).mean()
    assert 0.3 < v < 0.7  # lifting, slowly


def test_an_overload_slips_out_over_the_relief_instead_of_exceeding_350_bar():
    # 60 t needs 360 bar: with the brake released by the demand, line A's relief lets the
    # load pay out (no load-moment limiter here: see the module doc of the winch circuit)
    _, _, rows = run(1.5, -2.0, 60e3 * G)
    assert col(rows, "pressure_max").max() <= P_LIMIT
    assert col(rows, "wire_length_rate", last=200).mean() > 0.0


def test_paying_out_a_hanging_load_runs_at_the_demanded_speed_held_on_line_a():
    _, _, rows = run(2.0, 1.0, 10e3 * G)
    v = col(rows, "wire_length_rate", last=500).mean()
    # the meter-in edge feeds the demand, the meter-out edge allows it + 5 %: whichever is
    # binding, the speed lies between (2 % below for the pump's droop and the motor's leakage)
    assert 0.98 <= v <= 1.07
    assert (col(rows, "motor_p_a", last=500) > col(rows, "motor_p_b", last=500)).all()  # holding, not driving
    assert not col(rows, "cavitation").any()


def test_paying_out_a_light_load_drives_the_motor_with_a_negative_pressure_difference():
    # what the paper's Fig. 11(b) shows when winding out: the pump drives the drum outwards
    _, _, rows = run(2.0, 1.0, 200.0)
    assert col(rows, "wire_length_rate", last=500).mean() == pytest.approx(1.0, rel=0.02)
    assert (col(rows, "motor_p_a", last=500) < col(rows, "motor_p_b", last=500)).all()
    assert (col(rows, "motor_torque", last=500) < 0).all()


@pytest.mark.parametrize("tons", [10.0, 50.0])
def test_brake_holds_the_load_when_nothing_is_demanded(tons):
    model, state, rows = run(0.5, 0.0, 0.0)
    _, _, rows = run(5.0, 0.0, tons * 1e3 * G, model, state)
    length = col(rows, "wire_length")
    # the brake's slip law creeps at omega_s atanh(T_load / T_brake): 0.1 mm/s at the SWL
    assert abs(length[-1] - length[0]) < 1e-3
    assert col(rows, "brake_engaged").min() == 1.0


def test_brake_holds_after_a_stop_and_the_valve_stops_the_drum_first():
    model, state, rows = run(1.5, -2.0, 10e3 * G)
    _, _, rows = run(2.0, 0.0, 10e3 * G, model, state)
    length = col(rows, "wire_length")
    assert np.ptp(length[500:]) < 1e-3  # held once stopped
    assert col(rows, "pressure_max").max() <= P_LIMIT


def test_limit_switch_stops_paying_in_at_the_shortest_length():
    p = WinchHydraulicsParams(wire_length0=1.0)
    _, _, rows = run(1.5, -2.0, 10e3 * G, WinchHydraulicsModel(p))
    # stops within its braking distance: the spool closes in ~3 x 30 ms from 2 m/s
    assert p.wire_length_min - 0.1 < col(rows, "wire_length").min() < p.wire_length_min


@pytest.mark.parametrize("speed", [-1.0, 1.0])
def test_payload_on_a_wire_spring_follows_a_ramped_demand_without_slack(speed):
    # the multibody unit's view: 10 t on 10 m of wire (k = EA / L, 5 % damping), explicit
    # coupling at 1 ms. The demand ramps at 1 m/s2 as the controller's (cmd_max_acc): a step
    # of line speed v would surge the tension by v sqrt(k m) = 3.3 m g per m/s whatever the
    # winch does, since the wire mode (33 rad/s) is as fast as the 30 ms spool
    model = WinchHydraulicsModel()
    m, ea, length0 = 10e3, 1.1e8, 10.0
    state = model.make_state(WinchInputs(0.0, m * G))
    z, vz, stretch = 0.0, 0.0, m * G * length0 / ea
    tensions, speeds = [], []
    for k in range(3000):
        o = state.outputs
        line = -(o.wire_length - length0)
        k_wire = ea / max(o.wire_length, 0.5)
        damping = 0.05 * 2.0 * np.sqrt(k_wire * m)  # docs/physics.md#reference-crane: 5 % of critical
        tension = max(k_wire * (line - z + stretch) + damping * (-o.wire_length_rate - vz), 0.0)
        ref = speed * min(max((k - 200) * H, 0.0), 1.0)
        model.step(state, WinchInputs(ref, tension), H)
        vz += (tension - m * G) / m * H
        z += vz * H
        tensions.append(tension)
        speeds.append(vz)
    assert np.mean(speeds[-500:]) == pytest.approx(-speed, rel=0.06)  # up to the 5 % pay-out margin
    daf = np.array(tensions) / (m * G)
    # 1 m/s2 asks for m a = 0.1 m g; the brake release and the wire's ringing add some
    assert daf.max() < 1.3 and daf.min() > 0.7


def test_graph_is_drawable_and_has_the_paper_chain():
    g = winch_hydraulics_graph()
    dot = g.to_dot()
    assert "color=red" not in dot
    for label in ("TF: motor.motor", "TF: motor.gear", "I: drum", "TF: drum.tf", "R: brake", "EffortPort: wire"):
        assert label in dot
    assert len(g.compile().state_names) == 5  # pump line, motor lines A and B, drum momentum, wire length


def test_checkpoint_and_restore_continue_identically():
    model, state, _ = run(0.5, -1.0, 10e3 * G)
    saved = model.checkpoint(state)
    _, _, first = run(0.1, 1.0, 10e3 * G, model, state)
    _, _, again = run(0.1, 1.0, 10e3 * G, model, model.restore(saved))
    assert again == first


def test_set_pressure_output_is_the_pump_laws_set_point():
    # the step writes load sensing out instead of calling the functions the pump law shares
    model, state, spools = WinchHydraulicsModel(), None, set()
    p = model.params
    for speed in (-1.0, 0.0, 1.0, 0.0):
        model, state, _ = run(0.8, speed, 10e3 * G, model, state)
        o = state.outputs
        for _ in range(200):
            o = model.step(state, WinchInputs(speed, 10e3 * G), H)
            sensed = load_sense_pressure(p.fluid.tank_pressure, [(o.valve_spool, o.motor_p_a, o.motor_p_b)])
            assert o.pump_set_pressure == pump_set_pressure(p.pump, sensed)
            spools.add((o.valve_spool > 0.0) - (o.valve_spool < 0.0))
    assert spools == {-1, 0, 1}


@pytest.mark.parametrize("target", [0.0, 1.0])
def test_brake_held_at_its_target_stays_exactly_there(target):
    # the brake lag skips its arithmetic at the target: what the lag formula gives there
    b = BrakeState(target)
    e = np.exp(-H / 0.005)
    assert b.advance(target, H, 0.3, 0.005) == target + (target - target) * 0.005 / H * (1.0 - e) == target
    assert b.engagement == target
    moving = BrakeState(0.5)
    assert 0.5 < moving.advance(1.0, H, 0.3, 0.005) < moving.engagement < 1.0
