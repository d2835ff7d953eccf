"""One shipped scenario's run, timed, with the code of a given checkout (the working tree or a
baseline commit's worktree): the child process of ``benchmarks/system.py``'s scenario rows.

    python benchmarks/scenario_rtf.py --repo DIR recovery.yaml --stop-time 30 [--direct]

The checkout's folder goes first on ``sys.path``, so ``orchestrator`` and ``units`` (and the
FMUs built from them, keyed by their own content hash) are that checkout's, whatever is
installed. Only interfaces both sides have are used (``Scenario.load(...).run(...)``), so a
baseline from before this script existed runs too. Prints one JSON line: the loop's wall time,
the run's CPU time (set-up included: on a shared machine the steadier measure), the per-unit
profile of ``summary.json`` and which ``orchestrator`` ran.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repo", type=Path, required=True)
    parser.add_argument("scenario", help="a file name in the checkout's scenarios/ folder")
    parser.add_argument("--stop-time", type=float, required=True)
    parser.add_argument("--direct", action="store_true")
    args = parser.parse_args()
    repo = args.repo.resolve()
    sys.path.insert(0, str(repo))
    import orchestrator

    try:
        from orchestrator.scenario.scenario import Scenario
    except ModuleNotFoundError:  # a baseline from before the orchestrator had sub-packages
        from orchestrator.scenario import Scenario

    ran = Path(orchestrator.__file__).resolve()
    if repo not in ran.parents:
        print(f"orchestrator came from {ran}, not from {repo}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        cpu = time.process_time()
        result = Scenario.load(repo / "scenarios" / args.scenario).run(
            Path(tmp) / "out", stop_time=args.stop_time, plots=False, direct=args.direct)[0]
        cpu = time.process_time() - cpu
    summary = result.summary
    if not result.ok:
        print(f"{args.scenario} failed: {summary.get('error')}", file=sys.stderr)
        return 1
    print(json.dumps({"loop_wall_time_s": summary["loop_wall_time_s"], "end_time": summary["end_time"], "cpu_s": cpu,
                      "master_overhead_share": summary["master_overhead_share"],
                      "units": {name: {"steps": u["steps"], "seconds": u["seconds"]}
                                for name, u in summary["units"].items()},
                      "orchestrator": str(ran)}))
    return 0


if __name__ == "__main__":
    code = main()
    try:
        from orchestrator.slaves.process import end_process
    except ModuleNotFoundError:  # a baseline from before the orchestrator had sub-packages
        from orchestrator.process import end_process

    end_process(code)  # results printed: skip PythonFMU's exit-time clean-up
