"""Cost of the system FMU (``cranesim export --system-fmu``) beside ``cranesim run`` of the same system.

Run: ``python benchmarks/system_fmu.py [--system ideal] [--stop-time 10] [--repeat 3]``

Each figure is wall seconds per simulated second of the stepping loop alone (start-up and
initialization excluded), measured in a fresh process per run, the modes taking turns
(A B C A B C ...) so that a drift of the machine's speed touches all alike; the best run of
each counts. Modes:

* ``fmu``: the system FMU in fmpy's FMU2Slave, 10 ms outer steps, the operator's joystick
  inputs set before every step, as a host would drive it;
* ``direct``: ``cranesim run --direct`` on the same system file (what the FMU runs inside);
* ``run``: ``cranesim run`` in its default FMU mode.

``outer_overhead`` = fmu / direct - 1: what the outer FMI layer and its per-step input
and output copies add to the inner co-simulation. The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

OUTER_STEP = 0.01
JOYSTICK = {"control.cmd.vx": 0.3, "control.cmd.winch_speed": -0.2}


def _joystick(t: float) -> dict[str, float]:
    """The operator's commands: still for a second, then a steady tip and winch demand."""
    return {name: (level if t >= 1.0 else 0.0) for name, level in JOYSTICK.items()}


def child_fmu(fmu: str, stop_time: float) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="crane")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    refs = [vr[name] for name in JOYSTICK]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    n = round(stop_time / OUTER_STEP)
    started = time.perf_counter()
    for k in range(n):
        t = k * OUTER_STEP
        slave.setReal(refs, list(_joystick(t).values()))
        slave.doStep(t, OUTER_STEP)
        slave.getReal(outputs)
    return time.perf_counter() - started


def child_run(ssd: str, stop_time: float, direct: bool) -> float:
    from orchestrator.crane.holding import apply_holding_efforts
    from orchestrator.manipulators.events import Timeline, TimelineManipulator
    from orchestrator.scenario.simulation import Simulation

    sim = Simulation.from_ssd(ssd, direct=direct)
    apply_holding_efforts(sim.system, set())
    lines = [Timeline(*name.split(".", 1), [0.0, 1.0 - 1e-12, 1.0], [0.0, 0.0, level])
             for name, level in JOYSTICK.items()]
    result = sim.run(stop_time=stop_time, manipulators=[TimelineManipulator(lines)], keep_in_memory=False)
    if not result.ok:
        raise SystemExit(f"run failed: {result.summary.get('error')}")
    return float(result.summary["loop_wall_time_s"])  # simulate_until alone, as the FMU loop is timed


def _measure(mode: str, target: str, stop_time: float) -> float:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(["timeout", "-k", "5", "1800", sys.executable, __file__, "--child", mode, target,
                           repr(stop_time)], capture_output=True, text=True, env=env)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"{mode} run failed: {proc.stderr[-2000:]}")
    return float(lines[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="ideal", help="ideal, hydraulic, or an .ssd path (default ideal)")
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run (default 10)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each mode, taking turns (default 3)")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        mode, target, stop = args.child
        seconds = child_fmu(target, float(stop)) if mode == "fmu" else child_run(target, float(stop), mode == "direct")
        print(seconds)
        from orchestrator.slaves.process import end_process

        end_process(0)
    from orchestrator.crane.system_fmu import export_system_fmu, resolve_system_argument

    ssd = str(resolve_system_argument(args.system))
    with tempfile.TemporaryDirectory(prefix="cranesim_bench_system_fmu_") as tmp:
        fmu = str(export_system_fmu(args.system, Path(tmp)))
        best = {"fmu": float("inf"), "direct": float("inf"), "run": float("inf")}
        for _ in range(args.repeat):
            for mode in best:
                seconds = _measure(mode, fmu if mode == "fmu" else ssd, args.stop_time)
                best[mode] = min(best[mode], seconds)
    per_s = {mode: seconds / args.stop_time for mode, seconds in best.items()}
    print(f"system {args.system}, {args.stop_time:g} s simulated, best of {args.repeat}; load {os.getloadavg()[0]:.2f}")
    for mode, cost in per_s.items():
        print(f"  {mode:7s} {cost * 1e3:8.1f} ms per simulated second (real-time factor {1.0 / cost:6.1f})")
    report = {"system": args.system, "fmu_s_per_s": per_s["fmu"], "direct_s_per_s": per_s["direct"],
              "run_s_per_s": per_s["run"], "outer_overhead": per_s["fmu"] / per_s["direct"] - 1.0,
              "fmu_vs_run": per_s["fmu"] / per_s["run"]}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
