"""The native hydraulic FMUs (``cranesim export --native``) against the PythonFMU ones, side by side in one run.

    python benchmarks/native_fmu.py [--steps 4000] [--repeat 3] [--scenario-time 30] [--baseline f7fb26c]

Per hydraulic unit, microseconds per 1 ms unit-step:

* ``fmpy``: through fmpy's ``FMU2Slave`` in a fresh process (set the inputs, fmi2DoStep, get the
  Real outputs), for the native FMU, the PythonFMU FMU on its C kernel (``solver.kernel = c``,
  the default: the whole step in one C call) and on the Python kernel (``solver.kernel =
  python``; a fifth of the steps, it is that much slower);
* ``master``: through cranesim's master, from its per-unit profile of ``recovery.yaml`` (its
  first ``--scenario-time`` seconds) on the hydraulic system, FMU mode, with the native FMUs
  swapped in, with the PythonFMU C kernel, and with the Python kernel (its first 5 s).

Then the whole scenario: the real-time factor of ``recovery.yaml`` with the native FMUs swapped
in, against the baseline commit's FMU mode on **today's** ``recovery.yaml`` (the baseline's
own file has other controller settings; the file is copied into its checkout), the figure of
issue 26's 6x target, in wall time and in CPU time (the steadier one on a shared machine).
Every measurement runs once per round, so a change of load hits all of them; the fastest of
``--repeat`` rounds counts. The last
line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

UNITS = {"CraneHydraulics": "hydraulics", "WinchHydraulics": "winch"}
VARIANTS = ("native", "pythonfmu-c", "pythonfmu-python")


def _inputs(unit: str, k: int) -> dict[str, float]:
    t = k * 1e-3
    if unit == "CraneHydraulics":
        v = 0.05 * math.sin(3.0 * t)
        return {"boom_cyl.velocity_ref": v, "jib_cyl.velocity_ref": -v, "slew.rate_ref": 0.1 * math.sin(t),
                "boom_cyl.velocity": 0.8 * v, "boom_cyl.stroke": 1.2, "jib_cyl.stroke": 1.0}
    return {"wire.speed_ref": -1.0 if (k // 1000) % 2 else 0.8, "wire.tension": 98.1e3}


def fmpy_child(fmu: str, unit: str, kernel: str, steps: int) -> None:
    """One FMU through FMU2Slave: prints microseconds per step (set, doStep, get) as JSON."""
    import zipfile

    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzip = tempfile.mkdtemp(prefix="cranesim_bench_")
    zipfile.ZipFile(fmu).extractall(unzip)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    if kernel:
        slave.setString([vr["solver.kernel"]], [kernel])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    names = list(_inputs(unit, 0))
    in_vr = [vr[n] for n in names]
    values = [[_inputs(unit, k)[n] for n in names] for k in range(steps)]
    started = time.perf_counter()
    for k in range(steps):
        slave.setReal(in_vr, values[k])
        slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        slave.getReal(outputs)
    wall = time.perf_counter() - started
    slave.terminate()
    print(json.dumps({"us_per_step": 1e6 * wall / steps}), flush=True)
    # a PythonFMU FMU can corrupt the heap at interpreter exit (numpy loaded in the FMU's
    # interpreter state): leave without running the finalizers, the figure is printed
    os._exit(0)


def _child(args: list[str]) -> dict:
    proc = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, cwd=REPO)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _scenario(repo: Path, scenario: Path, stop: float, parameters: dict | None = None) -> dict:
    from system import scenario_child

    if parameters:  # a copy of the scenario with the extra parameters (the kernel choice)
        import yaml

        data = yaml.safe_load(scenario.read_text())
        data.setdefault("parameters", {}).update(parameters)
        copy = scenario.with_name(scenario.stem + "_bench.yaml")
        copy.write_text(yaml.safe_dump(data, sort_keys=False))
        scenario = copy
    return scenario_child(repo, str(scenario), stop, direct=False)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--scenario-time", type=float, default=30.0)
    parser.add_argument("--baseline", default="f7fb26c", help="commit to compare recovery.yaml against ('' for none)")
    parser.add_argument("--child-fmpy", nargs=4, metavar=("FMU", "UNIT", "KERNEL", "STEPS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_fmpy:
        fmu, unit, kernel, steps = args.child_fmpy
        fmpy_child(fmu, unit, kernel, int(steps))
        return

    from orchestrator.crane.build import ensure_fmu
    from orchestrator.crane.native_export import export_native

    tmp = Path(tempfile.mkdtemp(prefix="cranesim_native_bench_"))
    native = export_native(tmp / "native")["fmus"]
    fmus = {"native": native, "pythonfmu-c": {u: ensure_fmu(u) for u in UNITS},
            "pythonfmu-python": {u: ensure_fmu(u) for u in UNITS}}
    kernel = {"native": "", "pythonfmu-c": "c", "pythonfmu-python": "python"}
    # the hydraulic system with the native FMUs beside its SSD (they win over the project's units)
    systems = tmp / "systems" / "hydraulic"
    systems.mkdir(parents=True)
    shutil.copy2(REPO / "scenarios" / "systems" / "hydraulic" / "SystemStructure.ssd", systems)
    for path in native.values():
        shutil.copy2(path, systems)
    native_scenario = tmp / "recovery.yaml"
    shutil.copy2(REPO / "scenarios" / "recovery.yaml", native_scenario)
    today = tmp / "today"
    today.mkdir()
    (today / "systems").symlink_to(REPO / "scenarios" / "systems", target_is_directory=True)
    shutil.copy2(REPO / "scenarios" / "recovery.yaml", today / "recovery.yaml")

    fmpy_us: dict[str, dict[str, float]] = {u: {} for u in UNITS}
    master_us: dict[str, dict[str, float]] = {u: {} for u in UNITS}
    rtf: dict[str, float] = {}
    cpu: dict[str, float] = {}
    stop = args.scenario_time
    with contextlib.ExitStack() as stack:
        checkout = None
        if args.baseline:
            from system import BaselineCheckout

            checkout = stack.enter_context(BaselineCheckout(args.baseline))
            # today's scenario file on the baseline's code (its own recovery.yaml tunes the controller otherwise)
            shutil.copy2(REPO / "scenarios" / "recovery.yaml", checkout.path / "scenarios" / "recovery.yaml")
        for _ in range(args.repeat):  # every measurement once per round: the load of the moment hits all alike
            for unit in UNITS:
                for variant in VARIANTS:
                    steps = args.steps // 5 if variant == "pythonfmu-python" else args.steps
                    row = _child(["--child-fmpy", str(fmus[variant][unit]), unit, kernel[variant], str(steps)])
                    us = row["us_per_step"]
                    fmpy_us[unit][variant] = min(fmpy_us[unit].get(variant, us), us)
            runs = {"native": _scenario(REPO, native_scenario, stop),
                    "pythonfmu-c": _scenario(REPO, today / "recovery.yaml", stop)}
            if checkout is not None:
                runs["baseline"] = scenario_row(checkout.path, stop)
            runs["pythonfmu-python"] = _scenario(REPO, today / "recovery.yaml", min(stop, 5.0),
                                                 {"hydraulics.solver.kernel": "python",
                                                  "winch.solver.kernel": "python"})
            for variant, row in runs.items():
                if variant != "baseline":
                    for unit, instance in UNITS.items():
                        u = row["units"][instance]
                        us = 1e6 * u["seconds"] / u["steps"]
                        master_us[unit][variant] = min(master_us[unit].get(variant, us), us)
                if variant != "pythonfmu-python":
                    rtf[variant] = max(rtf.get(variant, 0.0), stop / row["loop_wall_time_s"])
                    cpu[variant] = min(cpu.get(variant, math.inf), row["cpu_s"])
        baseline = None if checkout is None else {"commit": checkout.commit, "rtf": rtf.pop("baseline"),
                                                  "cpu_s": cpu.pop("baseline")}
    print(f"per 1 ms unit-step (us), fastest of {args.repeat}")
    print(f"{'unit':<16} {'path':<8} " + " ".join(f"{v:>17}" for v in VARIANTS))
    for unit in UNITS:
        for path, table in (("fmpy", fmpy_us), ("master", master_us)):
            print(f"{unit:<16} {path:<8} " + " ".join(f"{table[unit][v]:>17.2f}" for v in VARIANTS))
    print(f"recovery.yaml, first {stop:g} s, FMU mode: RTF native {rtf['native']:.2f}, PythonFMU C kernel "
          f"{rtf['pythonfmu-c']:.2f}" + (f", baseline {baseline['commit'][:10]} {baseline['rtf']:.2f}: native "
                                         f"{rtf['native'] / baseline['rtf']:.2f}x faster in wall time, "
                                         f"{baseline['cpu_s'] / cpu['native']:.2f}x in CPU time (target 6x)"
                                         if baseline else ""))
    print(json.dumps({"fmpy_us": fmpy_us, "master_us": master_us, "rtf_recovery": rtf, "cpu_s_recovery": cpu,
                      "baseline": baseline,
                      "speedup_native_vs_baseline": rtf["native"] / baseline["rtf"] if baseline else None,
                      "cpu_speedup_native_vs_baseline": baseline["cpu_s"] / cpu["native"] if baseline else None,
                      "scenario_time_s": stop}))
    shutil.rmtree(tmp, ignore_errors=True)


def scenario_row(checkout: Path, stop: float) -> dict:
    from system import scenario_child

    return scenario_child(checkout, "recovery.yaml", stop, direct=False)


if __name__ == "__main__":
    main()
