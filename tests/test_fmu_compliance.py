"""FMU compliance, parametrized over every unit, tested as a user gets the FMU: built,
validated, run in fresh processes (fmpy, libcosim), the FMI state machine and wrong calls,
FMU-state round trip, and runs in libcosim from both an SSD and an OSP configuration."""

from __future__ import annotations

import pytest
from conftest import TESTS

from orchestrator.crane.build import ensure_fmu, ensure_fmu_for_script
from orchestrator.crane.catalog import project_units
from orchestrator.verify.compliance import check_fmu

UNITS = sorted(project_units())
TEST_UNITS = sorted(p for p in (TESTS / "fmus").glob("cranesim_test_*.py") if "faulty" not in p.name)
# Inputs that must be given for a meaningful run (other units' outputs that default to 0 are fine).
STEP = {"CraneMultibody": 0.001, "CraneHydraulics": 0.001, "WinchHydraulics": 0.001, "IdealActuators": 0.001}


@pytest.mark.parametrize("unit", UNITS)
def test_project_unit_fmu_is_compliant(unit):
    step = STEP.get(unit, 0.01)
    assert check_fmu(ensure_fmu(unit), stop_time=50 * step, step_size=step) == []


@pytest.mark.parametrize("script", TEST_UNITS, ids=[p.stem for p in TEST_UNITS])
def test_test_unit_fmu_is_compliant(script):
    assert check_fmu(ensure_fmu_for_script(script)) == []


@pytest.mark.parametrize("unit", UNITS)
def test_unit_runs_in_libcosim_from_ssd_and_from_osp_config(tmp_path, unit):
    import shutil

    from orchestrator.crane.resolver import PROJECT_UNITS
    from orchestrator.formats.osp import system_structure_xml
    from orchestrator.model.wiring import InstanceSpec, compose, write_system
    from orchestrator.verify.libcosim_runner import run_libcosim

    step = STEP.get(unit, 0.01)
    inputs_ok = tuple(f"u.{v}" for v in _inputs(unit))
    system = compose("single", [InstanceSpec("u", unit, step)], step, 20 * step, unconnected_ok=inputs_ok,
                     resolver=PROJECT_UNITS)
    system.components[0].connectors = [c for c in system.components[0].connectors if c.kind == "output"]
    ssd = write_system(system, tmp_path / "ssp", copy_fmus=PROJECT_UNITS)
    from_ssd = run_libcosim(ssd, 20 * step)
    assert any(k.startswith("u.") and not k.endswith("__time") for k in from_ssd)
    osp_dir = tmp_path / "osp"
    osp_dir.mkdir()
    shutil.copy2(ensure_fmu(unit), osp_dir / f"{unit}.fmu")
    system.path = osp_dir / "OspSystemStructure.xml"
    (osp_dir / "OspSystemStructure.xml").write_bytes(system_structure_xml(system, [], set()))
    from_osp = run_libcosim(osp_dir / "OspSystemStructure.xml", 20 * step)
    assert from_osp.keys() == from_ssd.keys()


def _inputs(unit: str) -> list[str]:
    from orchestrator.model.system import describe_fmu, variables_of

    md, _ = describe_fmu(ensure_fmu(unit))
    return [v.name for v in variables_of(md).values() if v.causality == "input"]
