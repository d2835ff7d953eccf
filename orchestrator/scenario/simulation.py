"""The Python API: load a system, run it, get results and a summary.

    from orchestrator.scenario.simulation import Simulation
    result = Simulation.from_ssd("scenarios/systems/ideal/SystemStructure.ssd").run(stop_time=2, out_dir="out")
    result.arrays["crane.load.z"], result.kpis, result.summary["real_time_factor"]

Whatever ends a run (its stop time, a unit's error, a NaN, Ctrl-C, SIGTERM), the results
recorded so far stay on disk and ``summary.json`` says why it ended.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import platform
import threading
import time as _time
import traceback
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator import __version__
from orchestrator.engine.capabilities import steps_variably
from orchestrator.engine.interrupts import EXIT_INTERRUPTED, StopHandlers
from orchestrator.engine.master import (
    EccoAlgorithm,
    Execution,
    GaussSeidelAlgorithm,
    JacobiAlgorithm,
    Manipulator,
    Observer,
    SlaveFactory,
)
from orchestrator.engine.watchdog import Watchdog
from orchestrator.errors import InputError, SimulationError
from orchestrator.model.system import LoadedSystem, load_system
from orchestrator.observers.recording import CsvRecorder, MemoryRecorder

ALGORITHMS = ("jacobi", "gauss-seidel", "ecco")


class RunResult:
    """What a run gives back, from :meth:`Simulation.run` and from ``Scenario.run``
    (docs/architecture.md, "Python API").

    ``arrays`` maps ``time`` and each recorded ``instance.variable`` to a numpy array (read from
    the results folder's ``results.csv`` on first use when the run kept nothing in memory);
    ``kpis`` the key performance indicators (over the scenario's windows, or over the whole run
    for a plain system run); ``assertions`` the scenario's assertions judged; ``summary`` what
    ``summary.json`` holds. ``to_pandas()`` gives the arrays as a DataFrame indexed by time.
    ``summary_written`` is False when not even a short ``summary.json`` fitted on the disk.

    A scenario run's result still unpacks as the older ``(result, kpis, assertions)`` tuple.
    """

    def __init__(self, status: str, summary: dict[str, Any], out_dir: Path | None,
                 arrays: dict[str, np.ndarray] | None = None, kpis: dict[str, float] | None = None,
                 assertions: list[dict[str, Any]] | None = None, load_mass: float | None = None) -> None:
        self.status = status
        self.summary = summary
        self.out_dir = out_dir
        self._arrays = arrays if arrays else None
        self._kpis = kpis
        self.assertions: list[dict[str, Any]] = list(assertions or [])
        self._load_mass = load_mass
        self.summary_written = True

    @property
    def ok(self) -> bool:
        return self.status == "completed"

    @property
    def passed(self) -> bool:
        """The run completed and no assertion that was evaluated failed (skipped ones do not count)."""
        return self.ok and not any(a.get("passed") is False for a in self.assertions)

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        if self._arrays is None:
            csv = self.out_dir / "results.csv" if self.out_dir is not None else None
            if csv is not None and csv.is_file():
                from orchestrator.observers.recording import read_csv

                self._arrays = read_csv(csv)
            else:
                self._arrays = {}
        return self._arrays

    @arrays.setter
    def arrays(self, value: dict[str, np.ndarray]) -> None:
        self._arrays = value

    @property
    def kpis(self) -> dict[str, float]:
        if self._kpis is None:
            from orchestrator.crane.kpis import compute_kpis

            self._kpis = compute_kpis(self.arrays, (self.summary.get("start_time") or 0.0, None), self._load_mass)
            residual = self.summary.get("worst_bond_energy_residual_J")
            if residual is not None:
                self._kpis["worst_bond_energy_residual_J"] = residual
        return self._kpis

    def to_pandas(self) -> Any:  # a pandas.DataFrame: pandas is an optional extra, not imported for the hint
        """The recorded arrays as a ``pandas.DataFrame`` indexed by ``time`` (``pip install cranesim[pandas]``)."""
        try:
            import pandas as pd
        except ImportError:
            raise InputError("to_pandas() needs pandas, which is not installed",
                             expected="pip install 'cranesim[pandas]' (or pip install pandas)") from None
        arrays = dict(self.arrays)
        time = arrays.pop("time", None)
        return pd.DataFrame(arrays, index=pd.Index(time, name="time") if time is not None else None)

    def __iter__(self) -> Iterator[Any]:  # the (result, kpis, assertions) tuple scenario runs returned
        return iter((self, self.kpis, self.assertions))

    def __getitem__(self, index: int) -> Any:
        return (self, self.kpis, self.assertions)[index]

    def __repr__(self) -> str:
        return f"RunResult(status={self.status!r}, out_dir={self.out_dir!r}, kpis={len(self.kpis)})"


def _sha256(path: Path) -> str:
    """The file's SHA-256, read once per file and version (10,000 instances of one FMU in a summary)."""
    try:
        stat = os.stat(path)
    except OSError:
        return _sha256_uncached(path)
    return _sha256_of(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=256)
def _sha256_of(path: str, mtime_ns: int, size: int) -> str:
    return _sha256_uncached(Path(path))


def _sha256_uncached(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


class Simulation:
    """A checked system plus how to run it (algorithm, step sizes)."""

    def __init__(self, system: LoadedSystem, algorithm: str = "jacobi", extrapolate: bool = False,
                 isolate: bool = False, direct: bool = False, ecco: dict[str, float] | None = None,
                 step_timeout: float | None = None, codegen: bool = True,
                 dump_generated: str | Path | None = None, slave_factory: SlaveFactory | None = None) -> None:
        """``codegen`` False runs the engine's plain interpreted path instead of its generated
        code (the same results bit for bit; ``cranesim run --no-codegen``); ``dump_generated``
        a folder that receives every generated function as a ``.py`` file (``--dump-generated``;
        docs/architecture.md#a-generated-phase); ``slave_factory`` slaves made by the caller
        (see Execution; the tests' MockSlave)."""
        if algorithm not in ALGORITHMS:
            raise InputError(f"unknown algorithm {algorithm!r}", expected="one of " + ", ".join(ALGORITHMS))
        if extrapolate and algorithm != "jacobi":
            raise InputError("input extrapolation is available with the jacobi algorithm only",
                             expected="--algorithm jacobi with --extrapolate")
        self.system = system
        self.algorithm = algorithm
        self.extrapolate = extrapolate
        self.isolate = isolate  # each FMU in its own process
        self.direct = direct  # PythonFMU units stepped as Python objects (the fast path)
        self.ecco = dict(ecco or {})  # EccoParameters fields; step limits default from the base step
        # seconds an isolated unit may take for one doStep before its process is killed
        self.step_timeout = step_timeout
        self.codegen = codegen
        self.dump_generated = dump_generated
        self.slave_factory = slave_factory

    @classmethod
    def from_ssd(cls, path: str | Path, parameters: dict[str, Any] | None = None, base_step: float | None = None,
                 step_sizes: dict[str, float] | None = None, algorithm: str | None = None,
                 extrapolate: bool = False, parameter_source: str = "--set", isolate: bool = False,
                 direct: bool = False, ecco: dict[str, float] | None = None,
                 parameter_origins: dict[str, tuple[str | None, int | None]] | None = None,
                 step_timeout: float | None = None, parameter_set: str | None = None, codegen: bool = True,
                 dump_generated: str | Path | None = None, slave_factory: SlaveFactory | None = None) -> Simulation:
        """Load and check the system at ``path`` with ``parameters`` (``{"crane.load.mass": 20000.0}``)
        on top of its own values; a wrong parameter is blamed on ``parameter_origins[name]``
        (file, line) when given, else on ``parameter_source``.

        ``parameter_set``: None reads several ParameterBindings of a component as SSP 1.0 does
        (all apply, later ones win); a name picks libcosim's named set, "" its default (each
        component's first binding). ``algorithm`` None: the one the file asks for (an OSP
        ``<Algorithm>``), else jacobi."""
        from orchestrator.crane.resolver import PROJECT_UNITS

        system = load_system(path, parameters, base_step=base_step, step_sizes=step_sizes,
                             override_source=parameter_source, override_origins=parameter_origins,
                             parameter_set=parameter_set, resolver=PROJECT_UNITS)
        from orchestrator.crane.holding import apply_holding_efforts

        apply_holding_efforts(system, set(parameters or {}))  # the same start equilibrium on every route
        chosen = algorithm or system.structure.algorithm or "jacobi"
        return cls(system, chosen, extrapolate, isolate, direct, {**system.structure.ecco, **(ecco or {})},
                   step_timeout, codegen, dump_generated, slave_factory)

    def _make_algorithm(self):
        if self.algorithm == "gauss-seidel":
            return GaussSeidelAlgorithm()
        if self.algorithm == "ecco":
            from orchestrator.engine.master import EccoParameters

            base = self.system.base_step
            fields = {"initial_step": base, "min_step": base, "max_step": 100 * base}
            fields.update(self.ecco)
            # an OSP file's ECCO runs as libcosim runs it (orchestrator.engine.ecco_osp)
            as_libcosim = fields.pop("libcosim", 0.0)
            try:
                if as_libcosim:
                    from orchestrator.engine.ecco_osp import LibcosimEccoAlgorithm

                    return LibcosimEccoAlgorithm(EccoParameters(**fields))
                return EccoAlgorithm(EccoParameters(**fields))
            except TypeError as exc:
                raise InputError(f"ECCO parameters: {exc}", expected="initial_step, min_step, max_step, "
                                 "abs_tolerance, rel_tolerance, safety_factor, p_gain, i_gain, "
                                 "min_change_rate, max_change_rate (positive numbers), rollback (true or "
                                 "false), max_retries (a whole number >= 0)") from None
        return JacobiAlgorithm(extrapolate=self.extrapolate)

    def run(self, stop_time: float | None = None, out_dir: str | Path | None = None,
            outputs: list[str] | None = None, output_interval: float | None = None,
            manipulators: Iterable[Manipulator] = (), observers: Iterable[Observer] = (),
            keep_in_memory: bool = True, extra_summary: dict[str, Any] | None = None,
            progress: Any = None, start_time: float | None = None) -> RunResult:
        """Run from ``start_time`` to ``stop_time`` (defaults: the system's DefaultExperiment)."""
        stop = stop_time if stop_time is not None else self.system.structure.stop_time
        if stop is None:
            raise InputError("no stop time given and the system has no DefaultExperiment stopTime",
                             file=self.system.file, expected="--stop-time SECONDS")
        start = start_time if start_time is not None else self.system.structure.start_time
        if not math.isfinite(start):
            raise InputError(f"start time {start} is not a finite number", expected="--start-time SECONDS")
        if not stop > start:
            raise InputError(f"stop time {stop} is not after the start time {start}",
                             expected="a stop time > start time")
        check_run_length(stop - start, self.system.base_step, self.system.file)
        out_path = Path(out_dir) if out_dir is not None else None
        if out_path is None:
            return self._run(stop, start, None, outputs, output_interval, manipulators, observers, keep_in_memory,
                             extra_summary, progress)
        from orchestrator.scenario import outdir

        outdir.claim(out_path)
        try:
            outdir.mark_running(out_path)
            return self._run(stop, start, out_path, outputs, output_interval, manipulators, observers,
                             keep_in_memory, extra_summary, progress)
        finally:
            outdir.release(out_path)

    def _run(self, stop: float, start: float, out_path: Path | None, outputs: list[str] | None,
             output_interval: float | None,
             manipulators: Iterable[Manipulator], observers: Iterable[Observer], keep_in_memory: bool,
             extra_summary: dict[str, Any] | None, progress: Any) -> RunResult:
        all_observers: list[Observer] = []
        csv = None
        if out_path is not None:
            csv = CsvRecorder(out_path / "results.csv", outputs, output_interval)
            all_observers.append(csv)
        memory = MemoryRecorder(outputs, output_interval) if keep_in_memory else None
        if memory is not None:
            all_observers.append(memory)
        all_observers.extend(observers)
        energy = None
        if self.system.bonds:
            from orchestrator.observers.energy import EnergyMonitor

            energy = EnergyMonitor(self.system.bonds)
            all_observers.append(energy)
        from orchestrator.observers.mechanical_energy import MechanicalEnergyReport, energy_instances

        mechanical = MechanicalEnergyReport(energy_instances(self.system))
        if mechanical.instances:
            all_observers.append(mechanical)
        if progress is not None:
            all_observers.append(progress)
        dump = None
        if self.dump_generated is not None:
            from orchestrator.engine.codegen import GeneratedDump, prepare_dump_folder

            dump = GeneratedDump(prepare_dump_folder(self.dump_generated))
        algorithm = self._make_algorithm()
        if isinstance(algorithm, EccoAlgorithm) and energy is not None:
            # as libcosim's add_power_bond: the bonds it weighs (without any, its prepare refuses)
            algorithm.add_power_bonds(energy)
        execution = Execution(self.system, algorithm, all_observers, manipulators,
                              start_time=start, stop_time=stop, isolate=self.isolate, direct=self.direct,
                              step_timeout=self.step_timeout, codegen=self.codegen, dump_generated=dump,
                              slave_factory=self.slave_factory)
        status, error = "completed", None
        started = _time.perf_counter()

        def emergency(message: str, in_call: tuple[str, str] | None) -> None:
            # from a signal handler while a unit's call does not return: whole rows, the
            # summary, no unit process left, and out
            import sys

            if out_path is None and threading.current_thread() is threading.main_thread():
                # nothing on disk to keep (the Python API without a folder): the caller's interpreter
                # stays, and the interrupt goes where Ctrl-C would have gone
                raise KeyboardInterrupt(message)
            if csv is not None:
                csv.flush_now()
            for rt in execution.runtimes:
                kill = getattr(rt.slave, "kill", None)
                if kill is not None:
                    kill()
            err = {"message": message, "instance": in_call[0] if in_call else None,
                   "call": in_call[1] if in_call else None, "time": execution.time}
            try:
                summary = self._summary(execution, "interrupted", err, stop, _time.perf_counter() - started, csv)
            except Exception:  # noqa: BLE001 - a unit in an unknown state: the reason still gets out
                summary = {"status": "interrupted", "error": err}
            if out_path is not None:
                write_summary_or_report(out_path, summary)
            from orchestrator.formats.archive import remove_temporary

            remove_temporary()
            where = f"; results so far in {out_path}" if out_path is not None else ""
            print(f"cranesim: run interrupted: {message}{where}", file=sys.stderr)
            from orchestrator.slaves.process import end_process

            end_process(EXIT_INTERRUPTED)

        # The first request only sets a flag: raising from a handler could land inside a unit's
        # Python code (PythonFMU runs in this interpreter) and turn an interrupt into a unit failure.
        handlers = StopHandlers(execution.request_stop, emergency, lambda: execution.time,
                                lambda: execution.runtimes).install()
        watchdog = Watchdog(csv.flush_older_than if csv is not None else None, handlers, lambda: execution.time).start()
        try:
            execution.initialize()
            execution.simulate_until(stop)
            if execution.stop_reason is not None:
                status = "interrupted"
                error = {"message": f"interrupted by {execution.stop_reason}", "time": execution.time}
        except SimulationError as exc:
            status = "failed"
            error = {"message": exc.message, "instance": exc.instance, "variable": exc.variable,
                     "time": exc.time if exc.time is not None else execution.time, "detail": exc.detail}
        except KeyboardInterrupt:
            status, error = "interrupted", {"message": "interrupted by SIGINT (Ctrl-C)", "time": execution.time}
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - any other fault also ends the run with its results and reason
            status = "failed"
            error = {"message": f"{type(exc).__name__}: {exc}", "instance": None, "variable": None,
                     "time": execution.time, "detail": traceback.format_exc()}
        finally:
            wall = _time.perf_counter() - started
            watchdog.stop()
            execution.terminate()
            handlers.restore()
        if csv is not None and csv.write_error is not None and status != "failed":
            # the last rows met a full disk as the recorder closed
            status = "failed"
            error = {"message": f"cannot write results.csv: {csv.write_error}", "instance": None, "variable": None,
                     "time": execution.time, "detail": None}
        summary = self._summary(execution, status, error, stop, wall, csv)
        summary["generated_code"] = {"enabled": self.codegen, "batches": execution.batches,
                                     "dumped": [p.name for p in dump.written] if dump is not None else None}
        summary["warnings"] += execution.close_problems
        summary.update(execution.unit_log.summary())
        if energy is not None:
            summary.update(energy.summary())
        if mechanical.instances:
            summary.update(mechanical.summary())
        algorithm = execution.algorithm
        if steps_variably(algorithm):
            sizes = algorithm.step_sizes
            summary["macro_steps"] = {"count": len(sizes), "min": min(sizes, default=None),
                                      "max": max(sizes, default=None),
                                      "mean": (sum(sizes) / len(sizes)) if sizes else None,
                                      "over_tolerance": algorithm.over_tolerance,
                                      "over_tolerance_above_min_step": algorithm.over_tolerance_above_min,
                                      "rejected": algorithm.rejected}
        if extra_summary:
            summary.update(extra_summary)
        arrays = memory.arrays() if memory is not None else None
        from orchestrator.crane.kpis import load_mass_of

        result = RunResult(status, summary, out_path, arrays, load_mass=load_mass_of(self.system))
        if out_path is not None:
            result.summary_written = write_summary_or_report(out_path, summary)
        return result

    def _column_units(self, csv: CsvRecorder | None) -> dict[str, str | None] | None:
        """results.csv's columns with their units from the model descriptions (None: the FMU gives none)."""
        if csv is None:
            return None
        return {"time": "s", **{name: _unit_of_column(self.system, name) for name, _, _ in csv.columns}}

    def _summary(self, execution: Execution, status: str, error: dict | None, stop: float, wall: float,
                 csv: CsvRecorder | None) -> dict[str, Any]:
        reached = execution.time
        simulated = reached - execution.start_time
        units = execution.unit_statistics()
        for name, unit in self.system.units.items():
            units.setdefault(name, {"model": unit.model_name, "step_size": unit.step_size, "steps": 0,
                                    "seconds": 0.0})
            units[name]["fmu"] = str(unit.fmu_path)
            units[name]["fmu_sha256"] = _sha256(unit.fmu_path)
        in_units = sum(u["seconds"] for u in units.values())
        init = execution.init_report
        return {
            "status": status,
            "error": error,
            "system": self.system.file,
            "algorithm": execution.algorithm.name,
            "isolated_units": self.isolate,
            "direct_units": self.direct,
            "start_time": execution.start_time,
            "stop_time": stop,
            "end_time": reached,
            "base_step": execution.base_step,
            "wall_time_s": wall,
            "loop_wall_time_s": execution.wall_seconds,
            "real_time_factor": simulated / execution.wall_seconds if execution.wall_seconds > 0 else None,
            "master_overhead_share": (1.0 - in_units / execution.wall_seconds) if execution.wall_seconds > 0
            else None,
            "units": units,
            "initialization": None if init is None else {"iterations": init.iterations, "converged": init.converged,
                                                         "max_change": init.max_change, "worst": init.worst},
            "parameters": {f"{u.name}.{k}": v for u in self.system.units.values() for k, v in u.start_values.items()},
            "results_rows": csv.rows if csv is not None else None,
            "column_units": self._column_units(csv),
            "last_recorded_time": csv.last_time if csv is not None else None,
            "warnings": list(self.system.warnings) + (
                [f"initialization did not converge after {init.iterations} iterations (largest change "
                 f"{init.max_change:g} at {init.worst})"] if init is not None and not init.converged else []),
            "cranesim_version": __version__,
            "python": platform.python_version(),
        }


def _unit_of_column(system: LoadedSystem, column: str) -> str | None:
    instance, _, variable = column.partition(".")
    unit = system.units.get(instance)
    info = unit.variables.get(variable) if unit is not None else None
    return info.unit if info is not None else None


def write_summary(out_dir: Path, summary: dict[str, Any]) -> None:
    path = Path(out_dir) / "summary.json"
    tmp = path.with_suffix(".json.partial")
    try:
        tmp.write_text(json.dumps(summary, indent=2, default=_json_default), encoding="utf-8")
    except OSError:
        tmp.unlink(missing_ok=True)  # a full disk: no zero-byte leftover beside the last good summary
        raise
    tmp.replace(path)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


MAX_BASE_STEPS = 10**9  # a run of more base steps is refused (1e9 steps take hours at the least)


def check_run_length(duration: float, base_step: float, file: str) -> None:
    """Refuse a run whose count of base steps is not a sane number (a base step of 1e-300 s)."""
    steps = duration / base_step
    if not steps <= MAX_BASE_STEPS:
        raise InputError(f"a run of {duration:g} s at a base step of {base_step:g} s is {steps:.3g} base steps",
                         file=file, expected=f"at most {MAX_BASE_STEPS:.0e} base steps (a larger base step or a "
                         "shorter stop time)")


def write_summary_or_report(out_dir: Path, summary: dict[str, Any]) -> bool:
    """Write ``summary.json``; when the disk refuses, a short form, else say so on stderr and
    leave no partial file. True when a summary is on disk."""
    import sys

    try:
        write_summary(out_dir, summary)
        return True
    except OSError as exc:
        reason = exc.strerror or str(exc)
    error = summary.get("error") or {}
    short = {"status": summary.get("status"), "error": {"message": error.get("message"),
                                                        "instance": error.get("instance"), "time": error.get("time")},
             "end_time": summary.get("end_time"), "results_rows": summary.get("results_rows"),
             "last_recorded_time": summary.get("last_recorded_time"), "note": f"summary shortened: {reason}"}
    try:
        write_summary(out_dir, short)
        print(f"cranesim: summary.json shortened: {reason}", file=sys.stderr)
        return True
    except OSError:
        pass
    # Last, in place over the summary the run began with (its "running" mark reserved the space
    # for this): not atomic, but a full disk has no room for a second file.
    path = Path(out_dir) / "summary.json"
    try:
        text = json.dumps(short, default=_json_default).encode()
        with open(path, "r+b") as f:
            room = f.seek(0, 2)
            if len(text) <= room:
                f.seek(0)
                f.write(text + b" " * (room - len(text)))  # JSON ends at whitespace
                print(f"cranesim: summary.json shortened: {reason}", file=sys.stderr)
                return True
    except OSError:
        pass
    print(f"cranesim: cannot write {path}: {reason}", file=sys.stderr)
    return False
