"""The ShipMotion FMU: the slave class in-process, and the built FMU in fresh processes."""

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from orchestrator.crane.build import ensure_fmu
from orchestrator.verify.compliance import check_fmu
from units.wave.cranesim_ship_motion import ShipMotion
from units.wave.model import OUTPUT_NAMES, SEA_JONSWAP, SeaParameters, ShipMotionModel, ShipMotionParameters
from units.wave.rao import example_table

FIXED_PARAMETERS = {"sea.kind": "Integer", "sea.Hs": "Real", "sea.Tp": "Real", "sea.gamma": "Real",
                    "sea.seed": "Integer", "sea.heading": "Real", "heave.amplitude": "Real",
                    "heave.period": "Real", "roll.amplitude": "Real", "roll.period": "Real",
                    "ramp_time": "Real"}


def _slave(**values) -> ShipMotion:
    slave = ShipMotion(instance_name="ship", resources=None, visible=False)
    for name, value in values.items():
        setattr(slave, name.replace(".", "_"), value)
    return slave


def _outputs(slave: ShipMotion) -> np.ndarray:
    return np.array([getattr(slave, n.replace(".", "_")) for n in OUTPUT_NAMES])


# ---------------------------------------------------------------------- the slave class
def test_slave_declares_the_contract_names_with_units():
    specs = ShipMotion(instance_name="ship").specs()
    outputs = [s.name for s in specs.values() if s.causality == "output"]
    assert outputs == list(OUTPUT_NAMES)
    for name, type_name in FIXED_PARAMETERS.items():
        assert specs[name].causality == "parameter" and specs[name].type_name == type_name, name
    for spec in specs.values():
        if spec.type_name == "Real":
            assert spec.unit, f"{spec.name} has no unit"
        assert spec.description, f"{spec.name} has no description"
    assert specs["sea.heading"].unit == "rad" and specs["roll"].unit == "rad"


def test_outputs_are_right_at_the_start_time_after_initialisation():
    slave = _slave(sea_kind=3, sea_seed=4, ramp_time=0.0)
    slave.setup_experiment(30.0, None, None)
    slave.exit_initialization_mode()
    expected = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, seed=4),
                                                    ramp_time=0.0)).make_data(30.0).outputs
    assert np.array_equal(_outputs(slave), expected)
    assert abs(slave.heave) > 0.0


@pytest.mark.parametrize("step_size", [0.01, 0.1, 0.37])
def test_slave_outputs_are_the_model_at_the_end_of_each_step(step_size):
    slave = _slave(sea_kind=3)
    slave.exit_initialization_mode()
    model = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP)))
    t = 0.0
    for _ in range(50):
        assert slave.do_step(t, step_size) is True
        t_end = t + step_size
        assert np.array_equal(_outputs(slave)[:19], model.motion(t_end)[[*range(1, 19), 0]])
        t = t_end


def test_bad_parameters_fail_the_step_and_are_logged_without_an_exception():
    slave = _slave(sea_kind=3, sea_Hs=-1.0)
    slave.exit_initialization_mode()  # must not raise: an exception here becomes fmi2Fatal
    assert slave.do_step(0.0, 0.01) is False
    messages = [m.msg for m in slave.log_queue]
    assert any("sea.Hs" in m for m in messages), messages


def test_missing_rao_file_is_reported_by_name():
    slave = _slave(sea_kind=2, rao_file="no_such_rao.csv")
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.01) is False
    assert any("no_such_rao.csv" in m.msg for m in slave.log_queue)


def test_bundled_rao_file_is_found_by_its_name():
    slave = _slave(sea_kind=2, rao_file="rao_example.csv", ramp_time=0.0)
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.5)
    params = ShipMotionParameters(sea=SeaParameters(kind=2), ramp_time=0.0, raos=example_table())
    assert slave.heave == ShipMotionModel(params).motion(0.5)[1]


def test_fmu_state_round_trips_through_json():
    slave = _slave(sea_kind=3, mru_kind=1, mru_acc_noise_std=0.01)
    slave.exit_initialization_mode()
    for k in range(100):
        slave.do_step(k * 0.05, 0.05)
    state = json.loads(json.dumps(slave._get_fmu_state()))
    reference = []
    for k in range(100, 140):
        slave.do_step(k * 0.05, 0.05)
        reference.append(_outputs(slave))
    slave._set_fmu_state(state)
    for k, ref in zip(range(100, 140), reference, strict=True):
        slave.do_step(k * 0.05, 0.05)
        assert np.array_equal(_outputs(slave), ref)


# ---------------------------------------------------------------------- the built FMU
@pytest.fixture(scope="module")
def fmu_path() -> str:
    return str(ensure_fmu("ShipMotion"))


def test_fmu_passes_the_compliance_checks(fmu_path):
    assert check_fmu(fmu_path, stop_time=10.0, step_size=0.01) == []


def test_fmu_passes_the_compliance_checks_with_jonswap_sea_and_a_realistic_mru(fmu_path):
    starts = {"sea.kind": 3, "mru.kind": 1, "mru.delay": 0.05, "mru.noise_std": 0.01,
              "mru.acc_noise_std": 0.01, "mru.acc_bias": 0.001, "mru.x": 10.0, "mru.y": -8.0, "mru.z": 4.0}
    assert check_fmu(fmu_path, stop_time=5.0, step_size=0.01, start_values=starts) == []


_CHILD = textwrap.dedent("""
    import json, math, sys
    import numpy as np
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Slave

    fmu = sys.argv[1]
    report = {}
    names = %(names)r

    # The paper's case with a non-default amplitude, so the parameter visibly arrives.
    r = simulate_fmu(fmu, stop_time=40.0, step_size=0.01, output_interval=0.01,
                     start_values={"heave.amplitude": 1.5}, output=names)
    omega = 2 * math.pi / 10.0
    after = r["time"] >= 5.0
    amp = np.hypot(r["heave"][after], r["heave_rate"][after] / omega)
    report["amplitude_min"], report["amplitude_max"] = float(amp.min()), float(amp.max())
    report["heave_max"] = float(np.max(r["heave"][after]))
    report["early_in_ramp"] = float(np.max(np.abs(r["heave"][r["time"] < 0.5])))

    # Step-size independence: two runs, compared where fmpy's time grids coincide bit for bit.
    runs = {}
    for h in (0.01, 0.02):
        runs[h] = simulate_fmu(fmu, stop_time=20.0, step_size=h, output_interval=h,
                               start_values={"sea.kind": 3, "sea.seed": 9}, output=names)
    fine, coarse = runs[0.01], runs[0.02]
    common, i_f, i_c = np.intersect1d(fine["time"], coarse["time"], return_indices=True)
    report["common_times"] = int(common.size)
    report["step_mismatch"] = [n for n in names if not np.array_equal(fine[n][i_f], coarse[n][i_c])]

    # Tabulated RAOs through a String parameter, from the FMU's bundled data.
    r = simulate_fmu(fmu, stop_time=1.0, step_size=0.5, output_interval=0.5,
                     start_values={"sea.kind": 2, "rao.file": "rao_example.csv", "ramp_time": 0.0},
                     output=names)
    report["table_heave_at_1s"] = float(r["heave"][-1])

    # A bad parameter: an error status from doStep and a logged reason, not a crash.
    messages = []
    r = simulate_fmu(fmu, stop_time=0.1, step_size=0.01, output_interval=0.01,
                     start_values={"sea.kind": 3, "sea.Tp": -7.0}, debug_logging=True,
                     logger=lambda env, name, status, category, msg: messages.append((status, msg.decode())))
    report["bad_parameter_last_time"] = float(r["time"][-1])
    report["bad_parameter_errors"] = [m for status, m in messages if status >= 3]

    # get/set FMU state with the stateful MRU filter, and outputs at a late start time.
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ship")
    s.instantiate()
    s.setInteger([vr["sea.kind"], vr["mru.kind"], vr["sea.seed"]], [3, 1, 4])
    s.setReal([vr["ramp_time"]], [0.0])
    s.setupExperiment(startTime=30.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    outs = [vr[n] for n in names]
    report["initial"] = s.getReal(outs)
    h = 0.05
    for k in range(200):
        s.doStep(30.0 + k * h, h)
    state = s.getFMUstate()
    reference = []
    for k in range(200, 240):
        s.doStep(30.0 + k * h, h)
        reference.append(s.getReal(outs))
    s.setFMUstate(state)
    replay = []
    for k in range(200, 240):
        s.doStep(30.0 + k * h, h)
        replay.append(s.getReal(outs))
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    report["state_round_trip"] = reference == replay
    report["mru_moved"] = max(abs(row[names.index("mru.heave")]) for row in replay)
    print(json.dumps(report))
""")


@pytest.fixture(scope="module")
def fresh_process_report(fmu_path, tmp_path_factory) -> dict:
    # A fresh interpreter, outside the repository and without it on the path: the FMU has to
    # bring its own copy of units.wave.
    cwd = tmp_path_factory.mktemp("fmu_child")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", _CHILD % {"names": list(OUTPUT_NAMES)}, fmu_path],
                          capture_output=True, text=True, cwd=cwd, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_fmu_heave_amplitude_after_the_ramp_is_heave_amplitude(fresh_process_report):
    r = fresh_process_report
    assert r["amplitude_min"] == pytest.approx(1.5, abs=1e-9)
    assert r["amplitude_max"] == pytest.approx(1.5, abs=1e-9)
    assert r["heave_max"] == pytest.approx(1.5, abs=1e-6)  # sampled crests, 0.01 s apart
    assert r["early_in_ramp"] < 0.01  # a 5 s quintic ramp is below 1 % until 0.1 of its time


def test_fmu_series_does_not_depend_on_the_step_size(fresh_process_report):
    r = fresh_process_report
    assert r["common_times"] >= 900  # most of the 1001 coarse points coincide bit for bit
    assert r["step_mismatch"] == []


def test_fmu_reads_tabulated_raos_from_its_bundled_data(fresh_process_report):
    params = ShipMotionParameters(sea=SeaParameters(kind=2), ramp_time=0.0, raos=example_table())
    assert fresh_process_report["table_heave_at_1s"] == ShipMotionModel(params).motion(1.0)[1]


def test_fmu_reports_a_bad_parameter_as_an_error_status(fresh_process_report):
    r = fresh_process_report
    assert r["bad_parameter_last_time"] < 0.1  # the run stopped at the failed step...
    assert any("sea.Tp" in m for m in r["bad_parameter_errors"]), r["bad_parameter_errors"]  # ...saying why


def test_fmu_initial_outputs_and_state_round_trip(fresh_process_report):
    r = fresh_process_report
    sea = SeaParameters(kind=SEA_JONSWAP, seed=4)
    expected = ShipMotionModel(ShipMotionParameters(sea=sea, ramp_time=0.0))
    assert r["initial"][:10] == expected.make_data(30.0).outputs[:10].tolist()
    assert r["state_round_trip"] is True
    assert r["mru_moved"] > 0.0
    assert math.isfinite(r["mru_moved"])
