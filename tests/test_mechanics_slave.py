"""The CraneMultibody slave class in-process: contract names, t = 0 outputs, steps, state."""

import json
import math

import numpy as np
import pytest
from pythonfmu import Fmi2Slave

from units.mechanics import verification as v
from units.mechanics.cranesim_crane_multibody import CraneMultibody
from units.mechanics.model import INPUT_NAMES, OUTPUT_NAMES, CraneMultibodyModel
from units.mechanics.params import MultibodyParams

CONTRACT_INPUTS = ["heave", "heave_rate", "heave_acc", "roll", "roll_rate", "roll_acc", "pitch", "pitch_rate",
                   "pitch_acc", "slew.torque", "boom_cyl.force", "jib_cyl.force", "wire.length", "wire.length_rate"]
CONTRACT_OUTPUTS = ["slew.angle", "slew.rate", "boom.angle", "boom.rate", "jib.angle", "jib.rate", "boom_cyl.stroke",
                    "boom_cyl.velocity", "jib_cyl.stroke", "jib_cyl.velocity", "tip.x", "tip.y", "tip.z", "tip.vx",
                    "tip.vy", "tip.vz", "load.x", "load.y", "load.z", "load.vx", "load.vy", "load.vz", "base.z",
                    "sway.x", "sway.y", "wire.tension", "load.contact"]
CONTRACT_PARAMETERS = ["load.mass", "wire.EA", "wire.damping_ratio", "slew.angle0", "boom.angle0", "jib.angle0",
                       "sway.x0", "sway.y0"]


def _slave(**values) -> CraneMultibody:
    slave = CraneMultibody(instance_name="crane")
    for name, value in values.items():
        setattr(slave, name.replace(".", "_"), value)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


def test_slave_declares_the_contract_with_units_and_descriptions():
    specs = CraneMultibody(instance_name="crane").specs()
    by_causality = {c: [s.name for s in specs.values() if s.causality == c] for c in ("input", "output", "parameter")}
    assert set(CONTRACT_INPUTS) <= set(by_causality["input"])
    assert set(CONTRACT_OUTPUTS) <= set(by_causality["output"])
    assert set(CONTRACT_PARAMETERS) <= set(by_causality["parameter"])
    assert specs["load.contact"].type_name == "Boolean"
    assert specs["crane.locked"].type_name == "Boolean" and specs["solver.integrator"].type_name == "Integer"
    for spec in specs.values():
        assert spec.description, spec.name
        if spec.type_name == "Real":
            assert spec.unit, spec.name
    assert specs["boom_cyl.force"].unit == "N" and specs["slew.torque"].unit == "N.m"
    assert specs["sway.x"].unit == "rad" and specs["heave_acc"].unit == "m/s2"


def test_every_model_input_and_output_is_a_slave_variable():
    # the model reads and writes the slave's attributes directly (CraneMultibodyModel.bind)
    specs = CraneMultibody(instance_name="crane").specs()
    attributes = {s.attribute: s.causality for s in specs.values()}
    assert all(attributes.get(name) == "input" for name in INPUT_NAMES)
    assert all(attributes.get(name) == "output" for name in OUTPUT_NAMES)


def test_outputs_are_right_at_t0_and_the_load_hangs_at_its_static_stretch():
    slave = _slave(wire_length=15.0, load_mass=8000.0, boom_angle0=1.0, jib_angle0=-0.8, slew_angle0=-1.5)
    assert slave.wire_tension == pytest.approx(8000.0 * 9.81, rel=1e-9)
    assert slave.load_contact is False
    assert slave.sway_x == pytest.approx(0.0, abs=1e-12) and slave.sway_y == pytest.approx(0.0, abs=1e-12)
    model = CraneMultibodyModel(MultibodyParams(load_mass=8000.0))
    model.inputs.wire_length = 15.0
    model.reset(-1.5, 1.0, -0.8)
    for name, attr in (("tip_z", "tip_z"), ("load_z", "load_z"), ("boom_cyl_stroke", "boom_cyl_stroke"),
                       ("base_z", "base_z"), ("load_qw", "load_qw")):
        assert getattr(slave, name) == getattr(model.outputs, attr), name
    stretch = 8000.0 * 9.81 / (1.1e8 / 15.0)
    assert slave.wire_distance == pytest.approx(15.0 + stretch, rel=1e-12)


def test_initial_sway_angles_are_the_outputs_at_t0():
    slave = _slave(sway_x0=0.3, sway_y0=-0.2, wire_length=12.0, slew_angle0=-math.pi / 2)
    assert slave.sway_x == pytest.approx(0.3, abs=1e-9)
    assert slave.sway_y == pytest.approx(-0.2, abs=1e-9)


def test_steps_copy_inputs_in_and_outputs_out():
    slave = _slave(wire_length=20.0, crane_locked=True, slew_angle0=v.OVER_SIDE[0],
                   boom_angle0=v.OVER_SIDE[1], jib_angle0=v.OVER_SIDE[2])
    z0 = slave.load_z
    slave.heave_rate = 0.5
    slave.heave = 0.0
    for i in range(200):
        slave.heave = 0.5 * (i * 0.001)
        assert slave.do_step(i * 0.001, 0.001)
    assert slave.base_z == pytest.approx(4.0 + 0.5 * 0.2, abs=1e-9)  # deck follows the prescribed heave
    assert slave.load_z > z0 + 0.05  # and the payload with it (it started moving with the deck)
    assert slave.boom_angle == pytest.approx(v.OVER_SIDE[1], abs=1e-12)  # locked


def test_bad_parameters_fail_the_first_step_instead_of_raising():
    slave = _slave(load_mass=-5.0)
    assert slave.do_step(0.0, 0.001) is False
    assert any("load_mass" in str(m.msg) for m in slave.log_queue)
    slave = _slave(solver_integrator=7)
    assert slave.do_step(0.0, 0.001) is False


def test_a_diverging_step_returns_false():
    slave = _slave(wire_EA=1e15, wire_length=1.0, crane_locked=True)
    slave.wire_length = 0.99
    assert not all(slave.do_step(i * 0.001, 0.001) for i in range(1000))


def test_fmu_state_round_trip_through_bytes_reproduces_the_continuation():
    slave = _slave(wire_length=12.0, sway_x0=0.1, slew_angle0=v.OVER_SIDE[0], boom_angle0=v.OVER_SIDE[1],
                   jib_angle0=v.OVER_SIDE[2])
    slave.boom_cyl_force, slave.jib_cyl_force = 2.9e6, 1.3e6

    def run(n: int, t0: float) -> np.ndarray:
        rows = []
        for i in range(n):
            t = t0 + i * 0.001
            slave.heave, slave.heave_rate, slave.heave_acc = math.sin(t), math.cos(t), -math.sin(t)
            assert slave.do_step(t, 0.001)
            rows.append([slave.load_x, slave.load_y, slave.load_z, slave.wire_tension, slave.boom_angle,
                         slave.jib_rate, slave.tip_vz, float(slave.load_contact)])
        return np.array(rows)

    run(100, 0.0)
    blob = Fmi2Slave._fmu_state_to_bytes(slave._get_fmu_state())
    first = run(300, 0.1)
    slave._set_fmu_state(Fmi2Slave._fmu_state_from_bytes(blob))
    second = run(300, 0.1)
    assert np.array_equal(first, second)
    assert json.loads(blob.decode())["internal"]["model"]["steps"] == 100
