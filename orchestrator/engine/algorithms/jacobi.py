"""libcosim's fixed-step algorithm, with its phases as generated code
(docs/architecture.md#one-base-step)."""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Any

from orchestrator.engine.codegen import NON_FINITE, GeneratedCode, step_failed
from orchestrator.engine.phases import _due_units_code, _return_failure
from orchestrator.engine.runtime import UnitRuntime
from orchestrator.engine.transfers import Transfer, _apply_each, _transfer_lines, compile_transfers
from orchestrator.errors import SimulationError

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


class JacobiAlgorithm:
    """libcosim's fixed-step algorithm: every due unit steps from the same held inputs; a unit's
    outputs pass on when source and target have both completed a step (lcm of their decimations).

    With ``extrapolate`` the held value is replaced by a linear extrapolation of the last two
    transferred samples to the midpoint of the target's coming step.

    Without extrapolation the base steps repeat with the period L (lcm of all decimations):
    each distinct phase of that cycle runs as one generated straight-line function (the due
    units' set/doStep/get calls, their timing, the finite check of what was fetched, the due
    transfers).
    ``compiled=False``, or an execution made with ``codegen=False``, keeps the plain loop, the
    reference the generated code is tested against (``cranesim run --no-codegen``).
    """

    name = "jacobi"
    max_cycle = 10_000  # longer cycles (odd decimations) run the plain loop
    max_batch_cycle = 100  # the most base steps unrolled into one function of a batched run

    def __init__(self, extrapolate: bool = False, compiled: bool = True) -> None:
        self.extrapolate = extrapolate
        self.compiled = compiled and not extrapolate
        self.checks_finite = False
        if extrapolate:
            self.name = "jacobi-extrapolated"

    def prepare(self, execution: Execution) -> None:
        self._by_period: dict[int, list[Transfer]] = {}
        for tr in execution.transfers:
            self._by_period.setdefault(tr.period, []).append(tr)
        self._periods = sorted(self._by_period)
        self._extrapolated = [tr for tr in execution.transfers
                              if isinstance(tr, Transfer) and tr.connection.type_name == "Real"] \
            if self.extrapolate else []
        self._execution = execution
        self.recompile()

    def recompile(self) -> None:
        """Regenerate after transfers or bound calls changed (biases, resets, newly exposed outputs)."""
        execution = self._execution
        generate = self.compiled and execution.codegen
        # One generated function per period: straight-line assignments between the buffers
        # cost a third of calling Transfer.apply per connection.
        self._compiled = {period: compile_transfers(trs, execution.dump_generated) if execution.codegen
                          else _apply_each(trs) for period, trs in self._by_period.items()}
        self._phases: list[Callable[[float], Any]] | None = None
        self._cycle = 0
        if generate:
            cycle = 1
            for rt in self._execution.runtimes:
                for n in [rt.decimation] + rt.slow_periods:
                    cycle = math.lcm(cycle, n)
            for n in self._periods:
                cycle = math.lcm(cycle, n)
            self._cycle = cycle if cycle <= self.max_cycle else 0
        self.checks_finite = self._cycle > 0

    def _phase_plan(self, j: int) -> tuple[tuple[int, ...], tuple[int, ...], tuple, tuple]:
        """What phase ``j`` of the cycle does: (due units, transfer periods, units whose slower
        readers read after this step, held input groups the schedule sends)."""
        runtimes = self._execution.runtimes
        due = tuple(i for i, u in enumerate(runtimes) if j % u.decimation == 0)
        periods = tuple(p for p in self._periods if (j + 1) % p == 0)
        slow_reads = tuple(i for i in due if runtimes[i].reads_after_step_at(j))
        # the held input groups that the schedule sends in this phase (see _unit_step_parts)
        held_sends = tuple((i, key) for i in due for key in runtimes[i].inputs if key[1] and j % key[1] == 0)
        return due, periods, slow_reads, held_sends

    def _build_phases(self) -> list[Callable[[float], Any]]:
        by_signature: dict[tuple, Callable[[float], Any]] = {}
        phases = []
        for j in range(self._cycle):
            signature = self._phase_plan(j)
            if signature not in by_signature:
                # one base step: returns None, or (unit index, status) for a failed FMI call
                # (SET_FAILED, GET_FAILED, else the doStep status) or a non-finite output (NON_FINITE)
                code = GeneratedCode("phase", self._execution.dump_generated, perf=_time.perf_counter)
                by_signature[signature] = code.function("phase", ["t", "k"],
                                                        self.phase_lines(self._execution, j, code.bind))
            phases.append(by_signature[signature])
        return phases

    def batch_cycle(self) -> int:
        """Base steps in the cycle that :meth:`phase_lines` generates one by one (0: none; the
        execution then steps one base step at a time)."""
        return self._cycle if self._cycle <= self.max_batch_cycle else 0

    def phase_lines(self, execution: Execution, j: int, bind: Callable[[Any, str], str],
                    fail: Callable[[int, str], str] = _return_failure,
                    local_stats: list[tuple[str, str, str]] | None = None, batched: bool = False) -> list[str]:
        """Phase ``j`` of the cycle as lines of a generated function (with ``t`` its start time):
        the body of a per-step phase function, or with ``batched`` one phase of an execution's
        batch; see :func:`_due_units_code` for the arguments.

        No scenario action happens while a batch runs: the held inputs that one may have
        changed are sent in the cycle's first phase (where every unit is due), and left alone
        in the others."""
        due, periods = self._phase_plan(j)[:2]
        held_checks = not batched or j == 0
        # the phase's first base step: ``k`` of a per-step phase function, k + j in a batch
        first = f"k + {j}" if batched and j else "k"
        lines = _due_units_code(execution, due, bind, j, fail, local_stats, held_checks, first) if due else []
        transfers = _transfer_lines([tr for p in periods for tr in self._by_period[p]], bind, f"k + {j + 1}"
                                    if batched else "k + 1")
        if transfers:
            lines.append(f"    # the transfers due after this step (periods {', '.join(map(str, periods))})")
        return lines + transfers

    def step(self, execution: Execution) -> int:
        """One base step from ``execution.step_index``; returns 1, the base steps taken."""
        k = execution.step_index
        t = execution.time_at(k)
        if self._cycle:
            phases = self._phases
            if phases is None:
                phases = self._phases = self._build_phases()
            failed = phases[k % self._cycle](t, k)
            if failed is not None:
                self.step_failed(execution, k, *failed)
            return 1
        for unit in execution.runtimes:
            if k % unit.decimation == 0:
                if self._extrapolated:
                    self._extrapolate_into(unit, k, unit.decimation)
                status = unit.step(t, execution.time_at(k + unit.decimation) - t)
                if step_failed(status):
                    execution.fail_step(unit, status, t)
        k += 1
        for period in self._periods:
            if k % period == 0:
                if not self._extrapolated:
                    self._compiled[period](k)
                    continue
                for tr in self._by_period[period]:
                    tr.apply(k)
                    tr.history.append((k, tr.target_buffer[tr.target_index]))
                    if len(tr.history) > 2:
                        del tr.history[0]
        return 1

    def step_failed(self, execution: Execution, k: int, index: int, status: int | None) -> None:
        """Raise for what a generated phase reported at base step ``k`` (the execution's step
        index is k): ``status`` NON_FINITE for a non-finite output, else the failed call's (see
        :meth:`_build_phases`)."""
        rt = execution.runtimes[index]
        t = execution.time_at(k)
        if status is NON_FINITE:
            execution.reached(k + 1)  # the step completed, with outputs that are not finite
            end = execution.time_at(k + rt.decimation)
            execution.raise_non_finite(rt, end)
            # finite values whose sum overflows: near 1e308, no physical quantity in SI
            raise SimulationError(f"outputs beyond the floating-point range at t={end:g} s", instance=rt.name,
                                  time=end)
        execution.reached(k)  # the step did not complete
        execution.fail_step(rt, status, t)

    def _extrapolate_into(self, unit: UnitRuntime, k: int, decimation: int) -> None:
        for tr in self._extrapolated:
            if tr.target is not unit or len(tr.history) < 2:
                continue
            (k0, v0), (k1, v1) = tr.history
            midpoint = k + 0.5 * decimation
            tr.target_buffer[tr.target_index] = v1 + (v1 - v0) * (midpoint - k1) / (k1 - k0)
