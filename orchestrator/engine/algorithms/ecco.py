"""Energy-conservation-based co-simulation: a macro step set by the power bonds' energy
residual (docs/architecture.md#one-base-step, docs/physics.md#co-simulation-coupling)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from orchestrator.engine.capabilities import BondResiduals
from orchestrator.engine.codegen import step_failed

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


@dataclass
class EccoParameters:
    """Step-size control on the power-bond energy residual (libcosim's ECCO parameters)."""

    initial_step: float
    min_step: float
    max_step: float
    abs_tolerance: float = 1e-4
    rel_tolerance: float = 1e-4
    safety_factor: float = 0.8
    p_gain: float = 0.2
    i_gain: float = 0.15
    min_change_rate: float = 0.2
    max_change_rate: float = 1.5
    rollback: bool = False  # a step that misses the tolerance is undone (FMU state) and retaken smaller
    max_retries: int = 8  # retakes of one step at most

    def __post_init__(self) -> None:
        # a YAML or Python 0/1 is a yes/no; anything else that is no bool is a mistake
        if not isinstance(self.rollback, bool):
            if not (isinstance(self.rollback, (int, float)) and self.rollback in (0, 1)):
                raise TypeError(f"rollback is {self.rollback!r}, not true or false")
            self.rollback = bool(self.rollback)
        retries = self.max_retries
        if isinstance(retries, bool) or not isinstance(retries, (int, float)) or retries != int(retries) \
                or retries < 0:
            raise TypeError(f"max_retries is {retries!r}, not a whole number >= 0")
        self.max_retries = int(retries)


class EccoAlgorithm:
    """Energy-conservation-based co-simulation (Sadjina et al. 2017): every unit takes the same
    macro step, whose size a PI controller sets from the energy residual of the power bonds in
    the step just taken. Transfers happen after every step (Jacobi).

    The bonds are handed to it, as libcosim's ``add_power_bond`` does: :meth:`add_power_bonds`
    with the run's :class:`orchestrator.observers.energy.EnergyMonitor`, which samples them. Each step
    counts as one step of the execution; ``end_time`` is where it ended (the execution's clock,
    :class:`orchestrator.engine.capabilities.VariableStep`)."""

    name = "ecco"
    variable_step = True

    def __init__(self, params: EccoParameters) -> None:
        if not 0 < params.min_step <= params.initial_step <= params.max_step:
            from orchestrator.errors import InputError

            raise InputError(f"ECCO step limits {params.min_step} <= {params.initial_step} <= {params.max_step} "
                             "do not hold", expected="0 < min_step <= initial_step <= max_step")
        self.params = params
        self.monitor: BondResiduals | None = None
        self.end_time = 0.0
        self.step_size = params.initial_step
        self._previous_error = 0.0
        self.steps = 0
        self.step_sizes: list[float] = []
        self.over_tolerance = 0
        self.over_tolerance_above_min = 0
        self.rejected = 0

    def add_power_bonds(self, monitor: BondResiduals) -> None:
        """The power bonds whose energy residual sets the step, sampled by ``monitor`` (an
        observer of the same execution: it must have seen the step before the one just taken)."""
        self.monitor = monitor

    def prepare(self, execution: Execution) -> None:
        if self.monitor is None or not self.monitor.bonds:
            from orchestrator.errors import InputError

            raise InputError("the ECCO algorithm needs power bonds declared in the system",
                             file=execution.system.file, expected="cs:PowerBond annotations")
        self.end_time = execution.start_time

    def step(self, execution: Execution) -> int:
        """One macro step from ``execution.clock``, retaken smaller with ``rollback`` while it
        misses the tolerance; returns 1 and leaves its end in :attr:`end_time`."""
        t = execution.clock
        p = self.params
        h = min(self.step_size, (execution.stop_time or math.inf) - t)
        retries = 0
        while True:
            saved = [rt.slave.get_state() for rt in execution.runtimes] if p.rollback else None
            for unit in execution.runtimes:
                status = unit.step(t, h)
                if step_failed(status):
                    execution.fail_step(unit, status, t)
            error = self._error(h)
            if saved is None or error <= 1.0 or h <= p.min_step * (1 + 1e-9) or retries >= p.max_retries:
                break
            # Undo the step in every unit and retake it with the step the error asks for.
            for rt, state in zip(execution.runtimes, saved, strict=True):
                rt.slave.set_state(state)
                rt.slave.free_state(state)
                rt.forget_sent_inputs()
                rt.get_outputs()
            retries += 1
            self.rejected += 1
            shrink = max(p.min_change_rate, p.safety_factor * error ** -0.5)
            h = max(p.min_step, h * shrink)
        if saved is not None:
            for rt, state in zip(execution.runtimes, saved, strict=True):
                rt.slave.free_state(state)
        self.end_time = t + h
        after = execution.step_index + 1
        for tr in execution.transfers:
            tr.apply(after)
        self.steps += 1
        self.step_sizes.append(h)
        self.step_size = self._next_step(h, error)
        return 1

    def _error(self, h: float) -> float:
        """RMS over the bonds of the step's energy residual relative to abs + rel * level."""
        p = self.params
        monitor = self.monitor
        # The monitor (an observer) has not seen this step yet: estimate the residual from its latch.
        residuals = monitor.step_residuals(h)
        if not residuals:
            return 0.0
        level = max(residuals)
        scale = p.abs_tolerance + p.rel_tolerance * level
        return math.sqrt(sum((r / scale) ** 2 for r in residuals) / len(residuals))

    def _next_step(self, h: float, error: float) -> float:
        p = self.params
        if error > 1.0:
            # The step just taken missed the tolerance; at the minimum step nothing smaller is allowed.
            self.over_tolerance += 1
            if h > p.min_step * (1 + 1e-9):
                self.over_tolerance_above_min += 1
        if error == 0.0 or self._previous_error == 0.0:
            self._previous_error = error
            return min(max(h, p.min_step), p.max_step)
        gain = p.safety_factor * error ** (-p.i_gain - p.p_gain) * self._previous_error ** p.p_gain
        gain = min(max(gain, p.min_change_rate), p.max_change_rate)
        self._previous_error = error
        return min(max(gain * h, p.min_step), p.max_step)
