"""``cranesim sweep``: many runs of one scenario, over sea states, seeds and settings, and the
operability table they make.

    cranesim sweep SWEEP.yaml [--out DIR] [--workers N] [--scheduler tcp://host:port] [--dask-local]
                              [--quiet] [--dry-run]

The sweep file's form is in :mod:`orchestrator.sweeps.spec`. Cases run on a local process pool
(a fresh spawned process per case) by default, on a Dask cluster with ``--scheduler`` (workers
must see the same files at the same paths: a shared filesystem, and cranesim installed), or on
a Dask LocalCluster with ``--dask-local``. Results go to ``DIR`` (default
``results/<sweep name>/``): ``cases/<case id>/`` per case, ``sweep.csv``, and with criteria
``operability.csv`` and ``operability.png``. Running the same command again runs only the
cases not finished (completed with the same parameters, stop time and scenario).

Python API::

    from orchestrator.sweeps.sweep import run_sweep
    report = run_sweep("scenarios/sweeps/operability.yaml", out_dir="out/operability", workers=2)
    report.count("completed"), report.csv, report.table.cell(x=8.0, y=2.0, compare=2).fraction
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from orchestrator.errors import InputError
from orchestrator.sweeps.operability import (
    OperabilityTable,
    criteria_met,
    missing_kpis,
    operability_table,
    read_sweep_csv,
)
from orchestrator.sweeps.run import (
    Backend,
    CaseOutcome,
    DaskBackend,
    ProcessPoolBackend,
    SweepReport,
    run_cases,
)
from orchestrator.sweeps.spec import SweepSpec, check_against_system, load_sweep

__all__ = ["SweepReport", "default_workers", "load_sweep", "make_backend", "read_sweep_csv", "run_sweep"]


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def make_backend(workers: int | None = None, scheduler: str | None = None, dask_local: bool = False) -> Backend:
    """The local process pool, a Dask cluster at ``scheduler``, or a Dask LocalCluster."""
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}", place="command line", expected="a number of workers >= 1")
    if scheduler is not None and dask_local:
        raise InputError("--scheduler and --dask-local both given", place="command line",
                         expected="one of them: a running cluster's address, or a LocalCluster started here")
    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers does not apply with --scheduler", place="command line",
                             expected="the cluster's workers run the cases; start as many as you want there")
        return DaskBackend(scheduler=scheduler)
    if dask_local:
        return DaskBackend(local_workers=workers or default_workers())
    return ProcessPoolBackend(workers or default_workers())


def run_sweep(sweep: str | Path | SweepSpec, out_dir: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, dask_local: bool = False, backend: Backend | None = None,
              progress: bool = False, log: Callable[[str], None] = print) -> SweepReport:
    """Run a sweep (resuming), write ``sweep.csv`` and, with criteria, the operability table.

    ``backend`` overrides ``workers``/``scheduler``/``dask_local`` (and is not closed here)."""
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    check_against_system(spec)
    out = Path(out_dir) if out_dir is not None else Path("results") / spec.name
    cases = spec.lazy_cases()  # made as they are sent to the workers (orchestrator.sweeps.cases)
    judge: Callable[[CaseOutcome], bool | None] | None = None
    if spec.criteria:
        def judge(o: CaseOutcome) -> bool | None:
            return criteria_met(spec.criteria, o.status, o.kpis)

    own = backend is None
    backend = backend or make_backend(workers, scheduler, dask_local)
    try:
        if getattr(backend, "multi_threaded", None):
            log("warning: Dask workers with more than one thread run several cases in one process, where "
                "PythonFMU units share an interpreter; start the workers with --nthreads 1")
        started = time.perf_counter()
        report = run_cases(spec, cases, out, backend, judge, progress, log)
        report.wall_time_s = time.perf_counter() - started
    finally:
        if own:
            backend.close()
    if spec.criteria:
        _tables(spec, report, log)
    return report


def _tables(spec: SweepSpec, report: SweepReport, log: Callable[[str], None]) -> None:
    from orchestrator.sweeps.run import CsvTable

    _, rows = CsvTable(report.csv, spec, report.cases, None).rows(report.outcomes)
    for name, n in missing_kpis(spec.criteria, rows).items():
        reasons = [o.not_evaluated[name] for o in report.outcomes.values() if name in o.not_evaluated]
        if reasons:
            log(f"warning: KPI {name} was not evaluated in {len(reasons)} completed case(s) ({reasons[0]}); "
                "they are not judged")
        if n > len(reasons):
            log(f"warning: KPI {name} is missing in {n - len(reasons)} completed case(s): the system has no signal "
                "for it; they are not judged")
    if spec.operability is None:
        return
    table: OperabilityTable = operability_table(rows, spec.criteria, spec.operability)
    report.table = table
    report.files.append(table.write_csv(report.out_dir / "operability.csv"))
    report.files.append(table.heatmap(report.out_dir / "operability.png", spec.name, _labels(spec)))


def _labels(spec: SweepSpec) -> dict[str, str]:
    """The heat map's axis names with their units, from the scenario's system."""
    from orchestrator.scenario.scenario import Scenario
    from orchestrator.sweeps.operability import axis_labels

    try:
        system = Scenario.load(spec.scenario).simulation().system
    except InputError:  # checked before the cases ran; a label is not worth failing the table for
        return {}
    names = [n for n in (spec.operability.x, spec.operability.y) if n]
    return axis_labels(system, names)
