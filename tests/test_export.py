"""cranesim export: units and shipped systems packaged for other tools, and proof that they
run there: libcosim from the .ssp and from the OSP configuration gives our trajectories."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from conftest import REPO, gain_chain

from orchestrator.crane.shipped import SHIPPED
from orchestrator.scenario.libcosim_scenario import libcosim_scenario
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.libcosim_runner import compare_with_libcosim, run_libcosim


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    return out


def test_export_writes_fmus_model_descriptions_requirements_and_packages(exported):
    from orchestrator.crane.catalog import project_units

    for unit in project_units():
        assert (exported / "fmus" / f"{unit}.fmu").is_file()
        reqs = (exported / "fmus" / f"{unit}.requirements.txt").read_text()
        assert "numpy==" in reqs
        assert (exported / "fmus" / f"{unit}_OspModelDescription.xml").is_file()
    assert "mujoco==" in (exported / "fmus" / "CraneMultibody.requirements.txt").read_text()
    for name in SHIPPED:
        with zipfile.ZipFile(exported / f"{name}.ssp") as zf:
            names = zf.namelist()
        assert "SystemStructure.ssd" in names
        assert any(n.startswith("resources/") and n.endswith(".fmu") for n in names)
        osp = (exported / name / "OspSystemStructure.xml").read_text()
        assert osp.count("<VariableGroupConnection>") == 4  # slew, boom_cyl, jib_cyl, wire


def test_osp_model_description_declares_power_bond_ports(exported):
    from orchestrator.formats.osp import read_model_groups

    groups = read_model_groups(exported / "fmus" / "CraneMultibody_OspModelDescription.xml")
    assert groups["slew"].kind == "AngularMechanicalPort" and groups["slew"].flat() == ["slew.torque", "slew.rate"]
    assert groups["boom_cyl"].kind == "LinearMechanicalPort"
    assert groups["wire"].flat() == ["wire.tension", "wire.length_rate"]


@pytest.mark.parametrize("name", sorted(SHIPPED))
@pytest.mark.parametrize("form", ["ssp", "osp"])
def test_every_shipped_system_agrees_with_libcosim(exported, name, form):
    stop = 1.0
    ours = Simulation.from_ssd(exported / f"{name}.ssp").run(stop_time=stop).arrays
    target = exported / f"{name}.ssp" if form == "ssp" else exported / name / "OspSystemStructure.xml"
    theirs = run_libcosim(target, stop)
    worst = compare_with_libcosim(ours, theirs)
    assert len(worst) > 30
    assert max(worst.values()) < 1e-6, {k: v for k, v in worst.items() if v >= 1e-6}


def test_our_master_runs_the_exported_osp_configuration(exported):
    name = sorted(SHIPPED)[0]
    via_osp = Simulation.from_ssd(exported / name / "OspSystemStructure.xml").run(stop_time=0.5).arrays
    via_ssp = Simulation.from_ssd(exported / f"{name}.ssp").run(stop_time=0.5).arrays
    for key in via_ssp:
        np.testing.assert_array_equal(via_osp[key], via_ssp[key], err_msg=key)


def test_scenario_time_events_become_a_libcosim_scenario_with_the_same_effect(system_builder):
    gain_chain(system_builder, 4.0)
    yaml_path = system_builder.folder / "s.yaml"
    yaml_path.write_text(textwrap.dedent("""
        system: SystemStructure.ssd
        stop_time: 4
        events:
          - {time: 1, model: g, variable: u, action: override, value: 3}
          - {time: 2, model: h, variable: u, action: bias, value: 10}
          - {time: 3, model: g, variable: u, action: reset}
    """))
    converted = libcosim_scenario(yaml_path)
    assert [e["action"] for e in converted["events"]] == ["override", "bias", "reset"] and converted["end"] == 4
    scenario_file = system_builder.folder / "s.json"
    scenario_file.write_text(json.dumps(converted))
    from orchestrator.scenario.scenario import Scenario

    ours_dir = system_builder.folder / "ours"
    Scenario.load(yaml_path).run(ours_dir, plots=False)
    from orchestrator.observers.recording import read_csv

    ours = read_csv(ours_dir / "results.csv")
    theirs = run_libcosim(system_builder.folder / "SystemStructure.ssd", 4.0, scenario=scenario_file)
    for name in ("g.y", "h.y"):
        t, y = theirs[f"{name}.__time"], theirs[name]
        idx = np.searchsorted(ours["time"], t - 1e-9)
        # Same values at every sample: the events fire at the same step in both engines.
        np.testing.assert_array_equal(ours[name][idx], y, err_msg=name)
    assert theirs["h.y"][np.argmin(np.abs(theirs["h.y.__time"] - 2.5))] == 16.0
