"""The start-up equilibrium does not depend on the route that set the payload (issue 23, item 2).

CraneMultibody gives the efforts that hold it and its hanging payload still at the start
attitude during initialization; the actuator units start their efforts there. With 20 t set
on the SSD route (an SSD binding, ``--set``, the Python API) the wire tension stays at m g in
cranesim and in libcosim.

Tolerance: the issue's 1 % of m g over the first 0.5 s. The payload hangs at its static
stretch at t = 0, so the tension starts at m g exactly; what moves it afterwards is the
mismatch between the statics and the efforts the actuators start with. With the 10 t efforts
the SSD binds (the start-up jolt this fixes) the tension swings by 35-40 % (checked below, so
the tolerance can tell the two apart); the statics leave residuals far below 1 %.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from orchestrator.crane.resolver import PROJECT_UNITS
from orchestrator.formats.ssp import Parameter, ParameterBinding, ParameterSet, read_ssd
from orchestrator.model.wiring import write_system
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.libcosim_runner import run_libcosim

G = 9.81
IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
HYDRAULIC = REPO / "scenarios" / "systems" / "hydraulic" / "SystemStructure.ssd"
CALM = {"ship.heave.amplitude": 0.0}  # a still deck: the tension then shows the start-up alone


def _worst_deviation(tension: np.ndarray, mass: float) -> float:
    return float(np.max(np.abs(tension / (mass * G) - 1.0)))


def _ssd_with(tmp_path, source, bindings: dict[str, dict[str, float]]):
    """A copy of a shipped system with extra parameter bindings and its FMUs beside it (libcosim reads it)."""
    structure = read_ssd(source)
    for comp in structure.components:
        values = bindings.get(comp.name)
        if values:
            comp.bindings.append(ParameterBinding(ParameterSet(f"{comp.name}_route", [
                Parameter(name, "Real", value) for name, value in values.items()])))
    return write_system(structure, tmp_path / "system", copy_fmus=PROJECT_UNITS)


def test_a_20_t_payload_given_to_the_python_api_starts_at_its_static_tension():
    result = Simulation.from_ssd(IDEAL, parameters={"crane.load.mass": 20000.0, **CALM}).run(
        stop_time=0.5, outputs=["crane.wire.tension"])
    assert result.ok, result.summary["error"]
    assert _worst_deviation(result.arrays["crane.wire.tension"], 20000.0) < 0.01


def test_without_the_cranes_holding_efforts_the_same_run_jolts():
    # the control case: the 10 t efforts the SSD binds, as every route but the scenario's had
    result = Simulation.from_ssd(IDEAL, parameters={"crane.load.mass": 20000.0, "actuators.holding.from_crane": False,
                                                    **CALM}).run(stop_time=0.5, outputs=["crane.wire.tension"])
    assert _worst_deviation(result.arrays["crane.wire.tension"], 20000.0) > 0.2


def test_a_20_t_payload_set_on_the_command_line_starts_at_its_static_tension(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(IDEAL), "--stop-time", "0.5",
                           "--set", "crane.load.mass=20000", "--set", "ship.heave.amplitude=0", "--output",
                           "crane.wire.tension", "--out", str(out), "--quiet"], capture_output=True, text=True,
                          cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    from orchestrator.observers.recording import read_csv

    assert _worst_deviation(read_csv(out / "results.csv")["crane.wire.tension"], 20000.0) < 0.01
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["crane.load.mass"] == 20000


def test_a_20_t_payload_bound_in_the_ssd_starts_at_its_static_tension_in_cranesim_and_libcosim(tmp_path):
    ssd = _ssd_with(tmp_path, IDEAL, {"crane": {"load.mass": 20000.0}, "ship": {"heave.amplitude": 0.0}})
    ours = Simulation.from_ssd(ssd).run(stop_time=0.5, outputs=["crane.wire.tension"]).arrays
    assert _worst_deviation(ours["crane.wire.tension"], 20000.0) < 0.01
    theirs = run_libcosim(ssd, 0.5, ["crane.wire.tension", "actuators.boom_cyl.force"])
    assert len(theirs["crane.wire.tension"]) >= 400  # every step of the first 0.5 s, not a lucky sample
    assert _worst_deviation(theirs["crane.wire.tension"], 20000.0) < 0.01
    # libcosim's actuators start at the 20 t holding force, not at the 10 t one the SSD binds
    bound = next(p.value for c in read_ssd(IDEAL).components if c.name == "actuators"
                 for p in c.parameter_values().values() if p.name == "boom_cyl.force0")
    assert theirs["actuators.boom_cyl.force"][0] > 1.4 * float(bound)


@pytest.mark.parametrize("route", ["parameters", "ssd"])
def test_the_hydraulic_system_starts_at_the_static_tension_of_a_heavier_payload(tmp_path, route):
    # 15 t: the 20 t holding force at this attitude needs more than the relief pressure (the
    # crane would be overloaded and lower the boom, correctly); 15 t is held
    mass = 15000.0
    if route == "ssd":
        sim = Simulation.from_ssd(_ssd_with(tmp_path, HYDRAULIC, {"crane": {"load.mass": mass},
                                                                  "ship": {"heave.amplitude": 0.0}}))
    else:
        sim = Simulation.from_ssd(HYDRAULIC, parameters={"crane.load.mass": mass, **CALM})
    result = sim.run(stop_time=0.5, outputs=["crane.wire.tension"])
    assert result.ok, result.summary["error"]
    assert _worst_deviation(result.arrays["crane.wire.tension"], mass) < 0.01


def test_a_start_force_the_user_gives_still_wins_over_the_cranes():
    sim = Simulation.from_ssd(IDEAL, parameters={"actuators.boom_cyl.force0": 3.0e6})
    assert sim.system.units["actuators"].start_values["holding.from_crane"] is False
    result = sim.run(stop_time=0.01, outputs=["actuators.boom_cyl.force"])
    assert result.arrays["actuators.boom_cyl.force"][0] == pytest.approx(3.0e6, rel=1e-12)


def test_a_locked_crane_asks_its_actuators_for_no_holding_effort():
    # the structure carries the load (winch_lift's 55 t): the cylinders' oil is not loaded
    sim = Simulation.from_ssd(HYDRAULIC, parameters={"crane.crane.locked": True, "crane.load.mass": 55000.0, **CALM})
    result = sim.run(stop_time=0.01, outputs=["crane.*_hold", "hydraulics.boom_cyl.force", "hydraulics.boom_cyl.p_a"])
    assert result.ok, result.summary["error"]
    for name in ("crane.slew.torque_hold", "crane.boom_cyl.force_hold", "crane.jib_cyl.force_hold"):
        assert np.all(result.arrays[name] == 0.0), name
    assert abs(result.arrays["hydraulics.boom_cyl.force"][0]) < 1.0e4  # 1 t-force of seal friction and rod side


@pytest.mark.parametrize("mode", ["direct", "isolate"])
def test_a_20_t_payload_starts_at_its_static_tension_with_units_stepped_directly_or_isolated(mode):
    # --direct reads the crane's outputs as attributes, --isolate runs each unit in its own process
    sim = Simulation.from_ssd(IDEAL, parameters={"crane.load.mass": 20000.0, **CALM}, **{mode: True})
    result = sim.run(stop_time=0.3, outputs=["crane.wire.tension"])
    assert result.ok, result.summary["error"]
    assert _worst_deviation(result.arrays["crane.wire.tension"], 20000.0) < 0.01
