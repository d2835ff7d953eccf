"""The whole crane as one FMU (``cranesim export --system-fmu``), tested as a user gets it.

Every FMU run happens in a fresh process (tests/system_fmu_child.py): fmpy's FMU2Slave, fmpy's
simulate_fmu and libcosimpy, as a host would load it. The reference is cranesim's own master
on the same system file, parameters and operator timeline (``cranesim run`` semantics).

Parity tolerance 1e-9 of each signal's largest magnitude: the FMU runs the very same master
and unit code, so the two agree to the last bit unless the outer layer changes what the
units see (a held input sampled at another time, a start value lost, a step split
differently): any of those moves a crane signal by far more than 1e-9.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sweep_data.systems import faulty_system

from orchestrator.crane.holding import apply_holding_efforts
from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.crane.system_fmu import DEFAULT_INPUTS, export_system_fmu
from orchestrator.manipulators.events import Timeline, TimelineManipulator
from orchestrator.scenario.simulation import Simulation

REPO = Path(__file__).resolve().parent.parent
CHILD = Path(__file__).resolve().parent / "system_fmu_child.py"
IDEAL = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
OUTER_STEP = 0.01
PARITY = 1e-9

# The demo scenario's sea and operator (scenarios/demo.yaml), its AHC event as a step in the mode input.
DEMO_PARAMETERS = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0,
                   "ship.ramp_time": 5.0}
DEMO_TIMELINES = {
    "control.cmd.winch_speed": [[0, 0], [2, 0], [3, -0.5], [10, -0.5], [11, 0], [37, 0], [38, 0.4], [44, 0.4],
                                [45, 0]],
    "control.cmd.vx": [[0, 0], [12, 0], [13, 0.4], [22, 0.4], [23, 0]],
    "control.cmd.vy": [[0, 0], [14, 0], [15, 0.3], [24, 0.3], [25, 0]],
    "control.mode.antisway": [[0, 1]],
    "control.mode.ahc": [[0, 0], [24, 0], [24, 2]],
}
COMPARED = ["crane.tip.x", "crane.tip.y", "crane.tip.z", "crane.load.x", "crane.load.y", "crane.load.z",
            "crane.sway.x", "crane.sway.y", "crane.wire.tension", "crane.wire.length", "ship.heave", "ship.roll"]


@pytest.fixture(scope="module")
def ideal_fmu(tmp_path_factory) -> Path:
    return export_system_fmu("ideal", tmp_path_factory.mktemp("system_fmu"))


def drive(mode: str, fmu: Path, spec: dict, tmp_path: Path, timeout: float = 600) -> tuple[dict, str]:
    spec_path = tmp_path / f"{mode}.json"
    spec_path.write_text(json.dumps(spec))
    out = tmp_path / f"{mode}.npz"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(CHILD.parent), env.get("PYTHONPATH", "")])
    proc = subprocess.run(["timeout", "-k", "5", str(timeout), sys.executable, str(CHILD), mode, str(fmu),
                           str(spec_path), str(out)], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as data:
        return {k: data[k] for k in data.files}, proc.stdout


def reference(ssd: Path, parameters: dict, timelines: dict, stop_time: float, outputs: list[str],
              interval: float = OUTER_STEP) -> dict:
    """cranesim's master on the same system, parameters and operator timeline."""
    sim = Simulation.from_ssd(ssd, parameters=parameters)
    apply_holding_efforts(sim.system, set())
    lines = [Timeline(*name.split(".", 1), [p[0] for p in points], [p[1] for p in points])
             for name, points in timelines.items()]
    result = sim.run(stop_time=stop_time, outputs=outputs, output_interval=interval,
                     manipulators=[TimelineManipulator(lines)])
    assert result.ok, result.summary.get("error")
    return result.arrays


def assert_parity(fmu_arrays: dict, ref: dict, names: list[str], prefix: str = "") -> None:
    times = fmu_arrays[f"{prefix}time"]
    rows = np.searchsorted(ref["time"], times - 1e-9)
    assert np.allclose(ref["time"][rows], times, atol=1e-9, rtol=0.0)
    for name in names:
        ours, theirs = fmu_arrays[f"{prefix}{name}"], ref[name][rows]
        scale = max(float(np.max(np.abs(theirs))), 1e-12)
        worst = float(np.max(np.abs(ours - theirs))) / scale
        assert worst <= PARITY, f"{name}: worst deviation {worst:.3g} of its largest magnitude"


def test_the_system_fmu_passes_fmpy_validation_and_the_compliance_suite(ideal_fmu):
    from orchestrator.verify.compliance import check_fmu

    assert check_fmu(ideal_fmu, stop_time=0.2, step_size=OUTER_STEP) == []


def test_the_interface_shows_the_operator_inputs_and_crane_outputs_with_the_inner_names_units_and_descriptions(
        ideal_fmu):
    from fmpy import read_model_description

    md = read_model_description(str(ideal_fmu))
    variables = {v.name: v for v in md.modelVariables}
    assert {v.name for v in md.modelVariables if v.causality == "input"} == set(DEFAULT_INPUTS)
    for name in ("crane.tip.z", "crane.load.z", "crane.sway.x", "crane.wire.tension", "ship.heave"):
        assert variables[name].causality == "output", name
    for name in ("crane.load.mass", "ship.sea.Hs", "ship.sea.kind", "actuators.wire.length0", "crane.boom.angle0"):
        assert variables[name].causality == "parameter", name
    assert variables["control.mode.ahc"].type == "Integer" and variables["control.mode.antisway"].type == "Boolean"
    inner = Simulation.from_ssd(IDEAL).system.units["crane"]
    tension = next(v for v in inner.model_description.modelVariables if v.name == "wire.tension")
    assert variables["crane.wire.tension"].unit == "N"
    assert variables["crane.wire.tension"].description == tension.description
    assert md.coSimulation.canGetAndSetFMUstate and md.defaultExperiment.stepSize == "0.01"


def test_the_system_fmu_driven_by_fmpy_equals_cranesim_run_on_the_demo_at_every_outer_step(ideal_fmu, tmp_path):
    stop = 47.0
    spec = {"stop_time": stop, "step": OUTER_STEP, "parameters": DEMO_PARAMETERS, "timelines": DEMO_TIMELINES,
            "outputs": COMPARED}
    fmu_arrays, _ = drive("run", ideal_fmu, spec, tmp_path)
    assert len(fmu_arrays["time"]) == round(stop / OUTER_STEP)
    ref = reference(IDEAL, DEMO_PARAMETERS, DEMO_TIMELINES, stop, COMPARED)
    assert_parity(fmu_arrays, ref, COMPARED)
    # the demo did what it does: hoisted, moved out, compensated
    assert fmu_arrays["crane.tip.x"][-1] - fmu_arrays["crane.tip.x"][0] > 3.0


def test_outer_steps_finer_than_the_slower_inner_units_give_their_last_completed_values(ideal_fmu, tmp_path):
    # 2 ms outer steps on the 1 ms crane and the 10 ms ship: ship.heave holds the value of the
    # ship's last completed step for five outer steps, as a results row at 2 ms holds it
    step, stop = 0.002, 1.0
    spec = {"stop_time": stop, "step": step, "parameters": DEMO_PARAMETERS, "timelines": DEMO_TIMELINES,
            "outputs": COMPARED}
    fmu_arrays, _ = drive("run", ideal_fmu, spec, tmp_path)
    assert len(fmu_arrays["time"]) == round(stop / step)
    ref = reference(IDEAL, DEMO_PARAMETERS, DEMO_TIMELINES, stop, COMPARED, interval=step)
    assert_parity(fmu_arrays, ref, COMPARED)
    heave = fmu_arrays["ship.heave"]
    assert np.all(heave[0:4] == heave[0]) and heave[4] != heave[3]  # changes at 0.01 s, the 5th row


def test_the_system_fmu_starts_at_rest_with_a_changed_payload(ideal_fmu, tmp_path):
    """Holding efforts are computed inside: 20 t on the FMU's parameter, the wire holds m g from the start."""
    mass = 20_000.0
    spec = {"stop_time": 0.5, "step": OUTER_STEP, "parameters": {"crane.load.mass": mass, "ship.sea.kind": 0},
            "outputs": ["crane.wire.tension"]}
    arrays, _ = drive("run", ideal_fmu, spec, tmp_path)
    weight = mass * 9.81
    # 1 %: the wire's static stretch settles within the first step; a 10 t holding effort left
    # in place would let the boom sag and swing the tension by tens of percent.
    assert np.max(np.abs(arrays["crane.wire.tension"] / weight - 1.0)) < 0.01


def test_getting_and_setting_the_fmu_state_restores_the_whole_inner_system_without_changing_the_run(
        ideal_fmu, tmp_path):
    spec = {"stop_time": 6.0, "save_at": 3.0, "step": OUTER_STEP, "parameters": DEMO_PARAMETERS,
            "timelines": {"control.cmd.vx": [[0, 0], [2, 0], [3, 0.4]],
                          "control.cmd.winch_speed": [[0, 0], [3.5, -0.4]]}, "outputs": COMPARED}
    states, _ = drive("state", ideal_fmu, spec, tmp_path)
    plain, _ = drive("run", ideal_fmu, spec, tmp_path)
    after = plain["time"] > spec["save_at"] + 1e-9
    for name in COMPARED:
        np.testing.assert_array_equal(states[f"first.{name}"], plain[name][after], err_msg=name)
        np.testing.assert_array_equal(states[f"second.{name}"], states[f"first.{name}"], err_msg=name)


def test_two_instances_of_the_system_fmu_are_independent(ideal_fmu, tmp_path):
    base = {"stop_time": 2.0, "step": OUTER_STEP, "timelines": {"control.cmd.vx": [[0, 0], [0.5, 0.4]]},
            "outputs": ["crane.wire.tension", "crane.tip.x"]}
    light, heavy = {"crane.load.mass": 10_000.0}, {"crane.load.mass": 25_000.0}
    both, _ = drive("two", ideal_fmu, {**base, "parameters": light, "parameters_b": heavy}, tmp_path)
    alone_light, _ = drive("run", ideal_fmu, {**base, "parameters": light}, tmp_path)
    alone_heavy, _ = drive("run", ideal_fmu, {**base, "parameters": heavy}, tmp_path)
    for name in base["outputs"]:
        np.testing.assert_array_equal(both[f"a.{name}"], alone_light[name], err_msg=name)
        np.testing.assert_array_equal(both[f"b.{name}"], alone_heavy[name], err_msg=name)
    assert np.mean(both["b.crane.wire.tension"]) > 2.0 * np.mean(both["a.crane.wire.tension"])


def test_an_outer_step_that_is_no_whole_number_of_inner_base_steps_is_discarded_with_a_message(ideal_fmu, tmp_path):
    spec = {"probe_steps": [[0.0, 0.0105], [0.0, 0.01], [0.01, 0.002]]}
    arrays, stdout = drive("probe", ideal_fmu, spec, tmp_path)
    assert list(arrays["status"]) == [2, 0, 0]  # fmi2Discard, then whole base steps go on
    assert "not a whole number of inner base steps" in stdout


def test_an_inner_failure_fails_the_step_with_the_reason_logged_and_refuses_later_steps(system_builder, tmp_path):
    ssd = faulty_system(system_builder)
    fmu = export_system_fmu(str(ssd), tmp_path / "faulty", expose=["f.y", "f.mode", "f.fail_time"])
    spec = {"parameters": {"f.mode": 3, "f.fail_time": 0.05}, "probe_steps": [[0.0, 0.02], [0.02, 0.02],
                                                                                [0.04, 0.02], [0.06, 0.02]]}
    arrays, stdout = drive("probe", fmu, spec, tmp_path)
    assert list(arrays["status"]) == [0, 0, 2, 2]
    assert "f.y" in stdout or "y is not finite" in stdout
    assert "failed earlier" in stdout


def test_fmpy_simulate_runs_the_system_fmu_with_inputs_from_a_csv(ideal_fmu, tmp_path):
    csv = tmp_path / "operator.csv"
    csv.write_text("time,control.cmd.vx,control.cmd.winch_speed\n0,0,0\n1,0,0\n2,0.4,-0.3\n4,0.4,-0.3\n5,0,0\n")
    code = (
        "import sys, numpy as np, fmpy\n"
        "from fmpy.util import read_csv\n"
        f"r = fmpy.simulate_fmu({str(ideal_fmu)!r}, stop_time=6.0, step_size=0.01, output_interval=0.01,\n"
        f"    input=read_csv({str(csv)!r}), output={COMPARED!r})\n"
        f"np.savez({str(tmp_path / 'sim.npz')!r}, **{{n: r[n] for n in r.dtype.names}})\n"
        # orchestrator in sys.modules is the FMU's own copy, whose folder fmpy has removed by now
        "import importlib.util\n"
        f"spec = importlib.util.spec_from_file_location('end', {str(REPO / 'orchestrator/slaves/process.py')!r})\n"
        "process = importlib.util.module_from_spec(spec)\nspec.loader.exec_module(process)\nprocess.end_process(0)\n")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(["timeout", "-k", "5", "600", sys.executable, "-c", code], capture_output=True, text=True,
                          env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(tmp_path / "sim.npz") as data:
        sim = {k: data[k][1:] for k in data.files}  # row 0 is the initial state
    timelines = {"control.cmd.vx": [[0, 0], [1, 0], [2, 0.4], [4, 0.4], [5, 0]],
                 "control.cmd.winch_speed": [[0, 0], [1, 0], [2, -0.3], [4, -0.3], [5, 0]]}
    ref = reference(IDEAL, {}, timelines, 6.0, COMPARED)
    # fmpy interpolates the CSV itself (its own arithmetic, not the timeline's): 1e-6 of each
    # signal's magnitude holds that round-off, far below a step's worth of a changed command.
    rows = np.searchsorted(ref["time"], sim["time"] - 1e-9)
    for name in COMPARED:
        scale = max(float(np.max(np.abs(ref[name]))), 1e-12)
        assert float(np.max(np.abs(sim[name] - ref[name][rows]))) / scale <= 1e-6, name


def test_the_system_fmu_in_libcosim_driven_by_a_joystick_fmu_equals_cranesim_run(ideal_fmu, test_fmus, tmp_path):
    stick = {"vx.start": 1.0, "vx.ramp": 1.0, "vx.stop": 4.0, "vx.level": 0.4,
             "winch_speed.start": 0.5, "winch_speed.ramp": 1.0, "winch_speed.stop": 3.0, "winch_speed.level": -0.3,
             "vy.level": 0.0}
    spec = {"stop_time": 6.0, "step": OUTER_STEP, "joystick": str(test_fmus["TestJoystick"]),
            "joystick_parameters": stick, "outputs": COMPARED,
            "connections": [["cmd.vx", "control.cmd.vx"], ["cmd.vy", "control.cmd.vy"],
                            ["cmd.winch_speed", "control.cmd.winch_speed"]]}
    arrays, _ = drive("libcosim", ideal_fmu, spec, tmp_path)
    arrays = {k: v[1:] if k == "time" or k in COMPARED else v for k, v in arrays.items()}  # sample 0: t = 0
    timelines = {"control.cmd.vx": [[1, 0], [2, 0.4], [4, 0.4], [5, 0]],
                 "control.cmd.winch_speed": [[0.5, 0], [1.5, -0.3], [3, -0.3], [4, 0]]}
    ref = reference(IDEAL, {}, timelines, 6.0, COMPARED)
    assert_parity(arrays, ref, COMPARED)


@pytest.mark.parametrize("argv, message", [
    (["--system-fmu", "ideal", "--expose", "crane.no_such_thing"], "crane.no_such_thing: the system has no such"),
    (["--system-fmu", "nonesuch"], "no shipped system named 'nonesuch'"),
    (["--system-fmu", "missing/SystemStructure.ssd"], "system file not found"),
    (["--expose", "crane.tip.x"], "--expose applies to a system FMU only"),
])
def test_a_bad_system_fmu_export_exits_2_naming_what_was_expected(argv, message, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "--out", str(tmp_path), *argv],
                          capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "expected" in proc.stderr and "Traceback" not in proc.stderr


def test_a_system_that_does_not_load_is_refused_with_its_file_and_line(tmp_path):
    broken = tmp_path / "SystemStructure.ssd"
    broken.write_text(IDEAL.read_text().replace('name="crane"', 'name="crane" source="Nonesuch.fmu" x="', 1)[:4000])
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "--out", str(tmp_path / "o"),
                           "--system-fmu", str(broken)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert str(broken) in proc.stderr and "Traceback" not in proc.stderr


def test_the_hydraulic_system_fmu_equals_cranesim_run_at_every_outer_step(tmp_path):
    fmu = export_system_fmu("hydraulic", tmp_path / "hydraulic")
    hydraulic = SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd"
    timelines = {"control.cmd.vx": [[0, 0], [0.5, 0], [1.0, 0.3]],
                 "control.cmd.winch_speed": [[0, 0], [1.0, 0], [1.5, -0.3]]}
    outputs = COMPARED + ["hydraulics.boom_cyl.p_a", "winch.motor.p_a"]
    spec = {"stop_time": 3.0, "step": OUTER_STEP, "parameters": {"crane.load.mass": 15_000.0},
            "timelines": timelines, "outputs": outputs}
    fmu_arrays, _ = drive("run", fmu, spec, tmp_path)
    ref = reference(hydraulic, {"crane.load.mass": 15_000.0}, timelines, 3.0, outputs)
    assert_parity(fmu_arrays, ref, outputs)


def test_the_system_fmu_benchmark_reports_its_cost_beside_cranesim_run():
    proc = subprocess.run([sys.executable, "benchmarks/system_fmu.py", "--stop-time", "0.2", "--repeat", "1"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("fmu_s_per_s", "direct_s_per_s", "run_s_per_s", "fmu_vs_run"):
        assert np.isfinite(report[key]) and report[key] > 0.0, key
    assert np.isfinite(report["outer_overhead"])
