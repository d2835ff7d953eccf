"""The FMU build pipeline: content-hash cache, bundled code, valid model descriptions."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

from conftest import TESTS

from orchestrator.crane.build import bundled_packages, ensure_fmu_for_script, source_hash
from orchestrator.crane.catalog import project_units


def test_a_cached_fmu_is_reused_until_its_sources_change(tmp_path):
    script = tmp_path / "cranesim_test_copy_of_gain.py"
    shutil.copy2(TESTS / "fmus" / "cranesim_test_gain.py", script)
    cache = tmp_path / "cache"
    first = ensure_fmu_for_script(script, cache)
    stamp = first.stat().st_mtime_ns
    again = ensure_fmu_for_script(script, cache)
    assert again == first and again.stat().st_mtime_ns == stamp
    script.write_text(script.read_text().replace("Static gain", "Static gain, edited"))
    rebuilt = ensure_fmu_for_script(script, cache)
    assert rebuilt != first and rebuilt.is_file()
    with zipfile.ZipFile(rebuilt) as zf:
        assert "edited" in zf.read("modelDescription.xml").decode()


def test_the_hash_covers_the_unit_packages_the_slave_imports():
    script = TESTS / "fmus" / "cranesim_test_gain.py"
    assert bundled_packages(script) == ["common"]
    assert len(source_hash(script)) == 16


def test_the_fmu_bundles_the_imported_unit_code(test_fmus):
    with zipfile.ZipFile(test_fmus["TestOscillator"]) as zf:
        names = zf.namelist()
    assert "resources/units/common/fmu_base.py" in names
    assert "resources/cranesim_test_oscillator.py" in names
    assert "binaries/linux64/TestOscillator.so" in names
    assert not any(n.startswith("resources/units/wave") for n in names)


def test_built_test_fmus_pass_fmpy_validation(test_fmus):
    from fmpy.validation import validate_fmu

    for name, fmu in test_fmus.items():
        assert validate_fmu(str(fmu)) == [], name


def test_model_description_has_units_dependencies_and_initial_unknowns(test_fmus):
    from fmpy import read_model_description

    md = read_model_description(str(test_fmus["TestGain"]))
    assert md.initialUnknowns
    y = next(v for v in md.modelVariables if v.name == "y")
    u = next(v for v in md.modelVariables if v.name == "u")
    (unknown,) = md.outputs
    assert unknown.variable is y and unknown.dependencies == [u]
    osc = read_model_description(str(test_fmus["TestOscillator"]))
    units = {u.name for u in osc.unitDefinitions}
    assert {"m", "m/s", "kg", "N/m"} <= units
    steps = next(v for v in osc.modelVariables if v.name == "steps")
    assert steps.variability == "discrete"


def test_every_project_unit_has_a_unique_slave_module_and_class():
    units = project_units().values()
    modules = [u.script.stem for u in units]
    names = [u.name for u in units]
    assert len(set(modules)) == len(modules) and len(set(names)) == len(names)
    test_modules = [p.stem for p in (TESTS / "fmus").glob("*.py")]
    assert not set(test_modules) & set(modules)
    assert all(Path(m).name.startswith("cranesim_") for m in modules + test_modules)
