"""The generated code of the units due in one phase: set inputs, doStep, get outputs, their
timing and checks (docs/architecture.md#a-generated-phase)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from orchestrator.engine.capabilities import InlineStep, steps_combined
from orchestrator.engine.codegen import comment, identifier
from orchestrator.engine.runtime import UnitRuntime

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


def _return_failure(index: int, status: str) -> str:
    return f"return ({index}, {status})"


def _unit_step_parts(rt: UnitRuntime, i: int, h: str, bind: Callable[[Any, str], str], phase: int,
                     execution: Execution, fail: Callable[[int, str], str],
                     held_checks: bool = True) -> tuple[list[str], list[str], list[str]]:
    """A unit's step as (what the master decides before, the unit's calls, what the master
    checks after): see :func:`_due_units_code`. Without ``held_checks`` the held input groups
    are not sent at all (a batched run's phases after its first: no action can have changed
    them since)."""
    slave = rt.slave
    name = rt.name
    shown = comment(name)
    inline = isinstance(slave, InlineStep) and rt._set_calls_in_step is rt._set_calls
    before: list[str] = []
    calls: list[str] = [f"    # {shown}: " + ("set inputs, doStep, get outputs, inlined (the Python slave object)"
                                             if inline else "set inputs, doStep, get outputs")]
    after: list[str] = []
    finite = f"    if total - total != 0.0: {fail(i, 'NON_FINITE')}"  # NaN or Inf anywhere makes the sum so
    # an isolated unit moves its values inside its step call: no separate set/get calls then
    set_buffers = list(rt.inputs.values()) if rt._set_calls_in_step else []
    # Outputs read only by slower connections are fetched only when one of them reads next,
    # at the end of this unit step.
    get_slices, get_calls = (rt._get_slices, rt._get_calls) if rt.reads_after_step_at(phase) else \
        (rt._get_slices_frequent, rt._get_calls_frequent)
    if not rt._get_calls_in_step:
        get_slices, get_calls = [], []
        if steps_combined(slave) and rt.real_out is not None:
            # an isolated unit's outputs came back with its step call: checked all the same
            fetched = bind(rt.real_out.view, f"{rt.real_out.label}_view")
            after += [f"    # {shown}: are its outputs finite?", f"    total = sum({fetched})", finite]
    keys = list(rt.inputs) if set_buffers else []
    acted = f"{identifier(name)}_acted"
    for (_type, period), buffer, call in zip(keys, set_buffers, rt._set_calls_in_step, strict=True):
        code = slave.inline_set(buffer, bind) if inline else None
        code = code if code is not None else \
            [f"    if {bind(call, f'{name}_set_{buffer.label[len(name) + 8:]}')}() > FMI_WARNING: "
             f"{fail(i, 'SET_FAILED')}"]
        if period != rt.decimation and not (period and phase % period == 0):
            # Held since this unit's last step (a slower source between its transfers, or no
            # connection): sent only if a scenario action may have changed it since.
            if not held_checks:
                continue
            if not before:
                count, seen = bind(execution, "execution"), bind(rt.sent_at_manipulation, f"{name}_sent_at")
                before += [f"    # {shown}: has a scenario action come since its held inputs were last sent?",
                           f"    {acted} = {count}.manipulations != {seen}[0]",
                           f"    if {acted}: {seen}[0] = {count}.manipulations"]
            code = [f"    if {acted}:"] + ["    " + line for line in code]
        calls += code
    if inline:
        calls += slave.inline_step(bind, h, i, fail)
    else:
        calls += [f"    st = {bind(rt._do_step, f'{name}_do_step')}(t, {h})",
                  f"    if st > FMI_WARNING or st < 0: {fail(i, 'st')}"]
    for n, (piece, call) in enumerate(zip(get_slices, get_calls, strict=True)):
        buffer, start, stop = piece
        kept = f"{identifier(name)}_got_{n}" if buffer.type_name == "Real" else None
        code = slave.inline_get(*piece, bind, kept) if inline else None
        if code is not None and kept is not None:
            # the values the slave handed over, still as Python floats: summing them costs
            # 2/3 of summing the buffer
            total = kept if stop - start == 1 else f"sum({kept})"
            after += [f"    # {shown}: are its outputs finite?", f"    total = {total}", finite]
            calls += code
            continue
        got = bind(call, f"{name}_get_{buffer.label[len(name) + 9:]}_{start}_to_{stop}")
        calls += code if code is not None else [f"    if {got}() > FMI_WARNING: {fail(i, 'GET_FAILED')}"]
        if buffer.type_name == "Real":
            fetched = bind(buffer.view[start:stop], f"{buffer.label}_{start}_to_{stop}")
            after += [f"    # {shown}: are its outputs finite?", f"    total = sum({fetched})", finite]
    return before, calls, after


def _due_units_code(execution: Execution, due: list[int] | tuple[int, ...], bind: Callable[[Any, str], str],
                    phase: int, fail: Callable[[int, str], str] = _return_failure,
                    local_stats: list[tuple[str, str, str]] | None = None, held_checks: bool = True,
                    first: str = "k") -> list[str]:
    """The steps of the units due in a phase: the master decides what to send, then the
    units' calls (set inputs, doStep, get outputs; inlined where the slave can) run back to
    back, each timed as its unit's between two clock readings, then the master checks what
    came back. Only a unit's own calls lie inside its window; the time outside the windows
    is the master's, as in :meth:`UnitRuntime.step`. Jacobi units step from held inputs, so
    one unit's outputs are checked after the others have stepped; the step that produced a
    non-finite output is still the one reported (a failed call ends the step at once, and
    the units timed before it in that step go uncounted).

    ``fail(unit index, status)`` is the statement ending the step on a failure; with
    ``local_stats`` (per unit, names of the step count, seconds and longest step) the
    statistics accumulate in locals of the generated function instead of the unit's
    :class:`UnitStats`; ``held_checks``: see :func:`_unit_step_parts`; ``first``: the expression of
    the phase's base step index (a unit's step is the difference of the clock's readings at
    its ends, see :meth:`Execution.time_at`)."""
    runtimes = execution.runtimes
    ends = [execution.clock_expression(f"{first} + {runtimes[i].decimation}") for i in due]
    parts = [_unit_step_parts(runtimes[i], i, f"{end} - t", bind, phase, execution, fail, held_checks)
             for i, end in zip(due, ends, strict=True)]
    lines = [line for before, _calls, _after in parts for line in before]
    lines.append("    p0 = perf()  # each unit's calls lie between two clock readings")
    for n, (_before, calls, _after) in enumerate(parts):
        lines += calls + [f"    p{n + 1} = perf()"]
    lines.append("    # the units' statistics: steps, seconds, longest step")
    for n, i in enumerate(due):
        if local_stats is None:
            stats = bind(runtimes[i].stats, f"{runtimes[i].name}_stats")
            steps, seconds, longest = f"{stats}.steps", f"{stats}.seconds", f"{stats}.max_step_seconds"
        else:
            steps, seconds, longest = local_stats[i]
        lines += [f"    spent = p{n + 1} - p{n}", f"    {steps} += 1", f"    {seconds} += spent",
                  f"    if spent > {longest}: {longest} = spent"]
    for _before, _calls, after in parts:
        lines += after
    return lines
