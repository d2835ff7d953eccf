"""libcosim's own test files (tests/data/libcosim, copied from its repository) run in cranesim
as they are, and give what libcosim gives at every base step.

The reference reading is libcosim's last-value observer after every base step: each unit's
values from its last completed step. Both tools then make the same FMI calls with the same
doubles in the same order, so agreement is expected to the last bit; 1e-9 of each signal's
range is the project's bound for "the same trajectory" (docs/architecture.md). Where libcosim
cannot be the reference, a plain fmpy loop (tests/fmpy_reference.py) is.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy_reference import RefUnit, plain_loop

from orchestrator.errors import InputError
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.libcosim_runner import compare_with_libcosim, run_libcosim

CORPUS = Path(__file__).resolve().parent / "data" / "libcosim"
FMI2 = CORPUS / "fmi2"
DEMO_SSD = CORPUS / "ssp" / "demo" / "SystemStructure.ssd"
G = 9.81
# StateInitExample keeps its parameters in globals that its instances in one process share: an
# instance starts from the values an earlier one was given. Runs that rely on its own defaults
# (the constant 1 it integrates) run it in a process of its own (isolate=True).
SHARED_GLOBALS = "StateInitExample.fmu"


def _osp(folder: Path, simulators: str, base: float, connections: str = "", algorithm: str = "fixedStep",
         name: str = "OspSystemStructure.xml") -> Path:
    path = folder / name
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <BaseStepSize>{base!r}</BaseStepSize>
    <Algorithm>{algorithm}</Algorithm>
    <Simulators>{simulators}</Simulators>
    <Connections>{connections}</Connections>
</OspSystemStructure>
""", encoding="utf-8")
    return path


def _agree_at_every_base_step(path: Path, stop: float, base: float, isolate: bool = False) -> dict[str, float]:
    """Worst difference per variable between cranesim's rows and libcosim's last values, after
    checking that every base step was compared (``isolate``: see :data:`SHARED_GLOBALS`)."""
    ours = Simulation.from_ssd(path, isolate=isolate).run(stop_time=stop).arrays
    theirs = run_libcosim(path, stop, every_step=True)
    steps = int(round(stop / base))
    names = [k for k in theirs if not k.startswith("__") and not k.endswith(".__time")]
    assert names, "libcosim recorded nothing"
    for name in names:
        assert len(theirs[name]) == steps, name
        assert np.all(np.isfinite(theirs[name])), name
    assert len(ours["time"]) == steps + 1
    worst = compare_with_libcosim(ours, theirs)
    assert set(worst) == set(names), set(names) - set(worst)
    return worst


def _chassis(solver: str) -> str:
    return f"""
        <Simulator name="chassis" source="{FMI2 / 'quarter_truck' / 'Chassis.fmu'}">
            <InitialValues>
                <InitialValue variable="solverType"><String value="{solver}"/></InitialValue>
                <InitialValue variable="timeStep"><Real value="0.001"/></InitialValue>
                <InitialValue variable="inGravityField"><Boolean value="true"/></InitialValue>
            </InitialValues>
        </Simulator>"""


@pytest.mark.parametrize("solver", ["Euler", "RK4"])
def test_a_string_start_value_reaches_the_fmu_and_chooses_its_solver(tmp_path, solver):
    # Free fall in the chassis's own integrator (1 ms steps, force input at its start value 0):
    # RK4 is exact for the quadratic, explicit Euler lags by g t dt / 2 (x_n = g dt^2 n(n-1)/2).
    # 1e-9 m covers a thousand rounded additions of numbers near 5.
    path = _osp(tmp_path, _chassis(solver), 0.01)
    result = Simulation.from_ssd(path).run(stop_time=1.0)
    assert result.ok, result.summary.get("error")
    t, x = result.arrays["time"], result.arrays["chassis.position"]
    exact = -0.5 * G * t ** 2
    lag = 0.5 * G * t * 0.001 if solver == "Euler" else 0.0
    assert np.allclose(x, exact + lag, rtol=0, atol=1e-9), np.max(np.abs(x - exact - lag))


def test_a_slower_units_row_holds_its_last_completed_value_as_libcosim_reports_it(tmp_path):
    # StateInitExample integrates 1 from x0 = 10; at 0.02 s steps on a 0.01 s base its value at
    # t = 0.01 is still the one of t = 0 (the step to 0.02 has not completed there)
    sims = f"""
        <Simulator name="example" source="{FMI2 / 'StateInitExample.fmu'}" stepSize="0.02">
            <InitialValues>
                <InitialValue variable="Parameters.Integrator1_x0"><Real value="10.0"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="dq" source="{FMI2 / 'Dahlquist.fmu'}"/>"""
    path = _osp(tmp_path, sims, 0.01)
    arrays = Simulation.from_ssd(path, isolate=True).run(stop_time=0.1).arrays
    t, x = arrays["time"], arrays["example.Integrator_out1"]
    held = 0.02 * np.floor(np.round(t / 0.02, 9))
    assert np.allclose(x, 10.0 + held, rtol=0, atol=1e-12), list(zip(t, x, strict=True))[:4]
    worst = _agree_at_every_base_step(path, 1.0, 0.01, isolate=True)
    assert max(worst.values()) < 1e-9, worst


def test_a_slower_units_row_in_results_csv_holds_its_last_completed_value(tmp_path):
    sims = f"""
        <Simulator name="example" source="{FMI2 / 'StateInitExample.fmu'}" stepSize="0.03">
            <InitialValues>
                <InitialValue variable="Parameters.Integrator1_x0"><Real value="10.0"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="dq" source="{FMI2 / 'Dahlquist.fmu'}"/>"""
    path = _osp(tmp_path, sims, 0.01)
    from orchestrator.observers.recording import read_csv

    for interval in (None, 0.02):  # rows at every base step, and at every second one
        out = tmp_path / f"out{interval}"
        assert Simulation.from_ssd(path, isolate=True).run(stop_time=0.3, out_dir=out, output_interval=interval).ok
        rows = read_csv(out / "results.csv")
        t = rows["time"]
        assert np.allclose(rows["example.Integrator_out1"], 10.0 + 0.03 * np.floor(np.round(t / 0.03, 9)),
                           rtol=0, atol=1e-12), interval


def test_libcosims_demo_ssp_runs_with_its_parameters_sent_in_initialization_mode():
    # The 20-sim KnuckleBoomCrane honours mt0_init and Spring_Joint.k only when they are set in
    # initialization mode; libcosim sends them there (and before).
    worst = _agree_at_every_base_step(DEMO_SSD, 1.0, 1e-4)
    assert max(worst.values()) < 1e-9, worst


def test_libcosims_demo_ssp_matches_a_plain_fmpy_loop_beyond_five_seconds():
    # the plain loop is the reference where libcosim is not (it may turn the 20-sim crane NaN)
    conns = [("CraneController", f"p_Crane.e[{i}]", "KnuckleBoomCrane", f"p_Crane.e[{i}]") for i in (1, 2, 3)]
    conns += [("KnuckleBoomCrane", f"{v}[{i}]", "CraneController", f"{v}[{i}]")
              for v in ("p_Crane.f", "Act_Limits") for i in (1, 2, 3)]
    units = [RefUnit("CraneController", FMI2 / "CraneController.fmu"),
             RefUnit("KnuckleBoomCrane", FMI2 / "KnuckleBoomCrane.fmu", 1, {"Spring_Joint.k": 0.005, "mt0_init": 69.0})]
    reference = plain_loop(units, conns, 1e-4, 6.0)
    ours = Simulation.from_ssd(DEMO_SSD).run(stop_time=6.0).arrays
    assert np.array_equal(ours["time"], reference["time"])
    compared = [k for k in reference if k != "time"]
    assert len(compared) == 9
    for name in compared:
        scale = np.max(np.abs(reference[name]))
        assert np.max(np.abs(ours[name] - reference[name])) <= 1e-9 * scale, name
    # and without the values the crane is another crane: the test can tell
    bare = plain_loop([units[0], RefUnit("KnuckleBoomCrane", FMI2 / "KnuckleBoomCrane.fmu")], conns, 1e-4, 1.0)
    apart = {name: float(np.max(np.abs(bare[name] - reference[name][:10001])) / np.max(np.abs(reference[name])))
             for name in compared}
    assert max(apart.values()) > 1e-3, apart


def _package(folder: Path, ssd_text: str, name: str = "demo.ssp") -> Path:
    ssp = folder / name
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd_text)
        zf.write(FMI2 / "StateInitExample.fmu", "resources/StateInitExample.fmu")
    return ssp


_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription name="sie" version="1.0"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="sie">
    <ssd:Elements>
      <ssd:Component name="example" source="resources/StateInitExample.fmu">
        <ssd:Connectors>
          <ssd:Connector name="{output}" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment>
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def _cranesim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          timeout=300)


def test_validate_names_the_ssp_package_and_the_line_not_a_temporary_path(tmp_path):
    good = _package(tmp_path, _SSD.format(output="Integrator_out1"), "good.ssp")
    done = _cranesim("validate", str(good))
    assert done.returncode == 0, done.stderr
    assert f"{good}!SystemStructure.ssd: valid" in done.stdout
    bad = _package(tmp_path, _SSD.format(output="Integrator_out2"), "bad.ssp")
    done = _cranesim("validate", str(bad))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith(f"cranesim: error: {bad}!SystemStructure.ssd:10: "), lines
    assert "cranesim_ssp_" not in done.stderr and "Integrator_out1" in done.stderr
    with pytest.raises(InputError) as info:
        Simulation.from_ssd(bad)
    assert "/tmp/cranesim_ssp_" not in str(info.value)


def test_variable_groups_come_from_the_model_name_file_beside_the_fmu_then_beside_the_configuration(tmp_path):
    # libcosim's OspSystemStructure_Bond.xml without its FMI 1.0 identities: KnuckleBoomCrane's
    # groups lie beside its FMU, CraneController's beside the configuration (msmi/)
    (tmp_path / "CraneController_OspModelDescription.xml").write_bytes(
        (CORPUS / "msmi" / "CraneController_OspModelDescription.xml").read_bytes())
    sims = f"""
        <Simulator name="CraneController" source="{FMI2 / 'CraneController.fmu'}" stepSize="2e-4">
            <InitialValues>
                <InitialValue variable="cl1_min"><Real value="2.2"/></InitialValue>
                <InitialValue variable="cl1_max"><Real value="3.8"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="KnuckleBoomCrane" source="{FMI2 / 'KnuckleBoomCrane.fmu'}" stepSize="2e-4"/>"""
    groups = """
        <VariableGroupConnection>
            <VariableGroup simulator="KnuckleBoomCrane" name="actuatorLimits"/>
            <VariableGroup simulator="CraneController" name="actuatorLimits"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="KnuckleBoomCrane" name="linear mechanical port"/>
            <VariableGroup simulator="CraneController" name="linear mechanical port"/>
        </VariableGroupConnection>"""
    path = _osp(tmp_path, sims, 1e-4, groups)
    sim = Simulation.from_ssd(path)
    assert len(sim.system.connections) == 9
    worst = _agree_at_every_base_step(path, 0.5, 1e-4)
    assert max(worst.values()) < 1e-9, worst
    (tmp_path / "CraneController_OspModelDescription.xml").unlink()
    with pytest.raises(InputError, match="needs CraneController_OspModelDescription.xml") as info:
        Simulation.from_ssd(path)
    assert f"{path}:" in str(info.value)


_TWO_SETS = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription name="sets" version="1.0"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="sets">
    <ssd:Elements>
      <ssd:Component name="example" source="StateInitExample.fmu">
        <ssd:Connectors>
          <ssd:Connector name="Integrator_out1" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding><ssd:ParameterValues>
            <ssv:ParameterSet version="1.0" name="calm"><ssv:Parameters>
              <ssv:Parameter name="Parameters.Integrator1_x0"><ssv:Real value="10"/></ssv:Parameter>
              <ssv:Parameter name="Parameters.Constant_Value"><ssv:Real value="2"/></ssv:Parameter>
            </ssv:Parameters></ssv:ParameterSet>
          </ssd:ParameterValues></ssd:ParameterBinding>
          <ssd:ParameterBinding><ssd:ParameterValues>
            <ssv:ParameterSet version="1.0" name="rough"><ssv:Parameters>
              <ssv:Parameter name="Parameters.Integrator1_x0"><ssv:Real value="20"/></ssv:Parameter>
            </ssv:Parameters></ssv:ParameterSet>
          </ssd:ParameterValues></ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment>
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def _two_sets(folder: Path) -> Path:
    import shutil

    shutil.copy2(FMI2 / "StateInitExample.fmu", folder / "StateInitExample.fmu")
    path = folder / "SystemStructure.ssd"
    path.write_text(_TWO_SETS, encoding="utf-8")
    return path


def _start_and_slope(arrays: dict[str, np.ndarray]) -> tuple[float, float]:
    x, t = arrays["example.Integrator_out1"], arrays["time"]
    return float(x[0]), float((x[-1] - x[0]) / (t[-1] - t[0]))


def test_several_parameter_bindings_follow_ssp_1_0_by_default_all_apply_and_later_ones_win(tmp_path):
    # x0 from the second binding, the constant slope from the first (the second does not set it)
    arrays = Simulation.from_ssd(_two_sets(tmp_path)).run(stop_time=0.5).arrays
    start, slope = _start_and_slope(arrays)
    assert start == 20.0 and abs(slope - 2.0) < 1e-12


def test_a_named_parameter_set_reads_the_bindings_as_libcosim_does(tmp_path):
    ssd = _two_sets(tmp_path)
    # each run in its own process (SHARED_GLOBALS)
    calm, rough, first = (Simulation.from_ssd(ssd, parameter_set=name, isolate=True).run(stop_time=0.5).arrays
                          for name in ("calm", "rough", ""))
    assert _start_and_slope(calm) == pytest.approx((10.0, 2.0), abs=1e-12)
    assert _start_and_slope(rough) == pytest.approx((20.0, 1.0), abs=1e-12)  # the FMU's own slope
    assert _start_and_slope(first) == _start_and_slope(calm)
    # libcosim's default set is each component's first binding: the same rows as parameter_set=""
    theirs = run_libcosim(ssd, 0.5, every_step=True)
    assert len(theirs["example.Integrator_out1"]) == 50
    assert max(compare_with_libcosim(first, theirs).values()) < 1e-9
    assert max(compare_with_libcosim(Simulation.from_ssd(ssd).run(stop_time=0.5).arrays, theirs).values()) > 0.1


def test_an_unknown_parameter_set_is_refused_naming_the_sets_there_are(tmp_path):
    ssd = _two_sets(tmp_path)
    done = _cranesim("run", str(ssd), "--parameter-set", "stormy", "--out", str(tmp_path / "out"), "--quiet")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "'stormy'" in done.stderr and "'calm', 'rough'" in done.stderr and str(ssd) in done.stderr
    done = _cranesim("run", str(ssd), "--parameter-set", "calm", "--stop-time", "0.1", "--out",
                     str(tmp_path / "out"), "--quiet")
    assert done.returncode == 0, done.stderr


def test_a_scenario_chooses_a_parameter_set_by_its_parameter_set_key(tmp_path):
    ssd = _two_sets(tmp_path)
    from orchestrator.scenario.scenario import Scenario

    path = tmp_path / "calm.yaml"
    path.write_text(f"system: {ssd.name}\nstop_time: 0.5\nparameter_set: calm\n", encoding="utf-8")
    result = Scenario.load(path).simulation().run(stop_time=0.5)
    assert _start_and_slope(result.arrays) == pytest.approx((10.0, 2.0), abs=1e-12)
    path.write_text(f"system: {ssd.name}\nstop_time: 0.5\nparameter_set: stormy\n", encoding="utf-8")
    with pytest.raises(InputError, match="stormy") as info:
        Scenario.load(path).simulation()
    assert f"{path}:3:" in str(info.value)


FMI1_IDENTITY = CORPUS / "fmi1" / "identity.fmu"


def test_an_fmi1_cosimulation_fmu_runs_and_passes_each_type_through(tmp_path):
    # identity.fmu copies each input to the output of its type; a LinearTransformation on the way
    # between two of them checks that values cross units (0.1 * 5 + 123.4)
    sims = f"""
        <Simulator name="first" source="{FMI1_IDENTITY}">
            <InitialValues>
                <InitialValue variable="realIn"><Real value="5.0"/></InitialValue>
                <InitialValue variable="integerIn"><Integer value="-7"/></InitialValue>
                <InitialValue variable="booleanIn"><Boolean value="true"/></InitialValue>
                <InitialValue variable="stringIn"><String value="hello"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="second" source="{FMI1_IDENTITY}"/>"""
    path = tmp_path / "OspSystemStructure.xml"
    _osp(tmp_path, sims, 0.1)
    def signal(a: str, b: str) -> str:
        return f"<SignalConnection>{a}{b}</SignalConnection>"

    def variable(sim: str, name: str) -> str:
        return f'<Variable simulator="{sim}" name="{name}"/>'

    connections = [
        signal(variable("first", "realOut"), '<Signal function="scale" name="in"/>'),
        signal('<Signal function="scale" name="out"/>', variable("second", "realIn")),
        *(f"<VariableConnection>{variable('first', t + 'Out')}{variable('second', t + 'In')}</VariableConnection>"
          for t in ("integer", "boolean")),
    ]
    text = path.read_text().replace(
        "<Connections></Connections>",
        '<Functions><LinearTransformation name="scale" factor="0.1" offset="123.4"/></Functions>\n'
        f"    <Connections>{''.join(connections)}</Connections>")
    path.write_text(text)
    result = Simulation.from_ssd(path).run(stop_time=0.5)
    assert result.ok, result.summary.get("error")
    a = result.arrays
    assert np.all(a["first.realOut"] == 5.0) and np.all(a["first.integerOut"] == -7)
    assert np.all(a["first.booleanOut"] == 1.0)
    assert np.allclose(a["second.realOut"][1:], 0.1 * 5.0 + 123.4, rtol=1e-15)
    assert np.all(a["second.integerOut"][1:] == -7) and np.all(a["second.booleanOut"][1:] == 1.0)
    worst = _agree_at_every_base_step(path, 0.5, 0.1)
    assert max(worst.values()) < 1e-9, worst


def test_an_fmi1_slave_takes_and_gives_back_a_string():
    from orchestrator.model.system import describe_fmu, variables_of
    from orchestrator.slaves.fmi1 import open_slave

    md, unzip = describe_fmu(FMI1_IDENTITY)
    variables = variables_of(md)
    slave = open_slave(md, unzip, "strings")
    slave.instantiate()
    slave.set_string([variables["stringIn"].vr], ["Grüße"])
    slave.setup_experiment(0.0, 1.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.bind_do_step()(0.0, 0.1)
    assert slave.get_string([variables["stringOut"].vr]) == ["Grüße"]
    slave.terminate()
    slave.free()


def test_libcosims_bond_configuration_with_fmi1_identities_matches_libcosim_at_every_base_step():
    # OspSystemStructure_Bond.xml as it is: FMI 1.0 identities at 2.03e-4 s (rounded to 2e-4 as
    # libcosim does), CraneController's groups beside the configuration
    path = CORPUS / "msmi" / "OspSystemStructure_Bond.xml"
    sim = Simulation.from_ssd(path)
    assert sum("rounded" in w for w in sim.system.warnings) == 2
    worst = _agree_at_every_base_step(path, 0.5, 1e-4)
    assert {"TrueIdentity.realOut", "KnuckleBoomCrane.p_Crane.f[2]"} <= set(worst)
    assert max(worst.values()) < 1e-9, worst


def test_libcosims_full_configuration_ends_where_its_crane_turns_non_finite_as_libcosim_shows(tmp_path):
    # OspSystemStructure.xml (start 0.01 s, a Sum of the crane's three velocities into one input,
    # a LinearTransformation, FMI 1.0 identities): the crane's own outputs turn NaN at 1.204 s in
    # both tools. cranesim ends the run there with the reason; every row before agrees.
    path = CORPUS / "msmi" / "OspSystemStructure.xml"
    result = Simulation.from_ssd(path).run(stop_time=1.5, out_dir=tmp_path / "out")
    assert not result.ok
    error = result.summary["error"]
    assert error["instance"] == "KnuckleBoomCrane" and "not finite" in error["message"]
    assert abs(error["time"] - 1.204) < 1e-3
    theirs = run_libcosim(path, 1.5, every_step=True)
    f1 = "KnuckleBoomCrane.p_Crane.f[1]"
    nan_at = theirs[f"{f1}.__time"][np.flatnonzero(np.isnan(theirs[f1]))[0]]
    assert abs(nan_at - error["time"]) < 1e-9
    from orchestrator.observers.recording import read_csv

    rows = read_csv(tmp_path / "out" / "results.csv")
    assert rows["time"][0] == 0.01 and len(rows["time"]) > 11000
    worst = compare_with_libcosim(rows, theirs)
    assert len(worst) == len([k for k in theirs if not k.startswith("__") and not k.endswith(".__time")])
    assert max(worst.values()) < 1e-9, worst


QUARTER_TRUCK = FMI2 / "quarter_truck" / "OspSystemStructure.xml"


def test_libcosims_quarter_truck_runs_unmodified_with_its_ecco_configuration_as_in_libcosim():
    # <Algorithm>ecco</Algorithm>, <EccoConfiguration>, powerBond connections and String start
    # values, as the file is: the same macro steps as libcosim's and the same values after each
    sim = Simulation.from_ssd(QUARTER_TRUCK)
    assert sim.algorithm == "ecco" and [b.name for b in sim.system.bonds] == ["wheelchassis"]
    result = sim.run(stop_time=0.3)
    assert result.ok, result.summary.get("error")
    ours = result.arrays
    theirs = run_libcosim(QUARTER_TRUCK, 0.3, every_step=True)
    t_theirs = theirs["chassis.position.__time"]
    steps = np.diff(ours["time"])
    assert steps.min() < 0.5e-4 and steps.max() > 1.2e-4  # the step size did move
    n = len(ours["time"]) - 1  # libcosim's last step may pass the stop time; cranesim's ends on it
    assert len(t_theirs) in (n, n + 1)
    # the same instants, in whole nanoseconds (libcosim's clock)
    assert np.array_equal(np.round(ours["time"][1:n] * 1e9), np.round(t_theirs[:n - 1] * 1e9))
    worst = compare_with_libcosim(ours, theirs)
    assert set(worst) == {k for k in theirs if not k.startswith("__") and not k.endswith(".__time")}
    assert max(worst.values()) < 1e-9, worst
    assert result.summary["macro_steps"]["count"] == n
    assert "wheelchassis" in result.summary["power_bonds"]


@pytest.mark.parametrize(("edit", "message", "line"), [
    ("<SafetyFactor>0.99</SafetyFactor>", "<EccoConfiguration> has no <SafetyFactor>", 43),
    ("<MinimumStepSize>0.00001</MinimumStepSize>", "<MinimumStepSize> 'fast'", 46),
    ('<VariableConnection powerBond="wheelchassis">\n            <Variable simulator="wheel" '
     'name="out_spring_damper_f"', "power bond 'wheelchassis' has 1 connection(s)", 34),
])
def test_a_broken_ecco_configuration_is_refused_naming_the_line(tmp_path, edit, message, line):
    import shutil

    for f in (FMI2 / "quarter_truck").iterdir():
        shutil.copy2(f, tmp_path / f.name)
    path = tmp_path / "OspSystemStructure.xml"
    text = path.read_text()
    assert edit in text
    replacement = {"<MinimumStepSize>0.00001</MinimumStepSize>": "<MinimumStepSize>fast</MinimumStepSize>"}.get(
        edit, "" if "Safety" in edit else edit.replace(' powerBond="wheelchassis"', ""))
    path.write_text(text.replace(edit, replacement))
    with pytest.raises(InputError) as info:
        Simulation.from_ssd(path)
    assert str(info.value).startswith(f"{path}:{line}: {message}"), str(info.value)


_SCENARIO = """{
  "defaults": {"model": "v", "variable": "input[0]", "action": "override"},
  "events": [
    {"time": 0.2, "value": 2.5},
    {"time": 0.3, "model": "w", "action": "bias", "value": 1.0},
    {"time": 0.35, "variable": "input[1]", "value": -4.0},
    {"time": 0.5, "action": "reset"},
    {"time": 0.6, "model": "w", "action": "reset"}
  ],
  "end": 1.0
}
"""


def test_a_libcosim_scenario_file_runs_on_a_system_as_in_libcosim(tmp_path):
    # vector.fmu copies inputs to outputs; v (0.02 s) feeds w (0.01 s). Overrides, a bias on a
    # connected input and resets, with the defaults filling what an event leaves out.
    sims = f"""
        <Simulator name="v" source="{FMI2 / 'vector.fmu'}" stepSize="0.02"/>
        <Simulator name="w" source="{FMI2 / 'vector.fmu'}"/>"""
    conns = """<VariableConnection><Variable simulator="v" name="output[0]"/>
        <Variable simulator="w" name="input[0]"/></VariableConnection>"""
    path = _osp(tmp_path, sims, 0.01, conns)
    scenario = tmp_path / "events.json"
    scenario.write_text(_SCENARIO)
    done = _cranesim("run", str(path), "--scenario", str(scenario), "--out", str(tmp_path / "out"), "--quiet")
    assert done.returncode == 0, done.stderr
    from orchestrator.observers.recording import read_csv

    rows = read_csv(tmp_path / "out" / "results.csv")
    assert rows["time"][-1] == pytest.approx(1.0)  # the scenario's end: the system has no stop time
    t = rows["time"]

    def at(time: float, name: str) -> float:
        return float(rows[name][np.argmin(np.abs(t - time))])

    assert at(0.1, "v.output[0]") == 0.0 and at(0.25, "v.output[0]") == 2.5 and at(0.55, "v.output[0]") == 0.0
    assert at(0.32, "w.output[0]") == 3.5 and at(0.7, "w.output[0]") == 0.0 and at(0.4, "v.output[1]") == -4.0
    theirs = run_libcosim(path, 1.0, scenario=scenario, every_step=True)
    assert len(theirs["w.output[0]"]) == 100
    worst = compare_with_libcosim(rows, theirs)
    assert len(worst) == 6 and max(worst.values()) < 1e-9, worst
    import json

    fired = json.loads((tmp_path / "out" / "summary.json").read_text())["events"]
    assert [e["time"] for e in fired] == pytest.approx([0.2, 0.3, 0.35, 0.5, 0.6])


def test_libcosims_own_scenario_file_is_read_and_its_output_override_refused_by_line(tmp_path):
    # libcosim's scenario1.json overrides outputs (realOut) too: cranesim acts on inputs only
    from orchestrator.scenario.libcosim_scenario import load_libcosim_scenario

    sims = f"""<Simulator name="slave uno" source="{FMI1_IDENTITY}"/>"""
    system = Simulation.from_ssd(_osp(tmp_path, sims, 0.1)).system
    source = CORPUS / "scenarios" / "scenario1.json"
    with pytest.raises(InputError) as info:
        load_libcosim_scenario(source, system)
    assert str(info.value).startswith(f"{source}:14: slave uno.realOut is an output"), str(info.value)
    broken = tmp_path / "broken.json"
    broken.write_text('{"events": [\n  {"time": 0.1,}\n]}')
    with pytest.raises(InputError, match=f"{broken}:2: is not valid JSON"):
        load_libcosim_scenario(broken, system)
    unknown = tmp_path / "unknown.json"
    unknown.write_text('{"events": [\n  {"time": 0.1, "model": "slave dos", "variable": "realIn",'
                       ' "action": "override", "value": 1}\n]}')
    with pytest.raises(InputError, match=f"{unknown}:2: model 'slave dos' is not a simulator") as info:
        load_libcosim_scenario(unknown, system)
    assert "slave uno" in str(info.value)


def test_a_condition_on_a_slower_unit_fires_when_its_completed_value_meets_it(tmp_path):
    # x = 10 + t in 0.02 s steps on a 0.01 s base: x >= 10.05 first holds for the value completed
    # at t = 0.06 (the step to 0.06 has been taken at 0.04, but is not complete there)
    sims = f"""
        <Simulator name="example" source="{FMI2 / 'StateInitExample.fmu'}" stepSize="0.02">
            <InitialValues>
                <InitialValue variable="Parameters.Integrator1_x0"><Real value="10.0"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="w" source="{FMI2 / 'vector.fmu'}"/>"""
    _osp(tmp_path, sims, 0.01)
    scenario = tmp_path / "when.yaml"
    scenario.write_text("system: OspSystemStructure.xml\nstop_time: 0.2\nevents:\n"
                        "  - {when: 'example.Integrator_out1 >= 10.05', model: w, variable: 'input[0]', "
                        "action: override, value: 1.0}\n", encoding="utf-8")
    from orchestrator.scenario.scenario import Scenario

    result, _kpis, _assertions = Scenario.load(scenario).run(tmp_path / "out", plots=False, isolate=True)
    assert result.ok, result.summary.get("error")
    fired = [e for e in result.summary["events"] if e["kind"] == "condition"]
    assert len(fired) == 1 and fired[0]["time"] == pytest.approx(0.06, abs=1e-12), fired


def test_libcosims_dahlquist_and_state_init_configurations_run_as_they_are_and_match_their_analytic_results():
    # Dahlquist (Reference FMUs): x' = -k x by forward Euler in its own fixed 0.1 s steps, so
    # x = (1 - 0.1 k)^n after n of them (k = 1); StateInitExample integrates its constant 1 from
    # x0 = 10. Exact arithmetic up to rounding: 1e-12.
    dq = CORPUS / "msmi" / "OspSystemStructure_Dahlquist.xml"
    arrays = Simulation.from_ssd(dq).run(stop_time=1.0).arrays
    t = arrays["time"]
    assert np.allclose(arrays["dq.x"], 0.9 ** np.floor(np.round(t / 0.1, 9)), rtol=0, atol=1e-12)
    assert max(_agree_at_every_base_step(dq, 1.0, 0.01).values()) < 1e-9
    sie = CORPUS / "msmi" / "OspSystemStructure_StateInitExample.xml"
    arrays = Simulation.from_ssd(sie, isolate=True).run(stop_time=1.0).arrays
    assert np.allclose(arrays["example.Integrator_out1"], 10.0 + arrays["time"], rtol=0, atol=1e-12)
    assert max(_agree_at_every_base_step(sie, 1.0, 0.01, isolate=True).values()) < 1e-9


def test_a_scenario_on_an_osp_ecco_file_keeps_the_files_algorithm_unless_it_names_one(tmp_path):
    from orchestrator.scenario.scenario import Scenario

    path = tmp_path / "truck.yaml"
    path.write_text(f"system: {QUARTER_TRUCK}\nstop_time: 0.1\n", encoding="utf-8")
    assert Scenario.load(path).simulation().algorithm == "ecco"
    path.write_text(f"system: {QUARTER_TRUCK}\nstop_time: 0.1\nalgorithm: jacobi\n", encoding="utf-8")
    assert Scenario.load(path).simulation().algorithm == "jacobi"


def test_the_masters_clock_reads_whole_nanoseconds_as_libcosims_does():
    from orchestrator.engine.execution import _clock_of

    origin, step, scale = _clock_of(0.01, 1e-4)
    assert (origin, step, scale) == (10_000_000, 100_000, 1e9)
    # k * 1e-4 and k * 100000 / 1e9 differ in the last bit for some k: the clock gives the latter
    k = next(k for k in range(1, 1000) if k * 1e-4 != k * 100_000 / 1e9)
    assert (origin + k * step) / scale == (10_000_000 + k * 100_000) / 1e9
    assert _clock_of(0.0, 3e-4)[1] == 300_000  # rounded (libcosim truncates it to 299999 ns)
    assert _clock_of(0.0, 1 / 3) == (0.0, 1 / 3, 1.0)  # no whole number of ns: start + k * base
