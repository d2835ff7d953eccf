"""The shipped systems are valid, match what the units' interfaces generate, and run."""

from __future__ import annotations

import pytest

from orchestrator.crane.shipped import SHIPPED, SYSTEMS_DIR
from orchestrator.formats.ssp import read_ssd, ssd_element
from orchestrator.scenario.simulation import Simulation

NAMES = sorted(SHIPPED)


@pytest.mark.parametrize("name", NAMES)
def test_committed_system_matches_the_generated_one(name):
    from lxml import etree

    generated = etree.tostring(ssd_element(SHIPPED[name]()), pretty_print=True)
    committed = etree.tostring(ssd_element(read_ssd(SYSTEMS_DIR / name / "SystemStructure.ssd")), pretty_print=True)
    assert committed == generated, "run: python -m orchestrator.crane.shipped"


@pytest.mark.parametrize("name", NAMES)
def test_shipped_system_loads_with_power_bonds_and_runs(name):
    sim = Simulation.from_ssd(SYSTEMS_DIR / name / "SystemStructure.ssd")
    assert {b.name for b in sim.system.bonds} == {"slew", "boom_cyl", "jib_cyl", "wire"}
    result = sim.run(stop_time=0.5, outputs=["crane.*"])
    assert result.ok, result.summary["error"]
    assert result.summary["worst_bond_energy_residual_J"] is not None


def test_a_10_ms_ship_moves_the_crane_as_a_1_ms_ship_does():
    parameters = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0}
    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
    fine = Simulation.from_ssd(ssd, parameters, step_sizes={"ship": 0.001}).run(stop_time=8.0, outputs=["crane.*"])
    coarse = Simulation.from_ssd(ssd, parameters, step_sizes={"ship": 0.01}).run(stop_time=8.0, outputs=["crane.*"])
    import numpy as np

    # The crane extrapolates the held deck motion to 2nd order: the error is (w h)^3 / 6 of the
    # heave amplitude, 4e-8 m for a 10 s heave and a 10 ms ship; the rest is the start-up ramp.
    assert np.max(np.abs(fine.arrays["crane.base.z"] - coarse.arrays["crane.base.z"])) < 1e-6
    tension = fine.arrays["crane.wire.tension"]
    assert np.max(np.abs(tension - coarse.arrays["crane.wire.tension"])) < 1e-3 * np.ptp(tension)
