"""CraneHydraulics and WinchHydraulics as FMUs: compliance, the wiring contract, the cavitation
warning, and the hydraulic system that swaps them in for IdealActuators."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.crane.build import ensure_fmu
from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.formats.ssp import read_ssd
from orchestrator.verify.compliance import check_fmu
from units.hydraulics.cranesim_crane_hydraulics import CraneHydraulics
from units.hydraulics.cranesim_winch_hydraulics import WinchHydraulics

DT = 1e-3
CONTRACT = {  # docs/architecture.md#wiring
    "CraneHydraulics": ({"slew.rate_ref", "boom_cyl.velocity_ref", "jib_cyl.velocity_ref", "slew.rate",
                         "boom_cyl.stroke", "boom_cyl.velocity", "jib_cyl.stroke", "jib_cyl.velocity",
                         # CraneMultibody's holding efforts: the start efforts (issue 23)
                         "slew.torque_hold", "boom_cyl.force_hold", "jib_cyl.force_hold"},
                        {"slew.torque", "boom_cyl.force", "jib_cyl.force", "pump.pressure", "pump.flow", "pump.power",
                         "boom_cyl.p_a", "boom_cyl.p_b", "jib_cyl.p_a", "jib_cyl.p_b", "slew.p_a", "slew.p_b"}),
    "WinchHydraulics": ({"wire.speed_ref", "wire.tension"},
                        {"wire.length", "wire.length_rate", "drum.speed", "motor.torque", "motor.p_a", "motor.p_b",
                         "pump.pressure"}),
}


@pytest.mark.parametrize("cls", [CraneHydraulics, WinchHydraulics], ids=lambda c: c.__name__)
def test_slave_has_exactly_the_contracts_inputs_and_its_outputs(cls):
    specs = cls(instance_name="unit").specs()
    inputs = {s.name for s in specs.values() if s.causality == "input"}
    outputs = {s.name for s in specs.values() if s.causality == "output"}
    want_in, want_out = CONTRACT[cls.__name__]
    # exactly the contract's inputs: the shipped system wires every input to a same-named output
    assert inputs == want_in
    assert want_out <= outputs and "cavitation" in outputs
    assert all(s.unit for s in specs.values() if s.type_name == "Real")


@pytest.mark.parametrize("unit, starts", [
    ("CraneHydraulics", {}),
    ("CraneHydraulics", {"boom_cyl.velocity_ref": 0.1, "slew.rate_ref": -0.05, "jib_cyl.velocity": 0.02}),
    ("WinchHydraulics", {}),
    ("WinchHydraulics", {"wire.speed_ref": -1.0, "wire.tension": 98.1e3}),
], ids=["crane", "crane-moving", "winch", "winch-hoisting"])
def test_fmu_is_compliant(unit, starts):
    # with start demands the valves move and the state round trip covers a running integrator
    assert check_fmu(ensure_fmu(unit), stop_time=0.05, step_size=0.001, start_values=starts) == []


def _slave(cls, **values):
    slave = cls(instance_name="unit", resources=None, visible=False)
    for name, value in values.items():
        setattr(slave, name.replace(".", "_"), value)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


def test_cavitation_sets_the_flag_and_logs_a_warning_once():
    slave = _slave(CraneHydraulics, **{"boom_cyl.stroke": 1.5, "jib_cyl.stroke": 1.2})
    assert slave.cavitation is False
    slave.boom_cyl_velocity = 0.6  # the crane pulls the rod out of a closed cylinder
    for k in range(300):
        assert slave.do_step(k * DT, DT)
    assert slave.cavitation is True and slave.pressure_min < slave.cavitation_pressure
    messages = [m.msg for m in slave.log_queue if "cavitation at" in m.msg]
    assert len(messages) == 1
    slave.boom_cyl_velocity = 0.0
    for k in range(300, 600):
        assert slave.do_step(k * DT, DT)
    assert any("cavitation over" in m.msg for m in slave.log_queue)


def test_winch_outputs_follow_wire_length0_from_initialisation_on():
    slave = WinchHydraulics(instance_name="winch", resources=None, visible=False)
    slave.wire_length0 = 25.0
    slave.enter_initialization_mode()
    assert slave.wire_length == 25.0
    slave.exit_initialization_mode()
    assert slave.wire_length == 25.0 and slave.brake_engaged == 1.0


def test_bad_parameters_fail_the_first_step_and_are_logged():
    slave = _slave(WinchHydraulics, **{"wire.length0": 0.1})  # below wire.length_min
    assert slave.do_step(0.0, DT) is False
    assert any("set-up failed" in m.msg for m in slave.log_queue)


def test_hydraulic_system_swaps_in_for_the_ideal_one_with_the_same_crane_wiring():
    ideal = read_ssd(SYSTEMS_DIR / "ideal" / "SystemStructure.ssd")
    hydraulic = read_ssd(SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd")

    def into(system, element, replaced):
        return {(c.end_connector, "ACT" if c.start_element in replaced else c.start_element)
                for c in system.connections if c.end_element == element}

    for element in ("crane", "control"):
        assert into(ideal, element, {"actuators"}) == into(hydraulic, element, {"hydraulics", "winch"})
    assert {b.name for b in hydraulic.power_bonds} == {"slew", "boom_cyl", "jib_cyl", "wire"}


def test_hydraulic_system_runs_and_holds_the_payload():
    from orchestrator.scenario.simulation import Simulation

    sim = Simulation.from_ssd(SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd")
    result = sim.run(stop_time=2.0, outputs=["crane.*", "hydraulics.*", "winch.*"])
    assert result.ok, result.summary["error"]
    a = {k: np.asarray(v, dtype=float) for k, v in result.arrays.items()}
    # the ship heaves (the default sea), so the payload is judged against the crane base
    rel = a["crane.load.z"] - a["crane.base.z"]
    assert np.ptp(rel) < 0.02  # not falling: the wire's dynamic stretch under the heave only
    assert np.ptp(a["crane.boom_cyl.stroke"]) < 2e-3 and np.ptp(a["crane.jib_cyl.stroke"]) < 2e-3
    assert np.ptp(a["winch.wire.length"]) < 1e-3
    pressures = [a[f"hydraulics.{n}"] for n in ("boom_cyl.p_a", "boom_cyl.p_b", "jib_cyl.p_a", "jib_cyl.p_b",
                                                 "slew.p_a", "slew.p_b", "pump.pressure")]
    pressures += [a[f"winch.{n}"] for n in ("motor.p_a", "motor.p_b", "pump.pressure")]
    assert all(p.min() > 0.5e5 and p.max() < 350e5 for p in pressures)
    # the boom carries the 10 t payload at 45 deg: about 264 bar on its piston side
    assert 240e5 < a["hydraulics.boom_cyl.p_a"].mean() < 290e5
    assert not a["hydraulics.cavitation"].any() and not a["winch.cavitation"].any()
