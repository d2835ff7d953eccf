"""The holding efforts have one home, orchestrator/crane/holding.py, and come from the system's own
crane parameters, not the default crane (issue 24, item 6; docs/physics.md, "Start-up equilibrium").

Checks: the virtual-work result for a changed boom mass (its centre of mass at half the boom,
so the boom joint carries dm g (L2/2) cos(boom angle) more and nothing else changes), the same
numbers CraneMultibody reports for itself at another attitude and masses, and a legacy actuator
unit (one without ``holding.from_crane``) given the efforts of the scenario's crane.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from conftest import REPO

from orchestrator.crane.holding import HOLDING_EFFORTS, START_ATTITUDE, apply_holding_efforts, holding_efforts
from orchestrator.scenario.simulation import Simulation
from units.mechanics.params import MultibodyParams

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
ATTITUDE = {"slew.angle0": 0.3, "boom.angle0": 0.5, "jib.angle0": -0.9}


def test_a_heavier_boom_asks_the_boom_cylinder_for_its_extra_moment_and_nothing_else():
    params = MultibodyParams()
    light = holding_efforts(ATTITUDE)
    heavy = holding_efforts({**ATTITUDE, "boom.mass": params.boom_mass + 3000.0})
    g = params.geometry
    extra_torque = 3000.0 * params.gravity * 0.5 * g.boom_length * math.cos(ATTITUDE["boom.angle0"])
    expected = extra_torque / g.boom_cylinder_dl_dtheta(ATTITUDE["boom.angle0"])
    # a sum of a few products of order 1e6 N: 1e-9 relative is round-off
    assert heavy["boom_cyl.force0"] - light["boom_cyl.force0"] == pytest.approx(expected, rel=1e-9)
    assert heavy["jib_cyl.force0"] == pytest.approx(light["jib_cyl.force0"], rel=1e-12)
    assert heavy["slew.torque0"] == pytest.approx(light["slew.torque0"], abs=1e-6)


def test_the_efforts_are_those_the_crane_reports_for_itself_at_another_attitude_and_masses():
    changed = {**ATTITUDE, "load.mass": 14000.0, "boom.mass": 15000.0, "jib.mass": 4000.0}
    sim = Simulation.from_ssd(IDEAL, parameters={f"crane.{k}": v for k, v in changed.items()})
    result = sim.run(stop_time=0.002, outputs=["crane.slew.torque_hold", "crane.boom_cyl.force_hold",
                                               "crane.jib_cyl.force_hold"])
    assert result.ok, result.summary.get("error")
    ours = holding_efforts(changed)
    for effort, output in zip(HOLDING_EFFORTS, ("slew.torque_hold", "boom_cyl.force_hold", "jib_cyl.force_hold"),
                              strict=True):
        # the same statics on the same floats: equal to round-off (the FMU adds the deck's
        # roll and pitch, zero here)
        assert float(result.arrays[f"crane.{output}"][0]) == pytest.approx(ours[effort], rel=1e-12, abs=1e-6)


def _unit(name: str, model: str, starts: dict[str, float]) -> SimpleNamespace:
    variables = {n: SimpleNamespace(start=v) for n, v in starts.items()}
    return SimpleNamespace(name=name, model_name=model, variables=variables, start_values={})


def test_a_legacy_actuator_unit_gets_the_efforts_of_the_scenarios_crane_not_the_default_one():
    crane = _unit("crane", "CraneMultibody", {**{n: 0.0 for n in START_ATTITUDE}, "load.mass": 10000.0,
                                              "boom.mass": 12000.0, "jib.mass": 6000.0, "crane.locked": False})
    crane.start_values.update({**ATTITUDE, "boom.mass": 20000.0, "load.mass": 5000.0})
    legacy = _unit("act", "OldActuators", {n: 0.0 for n in HOLDING_EFFORTS})
    apply_holding_efforts(SimpleNamespace(units={"crane": crane, "act": legacy}), given={"act.slew.torque0"})
    expected = holding_efforts({**ATTITUDE, "boom.mass": 20000.0, "load.mass": 5000.0, "jib.mass": 6000.0})
    assert legacy.start_values == {n: expected[n] for n in ("boom_cyl.force0", "jib_cyl.force0")}
    default = holding_efforts({**ATTITUDE, "load.mass": 5000.0})
    assert abs(expected["boom_cyl.force0"] - default["boom_cyl.force0"]) > 1e4  # the boom mass counted
