"""Running a sweep's cases through a ``concurrent.futures.Executor``, with resume and crash recovery.

A case runs in a worker (a fresh spawned process per case on the local pool, a Dask worker on a
cluster) and writes its own folder ``cases/<id>/`` (results.csv, summary.json). The parent keeps
the table: ``sweep.csv``. Whatever happens to one case (an exception, a failed run, its process
dying) is that case's status; the other cases go on.

This module imports nothing heavy at the top: a spawned worker imports it before its
initializer runs, and numerical libraries must not be loaded before the initializer has
limited their threads.
"""

from __future__ import annotations

import csv
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from orchestrator.errors import CranesimError, InputError

if TYPE_CHECKING:
    from orchestrator.sweeps.spec import Case, SweepSpec

STATUSES = ("completed", "failed", "interrupted", "error", "crashed", "pending")
STARTED_MARKER = ".started"
STOP_FILE = ".stopping"
CASES_FOLDER = "cases"
# A case whose pool broke before it had even started is resubmitted this many times before it is
# run alone (it might be what breaks the pool, e.g. a crash while the worker starts).
MAX_UNSTARTED_RETRIES = 2
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs to run one case (picklable, paths absolute)."""

    case_id: str
    index: int
    scenario: str
    folder: str
    overrides: dict[str, Any]
    stop_time: float | None
    plots: bool
    fingerprint: dict[str, Any]
    stop_file: str | None = None  # exists while the sweep is being stopped: cases not started stay so


@dataclass
class CaseOutcome:
    case_id: str
    index: int
    status: str
    error: str | None = None
    kpis: dict[str, float] = field(default_factory=dict)
    wall_time_s: float | None = None
    cpu_time_s: float | None = None  # this process's CPU time for the case: wall >> CPU means a crowded machine
    ran: bool = True  # False: finished in an earlier run of the sweep, read back from its folder
    not_evaluated: dict[str, str] = field(default_factory=dict)  # KPI -> why (its window lies beyond the run)

    @property
    def ok(self) -> bool:
        return self.status == "completed"


# ---------------------------------------------------------------------------- the worker side
def worker_init(parent_pid: int | None = None) -> None:
    """Initializer of the local pool's processes."""
    from orchestrator.slaves.lifeline import die_with_parent

    # a worker left behind by a killed sweep would finish its case into a folder a resumed
    # sweep may be running again
    die_with_parent(parent_pid)
    # One case per core: BLAS/OpenMP threads inside a case would oversubscribe the cores the pool
    # already fills (setdefault: the user's own setting wins).
    for name in _THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    # Ctrl-C on a terminal reaches every process of the group. A running case catches it itself
    # (it stops with an 'interrupted' summary, results kept); outside a run, a worker ignores it
    # instead of printing a KeyboardInterrupt traceback, and the parent winds the sweep down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_case(task: CaseTask) -> CaseOutcome:
    """Run one case in this process and leave its folder complete; never raises for the case's
    own problems (they become its status)."""
    if task.stop_file and os.path.exists(task.stop_file):
        return CaseOutcome(task.case_id, task.index, "pending", "not started: the sweep was stopped")
    from orchestrator.scenario import outdir

    folder = Path(task.folder)
    try:
        outdir.claim(folder)  # one process per case folder: another run of the same case leaves it alone
    except InputError as exc:
        return CaseOutcome(task.case_id, task.index, "error", exc.message)
    try:
        return _run_claimed_case(task, folder)
    finally:
        outdir.release(folder)


def _run_claimed_case(task: CaseTask, folder: Path) -> CaseOutcome:
    started, cpu_started = time.perf_counter(), time.process_time()
    # A summary from an earlier attempt must not outlive this one if this process dies.
    (folder / "summary.json").unlink(missing_ok=True)
    marker = folder / STARTED_MARKER
    marker.write_text(str(os.getpid()), encoding="utf-8")
    summary: dict[str, Any]
    try:
        from orchestrator.scenario.scenario import Scenario

        scenario = Scenario.load(task.scenario)
        result, _, _ = scenario.run(folder, stop_time=task.stop_time, overrides=task.overrides, plots=task.plots)
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        status, error = result.status, _run_error(summary.get("error"))
    except CranesimError as exc:
        status, error, summary = "error", str(exc), {}
    except Exception as exc:  # noqa: BLE001 - any failure of this case is this case's result
        import traceback

        (folder / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
        status, error, summary = "error", f"{type(exc).__name__}: {exc} (traceback in error.txt)", {}
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu_started
    if status == "error":
        summary = {"status": "error", "error": {"message": error}, "kpis": {}}
    summary["sweep_case"] = {"id": task.case_id, "index": task.index, "fingerprint": task.fingerprint,
                             "case_wall_time_s": wall, "case_cpu_time_s": cpu}
    _write_summary(folder, summary)
    marker.unlink(missing_ok=True)
    # KPIs of a run that stopped early cover part of the window only: they stay in the case's
    # summary.json, not in the sweep's table, where they would pass for results.
    kpis = dict(summary.get("kpis") or {}) if status == "completed" else {}
    return CaseOutcome(task.case_id, task.index, status, error, kpis, wall, cpu,
                       not_evaluated=dict(summary.get("kpis_not_evaluated") or {}))


def _run_error(err: dict | None) -> str | None:
    if not err:
        return None
    where = ", ".join(f"{k}={err[k]}" for k in ("instance", "variable", "time") if err.get(k) is not None)
    return str(err.get("message")) + (f" ({where})" if where else "")


def _write_summary(folder: Path, summary: dict[str, Any]) -> None:
    from orchestrator.scenario.simulation import write_summary

    write_summary(folder, summary)


def _isolated_entry(task: CaseTask, conn: Any, parent_pid: int | None = None) -> None:
    worker_init(parent_pid)
    conn.send(run_case(task))
    conn.close()


def run_isolated(task: CaseTask) -> CaseOutcome:
    """Run one case alone in a fresh spawned process; if the process dies, say how."""
    ctx = multiprocessing.get_context("spawn")
    receiver, sender = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_isolated_entry, args=(task, sender, os.getpid()), name=f"cranesim-case-{task.index}")
    proc.start()
    sender.close()
    try:
        outcome = receiver.recv()
    except EOFError:
        outcome = None
    except KeyboardInterrupt:
        proc.terminate()  # SIGTERM: the case stops at its next step with an 'interrupted' summary
        raise
    finally:
        receiver.close()
        proc.join(timeout=30)
        if proc.is_alive():
            proc.kill()
            proc.join()
    if outcome is not None:
        return outcome
    return crashed(task, f"the case's process died ({_exit_description(proc.exitcode)})")


def _exit_description(code: int | None) -> str:
    if code is None:
        return "exit code unknown"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        hint = ", out of memory?" if -code == signal.SIGKILL else ""
        return f"killed by {name}{hint}"
    return f"exit code {code}"


def crashed(task: CaseTask, message: str) -> CaseOutcome:
    """Record a case whose worker could not report: its folder says so (resume will retry it)."""
    folder = Path(task.folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _write_summary(folder, {"status": "crashed", "error": {"message": message}, "kpis": {},
                                "sweep_case": {"id": task.case_id, "index": task.index,
                                               "fingerprint": task.fingerprint}})
        (folder / STARTED_MARKER).unlink(missing_ok=True)
    except OSError:  # a remote worker's folder may not be reachable from here
        pass
    return CaseOutcome(task.case_id, task.index, "crashed", message)


# ---------------------------------------------------------------------------- backends
class Backend:
    """Where cases run: makes executors and says how to read what comes back."""

    description = "executor"
    #: the pool reports a dead worker as BrokenProcessPool: suspects are re-run alone
    recovers_broken_pool = False

    def executor(self) -> Executor:
        raise NotImplementedError

    def release(self, executor: Executor, interrupted: bool) -> None:
        executor.shutdown(wait=not interrupted, cancel_futures=True)

    def close(self) -> None:
        pass


class ProcessPoolBackend(Backend):
    """Local process pool: spawned processes, a fresh one per case (no state carries over from
    one case to the next: PythonFMU units live in the worker's interpreter)."""

    recovers_broken_pool = True

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.description = f"a local process pool of {workers} worker{'s' if workers != 1 else ''}"

    def executor(self) -> Executor:
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=worker_init, initargs=(os.getpid(),), max_tasks_per_child=1)

    def release(self, executor: Executor, interrupted: bool) -> None:
        if interrupted:
            # SIGTERM makes a running case stop at its next step and write an 'interrupted'
            # summary, as `cranesim run` does; without it the pool would wait for every running case.
            for proc in list((getattr(executor, "_processes", None) or {}).values()):
                try:
                    proc.terminate()
                except (OSError, AttributeError):
                    pass
        executor.shutdown(wait=True, cancel_futures=True)


class DaskBackend(Backend):
    """A Dask distributed cluster: the one at ``scheduler``, or a LocalCluster started here."""

    def __init__(self, scheduler: str | None = None, local_workers: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("Dask distributed is not installed", place="--scheduler/--dask-local",
                             expected="pip install 'cranesim[dask]' (or run without --scheduler/--dask-local)") \
                from None
        self.cluster = None
        if scheduler is None:
            import logging

            # One thread per worker process: PythonFMU units run in the worker's interpreter and the
            # master is written for one simulation per process. Logs stay quiet: a worker that dies
            # is reported as its case's error, in sweep.csv.
            self.cluster = LocalCluster(n_workers=local_workers or 1, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.CRITICAL,
                                        env={k: os.environ.get(k, "1") for k in _THREAD_VARIABLES})
            self.client = Client(self.cluster)
            # distributed's own watch of its parent is a thread: a case holding the GIL in C starves it
            from orchestrator.sweeps.dask_plugin import DieWithSweep

            self.client.register_plugin(DieWithSweep(os.getpid()), name="cranesim-die-with-sweep")
            self.description = f"a Dask LocalCluster of {local_workers or 1} workers"
        else:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}", place="--scheduler",
                                 expected="the address of a running scheduler, e.g. tcp://host:8786") from None
            self.description = f"the Dask cluster at {scheduler}"
        self.multi_threaded = sorted(w for w, n in self.client.nthreads().items() if n > 1)

    def executor(self) -> Executor:
        return self.client.get_executor(pure=False)

    def release(self, executor: Executor, interrupted: bool) -> None:
        executor.shutdown(wait=not interrupted)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


# ---------------------------------------------------------------------------- the parent side
@dataclass
class SweepReport:
    spec: SweepSpec
    out_dir: Path
    cases: Sequence[Case]  # a CaseList: each case made when read (orchestrator.sweeps.cases)
    outcomes: dict[int, CaseOutcome]
    interrupted: bool = False
    stop_reason: str | None = None
    wall_time_s: float = 0.0
    table: Any = None  # the OperabilityTable, when the sweep has operability
    files: list[Path] = field(default_factory=list)  # operability.csv, operability.png

    @property
    def csv(self) -> Path:
        return self.out_dir / "sweep.csv"

    def count(self, status: str) -> int:
        return sum(1 for o in self.outcomes.values() if o.status == status)

    @property
    def ran(self) -> int:
        return sum(1 for o in self.outcomes.values() if o.ran)

    @property
    def skipped(self) -> int:
        return sum(1 for o in self.outcomes.values() if not o.ran)

    @property
    def pending(self) -> int:
        """Cases sweep.csv lists as pending: never handed out, or handed out and not begun."""
        # every case has an index in range(len(cases)); counted from the outcomes, not the cases
        return len(self.cases) - sum(1 for o in self.outcomes.values() if o.status != "pending")

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 0 if all(o.ok for o in self.outcomes.values()) and len(self.outcomes) == len(self.cases) else 1


def scenario_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def make_tasks(spec: SweepSpec, cases: Iterable[Case], out_dir: Path) -> Iterator[CaseTask]:
    """One task per case, made as the cases are read."""
    digest = scenario_digest(spec.scenario)
    # resolved once: resolving per case cost 0.2 ms each, 20 s for a sweep of 10^5 cases
    scenario = str(spec.scenario.resolve())
    cases_dir = str((out_dir / CASES_FOLDER).resolve())
    stop_file = str((out_dir / STOP_FILE).resolve())
    for case in cases:
        overrides = {**spec.parameters, **case.parameters}
        # What makes a finished case the same case: its values, its stop time, its scenario's text.
        fingerprint = json.loads(json.dumps({"parameters": overrides, "stop_time": spec.stop_time,
                                             "scenario_sha256": digest}, sort_keys=True))
        yield CaseTask(case.id, case.index, scenario, os.path.join(cases_dir, case.id), overrides,
                       spec.stop_time, spec.plots, fingerprint, stop_file)


def finished_outcome(task: CaseTask) -> CaseOutcome | None:
    """The outcome recorded in the case's folder when it completed with the same fingerprint."""
    path = Path(task.folder) / "summary.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    info = summary.get("sweep_case") if isinstance(summary, dict) else None
    if summary.get("status") != "completed" or not isinstance(info, dict) or \
            info.get("fingerprint") != task.fingerprint:
        return None
    return CaseOutcome(task.case_id, task.index, "completed", None, dict(summary.get("kpis") or {}),
                       info.get("case_wall_time_s"), info.get("case_cpu_time_s"), ran=False,
                       not_evaluated=dict(summary.get("kpis_not_evaluated") or {}))


# Cases handed to the executor ahead of the running ones: enough to keep every worker busy, few
# enough that a sweep of 10^6 cases never holds 10^6 futures (cases are made as they are sent).
SUBMIT_WINDOW = 256


def drive(tasks: Iterable[CaseTask], backend: Backend, on_done: Callable[[CaseOutcome], None],
          window: int = SUBMIT_WINDOW) -> None:
    """Run ``tasks`` on ``backend``, read as they are sent, at most ``window`` waiting at a time;
    calls ``on_done`` once per task, in completion order.

    A local pool breaks as a whole when one of its processes dies: every case not finished by then
    fails with BrokenProcessPool, and nothing says which one died. Cases that had started are the
    suspects: each is run alone, where a death is that case's own. The others go to a fresh pool.
    """
    source = iter(tasks)
    again: list[CaseTask] = []  # from a broken pool: sent before the rest
    unstarted_retries: dict[int, int] = {}
    exhausted = False

    def next_task() -> CaseTask | None:
        nonlocal exhausted
        if again:
            return again.pop(0)
        task = next(source, None)
        exhausted = task is None
        return task

    while not (exhausted and not again):
        executor = backend.executor()
        futures: dict[Future, CaseTask] = {}
        waiting: set[Future] = set()
        broken: list[CaseTask] = []
        delivered: set[Future] = set()
        interrupted = False

        refused = False

        try:
            refused = _fill(executor, futures, waiting, window, next_task, again)
            while waiting:
                done, _ = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in done:
                    waiting.discard(fut)
                    task = futures[fut]
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        broken.append(task)
                        continue
                    except CancelledError:
                        outcome = crashed(task, "cancelled by the executor")
                    except Exception as exc:  # noqa: BLE001 - e.g. Dask's KilledWorker: the case's worker died
                        outcome = crashed(task, f"{type(exc).__name__}: {exc}")
                    delivered.add(fut)
                    on_done(outcome)
                if not (broken or refused):  # after a break nothing more goes to this executor
                    refused = _fill(executor, futures, waiting, window, next_task, again)
        except KeyboardInterrupt:
            interrupted = True
            # Cases already handed to a worker but not begun must not begin now: a fresh process
            # per case means the pool starts new ones while it winds down.
            for stop_file in {t.stop_file for t in futures.values() if t.stop_file}:
                Path(stop_file).touch()
            backend.release(executor, interrupted=True)
            # The running cases stopped early and reported 'interrupted': keep what they said.
            for fut in futures:
                if fut not in delivered and fut.done() and not fut.cancelled() and fut.exception() is None:
                    on_done(fut.result())
            raise
        finally:
            if not interrupted:
                backend.release(executor, interrupted=False)
        requeue = []
        for task in sorted(broken, key=lambda t: t.index):
            started = (Path(task.folder) / STARTED_MARKER).exists()
            tries = unstarted_retries.get(task.index, 0)
            if started or tries >= MAX_UNSTARTED_RETRIES or not backend.recovers_broken_pool:
                on_done(run_isolated(task) if backend.recovers_broken_pool else
                        crashed(task, "the worker pool broke"))
            else:
                unstarted_retries[task.index] = tries + 1
                requeue.append(task)
        again[:0] = requeue


def _fill(executor: Executor, futures: dict[Future, CaseTask], waiting: set[Future], window: int,
          next_task: Callable[[], CaseTask | None], again: list[CaseTask]) -> bool:
    """Send tasks until ``window`` wait; True when the executor refused one (a broken pool)."""
    while len(waiting) < window:
        task = next_task()
        if task is None:
            return False
        (Path(task.folder) / STARTED_MARKER).unlink(missing_ok=True)
        try:
            fut = executor.submit(run_case, task)
        except BrokenProcessPool:  # broke while we were still submitting: this one never started
            again.insert(0, task)
            return True
        futures[fut] = task
        waiting.add(fut)
    return False


class CsvTable:
    """``sweep.csv``: one row per case (case id, parameters, KPIs, criteria, status, error, wall time)."""

    def __init__(self, path: Path, spec: SweepSpec, cases: Sequence[Case],
                 criteria_met: Callable[[CaseOutcome], bool | None] | None) -> None:
        self.path = path
        self.spec = spec
        self.cases = cases
        self.criteria_met = criteria_met
        self._last_write = 0.0
        self._write_cost = 0.0

    def rows(self, outcomes: dict[int, CaseOutcome]) -> tuple[list[str], list[dict[str, Any]]]:
        header, rows = self.iter_rows(outcomes)
        return header, list(rows)

    def iter_rows(self, outcomes: dict[int, CaseOutcome]) -> tuple[list[str], Iterator[dict[str, Any]]]:
        """The header and the rows, each made as it is read (a sweep of 10^6 cases)."""
        from orchestrator.crane.kpis import KPI_NAMES

        params = self.spec.swept_parameters
        present = {k for o in outcomes.values() for k in o.kpis}
        kpis = [k for k in KPI_NAMES if k in present] + sorted(present - set(KPI_NAMES))
        header = ["case", "index", *params, *kpis] + (["criteria_met"] if self.criteria_met else []) + \
            ["status", "error", "wall_time_s"]

        def rows() -> Iterator[dict[str, Any]]:
            for case in self.cases:
                o = outcomes.get(case.index)
                row: dict[str, Any] = {"case": case.id, "index": case.index, **case.parameters}
                if o is None:
                    row["status"] = "pending"
                else:
                    row.update(o.kpis)
                    row.update(status=o.status, error=o.error or "", wall_time_s=o.wall_time_s)
                    if self.criteria_met:
                        row["criteria_met"] = self.criteria_met(o)
                yield row

        return header, rows()

    def write(self, outcomes: dict[int, CaseOutcome], force: bool = True) -> None:
        now = time.monotonic()
        # Rewritten whole, so throttled: a per-case rewrite would cost O(cases^2) on big sweeps,
        # and a write of 10^6 rows takes seconds itself (never more than a tenth of the time).
        if not force and now - self._last_write < max(2.0, 10 * self._write_cost):
            return
        header, rows = self.iter_rows(outcomes)
        tmp = self.path.with_suffix(".csv.partial")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
            w.writeheader()
            for row in rows:
                w.writerow({k: _cell(v) for k, v in row.items()})
        tmp.replace(self.path)
        self._last_write = time.monotonic()
        self._write_cost = self._last_write - now


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return value


class Progress:
    """A bar over cases on a terminal: done/total, failures, elapsed and remaining time."""

    def __init__(self, total: int, stream: TextIO = sys.stderr) -> None:
        self.total = total
        self.stream = stream
        self.done = 0
        self.bad = 0
        self.started = time.monotonic()

    def update(self, outcome: CaseOutcome) -> None:
        self.done += 1
        self.bad += not outcome.ok
        elapsed = time.monotonic() - self.started
        left = elapsed / self.done * (self.total - self.done)
        bar = "#" * int(30 * self.done / self.total) if self.total else ""
        self.stream.write(f"\r[{bar:<30}] {self.done}/{self.total} cases  {self.bad} not completed  "
                          f"elapsed {_clock(elapsed)}  left ~{_clock(left)} ")
        self.stream.flush()

    def finish(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def run_cases(spec: SweepSpec, cases: list[Case], out_dir: Path, backend: Backend,
              criteria_met: Callable[[CaseOutcome], bool | None] | None = None, progress: bool = False,
              log: Callable[[str], None] = print) -> SweepReport:
    """Run every case not finished yet, write ``sweep.csv`` as cases finish; returns the report."""
    from orchestrator.scenario import outdir

    outdir.claim(out_dir)  # one sweep per folder: a second one (a resume started too early) exits 2
    try:
        return _run_cases(spec, cases, out_dir, backend, criteria_met, progress, log)
    finally:
        outdir.release(out_dir)


def _run_cases(spec: SweepSpec, cases: list[Case], out_dir: Path, backend: Backend,
               criteria_met: Callable[[CaseOutcome], bool | None] | None, progress: bool,
               log: Callable[[str], None]) -> SweepReport:
    (out_dir / STOP_FILE).unlink(missing_ok=True)
    tasks = make_tasks(spec, cases, out_dir)
    outcomes: dict[int, CaseOutcome] = {}
    todo: Iterable[CaseTask]
    if len(cases) <= LAZY_FROM:
        todo = []
        for task in tasks:
            done = finished_outcome(task)
            if done is not None:
                outcomes[task.index] = done
            else:
                todo.append(task)
        log(f"sweep {spec.name}: {len(cases)} cases" + (f", {len(outcomes)} finished earlier" if outcomes else "")
            + (f"; running {len(todo)} on {backend.description}" if todo else "; nothing to run"))
        to_run = len(todo)
    else:
        # made and checked for an earlier finish as they are sent: the first case starts at once
        todo = _unfinished(tasks, outcomes)
        log(f"sweep {spec.name}: {len(cases)} cases, made as they run (those finished earlier are skipped); "
            f"running on {backend.description}")
        to_run = len(cases)
    table = CsvTable(out_dir / "sweep.csv", spec, cases, criteria_met)
    table._last_write = time.monotonic()  # the first throttled write waits too
    report = SweepReport(spec, out_dir, cases, outcomes)
    bar = Progress(to_run) if progress and to_run else None

    def on_done(outcome: CaseOutcome) -> None:
        outcomes[outcome.index] = outcome
        if bar is not None:
            bar.update(outcome)
        table.write(outcomes, force=False)

    stop = _StopOnSignal()
    try:
        stop.install()
        drive(todo, backend, on_done)
    except KeyboardInterrupt:
        report.interrupted = True
        report.stop_reason = stop.reason or "SIGINT (Ctrl-C)"
    finally:
        stop.restore()
        (out_dir / STOP_FILE).unlink(missing_ok=True)
        if bar is not None:
            bar.finish()
        table.write(outcomes)
    return report


# Sweeps of more cases than this are made as they run: no up-front count of those finished earlier.
LAZY_FROM = 10_000


def _unfinished(tasks: Iterable[CaseTask], outcomes: dict[int, CaseOutcome]) -> Iterator[CaseTask]:
    """The tasks not finished earlier, read lazily; the finished ones go into ``outcomes``."""
    for task in tasks:
        done = finished_outcome(task)
        if done is not None:
            outcomes[task.index] = done
        else:
            yield task


class _StopOnSignal:
    """SIGINT and SIGTERM wind the sweep down: running cases stop with an 'interrupted' summary,
    sweep.csv is written, and the same command resumes. Without a SIGTERM handler a supervisor's
    kill would leave the workers running their cases to the end, orphaned."""

    NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}

    def __init__(self) -> None:
        self.reason: str | None = None
        self.previous: dict[int, Any] = {}

    def __call__(self, signum: int, frame: Any) -> None:
        if self.reason is None:  # a second signal must not break the winding down
            self.reason = self.NAMES.get(signum, str(signum))
            raise KeyboardInterrupt(self.reason)

    def install(self) -> None:
        for sig in self.NAMES:
            try:
                self.previous[sig] = signal.signal(sig, self)
            except ValueError:  # not the main thread: whoever runs us handles signals
                pass

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


def describe(outcomes: Iterable[CaseOutcome]) -> str:
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.status] = counts.get(o.status, 0) + 1
    return ", ".join(f"{counts[s]} {s}" for s in STATUSES if counts.get(s))
