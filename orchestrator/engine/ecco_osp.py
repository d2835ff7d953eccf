"""ECCO as libcosim runs it, for OSP files that ask for ``<Algorithm>ecco</Algorithm>``
(see docs/architecture.md; cranesim's own ECCO is :class:`orchestrator.engine.algorithms.ecco.EccoAlgorithm`).

The controller is the same PI law on the same parameters; what libcosim does differently, and
this class does the same way so that a file gives one trajectory in both tools:

- the error of a step is the power residual of each bond after it, |P_a - P_b| with P the
  product of a side's held input and new output, times the step (cranesim's own ECCO weighs
  the energy the coupling created over the step, a trapezoid of the powers);
- the step size lives in whole nanoseconds: each new size is truncated to them, the units'
  step is the difference of the clock's readings at its ends (integer ns / 1e9);
- the size is first adjusted after the second step, from a previous error of 1, and a step
  is never retaken.

cranesim ends the run at the stop time (libcosim's last step may pass it).
"""

from __future__ import annotations

import math

from orchestrator.engine.codegen import step_failed
from orchestrator.engine.master import EccoAlgorithm, EccoParameters, Execution


def _ns(seconds: float) -> int:
    # libcosim converts seconds to its nanosecond durations by truncation
    return int(seconds * 1e9)


class LibcosimEccoAlgorithm(EccoAlgorithm):
    name = "ecco-libcosim"

    def __init__(self, params: EccoParameters) -> None:
        super().__init__(params)
        self._step_ns = _ns(params.initial_step)
        self._min_ns, self._max_ns = _ns(params.min_step), _ns(params.max_step)
        self._now_ns = 0
        self._taken = 0
        self._sides: list[tuple] = []
        # libcosim starts its controller from an error of 1, not from "none yet"
        self._previous_error = 1.0

    def prepare(self, execution: Execution) -> None:
        super().prepare(execution)
        self._now_ns = round(execution.start_time * 1e9)
        self.end_time = self._now_ns / 1e9
        self._sides = []
        for bond in self.monitor.bonds:
            a, b = execution.by_name[bond.effort_side], execution.by_name[bond.flow_side]
            # (held input, new output) on each side: the flow into the effort side, the effort into the other
            self._sides.append((a.in_index[bond.flow_input], a.out_index[bond.effort_output],
                                b.in_index[bond.effort_input], b.out_index[bond.flow_output]))

    def step(self, execution: Execution) -> int:
        start_ns = self._now_ns
        step_ns = self._step_ns
        stop = execution.stop_time
        if stop is not None:
            step_ns = max(1, min(step_ns, round(stop * 1e9) - start_ns))
        t = start_ns / 1e9
        h = (start_ns + step_ns) / 1e9 - t
        for unit in execution.runtimes:
            status = unit.step(t, h)
            if step_failed(status):
                execution.fail_step(unit, status, t)
        self._taken += 1
        error = self._error(h)
        if self._taken >= 2:
            self._step_ns = self._adjust(h, error)
        self._now_ns = start_ns + step_ns
        self.end_time = self._now_ns / 1e9
        after = execution.step_index + 1
        for tr in execution.transfers:
            tr.apply(after)
        self.steps += 1
        self.step_sizes.append(h)
        if error > 1.0:
            self.over_tolerance += 1
            if h > self.params.min_step * (1 + 1e-9):
                self.over_tolerance_above_min += 1
        return 1

    def _error(self, h: float) -> float:
        p = self.params
        residuals = []
        for (ia, ja), (oa, ka), (ib, jb), (ob, kb) in self._sides:
            residuals.append(abs(ia.values[ja] * oa.values[ka] - ib.values[jb] * ob.values[kb]))
        if not residuals:
            return 0.0
        level = max(residuals) * h
        scale = p.abs_tolerance + p.rel_tolerance * level
        return math.sqrt(sum((r * h / scale) ** 2 for r in residuals) / len(residuals))

    def _adjust(self, h: float, error: float) -> int:
        p = self.params
        if self._previous_error == 0.0 or error == 0.0:
            self._previous_error = error
            return self._step_ns
        gain = p.safety_factor * error ** (-p.i_gain - p.p_gain) * self._previous_error ** p.p_gain
        gain = min(max(gain, p.min_change_rate), p.max_change_rate)
        self._previous_error = error
        return min(max(_ns(gain * h), self._min_ns), self._max_ns)
