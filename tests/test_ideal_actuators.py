"""IdealActuators: PID velocity loops on effort sources, the ideal winch, the FMU slave."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from orchestrator.crane.build import ensure_fmu
from orchestrator.verify.compliance import check_fmu
from units.hydraulics.cranesim_ideal_actuators import IdealActuators
from units.hydraulics.ideal import (
    ActuatorInputs,
    IdealActuatorsModel,
    IdealActuatorsParams,
    LoopGains,
    LoopState,
    bond_graph,
    loop_step,
)

DT = 0.001  # the co-simulation step the defaults are tuned for


def _mass_on_loop(gains: LoopGains, mass: float, load: float, v_ref, seconds: float,
                  position0: float = 0.0) -> tuple[list[float], list[float]]:
    """A mass under a constant load force, driven by one loop as in a Jacobi co-simulation:
    the effort computed from the velocity at the start of a step acts over the next step."""
    st = LoopState(effort=gains.effort0)
    x, v = position0, 0.0
    xs, vs = [], []
    for k in range(int(round(seconds / DT))):
        force = st.effort
        loop_step(gains, st, v_ref(k * DT), v, DT, 0.005, x)
        v += DT * (force + load) / mass  # semi-implicit Euler, as MuJoCo's default integrator
        x += DT * v
        xs.append(x)
        vs.append(v)
    return xs, vs


def test_velocity_loop_drives_a_mass_to_the_demanded_speed_under_a_constant_load():
    # Boom-cylinder gains on its equivalent mass (1.5e6 kg at boom 45 deg) carrying 2.6 MN:
    # the integral takes the load, so the steady speed error vanishes (below 1e-6 m/s after
    # 3 s; the slowest closed-loop pole is ki/kp = 10 1/s, so the start-up is gone by then).
    gains = IdealActuatorsParams().boom
    xs, vs = _mass_on_loop(gains, 1.5e6, -2.6e6, lambda t: 0.1, 3.0)
    assert vs[-1] == pytest.approx(0.1, abs=1e-6)
    assert max(abs(v - 0.1) for v in vs[2500:]) < 1e-5


@pytest.mark.parametrize("mass", [5.4e5, 1.5e6, 7.0e6])
def test_velocity_loop_is_stable_over_the_cranes_range_of_equivalent_masses(mass):
    # The boom cylinder's equivalent mass runs from 5.4e5 kg (boom low, long lever) to 7e6 kg
    # (boom high): a velocity step must settle without growing oscillation at the 1 ms step.
    gains = IdealActuatorsParams().boom
    _, vs = _mass_on_loop(gains, mass, 0.0, lambda t: 0.1, 4.0)
    assert abs(vs[-1] - 0.1) < 1e-4
    assert max(abs(v - 0.1) for v in vs[-500:]) < 1e-4


def test_start_effort_holds_the_static_load_without_sag():
    # With effort0 equal to the load the mass stays put (exact arithmetic: nothing moves);
    # without it, it sags until the integral takes the load, F / ki = 2.6 mm here.
    load = -2.6e6
    gains = IdealActuatorsParams().boom
    xs, _ = _mass_on_loop(replace(gains, effort0=-load), 1.5e6, load, lambda t: 0.0, 2.0, 1.0)
    assert max(abs(x - 1.0) for x in xs) < 1e-12
    xs, _ = _mass_on_loop(gains, 1.5e6, load, lambda t: 0.0, 3.0, 1.0)
    assert xs[-1] - 1.0 == pytest.approx(load / gains.ki, rel=0.01)


def test_anti_windup_stops_the_integral_at_an_end_stop():
    gains = LoopGains(kp=1e6, ki=1e7, stroke_range=(0.0, 2.0))
    st = LoopState()
    for _ in range(1000):  # 1 s pushing into the upper stop at 0.1 m/s demand
        loop_step(gains, st, 0.1, 0.0, DT, 0.005, position=2.0)
    assert st.integral == 0.0
    assert st.effort == pytest.approx(1e6 * 0.1)  # the proportional part still pushes
    loop_step(gains, st, -0.1, 0.0, DT, 0.005, position=2.0)  # pulling away integrates again
    assert st.integral == pytest.approx(-0.1 * DT)


def test_derivative_term_acts_on_the_filtered_error_rate():
    # the error ramps at 1 m/s2 for 0.2 s = 40 filter time constants: filtered rate -> 1, effort -> kd
    gains = LoopGains(kp=0.0, ki=0.0, kd=2.0)
    st = LoopState()
    for k in range(200):
        loop_step(gains, st, k * DT * 1.0, 0.0, DT, 0.005)
    assert st.effort == pytest.approx(2.0, rel=1e-3)


def test_winch_is_an_ideal_velocity_source_whatever_the_tension():
    model = IdealActuatorsModel(IdealActuatorsParams(wire_length0=12.0))
    st = model.make_state()
    inp = ActuatorInputs()
    expected = 12.0
    for k in range(2000):
        inp.wire_speed_ref = 0.8 * math.sin(k * 0.01)
        inp.wire_tension = 1e5 * (1 + math.sin(k * 0.37))  # ignored by an ideal winch
        model.step(st, inp, DT)
        expected += inp.wire_speed_ref * DT
        assert st.wire_length_rate == inp.wire_speed_ref
    assert st.wire_length == pytest.approx(expected, abs=1e-12)


def test_winch_stops_paying_in_at_its_shortest_length():
    model = IdealActuatorsModel(IdealActuatorsParams(wire_length0=1.0, wire_min_length=0.5))
    st = model.make_state()
    for _ in range(1000):
        model.step(st, ActuatorInputs(wire_speed_ref=-1.0), DT)
    assert st.wire_length == 0.5 and st.wire_length_rate == 0.0
    model.step(st, ActuatorInputs(wire_speed_ref=0.5), DT)  # paying out again works at once
    assert st.wire_length == pytest.approx(0.5005) and st.wire_length_rate == 0.5


# ---------------------------------------------------------------------- the FMU slave
# docs/architecture.md#wiring: IdealActuators takes the inputs of CraneHydraulics and WinchHydraulics and
# gives the efforts and the wire length, so an SSD swaps it for the pair.
_CRANE_HYDRAULICS_INPUTS = {"slew.rate_ref", "boom_cyl.velocity_ref", "jib_cyl.velocity_ref", "slew.rate",
                            "boom_cyl.stroke", "boom_cyl.velocity", "jib_cyl.stroke", "jib_cyl.velocity",
                            "slew.torque_hold", "boom_cyl.force_hold", "jib_cyl.force_hold"}
_WINCH_INPUTS = {"wire.speed_ref", "wire.tension"}
_OUTPUTS = {"slew.torque", "boom_cyl.force", "jib_cyl.force", "wire.length", "wire.length_rate"}


def _slave(**values) -> IdealActuators:
    slave = IdealActuators(instance_name="actuators", resources=None, visible=False)
    for name, value in values.items():
        setattr(slave, name.replace(".", "_"), value)
    return slave


def test_slave_has_the_connectors_of_the_hydraulic_pair():
    specs = IdealActuators(instance_name="actuators").specs()
    inputs = {s.name for s in specs.values() if s.causality == "input"}
    outputs = {s.name for s in specs.values() if s.causality == "output"}
    assert inputs == _CRANE_HYDRAULICS_INPUTS | _WINCH_INPUTS
    assert outputs == _OUTPUTS
    assert specs["wire.length0"].causality == "parameter" and specs["wire.length0"].unit == "m"
    for spec in specs.values():
        assert spec.unit or spec.type_name == "Boolean", spec.name
        assert spec.description, spec.name


def test_outputs_follow_the_parameters_from_the_start_of_initialisation():
    # CraneMultibody hangs its payload from the wire length it reads during initialisation.
    slave = _slave(**{"wire.length0": 25.0, "boom_cyl.force0": 2.5e6, "jib_cyl.force0": 1.0e6,
                      "slew.torque0": -3.0, "holding.from_crane": False})
    slave.enter_initialization_mode()
    assert (slave.wire_length, slave.boom_cyl_force, slave.jib_cyl_force, slave.slew_torque) == \
        (25.0, 2.5e6, 1.0e6, -3.0)
    slave.exit_initialization_mode()
    assert slave.wire_length == 25.0 and slave.wire_length_rate == 0.0


def test_start_efforts_come_from_the_cranes_holding_inputs_when_initialization_ends():
    slave = _slave(**{"boom_cyl.force0": 2.5e6, "boom_cyl.force_hold": 4.0e6, "jib_cyl.force_hold": 1.9e6,
                      "slew.torque_hold": 5.0})
    slave.enter_initialization_mode()
    slave.boom_cyl_force_hold = 4.1e6  # the crane's value after a parameter set during initialization
    slave.exit_initialization_mode()
    assert (slave.boom_cyl_force, slave.jib_cyl_force, slave.slew_torque) == (4.1e6, 1.9e6, 5.0)
    slave.boom_cyl_force_hold = 0.0  # read once: later values of the input change nothing
    assert slave.do_step(0.0, DT)
    assert slave.boom_cyl_force == pytest.approx(4.1e6, rel=1e-9)


def test_fmu_state_round_trip_reproduces_the_continued_run():
    slave = _slave(**{"pid.derivative_filter": 0.01, "boom_cyl.kd": 1e5})
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()

    def run(n: int, k0: int) -> list[tuple[float, ...]]:
        out = []
        for k in range(k0, k0 + n):
            slave.boom_cyl_velocity_ref = 0.1 * math.sin(0.01 * k)
            slave.boom_cyl_velocity = 0.09 * math.sin(0.01 * k - 0.1)
            slave.wire_speed_ref = 0.3 * math.cos(0.02 * k)
            assert slave.do_step(k * DT, DT)
            out.append((slave.boom_cyl_force, slave.wire_length, slave.slew_torque))
        return out

    run(100, 0)
    saved = json.loads(json.dumps(slave._get_fmu_state()))
    first = run(100, 100)
    slave._set_fmu_state(saved)
    assert run(100, 100) == first


def test_bad_parameters_fail_the_first_step_and_are_logged_without_an_exception():
    slave = _slave(**{"wire.length0": 0.1, "wire.length_min": 0.5})
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, DT) is False
    assert any("wire_length0" in m.msg for m in slave.log_queue)


def test_bond_graph_has_the_units_ports_with_consistent_causality():
    graph = bond_graph()
    specs = IdealActuators(instance_name="actuators").specs()
    inputs = {s.name for s in specs.values() if s.causality == "input"}
    outputs = {s.name for s in specs.values() if s.causality == "output"}
    assert set(graph.inputs) <= inputs and set(graph.outputs) <= outputs
    assert set(graph.outputs) == outputs - {"wire.length"}  # the length is the integral of the rate
    dot = graph.to_dot()
    assert "MSe: boom_cyl.pid" in dot and "MSf: winch" in dot
    assert "arrowtail=tee" in dot or "teelvee" in dot  # causal strokes could be assigned


def test_ideal_actuators_fmu_is_compliant():
    assert check_fmu(ensure_fmu("IdealActuators"), stop_time=1.0, step_size=0.001) == []
