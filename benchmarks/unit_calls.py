"""Per-call cost of each unit in FMU mode against PythonFMU's own floor, side by side in one run.

    python benchmarks/unit_calls.py [--stop-time 5] [--systems ideal hydraulic] [--repeat 2] [--steps 5000]

For every unit of the shipped systems under the steady load of ``benchmarks/system.py`` (the
crane holding its payload in a 1 m / 10 s heave), from the master's own per-unit profile:

* ``fmu``: microseconds per unit-step in FMU mode (batched set, fmi2DoStep, batched get,
  through PythonFMU's C wrapper);
* ``direct``: the same unit stepped as a Python object (``--direct``): its own work;
* ``fmi``: the difference, what the FMI layer costs this unit per step;
* ``floor``: a trivial unit with the same counts of connected Real inputs and outputs
  (``benchmarks/pythonfmu_floor.py``) through the same C wrapper, derived from the project's
  ``CranesimSlave``; ``bare`` the same on a bare ``pythonfmu.Fmi2Slave`` (PythonFMU's own
  getters and setters), with its set/doStep/get split.

``fmi / floor`` near 1 says the unit's marshalling is at the floor; above it, the unit's own
FMI-facing Python (its get/set, its step's wrapper) costs more than the variables it moves.
The last line is one JSON object with these figures per unit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from pythonfmu_floor import connected_counts, floor_costs  # noqa: E402
from system import PARAMETERS, run_ours  # noqa: E402

from orchestrator.crane.shipped import SHIPPED, SYSTEMS_DIR  # noqa: E402
from orchestrator.scenario.simulation import Simulation  # noqa: E402


def per_unit_us(summary: dict) -> dict[str, float]:
    return {name: 1e6 * u["seconds"] / u["steps"] for name, u in summary["units"].items() if u["steps"]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-time", type=float, default=5.0)
    parser.add_argument("--systems", nargs="+", default=["ideal", "hydraulic"])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--steps", type=int, default=5000, help="calls per floor measurement")
    args = parser.parse_args()
    shipped = set(SHIPPED)
    report: dict = {"stop_time_s": args.stop_time}
    floors: dict[tuple[int, int], tuple[dict, dict]] = {}
    print(f"{'system':<10} {'unit':<12} {'in':>3} {'out':>3} {'fmu us':>8} {'direct us':>9} {'fmi us':>7} "
          f"{'floor us':>8} {'fmi/floor':>9} {'bare us':>8} {'bare set/step/get us':>22}")
    for name in args.systems:
        if name not in shipped:
            print(f"{name:<10} (not a shipped system: {', '.join(sorted(shipped))})")
            continue
        ssd = SYSTEMS_DIR / name / "SystemStructure.ssd"
        counts = connected_counts(Simulation.from_ssd(ssd, PARAMETERS).system)
        fmu: dict[str, float] = {}
        direct: dict[str, float] = {}
        for _ in range(args.repeat):  # interleaved; the least disturbed (fastest) figure counts
            for unit, us in per_unit_us(run_ours(ssd, args.stop_time, direct=False)).items():
                fmu[unit] = min(fmu.get(unit, us), us)
            for unit, us in per_unit_us(run_ours(ssd, args.stop_time, direct=True)).items():
                direct[unit] = min(direct.get(unit, us), us)
            for c in set(counts.values()):
                ours, bare = floor_costs(*c, steps=args.steps), floor_costs(*c, steps=args.steps, kind="pythonfmu")
                if c in floors:
                    ours = min(ours, floors[c][0], key=lambda f: f["total_us"])
                    bare = min(bare, floors[c][1], key=lambda f: f["total_us"])
                floors[c] = (ours, bare)
        report[name] = {}
        for unit in fmu:
            n_in, n_out = counts[unit]
            ours, bare = floors[counts[unit]]
            fmi = fmu[unit] - direct[unit]
            entry = {"inputs": n_in, "outputs": n_out, "fmu_us": fmu[unit], "direct_us": direct[unit],
                     "fmi_us": fmi, "floor_us": ours["total_us"], "fmi_over_floor": fmi / ours["total_us"],
                     "floor_split_us": [ours["set_us"], ours["do_step_us"], ours["get_us"]],
                     "pythonfmu_floor_us": bare["total_us"],
                     "pythonfmu_floor_split_us": [bare["set_us"], bare["do_step_us"], bare["get_us"]]}
            report[name][unit] = {k: [round(x, 2) for x in v] if isinstance(v, list) else
                                  (round(v, 3) if isinstance(v, float) else v) for k, v in entry.items()}
            split = "/".join(f"{x:.1f}" for x in entry["pythonfmu_floor_split_us"])
            print(f"{name:<10} {unit:<12} {n_in:>3} {n_out:>3} {fmu[unit]:>8.2f} {direct[unit]:>9.2f} {fmi:>7.2f} "
                  f"{ours['total_us']:>8.2f} {fmi / ours['total_us']:>9.2f} {bare['total_us']:>8.2f} {split:>22}")
    print(json.dumps(report))


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
