"""Sweep throughput: the same cases on a local process pool of 1 and of 2 workers, and on a Dask
LocalCluster of 2 workers.

Each case is a pair of coupled test oscillators stepped at 1 ms (the master's and the units' own
work, recorded every 0.1 s), long enough that starting a fresh process per case is a small part.

Prints: wall time and cases/min for each executor, with the seconds one case takes inside its
worker (imports, loading the FMUs, the run); the 2-worker/1-worker speed-up; the pool's cost per
case outside that (spawning a process, starting the interpreter); Dask's overhead per case
against the pool (negative: Dask is faster, its worker processes stay up between cases) and the
LocalCluster's start-up time. "On the CPU x %" is a case's CPU time over its wall time inside the
worker: below 100 %, other processes took the cores (the machine, not the pool, limits the
speed-up then). Rounds are interleaved and the best of each setting counts; the
load average before and after is printed too: other processes on the machine lower the speed-up.

    python benchmarks/sweep_throughput.py [--cases 8] [--stop-time 60] [--repeat 2] [--no-dask] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# Keep the top of this file light: spawned workers import it again (as __mp_main__).
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
H = 0.001


def _system(folder: Path, stop: float, cases: int) -> Path:
    import shutil

    from orchestrator.crane.build import ensure_fmu_for_script
    from orchestrator.formats.ssp import (
        Component,
        Connection,
        Connector,
        Parameter,
        ParameterBinding,
        ParameterSet,
        SystemStructure,
        write_ssd,
    )

    fmu = ensure_fmu_for_script(REPO / "tests" / "fmus" / "cranesim_test_oscillator.py")
    shutil.copy2(fmu, folder / "TestOscillator.fmu")
    comps = []
    for name, x0, k in (("a", 1.0, 1.0), ("b", 0.0, 2.0)):
        c = Component(name, "TestOscillator.fmu", step_size=H)
        c.connectors = [Connector("x_other", "input", "Real", "m"), Connector("x", "output", "Real", "m"),
                        Connector("v", "output", "Real", "m/s")]
        c.bindings = [ParameterBinding(ParameterSet(f"{name}_p", [
            Parameter("x0", "Real", x0), Parameter("stiffness", "Real", k),
            Parameter("coupling_stiffness", "Real", 0.5)]))]
        comps.append(c)
    conns = [Connection("a", "x", "b", "x_other"), Connection("b", "x", "a", "x_other")]
    write_ssd(SystemStructure("pair", "pair", comps, conns, 0.0, stop, H), folder / "SystemStructure.ssd")
    (folder / "scenario.yaml").write_text(f"system: SystemStructure.ssd\nstop_time: {stop}\n"
                                          "outputs: {interval: 0.1}\n")
    sweep = folder / "sweep.yaml"
    last = 0.5 + 0.1 * (cases - 1)
    sweep.write_text(f"scenario: scenario.yaml\naxes:\n  a.x0: {{start: 0.5, stop: {last:g}, num: {cases}}}\n")
    return sweep


def _timed(sweep: Path, out: Path, backend: Any) -> tuple[float, list]:
    from orchestrator.sweeps.sweep import run_sweep

    started = time.perf_counter()
    report = run_sweep(sweep, out_dir=out, backend=backend, log=lambda _: None)
    wall = time.perf_counter() - started
    bad = [o for o in report.outcomes.values() if not o.ok]
    if bad or report.ran != len(report.cases):
        raise SystemExit(f"benchmark cases did not all run and complete: {bad[:3]}")
    return wall, list(report.outcomes.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--stop-time", type=float, default=60.0, help="simulated seconds per case")
    parser.add_argument("--repeat", type=int, default=2,
                        help="rounds (1 worker, 2 workers, Dask, interleaved); the best round of each counts")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON as well")
    args = parser.parse_args()

    from orchestrator.sweeps.run import ProcessPoolBackend

    try:
        import distributed  # noqa: F401

        dask_available = not args.no_dask
    except ImportError:
        dask_available = False
    load_before = os.getloadavg()
    walls: dict[str, list[float]] = {"pool1": [], "pool2": [], "dask2": []}
    in_worker: dict[str, list[float]] = {k: [] for k in walls}
    cpu_share: dict[str, list[float]] = {k: [] for k in walls}
    dask_start: list[float] = []
    with tempfile.TemporaryDirectory(prefix="cranesim_sweep_bench_") as tmp:
        folder = Path(tmp)
        sweep = _system(folder, args.stop_time, args.cases)
        for rep in range(args.repeat):
            # Interleaved, so that a burst of load from other processes does not hit one setting only.
            runs = [("pool1", lambda: ProcessPoolBackend(1)), ("pool2", lambda: ProcessPoolBackend(2))]
            if dask_available:
                from orchestrator.sweeps.run import DaskBackend

                def dask_backend():
                    started = time.perf_counter()
                    backend = DaskBackend(local_workers=2)
                    dask_start.append(time.perf_counter() - started)
                    return backend

                runs.append(("dask2", dask_backend))
            for key, make in runs:
                backend = make()
                try:
                    wall, outcomes = _timed(sweep, folder / f"{key}-{rep}", backend)
                finally:
                    backend.close()
                walls[key].append(wall)
                in_worker[key].append(sum(o.wall_time_s for o in outcomes) / len(outcomes))
                cpu_share[key].append(sum(o.cpu_time_s for o in outcomes) / sum(o.wall_time_s for o in outcomes))
    best = {k: min(v) for k, v in walls.items() if v}
    f: dict = {"cases": args.cases, "cpus": os.cpu_count(), "repeat": args.repeat, "walls_s": walls,
               "case_s_in_worker": in_worker, "case_cpu_share": cpu_share, "best_wall_s": best,
               "speedup_2_over_1": best["pool1"] / best["pool2"],
               "pool_overhead_per_case_s": best["pool1"] / args.cases - min(in_worker["pool1"]),
               "load_before": load_before[0], "load_after": os.getloadavg()[0]}
    if "dask2" in best:
        f.update(dask_overhead_per_case_s=(best["dask2"] - best["pool2"]) / args.cases,
                 dask_cluster_start_s=min(dask_start))

    print(f"{f['cases']} cases of {args.stop_time:g} s simulated (2 coupled oscillators, 1 ms steps) on "
          f"{f['cpus']} CPUs, best of {args.repeat}; load average {f['load_before']:.2f} before, "
          f"{f['load_after']:.2f} after")
    for key, label in (("pool1", "process pool, 1 worker"), ("pool2", "process pool, 2 workers"),
                       ("dask2", "Dask LocalCluster, 2 workers")):
        if key in best:
            print(f"  {label + ':':<32} {best[key]:6.2f} s  {60 * args.cases / best[key]:6.1f} cases/min  "
                  f"(rounds {', '.join(f'{w:.2f}' for w in walls[key])} s; one case in its worker "
                  f"{min(in_worker[key]):.2f} s, on the CPU {100 * max(cpu_share[key]):.0f} % of it)")
    print(f"  speed-up 2 workers / 1 worker:   {f['speedup_2_over_1']:.2f}x (target >= 1.8x)")
    print(f"  pool cost per case outside it:   {f['pool_overhead_per_case_s']:.2f} s (process spawn, interpreter "
          "start; imports and FMU loading are inside)")
    if "dask2" in best:
        print(f"  Dask overhead per case vs the pool: {f['dask_overhead_per_case_s']:+.3f} s "
              f"(LocalCluster start-up {f['dask_cluster_start_s']:.2f} s, not included)")
    elif not args.no_dask:
        print("  Dask: not installed (pip install 'cranesim[dask]')")
    if args.json:
        print(json.dumps(f))
    return 0


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    end_process(main())  # results printed: skip PythonFMU's exit-time clean-up
