"""``cranesim run SCENARIO.yaml``: the scenario run from the command line, its printed KPIs and
assertions and its exit code (docs/architecture.md, "Layers")."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from orchestrator.cli.progress import Progress, report_run
from orchestrator.cli.realtime_args import realtime_from_args
from orchestrator.scenario.scenario import Scenario


def run_scenario_file(path: Path, args: argparse.Namespace, overrides: dict[str, Any]) -> int:
    """``cranesim run SCENARIO.yaml``: exit 0 when the run completes and every assertion holds."""
    import datetime as _dt

    scenario = Scenario.load(path)
    out_dir = Path(args.out) if args.out else Path("results") / \
        f"{scenario.name}-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    stop = args.stop_time if args.stop_time is not None else scenario.stop_time
    progress = None
    if sys.stderr.isatty() and not args.quiet:
        progress = Progress(stop)
    ignored = [flag for flag, given in (("--base-step", getattr(args, "base_step", None) is not None),
                                        ("--algorithm", getattr(args, "algorithm", None) not in (None, "jacobi")),
                                        ("--extrapolate", getattr(args, "extrapolate", False)),
                                        ("--output", bool(getattr(args, "output", None))),
                                        ("--output-interval", getattr(args, "output_interval", None) is not None))
               if given]
    if ignored:  # the scenario's own base_step:, algorithm: and outputs: sections say these
        print(f"cranesim: warning: {', '.join(ignored)} do(es) not apply to a scenario run; set them in "
              f"{path} (base_step:, algorithm:, outputs:)", file=sys.stderr)
    result = scenario.run(out_dir, stop_time=stop, overrides=overrides, progress=progress,
                          isolate=getattr(args, "isolate", False), direct=getattr(args, "direct", False),
                          realtime=realtime_from_args(args), start_time=getattr(args, "start_time", None),
                          step_timeout=getattr(args, "step_timeout", None),
                          codegen=not getattr(args, "no_codegen", False),
                          dump_generated=getattr(args, "dump_generated", None))
    code = report_run(result)
    for name, value in result.kpis.items():
        print(f"  {name:<32} {value:10.4g}")
    for name, reason in result.summary.get("kpis_not_evaluated", {}).items():
        print(f"  {name:<32} not evaluated ({reason})")
    failed = [a for a in result.assertions if a["passed"] is False]
    skipped = [a for a in result.assertions if a["passed"] is None]
    for a in result.assertions:
        mark = {True: "ok  ", False: "FAIL", None: "skip"}[a["passed"]]
        detail = a.get("reason") or ", ".join(f"{k}={v:.4g}" for k, v in a.get("values", {}).items())
        print(f"  [{mark}] {a['assert']}  ({detail})")
    if skipped:
        print(f"cranesim: {len(skipped)} assertion(s) skipped: the run does not reach their KPI window; "
              f"the exit code judges the {len(result.assertions) - len(skipped)} evaluated", file=sys.stderr)
    if code == 0 and failed:
        print(f"cranesim: {len(failed)} assertion(s) failed", file=sys.stderr)
        return 1
    return code
