"""What the engine's generated code buys, side by side in one run: the shipped ideal crane run
on the generated phases and batches (the default) and on the plain interpreted path
(``--no-codegen``), in FMU mode and with ``--direct``. The two paths give the same results bit
for bit (tests/test_generated_code.py); this prints the master's own time per base step (loop
time minus the units' time) and the ratio, each the best of the repetitions.

    python benchmarks/codegen_paths.py [--stop-time 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.crane.shipped import SYSTEMS_DIR  # noqa: E402
from orchestrator.scenario.simulation import Simulation  # noqa: E402


def master_seconds_per_step(direct: bool, codegen: bool, stop: float) -> float:
    sim = Simulation.from_ssd(SYSTEMS_DIR / "ideal" / "SystemStructure.ssd", direct=direct, codegen=codegen)
    result = sim.run(stop_time=stop, keep_in_memory=False)
    assert result.ok, result.summary["error"]
    s = result.summary
    in_units = sum(u["seconds"] for u in s["units"].values())
    return (s["loop_wall_time_s"] - in_units) / round(stop / s["base_step"])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-time", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"ideal crane, {args.stop_time} s; master time per base step (us), best of {args.repeat}")
    print(f"{'mode':<8} {'generated':>10} {'plain':>10} {'plain/generated':>16}")
    for direct in (False, True):
        best = {True: float("inf"), False: float("inf")}
        for _ in range(args.repeat):
            for codegen in (True, False):  # interleaved: a load change hits both alike
                best[codegen] = min(best[codegen], master_seconds_per_step(direct, codegen, args.stop_time))
        name = "direct" if direct else "fmu"
        print(f"{name:<8} {1e6 * best[True]:>10.2f} {1e6 * best[False]:>10.2f} {best[False] / best[True]:>16.2f}")


if __name__ == "__main__":
    main()
