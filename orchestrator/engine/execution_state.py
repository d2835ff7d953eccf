"""Saving and restoring a whole running execution (FMI ``getFMUstate``/``setFMUstate`` of a system).

A fixed-step execution between two base steps is fully described by its clock (the step
index), every unit's FMU state, the master's value buffers (the outputs last fetched and
the inputs last written, held inputs included) and the scenario overrides in force. The
generated phase and batch code holds no state of its own: it reads the buffers and the
step index. See docs/architecture.md for the data flow of one base step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from orchestrator.engine.capabilities import steps_variably

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution


@dataclass
class UnitSnapshot:
    slave_state: Any
    buffers: list[tuple[Any, bytes]]  # (ctypes array, its bytes)


@dataclass
class ExecutionSnapshot:
    step_index: int
    clock: float | None
    units: list[UnitSnapshot]
    transfers: list[dict[str, Any]]
    overrides: dict[int, dict[tuple[str, str], list]]
    manipulations: int


def _buffers(execution: Execution) -> list[list[Any]]:
    return [[b.values for b in (*rt.outputs.values(), *rt.inputs.values())] for rt in execution.runtimes]


# What a transfer carries from one step to the next: the samples extrapolation uses, a
# scenario's bias, and an OSP Sum's latched source values.
_TRANSFER_STATE = ("history", "bias", "linear", "_latched")


def _transfer_state(transfer: Any) -> dict[str, Any]:
    state = {}
    for name in _TRANSFER_STATE:
        if hasattr(transfer, name):
            value = getattr(transfer, name)
            state[name] = list(value) if isinstance(value, list) else value
    return state


def save_execution(execution: Execution) -> ExecutionSnapshot:
    """A snapshot of ``execution`` that :func:`restore_execution` brings back exactly."""
    if steps_variably(execution.algorithm):
        raise ValueError("saving a variable-step (ECCO) execution is not supported: use a fixed-step algorithm")
    units = []
    for rt, arrays in zip(execution.runtimes, _buffers(execution), strict=True):
        units.append(UnitSnapshot(rt.slave.get_state(), [(a, bytes(a)) for a in arrays]))
    transfers = [_transfer_state(tr) for tr in execution.transfers]
    overrides = {unit: {key: list(slot) for key, slot in per_unit.items()}
                 for unit, per_unit in execution.overrides.items()}
    return ExecutionSnapshot(execution.step_index, execution.clock, units, transfers, overrides,
                             execution.manipulations)


def restore_execution(execution: Execution, snapshot: ExecutionSnapshot) -> None:
    """Bring ``execution`` back to ``snapshot`` (taken from the same execution)."""
    import ctypes

    if len(snapshot.units) != len(execution.runtimes):
        raise ValueError("the snapshot belongs to another execution")
    for rt, unit in zip(execution.runtimes, snapshot.units, strict=True):
        rt.slave.set_state(unit.slave_state)
        for array, data in unit.buffers:
            ctypes.memmove(array, data, len(data))
        rt.forget_sent_inputs()  # the unit's inputs are what its restored state holds, not what was sent
    for tr, state in zip(execution.transfers, snapshot.transfers, strict=True):
        for name, value in state.items():
            current = getattr(tr, name)
            if isinstance(current, list):
                current[:] = value
            else:
                setattr(tr, name, value)
    execution.overrides.clear()
    for unit, per_unit in snapshot.overrides.items():
        restored = {}
        for key, (buffer, index, value) in per_unit.items():
            restored[key] = [buffer, index, value]
            buffer[index] = value
        execution.overrides[unit] = restored
    execution.step_index = snapshot.step_index
    execution.clock = snapshot.clock
    # any action counts as a change: held inputs are sent again at the next step
    execution.manipulations = snapshot.manipulations + 1
    execution._batch = None  # generated batches are rebuilt for the overrides in force
