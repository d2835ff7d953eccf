"""Master cost per unit-step for N trivial PythonFMU units, side by side in one run:

- cranesim's master (raw FMI calls on preallocated buffers, one batched get/set per unit-step),
- libcosim (libcosimpy) on the same SSD with the same step sizes,
- a loop over fmpy's high-level FMU2Slave wrappers (setReal/doStep/getReal per unit-step).

Each unit is the test oscillator (a few float operations per step), connected in a ring,
so the figures are the cost of the co-simulation machinery itself.

    python benchmarks/master_overhead.py [--steps 5000] [--units 1 4 8]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.crane.build import ensure_fmu_for_script  # noqa: E402
from orchestrator.formats.ssp import (  # noqa: E402
    Component,
    Connection,
    Connector,
    Parameter,
    ParameterBinding,
    ParameterSet,
    SystemStructure,
    write_ssd,
)
from orchestrator.scenario.simulation import Simulation  # noqa: E402
from orchestrator.verify.libcosim_runner import run_libcosim  # noqa: E402

H = 0.001


def ring_system(folder: Path, fmu: Path, n: int, stop: float) -> Path:
    shutil.copy2(fmu, folder / "TestOscillator.fmu")
    comps, conns = [], []
    for i in range(n):
        c = Component(f"u{i}", "TestOscillator.fmu", step_size=H)
        c.connectors = [Connector("x_other", "input", "Real", "m"), Connector("x", "output", "Real", "m"),
                        Connector("v", "output", "Real", "m/s")]
        c.bindings = [ParameterBinding(ParameterSet("p", [Parameter("x0", "Real", float(i == 0)),
                                                          Parameter("coupling_stiffness", "Real", 0.5)]))]
        comps.append(c)
        conns.append(Connection(f"u{i}", "x", f"u{(i + 1) % n}", "x_other"))
    path = folder / "SystemStructure.ssd"
    write_ssd(SystemStructure("ring", "ring", comps, conns, 0.0, stop, H), path)
    return path


def ours(ssd: Path, stop: float, direct: bool = False) -> float:
    sim = Simulation.from_ssd(ssd, direct=direct)
    result = sim.run(stop_time=stop, keep_in_memory=False)
    assert result.ok, result.summary["error"]
    return result.summary["loop_wall_time_s"]


def bare_slave_step(fmu: Path, steps: int) -> float:
    """Seconds per doStep of the slave object itself: the unit's own work, the floor of any master."""
    from fmpy import read_model_description

    from orchestrator.model.system import describe_fmu
    from orchestrator.slaves.direct import DirectSlave

    md, unzip = describe_fmu(fmu)
    slave = DirectSlave(read_model_description(str(fmu)), unzip, "bare")
    slave.instantiate()
    slave.setup_experiment(0.0, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    obj = slave.slave
    started = time.perf_counter()
    for k in range(steps):
        obj.do_step(k * H, H)
    return (time.perf_counter() - started) / steps


def fmpy_loop(fmu: Path, n: int, steps: int) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    slaves = []
    for i in range(n):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"u{i}")
        s.instantiate()
        s.setReal([vr["x0"], vr["coupling_stiffness"]], [float(i == 0), 0.5])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    x = [s.getReal([vr["x"]])[0] for s in slaves]
    started = time.perf_counter()
    for k in range(steps):
        t = k * H
        for i, s in enumerate(slaves):
            s.setReal([vr["x_other"]], [x[(i - 1) % n]])
            s.doStep(t, H)
        x = [s.getReal([vr["x"]])[0] for s in slaves]
    wall = time.perf_counter() - started
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return wall


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--units", type=int, nargs="+", default=[1, 4, 8])
    args = parser.parse_args()
    fmu = ensure_fmu_for_script(REPO / "tests" / "fmus" / "cranesim_test_oscillator.py")
    stop = args.steps * H
    rows = []
    bare_us = 1e6 * bare_slave_step(fmu, args.steps)
    print(f"unit's own doStep (Python object, no master): {bare_us:.2f} us")
    print(f"{'units':>5} {'cranesim us':>12} {'direct us':>10} {'direct master us':>17} {'libcosim us':>12} "
          f"{'fmpy us':>10} {'lc/ours':>8} {'fmpy/ours':>9}")
    for n in args.units:
        with tempfile.TemporaryDirectory() as tmp:
            ssd = ring_system(Path(tmp), fmu, n, stop)
            unit_steps = n * args.steps
            t_ours = ours(ssd, stop)
            t_direct = ours(ssd, stop, direct=True)
            t_lc = float(run_libcosim(ssd, stop, variables=[])["__wall_s"])
            t_fmpy = fmpy_loop(fmu, n, args.steps)
        row = {"units": n, "ours_us": 1e6 * t_ours / unit_steps, "libcosim_us": 1e6 * t_lc / unit_steps,
               "fmpy_us": 1e6 * t_fmpy / unit_steps, "direct_us": 1e6 * t_direct / unit_steps}
        row["direct_master_us"] = row["direct_us"] - bare_us
        rows.append(row)
        print(f"{n:>5} {row['ours_us']:>12.2f} {row['direct_us']:>10.2f} {row['direct_master_us']:>17.2f} "
              f"{row['libcosim_us']:>12.2f} {row['fmpy_us']:>10.2f} "
              f"{row['libcosim_us'] / row['ours_us']:>8.2f} {row['fmpy_us'] / row['ours_us']:>9.2f}")
    print(json.dumps({"master_per_unit_step_us": {r["units"]: round(r["ours_us"], 2) for r in rows},
                      "direct_master_cost_per_unit_step_us": {r["units"]: round(r["direct_master_us"], 2)
                                                              for r in rows},
                      "libcosim_per_unit_step_us": {r["units"]: round(r["libcosim_us"], 2) for r in rows},
                      "fmpy_per_unit_step_us": {r["units"]: round(r["fmpy_us"], 2) for r in rows}}))


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
