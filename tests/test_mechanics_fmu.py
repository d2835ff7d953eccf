"""The built CraneMultibody FMU, each check in a fresh interpreter (the project's rule)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from orchestrator.crane.build import ensure_fmu
from orchestrator.verify.compliance import check_fmu

REPO = Path(__file__).resolve().parent.parent


# PythonFMU 0.7.0's fmi2FreeInstance corrupts the heap: glibc aborts the host at exit with
# "corrupted double-linked list" in about a third of the runs, depending on the process's
# memory layout (an extra environment variable is enough to change it), with the project's
# test oscillator FMU as well; not calling fmi2FreeInstance, it never happens. A child that
# reported everything and then died of exactly that is upstream's bug, not this unit's.
_TEARDOWN_CRASH = ("exit -6", "corrupted double-linked list")


def _assert_compliant(problems: list[str]) -> None:
    real = [p for p in problems if not all(sign in p for sign in _TEARDOWN_CRASH)]
    assert real == []
    if problems:
        pytest.xfail("PythonFMU 0.7.0 heap corruption at fmi2FreeInstance: " + "; ".join(problems)[:300])


@pytest.fixture(scope="module")
def fmu() -> Path:
    return ensure_fmu("CraneMultibody")


def test_fmu_is_compliant(fmu):
    # the default set-up with no efforts: the crane falls onto its end stops and the payload
    # onto the deck, so contacts and limits are exercised as well as the quiet path
    _assert_compliant(check_fmu(fmu, stop_time=2.0, step_size=0.001))


def test_fmu_is_compliant_with_long_steps_and_a_locked_crane(fmu):
    _assert_compliant(check_fmu(fmu, stop_time=3.0, step_size=0.02, start_values={"crane.locked": True}))


_STATE_SCRIPT = textwrap.dedent("""
    import json, math, os, shutil, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = sys.argv[1]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = extract(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="crane")
    s.instantiate()
    s.setReal([vr["wire.length"], vr["load.mass"], vr["slew.angle0"], vr["sway.y0"]], [15.0, 12000.0, -1.5708, 0.1])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    outputs = ["load.x", "load.y", "load.z", "wire.tension", "boom.angle", "tip.vz", "sway.y"]
    out_vr = [vr[n] for n in outputs]
    t0 = dict(zip(outputs, s.getReal(out_vr)))
    forces = [vr["boom_cyl.force"], vr["jib_cyl.force"], vr["heave"], vr["heave_rate"]]

    def run(n, t):
        rows = []
        for i in range(n):
            tt = t + i * 0.001
            s.setReal(forces, [3.0e6, 1.4e6, 0.3 * math.sin(tt), 0.3 * math.cos(tt)])
            s.doStep(currentCommunicationPoint=tt, communicationStepSize=0.001)  # raises on an error status
            rows.append(s.getReal(out_vr))
        return rows

    run(50, 0.0)
    blob = s.serializeFMUstate(s.getFMUstate())
    first = run(200, 0.05)
    s.setFMUstate(s.deSerializeFMUstate(blob))
    second = run(200, 0.05)
    s.terminate()
    s.freeInstance()
    shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps({"t0": t0, "same": first == second, "moved": first[-1] != first[0]}), flush=True)
    os._exit(0)  # skip interpreter finalisation: see _TEARDOWN_CRASH
""")


def test_serialized_fmu_state_reproduces_the_continuation_in_a_fresh_process(fmu):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run([sys.executable, "-c", _STATE_SCRIPT, str(fmu)], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["same"] and report["moved"]
    # at t = 0 the payload hangs at its set-up: static tension m g cos(sway), sway as given
    assert report["t0"]["sway.y"] == pytest.approx(0.1, abs=1e-9)
    assert report["t0"]["wire.tension"] == pytest.approx(12000.0 * 9.81 * 0.99500416527802582, rel=1e-9)
