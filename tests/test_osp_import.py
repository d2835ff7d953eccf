"""OSP configurations run as they are: simulators, initial values, variable and variable-group
connections, LinearTransformation and Sum functions; checked against libcosim's own run."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from conftest import REPO

from orchestrator.errors import InputError
from orchestrator.formats.osp import PortSpec, model_description_xml, read_model_groups
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.libcosim_runner import compare_with_libcosim, run_libcosim

HEADER = ('<?xml version="1.0" encoding="utf-8"?>\n<OspSystemStructure '
          'xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">\n')


def _osp(folder, body: str, fmus, names=("TestOscillator", "NativeOscillator")):
    for name in names:
        shutil.copy2(fmus[name], folder / f"{name}.fmu")
    path = folder / "OspSystemStructure.xml"
    path.write_text(HEADER + body + "</OspSystemStructure>\n")
    return path


SIMULATORS = """
  <StartTime>0.0</StartTime><BaseStepSize>0.001</BaseStepSize><Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="a" source="TestOscillator.fmu" stepSize="0.002">
      <InitialValues>
        <InitialValue variable="x0"><Real value="1.0"/></InitialValue>
        <InitialValue variable="coupling_stiffness"><Real value="0.5"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="b" source="NativeOscillator.fmu" stepSize="0.001">
      <InitialValues>
        <InitialValue variable="coupling_stiffness"><Real value="0.5"/></InitialValue>
        <InitialValue variable="mass"><Real value="0.5"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
"""


def test_osp_config_with_native_fmu_functions_and_initial_values_matches_libcosim(tmp_path, test_fmus):
    path = _osp(tmp_path, SIMULATORS + """
  <Functions>
    <LinearTransformation name="scale" factor="0.8" offset="0.05"/>
    <Sum name="sum" inputCount="2"/>
  </Functions>
  <Connections>
    <SignalConnection><Variable simulator="a" name="x"/><Signal function="scale" name="in"/></SignalConnection>
    <SignalConnection><Signal function="scale" name="out"/><Variable simulator="b" name="x_other"/></SignalConnection>
    <SignalConnection><Variable simulator="b" name="x"/><Signal function="sum" name="in[0]"/></SignalConnection>
    <SignalConnection><Variable simulator="b" name="v"/><Signal function="sum" name="in[1]"/></SignalConnection>
    <SignalConnection><Signal function="sum" name="out"/><Variable simulator="a" name="x_other"/></SignalConnection>
  </Connections>
""", test_fmus)
    ours = Simulation.from_ssd(path).run(stop_time=2.0, outputs=["a.*", "b.*"])
    assert ours.ok, ours.summary["error"]
    assert ours.arrays["a.x"][0] == 1.0
    theirs = run_libcosim(path, 2.0)
    worst = compare_with_libcosim(ours.arrays, theirs)
    assert {"a.x", "b.x", "a.v", "b.v"} <= set(worst)
    assert max(worst.values()) < 1e-9, worst


METRE = {"m": {"m": 1}}


def test_variable_group_connection_pairs_the_port_variables(tmp_path, test_fmus):
    (tmp_path / "TestOscillator_OspModelDescription.xml").write_bytes(
        model_description_xml([PortSpec("port", "linear", "x_other", "x")], {"x": "m", "x_other": "m"}, METRE))
    (tmp_path / "NativeOscillator_OspModelDescription.xml").write_bytes(
        model_description_xml([PortSpec("port", "linear", "x", "x_other")], {"x": "m", "x_other": "m"}, METRE))
    assert read_model_groups(tmp_path / "NativeOscillator_OspModelDescription.xml")["port"].flat() == ["x", "x_other"]
    path = _osp(tmp_path, SIMULATORS + """
  <Connections>
    <VariableGroupConnection>
      <VariableGroup simulator="a" name="port"/><VariableGroup simulator="b" name="port"/>
    </VariableGroupConnection>
  </Connections>
""", test_fmus)
    sim = Simulation.from_ssd(path)
    pairs = {(c.source, c.source_variable, c.target, c.target_variable) for c in sim.system.connections}
    assert pairs == {("a", "x", "b", "x_other"), ("b", "x", "a", "x_other")}
    ours = sim.run(stop_time=1.0)
    theirs = run_libcosim(path, 1.0)
    assert max(compare_with_libcosim(ours.arrays, theirs).values()) < 1e-9


def test_non_multiple_step_size_is_rounded_like_libcosim_with_a_warning(tmp_path, test_fmus):
    path = _osp(tmp_path, SIMULATORS.replace('stepSize="0.002"', 'stepSize="0.00203"') + """
  <Connections>
    <VariableConnection><Variable simulator="a" name="x"/><Variable simulator="b" name="x_other"/></VariableConnection>
    <VariableConnection><Variable simulator="b" name="x"/><Variable simulator="a" name="x_other"/></VariableConnection>
  </Connections>
""", test_fmus)
    result = Simulation.from_ssd(path).run(stop_time=0.5)
    assert result.summary["units"]["a"]["step_size"] == pytest.approx(0.002)
    assert any("rounded" in w for w in result.summary["warnings"])


@pytest.mark.parametrize("body, message", [
    ("<Algorithm>magic</Algorithm>", "is not supported; expected fixedStep or ecco"),
    ("<Algorithm>ecco</Algorithm>", "algorithm ecco needs an <EccoConfiguration>"),
    (SIMULATORS + "<Connections><VariableConnection><Variable simulator='a' name='x'/>"
     "<Variable simulator='b' name='x'/></VariableConnection></Connections>", "joins no output to an input"),
    (SIMULATORS + "<Connections><VariableConnection><Variable simulator='zz' name='x'/>"
     "<Variable simulator='b' name='x_other'/></VariableConnection></Connections>", "simulator 'zz' is not defined"),
    (SIMULATORS + "<Functions><VectorSum name='v' inputCount='2' dimension='3'/></Functions>", "is not supported"),
    (SIMULATORS + "<Connections><VariableGroupConnection><VariableGroup simulator='a' name='port'/>"
     "<VariableGroup simulator='b' name='port'/></VariableGroupConnection></Connections>",
     "needs TestOscillator_OspModelDescription.xml"),
])
def test_bad_osp_configs_exit_2_with_file_and_line(tmp_path, test_fmus, body, message):
    path = _osp(tmp_path, body, test_fmus)
    with pytest.raises(InputError, match=message):
        Simulation.from_ssd(path)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--stop-time", "0.1",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and str(path) in proc.stderr
