"""Every example in a module docstring loads (issue 23, items 7 and 11): the scenario and sweep
file forms, and the Python API examples, run in a scratch folder that looks like the checkout."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
from conftest import REPO

import cranesim
import orchestrator.scenario.scenario
import orchestrator.scenario.simulation
import orchestrator.sweeps.spec
import orchestrator.sweeps.sweep
from orchestrator.scenario.scenario import Scenario
from orchestrator.sweeps.spec import check_against_system, load_sweep


def _example(module, after: str = "") -> str:
    """The first indented block of a module docstring (after the line containing ``after``)."""
    lines = module.__doc__.splitlines()
    start = next(i for i, x in enumerate(lines) if after in x) + 1 if after else 0
    block = []
    for line in lines[start:]:
        if line.startswith("    ") or (block and not line.strip()):
            block.append(line)
        elif block:
            break
    return textwrap.dedent("\n".join(block)).strip() + "\n"


def test_the_scenario_form_in_the_scenario_module_docstring_loads_and_checks_against_its_system(tmp_path):
    (tmp_path / "systems").symlink_to(REPO / "scenarios" / "systems")
    path = tmp_path / "scenario.yaml"
    path.write_text(_example(orchestrator.scenario.scenario))
    scenario = Scenario.load(path)
    scenario.simulation()  # every timeline, event, condition and parameter checked against the system
    assert scenario.timelines and scenario.time_events and scenario.condition_events and scenario.assertions


def test_the_sweep_form_in_the_sweep_spec_docstring_loads_and_checks_against_its_system(tmp_path):
    (tmp_path / "systems").symlink_to(REPO / "scenarios" / "systems")
    (tmp_path / "lift.yaml").write_text("system: systems/ideal/SystemStructure.ssd\nstop_time: 60\n")
    path = tmp_path / "sweep.yaml"
    path.write_text(_example(orchestrator.sweeps.spec))
    spec = load_sweep(path)
    check_against_system(spec)  # crane.wire.EA and ship.mru.delay exist and can be set
    assert "crane.wire.EA" in {p for a in spec.axes for p in a.parameters}


@pytest.mark.parametrize("module, after", [(orchestrator.scenario.simulation, ""), (cranesim, "")],
                         ids=["orchestrator.scenario.simulation", "cranesim"])
def test_python_api_examples_in_docstrings_run(tmp_path, module, after):
    (tmp_path / "scenarios").symlink_to(REPO / "scenarios")
    code = _example(module, after)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr


def test_the_sweep_api_example_names_the_shipped_operability_sweep():
    example = _example(orchestrator.sweeps.sweep, "Python API")
    assert "scenarios/sweeps/operability.yaml" in example
    spec = load_sweep(REPO / "scenarios" / "sweeps" / "operability.yaml")
    check_against_system(spec)
    assert spec.case_count() == 36
    assert spec.operability.x == "ship.sea.Tp" and spec.operability.compare == "control.mode.ahc"
