"""SSP files: lossless round trip, transformations and parameter bindings applied,
and every malformed file refused with its own clear message (exit 2, no traceback)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, oscillator_pair

from orchestrator.errors import InputError
from orchestrator.formats.ssp import Parameter, ParameterSet, read_ssd, read_ssv, write_ssd, write_ssv
from orchestrator.scenario.simulation import Simulation


def test_written_ssd_reads_back_identical(system_builder, tmp_path):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 3.0)
    system_builder.connections[0].factor = 2.5
    system_builder.connections[0].offset = -0.25
    ssd = system_builder.write(0.001, 3.0)
    first = read_ssd(ssd)
    copy = tmp_path / "copy.ssd"
    write_ssd(first, copy)
    second = read_ssd(copy)
    for a, b in ((first, second),):
        a.path = b.path = None
        for comp in a.components + b.components:
            comp.line = None
            for c in comp.connectors:
                c.line = None
            for binding in comp.bindings:
                binding.line = None
                for p in binding.values.parameters:
                    p.line = None
        for c in a.connections + b.connections:
            c.line = None
    assert first == second
    assert first.components[1].step_size == 0.002 and first.base_step == 0.001
    assert (first.connections[0].factor, first.connections[0].offset) == (2.5, -0.25)


def test_written_ssv_reads_back_identical(tmp_path):
    pset = ParameterSet("p", [Parameter("a", "Real", 1.5, "m"), Parameter("n", "Integer", 3),
                              Parameter("flag", "Boolean", True), Parameter("s", "String", "x y")])
    write_ssv(pset, tmp_path / "p.ssv")
    back = read_ssv(tmp_path / "p.ssv")
    assert [(p.name, p.type_name, p.value, p.unit) for p in back.parameters] == \
        [(p.name, p.type_name, p.value, p.unit) for p in pset.parameters]


def test_linear_transformation_is_applied_on_the_connection(system_builder):
    oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.5)
    system_builder.connections[0].factor = 2.0
    system_builder.connections[0].offset = 0.5
    ssd = system_builder.write(0.01, 0.5)
    result = Simulation.from_ssd(ssd).run(stop_time=0.5, outputs=["a.x", "b.x_other"])
    np.testing.assert_allclose(result.arrays["b.x_other"], 2.0 * result.arrays["a.x"] + 0.5, rtol=1e-15)


def test_parameter_bindings_inline_and_from_ssv_are_applied(system_builder):
    write_ssv(ParameterSet("b_set", [Parameter("x0", "Real", 0.75), Parameter("mass", "Real", 2.0)]),
              system_builder.folder / "b.ssv")
    system_builder.add("a", "TestOscillator", 0.01, {"x0": -0.5})
    system_builder.add("b", "TestOscillator", 0.01, ssv="b.ssv")
    system_builder.connect("a.x", "b.x_other")
    system_builder.connect("b.x", "a.x_other")
    ssd = system_builder.write(0.01, 0.1)
    result = Simulation.from_ssd(ssd).run(stop_time=0.1)
    assert result.arrays["a.x"][0] == -0.5
    assert result.arrays["b.x"][0] == 0.75
    assert result.summary["parameters"]["b.mass"] == 2.0


def test_a_packaged_ssp_runs(system_builder, tmp_path):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.2)
    package = tmp_path / "pair.ssp"
    import zipfile

    with zipfile.ZipFile(package, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for fmu in ssd.parent.glob("*.fmu"):
            zf.write(fmu, fmu.name)
    result = Simulation.from_ssd(package).run(stop_time=0.2)
    assert result.ok and len(result.arrays["time"]) == 21


# ----------------------------------------------------------------------------- malformed files
@pytest.fixture
def good_ssd(system_builder) -> Path:
    return oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0)


def _mutate(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in the file"
    path.write_text(text.replace(old, new, count))


MALFORMED = [
    # (id, (old, new), expected message part)
    ("not_xml", ("</ssd:SystemStructureDescription>", ""), "not well-formed XML"),
    ("doctype_entity", ("<?xml version='1.0' encoding='UTF-8'?>",
                        "<?xml version='1.0'?><!DOCTYPE x [<!ENTITY e SYSTEM 'file:///etc/passwd'>]>"),
     "DOCTYPE"),
    ("schema_violation", ('<ssd:Elements>', '<ssd:Elements><ssd:Bogus/>'), "SSP 1.0 schema"),
    ("unknown_component_in_connection", ('startElement="a"', 'startElement="crane"'),
     "startElement 'crane' is not a component"),
    ("unknown_connector", ('startConnector="x" endElement="b"', 'startConnector="xx" endElement="b"'),
     "startConnector a.xx is not a connector"),
    ("connector_not_in_fmu", ('<ssd:Connector name="v" kind="output">', '<ssd:Connector name="speed" kind="output">'),
     "is not a variable of TestOscillator.fmu"),
    ("wrong_direction", ('startConnector="x" endElement="b" endConnector="x_other"',
                         'startConnector="x_other" endElement="b" endConnector="x"'),
     "expected an output at the start"),
    ("type_mismatch", ('<ssd:Connector name="x" kind="output">\n            <ssc:Real unit="m"/>',
                       '<ssd:Connector name="x" kind="output">\n            <ssc:Integer/>'), "declared Integer"),
    ("unit_mismatch", ('<ssd:Connector name="x_other" kind="input">\n            <ssc:Real unit="m"/>',
                       '<ssd:Connector name="x_other" kind="input">\n            <ssc:Real unit="m/s"/>'),
     "has unit 'm/s' but the FMU says 'm'"),
    ("step_not_multiple", ('<osp:StepSizeHint value="0.002"/>', '<osp:StepSizeHint value="0.0025"/>'),
     "not an integer multiple of the base step"),
    ("negative_step", ('<osp:StepSizeHint value="0.002"/>', '<osp:StepSizeHint value="-0.002"/>'),
     "must be positive"),
    ("nan_parameter", ('<ssv:Real value="1.0"/>', '<ssv:Real value="NaN"/>'), "not a valid Real"),
    ("duplicate_component", ('<ssd:Component name="b"', '<ssd:Component name="a"'), "defined twice"),
    ("missing_fmu", ('source="TestOscillator.fmu"', 'source="Missing.fmu"'), "FMU 'Missing.fmu' not found"),
    ("unknown_parameter", ('<ssv:Parameter name="stiffness">', '<ssv:Parameter name="stifness">'),
     "no such variable"),
    ("parameter_type_mismatch", ('<ssv:Parameter name="stiffness">\n                    <ssv:Real value="1.0"/>',
                                 '<ssv:Parameter name="stiffness">\n                    <ssv:Integer value="1"/>'),
     "is Integer but the variable is Real"),
    ("bad_base_step", ('baseStepSize="0.001"', 'baseStepSize="fast"'), "is not a number"),
    ("ssv_outside_folder", ('<ssd:ParameterBinding>', '<ssd:ParameterBinding source="../evil.ssv">'),
     "points outside the system folder"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_ssd_gives_its_own_clear_error(good_ssd, case):
    _, (old, new), message = case
    _mutate(good_ssd, old, new)
    with pytest.raises(InputError) as info:
        Simulation.from_ssd(good_ssd)
    assert message in str(info.value)
    assert str(good_ssd) in str(info.value)


def test_connected_twice_input_is_refused(system_builder):
    oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    system_builder.connect("a.x", "b.x_other")
    with pytest.raises(InputError, match="connected twice"):
        Simulation.from_ssd(system_builder.write(0.01, 0.1))


def test_unconnected_input_with_a_start_value_runs_with_it_and_a_warning_naming_it(system_builder):
    # libcosim runs such an input with its start value; so does cranesim, saying so
    system_builder.add("a", "TestOscillator", 0.01, {"x0": 1.0, "stiffness": 1.0, "mass": 1.0,
                                                      "coupling_stiffness": 0.5})
    sim = Simulation.from_ssd(system_builder.write(0.01, 0.1))
    assert any("a.x_other" in w and "start value" in w for w in sim.system.warnings), sim.system.warnings
    result = sim.run(stop_time=0.1)
    assert result.ok
    assert any("a.x_other" in w for w in result.summary["warnings"])
    # x_other held at its start value 0: the oscillator swings about 0 with k_eff = k + k_c
    import numpy as np

    t = result.arrays["time"]
    assert np.allclose(result.arrays["a.x"], np.cos(np.sqrt(1.5) * t), rtol=0, atol=1e-6)


def test_unconnected_input_without_a_start_value_is_refused(system_builder, tmp_path_factory):
    import zipfile

    native = system_builder.fmus["NativeOscillator"]
    nostart = tmp_path_factory.mktemp("nostart") / "NoStart.fmu"
    with zipfile.ZipFile(native) as src, zipfile.ZipFile(nostart, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'name="x_other" valueReference="5" causality="input" '
                                    b'variability="continuous"><Real start="0" unit="m"/>',
                                    b'name="x_other" valueReference="5" causality="input" '
                                    b'variability="continuous"><Real unit="m"/>')
                assert b'<Real unit="m"/>' in data
            dst.writestr(item, data)
    system_builder.fmus = {**system_builder.fmus, "NoStart": nostart}
    system_builder.add("a", "NoStart", 0.01)
    ssd = system_builder.write(0.01, 0.1)
    with pytest.raises(InputError, match="neither connected nor given a value") as info:
        Simulation.from_ssd(ssd)
    assert str(ssd) in str(info.value) and "no start value" in str(info.value)


def test_unit_mismatch_across_a_connection_needs_a_transformation(system_builder):
    system_builder.add("a", "TestOscillator", 0.01,
                       connectors=[("x_other", "input", "m"), ("v", "output", "m/s"), ("x", "output", "m")])
    system_builder.add("b", "TestOscillator", 0.01)
    system_builder.connect("a.v", "b.x_other")
    system_builder.connect("b.x", "a.x_other")
    with pytest.raises(InputError, match="joins different units"):
        Simulation.from_ssd(system_builder.write(0.01, 0.1))
    system_builder.connections[0].factor = 1.0
    system_builder.connections[0].offset = 1e-300  # an explicit transformation is the user's conversion
    assert Simulation.from_ssd(system_builder.write(0.01, 0.1))


def test_malformed_ssv_is_refused_with_file_and_line(good_ssd):
    (good_ssd.parent / "bad.ssv").write_text(
        '<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="p"><ssv:Parameters>\n<ssv:Parameter name="x0"><ssv:Real value="abc"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>')
    _mutate(good_ssd, "<ssd:ParameterBinding>", '<ssd:ParameterBinding source="bad.ssv">')
    with pytest.raises(InputError) as info:
        Simulation.from_ssd(good_ssd)
    assert "bad.ssv" in str(info.value)


@pytest.mark.parametrize("case", MALFORMED[:12], ids=[m[0] for m in MALFORMED[:12]])
def test_cli_exits_2_without_traceback_on_a_malformed_ssd(good_ssd, case):
    _, (old, new), message = case
    _mutate(good_ssd, old, new)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(good_ssd), "--out",
                           str(good_ssd.parent / "out")], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_hostile_ssp_archive_with_path_traversal_is_refused(tmp_path):
    import zipfile

    package = tmp_path / "evil.ssp"
    with zipfile.ZipFile(package, "w") as zf:
        zf.writestr("../../outside.txt", "x")
        zf.writestr("SystemStructure.ssd", "<x/>")
    with pytest.raises(InputError, match="points outside the archive"):
        read_ssd(package, extract_dir=tmp_path / "x")
    assert not (tmp_path.parent / "outside.txt").exists()
    shutil.rmtree(tmp_path / "x", ignore_errors=True)
