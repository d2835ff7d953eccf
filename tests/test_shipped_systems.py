"""The shipped systems are valid, match what the units' interfaces generate, and run."""

from __future__ import annotations

import pytest

from orchestrator.shipped import SYSTEMS_DIR, available
from orchestrator.simulation import Simulation
from orchestrator.ssp import read_ssd, ssd_element

SHIPPED = sorted(available())


@pytest.mark.parametrize("name", SHIPPED)
def test_committed_system_matches_the_generated_one(name):
    from lxml import etree

    generated = etree.tostring(ssd_element(available()[name]), pretty_print=True)
    committed = etree.tostring(ssd_element(read_ssd(SYSTEMS_DIR / name / "SystemStructure.ssd")), pretty_print=True)
    assert committed == generated, "run: python -m orchestrator.shipped"


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_system_loads_with_power_bonds_and_runs(name):
    sim = Simulation.from_ssd(SYSTEMS_DIR / name / "SystemStructure.ssd")
    assert {b.name for b in sim.system.bonds} == {"slew", "boom_cyl", "jib_cyl", "wire"}
    result = sim.run(stop_time=0.5, outputs=["crane.*"])
    assert result.ok, result.summary["error"]
    assert result.summary["worst_bond_energy_residual_J"] is not None
