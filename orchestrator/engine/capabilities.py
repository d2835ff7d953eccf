"""What the engine asks of the parts it runs, declared (docs/architecture.md#one-base-step).

An :class:`Algorithm`, an :class:`Observer` and a :class:`Manipulator` are what an execution is
made of, as in libcosim. Beyond that each part may offer a capability that lets the engine go
faster (generated code, batches) or take another path (a unit in another process, a variable
macro step). Each capability is a :class:`typing.Protocol` below; those the engine probes at
run time are ``runtime_checkable``, so an ``isinstance`` test is the probe and the protocol is
its documentation. Structural: a part offers a capability by having its members and imports
nothing from here (the slaves sit below the engine).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from orchestrator.slaves.fmi import Buffer

# orchestrator.engine.execution.Execution, not imported: these declarations sit below the engine that
# uses them (even a typing import would close a circle through it)
Execution = Any

Bind = Callable[[Any, str], str]  # GeneratedCode.bind: an object and a name hint -> its name in the code
Fail = Callable[[int, str], str]  # (unit index, status expression) -> the statement ending a generated step


class Algorithm(Protocol):
    """Decides which unit steps when and how values move (libcosim's ``algorithm``).

    ``step`` takes one macro step from the execution's current step and returns how far it
    went, in base steps (a fixed-step algorithm: 1); the execution then moves its clock (see
    :meth:`orchestrator.engine.execution.Execution.step`)."""

    name: str

    def prepare(self, execution: Execution) -> None: ...
    def step(self, execution: Execution) -> int: ...


class Observer(Protocol):
    """Called after every base step with the execution's new step index and time (recording,
    energy bookkeeping, pacing). One that only reads may offer :class:`Periodic` or
    :class:`InlineObserver`, which lets the execution run batches."""

    def start(self, execution: Execution) -> None: ...
    def observe(self, execution: Execution, step_index: int, time: float) -> None: ...
    def finish(self, execution: Execution) -> None: ...


class Manipulator(Protocol):
    """Acts on inputs before a base step (timelines, events, a live operator). One that can
    tell when it next acts offers :class:`Scheduled`."""

    def before_step(self, execution: Execution, step_index: int, time: float) -> None: ...


# ---------------------------------------------------------------- slaves
@runtime_checkable
class CombinedStep(Protocol):
    """A unit in another process (``--isolate``): inputs, doStep and outputs travel in one round
    trip, ``step_with_io``, instead of separate set, step and get calls. ``combined_step`` is
    True; the engine then moves whole buffers and fetches every output."""

    combined_step: bool

    def step_with_io(self, t: float, h: float, inputs: list[Buffer], outputs: list[Buffer]) -> int: ...


def steps_combined(slave: object) -> bool:
    """Whether ``slave`` offers :class:`CombinedStep`."""
    return isinstance(slave, CombinedStep) and bool(slave.combined_step)


@runtime_checkable
class InlineStep(Protocol):
    """A slave whose calls can be written into the engine's generated code (``--direct``: a
    PythonFMU slave object in this interpreter). Each method returns source lines, or None
    where the slave must be called through its bound function after all."""

    def inline_step(self, bind: Bind, h: str, index: int, fail: Fail | None = None) -> list[str]: ...
    def inline_set(self, buffer: Buffer, bind: Bind) -> list[str] | None: ...
    def inline_get(self, buffer: Buffer, start: int, stop: int, bind: Bind,
                   keep: str | None = None) -> list[str] | None: ...


# ---------------------------------------------------------------- algorithms
@runtime_checkable
class VariableStep(Protocol):
    """An algorithm whose macro step is not a fixed count of base steps (ECCO): every unit steps
    at every macro step, each macro step counts as one step of the execution, and
    ``end_time`` is where the last one ended (after ``prepare``: the start), which the
    execution takes as its clock."""

    variable_step: bool
    end_time: float


class BondResiduals(Protocol):
    """What a step-size controller is handed to weigh the power bonds (the run's
    ``EnergyMonitor``): the ``bonds`` and each one's |energy residual| over a step of ``h``
    the units just took."""

    bonds: list[Any]

    def step_residuals(self, h: float) -> list[float]: ...


def steps_variably(algorithm: object) -> bool:
    """Whether ``algorithm`` offers :class:`VariableStep`."""
    return isinstance(algorithm, VariableStep) and bool(algorithm.variable_step)


@runtime_checkable
class Recompiles(Protocol):
    """An algorithm holding generated code that depends on the transfers and the bound calls:
    ``recompile()`` after a bias, a reset or a newly exposed output changed them."""

    def recompile(self) -> None: ...


@runtime_checkable
class ChecksFinite(Protocol):
    """An algorithm whose steps check their units' outputs for NaN and Inf themselves
    (``checks_finite`` True), so that the execution need not."""

    checks_finite: bool


@runtime_checkable
class StepFailed(Protocol):
    """An algorithm that turns what generated code reported at base step ``k`` (unit index and
    status, see orchestrator.engine.codegen) into the run's error."""

    def step_failed(self, execution: Execution, k: int, index: int, status: int | None) -> None: ...


@runtime_checkable
class Batched(StepFailed, Protocol):
    """An algorithm whose base steps repeat in a cycle that it can write as code: the
    execution unrolls whole cycles into one generated batch (``batch_cycle()`` base steps,
    0 for none; ``phase_lines`` one phase's lines)."""

    def batch_cycle(self) -> int: ...
    def phase_lines(self, execution: Execution, j: int, bind: Bind, fail: Fail = ...,
                    local_stats: list[tuple[str, str, str]] | None = None, batched: bool = False) -> list[str]: ...


# ---------------------------------------------------------------- observers and manipulators
@runtime_checkable
class Periodic(Protocol):
    """An observer that only acts at steps that are multiples of ``every`` (an int >= 1; it
    still ignores the others itself: a run that cannot batch calls it at every step)."""

    every: int


def periodic(observer: object) -> bool:
    """Whether ``observer`` offers :class:`Periodic` with a usable ``every``."""
    if not isinstance(observer, Periodic):
        return False
    every = observer.every
    return isinstance(every, int) and not isinstance(every, bool) and every >= 1


@runtime_checkable
class InlineObserver(Protocol):
    """An observer whose per-step work can be written into a batch: ``inline_observe`` returns
    (lines before the batch, lines after each base step, lines after the batch)."""

    def inline_observe(self, execution: Execution, bind: Bind) -> tuple[list[str], list[str], list[str]]: ...


@runtime_checkable
class Scheduled(Protocol):
    """A manipulator that can tell when it next acts: ``next_action_step`` gives the first step
    index from the current one at which ``before_step`` may change anything (None: never
    again); the execution runs the steps before it in batches without calling it."""

    def next_action_step(self, execution: Execution) -> int | None: ...
