"""The execution: the unit instances, the clock, the algorithm, observers and manipulators,
as in libcosim (docs/architecture.md#one-base-step).

Time is an integer count of base steps, so a unit's step boundaries are exact; an algorithm's
step returns the base steps it took and the execution moves its clock by them."""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Iterable
from typing import Any

from orchestrator.engine.algorithms.jacobi import JacobiAlgorithm
from orchestrator.engine.batching import build_batch
from orchestrator.engine.capabilities import (
    Algorithm,
    Batched,
    ChecksFinite,
    InlineObserver,
    Manipulator,
    Observer,
    Recompiles,
    Scheduled,
    periodic,
    steps_variably,
)
from orchestrator.engine.codegen import failure_text
from orchestrator.engine.initialization import InitReport, propagate_initial_values
from orchestrator.engine.runtime import UnitRuntime, _as_c_value
from orchestrator.engine.transfers import SumTransfer, Transfer, connection_periods
from orchestrator.errors import SimulationError
from orchestrator.model.load_progress import LoadProgress
from orchestrator.model.system import LoadedSystem, UnitInstance
from orchestrator.slaves.fmi import FMI_WARNING, Buffer, FmiCallError, LogRecord
from orchestrator.slaves.protocol import Slave


def _unknown(message: str, name: str, known: Iterable[str], expected: str, prefix: str = "") -> Exception:
    """An :class:`InputError` for an unknown ``name``, with the known names closest to it."""
    import difflib

    from orchestrator.errors import InputError

    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
    hint = f" (closest: {', '.join(prefix + c for c in close)})" if close else ""
    return InputError(message + hint, expected=expected)


def _clock_of(start: float, base: float) -> tuple[Any, Any, float]:
    """(origin, step, scale) of the clock t(k) = (origin + k * step) / scale: integer
    nanoseconds as in libcosim where start and base step are whole nanoseconds (up to the
    rounding of the product; libcosim truncates the base step, cranesim rounds it: 3e-4 s is
    299999.99999999994 ns as a double), else the plain start + k * base."""
    ns = [x * 1e9 for x in (start, base)]
    whole = [round(x) for x in ns]
    if whole[1] >= 1 and all(abs(x - n) <= max(1e-6, 1e-12 * abs(x)) for x, n in zip(ns, whole, strict=True)):
        return whole[0], whole[1], 1e9
    return start, base, 1.0


# (unit, log sink) -> the unit's slave, or None for the unit's own FMU opened as usual
SlaveFactory = Callable[[UnitInstance, Callable[[Any], None]], Slave | None]


class Execution:
    """A running system: instances, clock, algorithm, observers, manipulators."""

    def __init__(self, system: LoadedSystem, algorithm: Algorithm | None = None,
                 observers: Iterable[Observer] = (), manipulators: Iterable[Manipulator] = (),
                 start_time: float | None = None, stop_time: float | None = None,
                 init_max_iterations: int = 50, init_tolerance: float = 1e-12, isolate: bool = False,
                 direct: bool = False, step_timeout: float | None = None, codegen: bool = True,
                 dump_generated: Callable[[str, str, dict[str, Any]], None] | None = None,
                 slave_factory: SlaveFactory | None = None) -> None:
        """``codegen`` False runs the plain interpreted path: no generated phases, batches or
        transfers (``cranesim run --no-codegen``; results are the same bit for bit, tested).
        ``dump_generated`` receives every function the engine generates
        (:class:`orchestrator.engine.codegen.GeneratedDump`, ``--dump-generated DIR``).
        ``slave_factory(unit, log_sink)``: a slave made by the caller for a unit (None: the
        unit's FMU is opened as usual), e.g. :class:`orchestrator.slaves.mock.MockSlave` in tests
        that build no FMU (docs/architecture.md#testing)."""
        if isolate and direct:
            from orchestrator.errors import InputError

            raise InputError("units cannot be both isolated in processes and stepped directly",
                             expected="--isolate or --direct")
        self.system = system
        self.isolate = isolate
        self.direct = direct
        self.step_timeout = step_timeout  # isolated units: see orchestrator.slaves.isolation
        self.codegen = codegen
        self.dump_generated = dump_generated
        self.slave_factory = slave_factory
        self.batches = 0  # batches run (see simulate_until)
        self.algorithm = algorithm or JacobiAlgorithm()
        self.observers = list(observers)
        self.manipulators = list(manipulators)
        self.base_step = system.base_step
        self.start_time = system.structure.start_time if start_time is None else start_time
        self.clock_origin, self.clock_step, self.clock_scale = _clock_of(self.start_time, self.base_step)
        self.stop_time = stop_time if stop_time is not None else system.structure.stop_time
        self.step_index = 0
        self.clock: float | None = None
        self.init_max_iterations = init_max_iterations
        self.init_tolerance = init_tolerance
        self.runtimes: list[UnitRuntime] = []
        self.by_name: dict[str, UnitRuntime] = {}
        self.transfers: list[Transfer] = []
        self.init_report: InitReport | None = None
        # Overrides per unit: (instance, variable) -> [buffer, index, value]; re-applied before every step.
        self.overrides: dict[int, dict[tuple[str, str], list]] = {}
        # counts the scenario actions on inputs: a manipulator can tell whether others acted
        self.manipulations = 0
        self.wall_seconds = 0.0
        self.stop_reason: str | None = None
        self.close_problems: list[str] = []  # what failed while terminate() closed the observers
        self._finite_checks: list = []
        self.algorithm_checks_finite = False
        self._initialized = False
        self._batch: Callable[[int, int], Any] | None = None  # built anew when what it holds changes
        from orchestrator.slaves.unit_log import UnitLog

        self.unit_log = UnitLog(lambda: self.time)  # the units' warnings and errors, with their time

    @property
    def time(self) -> float:
        if self.clock is not None:  # a variable-step algorithm keeps its own clock
            return self.clock
        return (self.clock_origin + self.step_index * self.clock_step) / self.clock_scale

    def time_at(self, k: int) -> float:
        """The time of base step ``k``, read as libcosim reads its clock: integer nanoseconds
        divided by 1e9 (k * 1e-4 and k * 100000 / 1e9 differ in the last bit, which a chaotic
        model such as libcosim's 20-sim crane turns into 1e-7 within two seconds). A unit's step
        is the difference of the readings at its ends. Start and base step that are no whole
        number of nanoseconds keep start + k * base."""
        return (self.clock_origin + k * self.clock_step) / self.clock_scale

    def clock_expression(self, k: str) -> str:
        """:meth:`time_at` as an expression of generated code, ``k`` the step index's expression."""
        return f"(({self.clock_origin!r} + ({k}) * {self.clock_step!r}) / {self.clock_scale!r})"

    # ------------------------------------------------------------------ set-up
    def instantiate(self) -> None:
        from orchestrator.slaves.fmi1 import open_slave

        slave_type: Any = open_slave
        if self.isolate:
            from functools import partial

            from orchestrator.slaves.isolation import RemoteSlave

            slave_type = partial(RemoteSlave, step_timeout=self.step_timeout)
        periods, read_periods = connection_periods(self.system)
        for unit in self.system.units.values():
            kind = slave_type
            if self.direct:
                from orchestrator.slaves.direct import DirectSlave, is_python_fmu

                if is_python_fmu(unit.unzip_dir):
                    kind = DirectSlave
            slave = self.slave_factory(unit, self.unit_log) if self.slave_factory is not None else None
            if slave is None:
                slave = kind(unit.model_description, unit.unzip_dir, unit.name, log_sink=self.unit_log)
            runtime = UnitRuntime(unit, slave, periods.get(unit.name), read_periods.get(unit.name))
            self.runtimes.append(runtime)
            self.by_name[unit.name] = runtime
        progress = LoadProgress("instantiating units", len(self.runtimes))
        for done, unit_rt in enumerate(self.runtimes, 1):
            progress.tick(done - 1)
            try:
                unit_rt.slave.instantiate()
            except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception, a remote one its own
                raise SimulationError(f"could not instantiate: {exc}", instance=unit_rt.name, time=self.start_time,
                                      ) from None
            unit_rt.bind(everything=True)
            self._apply_start_values(unit_rt)
        progress.tick(len(self.runtimes))
        for conn in self.system.connections:
            src, dst = self.by_name[conn.source], self.by_name[conn.target]
            sbuf, si = src.out_index[conn.source_variable]
            dbuf, di = dst.in_index[conn.target_variable]
            period = math.lcm(src.decimation, dst.decimation)
            linear = conn.factor != 1.0 or conn.offset != 0.0
            self.transfers.append(Transfer(src, sbuf.values, si, dst, dbuf.values, di, conn.factor, conn.offset,
                                           period, linear, conn))
        for total in self.system.sums:
            dst = self.by_name[total.target]
            dbuf, di = dst.in_index[total.target_variable]
            sources = []
            for inst, var, factor, offset in total.sources:
                src = self.by_name[inst]
                sbuf, si = src.out_index[var]
                sources.append((src, sbuf.values, si, factor, offset))
            self.transfers.append(SumTransfer(self, sources, dst, dbuf.values, di, total))

    def _apply_start_values(self, rt: UnitRuntime) -> None:
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        strings: tuple[list[int], list[str]] = ([], [])
        for name, value in rt.unit.start_values.items():
            var = rt.unit.variables[name]
            if var.type_name == "String":
                strings[0].append(var.vr)
                strings[1].append(str(value))
                continue
            vrs, vals = by_type.setdefault(var.type_name, ([], []))
            vrs.append(var.vr)
            vals.append(_as_c_value(var.type_name, value))
        try:
            for type_name, (vrs, vals) in by_type.items():
                rt.slave.set_values(type_name, vrs, vals)
            if strings[0]:
                rt.slave.set_string(*strings)
        except FmiCallError as exc:
            raise SimulationError(f"setting start values failed: {exc}; {rt.slave.last_error_message()}",
                                  instance=rt.name, time=self.start_time) from None

    def initialize(self) -> None:
        """Instantiate, set start values, propagate outputs to inputs until consistent, exit init."""
        if not self.runtimes:
            self.instantiate()
        for rt in self.runtimes:
            self.guarded_call(rt, lambda rt=rt: rt.slave.setup_experiment(self.start_time, self.stop_time))
            self.guarded_call(rt, rt.slave.enter_initialization_mode)
            # Sent again, as libcosim does: FMUs such as 20-sim's honour parameters only when
            # they are set in initialization mode (KnuckleBoomCrane's mt0_init, Spring_Joint.k).
            self._apply_start_values(rt)
        self.init_report = propagate_initial_values(self)
        for rt in self.runtimes:
            self.guarded_call(rt, rt.set_inputs)
            self.guarded_call(rt, rt.slave.exit_initialization_mode)
            self.guarded_call(rt, rt.get_outputs)
        for tr in self.transfers:
            tr.apply()
            tr.history.append((0, tr.target_buffer[tr.target_index]))
        self.algorithm.prepare(self)
        if steps_variably(self.algorithm):
            self.clock = self.algorithm.end_time  # a variable-step algorithm's time: the execution keeps it
        self._initialized = True
        for obs in self.observers:
            obs.start(self)
        for rt in self.runtimes:
            rt.bind()
        self._finite_checks = [(rt, rt.decimation, rt.real_out.view) for rt in self.runtimes
                               if rt.real_out is not None]
        self._transfers_changed()  # the calls were bound anew
        for obs in self.observers:
            obs.observe(self, 0, self.start_time)

    def guarded_call(self, rt: UnitRuntime, call: Callable[[], Any]) -> None:
        try:
            call()
        except FmiCallError as exc:
            raise SimulationError(f"{exc}: {rt.slave.last_error_message()}".rstrip(": "), instance=rt.name,
                                  time=self.time) from None
        except Exception as exc:  # noqa: BLE001 - e.g. the process of an isolated unit died
            raise SimulationError(str(exc).splitlines()[0], instance=rt.name, time=self.time,
                                  detail=str(exc)) from None

    # ------------------------------------------------------------------ stepping
    def fail_step(self, rt: UnitRuntime, status: int, t: float) -> None:
        what = failure_text(status)
        detail = rt.slave.last_error_message()
        first_line = detail.strip().splitlines()[0] if detail.strip() else ""
        raise SimulationError(f"{what} at t={t:g} s" + (f": {first_line}" if first_line else ""), instance=rt.name,
                              time=t, detail=detail or None)

    def apply_manipulations_for(self, unit: UnitRuntime) -> None:
        """Re-apply overrides after transfers (used by algorithms that transfer lazily)."""
        for buffer, index, value in self.overrides.get(id(unit), {}).values():
            buffer[index] = value

    def _runtime(self, instance: str, variable: str, what: str) -> UnitRuntime:
        """The unit ``instance``, or an error naming ``instance.variable`` and the closest names."""
        rt = self.by_name.get(instance)
        if rt is None:
            raise _unknown(f"{instance}.{variable}: the system has no instance {instance!r}", instance,
                           self.by_name, f"an instance.variable with causality {what}")
        return rt

    def _input_slot(self, instance: str, variable: str) -> tuple[UnitRuntime, Buffer, int]:
        rt = self._runtime(instance, variable, "input")
        if variable not in rt.in_index:
            raise _unknown(f"{instance}.{variable} is not an input of the system", variable, rt.in_index,
                           "an instance.variable with causality input", f"{instance}.")
        buf, index = rt.in_index[variable]
        return rt, buf, index

    def override_input(self, instance: str, variable: str, value: Any | None) -> None:
        """Hold an input at ``value`` regardless of its connection (None releases it)."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        per_unit = self.overrides.setdefault(id(rt), {})
        if value is None:
            if per_unit.pop((instance, variable), None) is not None:
                self._batch = None  # the batch code holds one line per override in force
            return
        value = _as_c_value(buf.type_name, value)
        slot = per_unit.get((instance, variable))
        if slot is None:
            per_unit[(instance, variable)] = [buf.values, index, value]
            self._batch = None
        else:
            slot[2] = value
        buf.values[index] = value

    def bias_input(self, instance: str, variable: str, bias: float) -> None:
        """Add ``bias`` to an input on top of what its connection (or its start value) gives."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        for tr in self.transfers:
            if isinstance(tr, Transfer) and tr.target is rt and tr.target_index == index \
                    and tr.target_buffer is buf.values:
                tr.set_bias(float(bias))
                tr.apply()
                self._transfers_changed()
                return
        start = rt.unit.start_values.get(variable, rt.unit.variables[variable].start) or 0.0
        buf.values[index] = _as_c_value(buf.type_name, float(start) + float(bias))

    def _transfers_changed(self) -> None:
        self._batch = None
        if isinstance(self.algorithm, Recompiles):
            self.algorithm.recompile()
        self.algorithm_checks_finite = isinstance(self.algorithm, ChecksFinite) and bool(self.algorithm.checks_finite)

    def reset_input(self, instance: str, variable: str) -> None:
        """Undo overrides and biases on an input (libcosim's "reset")."""
        rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        self.override_input(instance, variable, None)
        for tr in self.transfers:
            if isinstance(tr, Transfer) and tr.target is rt and tr.target_index == index \
                    and tr.target_buffer is buf.values:
                tr.set_bias(0.0)
                tr.apply()
                self._transfers_changed()
                return
        start = rt.unit.start_values.get(variable, rt.unit.variables[variable].start)
        buf.values[index] = _as_c_value(buf.type_name, start)

    def set_input(self, instance: str, variable: str, value: Any) -> None:
        """Write an input once; the next transfer on its connection replaces it."""
        _rt, buf, index = self._input_slot(instance, variable)
        self.manipulations += 1
        buf.values[index] = _as_c_value(buf.type_name, value)

    def expose(self, instance: str, variable: str, every: int = 1) -> None:
        """Make sure an output is fetched for reading after every ``every``-th base step
        (observers and events call this before they read a buffer)."""
        rt = self._runtime(instance, variable, "output")
        every = max(1, int(every))
        if variable not in rt.out_index:
            return  # inputs live in the master's own buffers
        periods = rt.read_periods.setdefault(variable, set())
        if every not in periods:
            periods.add(every)
            if self._initialized:
                rt.bind()
                self._transfers_changed()

    def value(self, instance: str, variable: str) -> Any:
        rt = self._runtime(instance, variable, "output or input")
        if variable in rt.out_index:
            buf, index = rt.out_index[variable]
        elif variable in rt.in_index:
            buf, index = rt.in_index[variable]
        else:
            raise _unknown(f"{instance}.{variable} is no output or input of the system", variable,
                           {**rt.out_index, **rt.in_index}, "an output or input of the instance", f"{instance}.")
        return buf.values[index]

    def step(self) -> None:
        # Runs once per base step: each part is skipped when it has nothing to do.
        if self.manipulators:
            k, t = self.step_index, self.time
            for manipulator in self.manipulators:
                manipulator.before_step(self, k, t)
        k = self.step_index
        self.step_index = k + self.algorithm.step(self)
        if self.clock is not None:
            self.clock = self.algorithm.end_time
        # Overrides win over the transfers just made, so recorders see what the units will see.
        if self.overrides:
            for per_unit in self.overrides.values():
                for buffer, index, value in per_unit.values():
                    buffer[index] = value
        if not self.algorithm_checks_finite:
            k = self.step_index
            for rt, decimation, view in self._finite_checks:
                if k % decimation == 0:
                    total = sum(view)  # NaN or Inf anywhere makes the sum non-finite
                    if total - total != 0.0:
                        self.raise_non_finite(rt)
        if self.observers:
            k = self.step_index
            t_now = self.clock if self.clock is not None else self.time_at(k)
            for obs in self.observers:
                obs.observe(self, k, t_now)

    def reached(self, step_index: int) -> None:
        """Where a run ends that fails inside an algorithm's step (or a batch): the algorithm
        says how far the step got, the execution keeps the clock."""
        self.step_index = step_index

    def raise_non_finite(self, rt: UnitRuntime, time: float | None = None) -> None:
        """Raise for the unit's first non-finite output, if it has one (at ``time``, default now)."""
        bad = rt.first_non_finite_output()
        if bad is not None:
            time = self.time if time is None else time
            raise SimulationError(f"output {bad} is not finite at t={time:g} s", instance=rt.name,
                                  variable=bad, time=time)

    def simulate_until(self, stop_time: float) -> None:
        """Step to ``stop_time``.

        A fixed-step run whose observers all say when they need to be called (an ``every``
        in base steps) or offer their update as generated code (``inline_observe``), and
        whose manipulators all say when they next act (``next_action_step``), runs in
        batches between those actions: whole cycles of the algorithm's phases unrolled into
        one generated function, observers included, so the per-step Python calls of
        :meth:`step` and the unit statistics' attribute traffic are spent once per batch.
        A stop request is then honoured at the end of the cycle it arrives in. Results are
        identical either way (tested)."""
        if not self._initialized:
            self.initialize()
        n_total = int(round((stop_time - self.start_time) / self.base_step))
        variable_step = steps_variably(self.algorithm)
        margin = 1e-9 * max(1.0, abs(stop_time))
        started = _time.perf_counter()
        try:
            if variable_step:
                while self.time < stop_time - margin and self.stop_reason is None:
                    self.step()
                return
            cycle = self._batch_cycle()
            if not cycle:
                while self.step_index < n_total and self.stop_reason is None:
                    self.step()
                return
            while self.step_index < n_total and self.stop_reason is None:
                k = self.step_index
                if k % cycle == 0:
                    end = n_total
                    for manipulator in self.manipulators:
                        quiet = manipulator.next_action_step(self)
                        if quiet is not None and quiet < end:
                            end = quiet
                    end = k + (end - k) // cycle * cycle
                    if end > k:
                        self._run_batch(end)
                        continue
                self.step()
        finally:
            self.wall_seconds += _time.perf_counter() - started

    def _batch_cycle(self) -> int:
        """Base steps per cycle of a batched run; 0 when this run must go step by step."""
        algorithm = self.algorithm
        if not isinstance(algorithm, Batched) or not self.codegen or self.clock is not None \
                or not self.algorithm_checks_finite:
            return 0
        if not all(isinstance(m, Scheduled) for m in self.manipulators):
            return 0
        if not all(isinstance(obs, InlineObserver) or periodic(obs) for obs in self.observers):
            return 0
        return algorithm.batch_cycle()

    def _run_batch(self, end: int) -> None:
        """Whole cycles from the current step (at a cycle boundary) to step ``end``."""
        batch = self._batch
        if batch is None:
            batch = self._batch = build_batch(self)
        self.batches += 1
        failed = batch(self.step_index, end)
        if failed is not None:
            self.algorithm.step_failed(self, *failed)

    def request_stop(self, reason: str) -> None:
        """Stop after the current step, in a batched run after the current cycle (safe to call
        from a signal handler)."""
        self.stop_reason = reason

    def terminate(self) -> None:
        """Finish the observers, terminate and free the units. A failure of one does not stop
        the others from closing: an observer's goes to :attr:`close_problems` (the summary's
        warnings), a unit's to its messages (``unit_messages`` in ``summary.json``)."""
        for obs in self.observers:
            try:
                obs.finish(self)
            except Exception as exc:  # noqa: BLE001 - one observer must not stop the others from closing
                self.close_problems.append(f"{type(obs).__name__} could not finish: {type(exc).__name__}: {exc}")
        for rt in self.runtimes:
            # the slave may be in an error state (the step that ended the run), or its process gone
            if self._initialized:
                self._close(rt, "fmi2Terminate", rt.slave.terminate)
            self._close(rt, "fmi2FreeInstance", rt.slave.free)

    def _close(self, rt: UnitRuntime, call: str, function: Callable[[], Any]) -> None:
        try:
            function()
        except Exception as exc:  # noqa: BLE001 - reported, and the other units still close
            detail = rt.slave.last_error_message() if isinstance(exc, FmiCallError) else ""
            message = f"{call} failed after the run: {type(exc).__name__}: {exc}" + (f"; {detail}" if detail else "")
            self.unit_log(LogRecord(rt.name, FMI_WARNING, "cranesim", message))

    def unit_statistics(self) -> dict[str, dict[str, Any]]:
        out = {}
        for rt in self.runtimes:
            s = rt.stats
            out[rt.name] = {
                "model": rt.unit.model_name,
                "step_size": rt.unit.step_size,
                "steps": s.steps,
                "seconds": s.seconds,
                "mean_step_us": 1e6 * s.seconds / s.steps if s.steps else 0.0,
                "max_step_us": 1e6 * s.max_step_seconds,
            }
        return out
