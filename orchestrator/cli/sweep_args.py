"""``cranesim sweep``: its options and the report it prints (docs/architecture.md, "Layers")."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from orchestrator.sweeps.run import CaseOutcome, describe
from orchestrator.sweeps.spec import check_against_system, load_sweep
from orchestrator.sweeps.sweep import run_sweep


def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``cranesim sweep`` on the CLI's subparsers."""
    p = subparsers.add_parser("sweep", help="run a scenario over a grid/random/Latin-hypercube of parameters and "
                                            "seeds; operability tables")
    p.add_argument("target", metavar="SWEEP.yaml")
    p.add_argument("--out", help="results folder (default results/<sweep name>/; the same folder resumes)")
    p.add_argument("--workers", type=int, help="parallel cases (default: the CPUs available)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the cases on this Dask cluster")
    where.add_argument("--dask-local", action="store_true", help="start a Dask LocalCluster of --workers workers")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true", help="list the cases and exit")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    """``cranesim sweep``: 0 when every case completed, 1 when some did not, 130 when interrupted."""
    spec = load_sweep(args.target)
    if getattr(args, "dry_run", False):
        check_against_system(spec)
        for case in spec.lazy_cases():
            print(f"{case.index:6d}  {case.id}  " + ", ".join(f"{k}={v}" for k, v in case.parameters.items()))
        print(f"{spec.case_count()} cases")
        return 0
    progress = sys.stderr.isatty() and not args.quiet
    report = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local,
                       progress=progress)
    outcomes = [report.outcomes[i] for i in sorted(report.outcomes)]
    bad = [o for o in outcomes if not o.ok]
    # counted as sweep.csv lists them: a case never handed out is pending there too
    unlisted = report.pending - sum(1 for o in outcomes if o.status == "pending")
    listed = outcomes + [CaseOutcome("", -1, "pending")] * unlisted
    print(f"{'interrupted' if report.interrupted else 'done'}: {describe(listed) or 'no cases'}"
          + (f" ({report.skipped} finished earlier)" if report.skipped else "")
          + f" in {report.wall_time_s:.1f} s; table in {report.csv}")
    for o in bad[:10]:
        print(f"  {o.case_id}: {o.status}: {o.error}")
    if len(bad) > 10:
        print(f"  ... and {len(bad) - 10} more (see {report.csv})")
    if report.interrupted:
        print(f"cranesim: sweep interrupted by {report.stop_reason} with {report.pending} case(s) pending and "
              f"{report.count('interrupted')} interrupted (as in sweep.csv); run the same command again to resume",
              file=sys.stderr)
    if report.table is not None:
        print(report.table.to_text())
        print("operability: " + ", ".join(str(f) for f in report.files))
    return report.exit_code
