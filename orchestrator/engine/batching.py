"""Whole cycles of an algorithm's phases, the overrides and the observers unrolled into one
generated function (docs/architecture.md#one-base-step, "Batches")."""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from typing import Any

from orchestrator.engine.capabilities import InlineObserver
from orchestrator.engine.codegen import GeneratedCode, comment, identifier
from orchestrator.engine.transfers import _values

# orchestrator's Execution, not imported here: this module sits below it (even a typing import
# would close an import circle)
Execution = Any


def build_batch(execution: Execution) -> Callable[[int, int], Any]:
    """One cycle's phases, overrides and observers unrolled in the loop of one generated
    function ``batch(k, end)``, returning None or (step, unit index, status) of a failure."""
    algorithm = execution.algorithm
    cycle = algorithm.batch_cycle()
    code = GeneratedCode("batch", execution.dump_generated, execution=execution, start=execution.clock_origin,
                         base=execution.clock_step, scale=execution.clock_scale, perf=_time.perf_counter)
    bind = code.bind
    before: list[str] = ["    # the units' statistics live in locals while the batch runs"]
    after: list[str] = ["    # the units' statistics back into their objects"]
    local_stats = []
    for rt in execution.runtimes:
        unit = identifier(rt.name)
        names = (f"{unit}_steps", f"{unit}_seconds", f"{unit}_longest")
        local_stats.append(names)
        stats = bind(rt.stats, f"{rt.name}_stats")
        fields = f"{stats}.steps, {stats}.seconds, {stats}.max_step_seconds"
        before.append(f"    {', '.join(names)} = {fields}")
        after.append(f"    {fields} = {', '.join(names)}")
    # the overrides in force (making or releasing one drops the batch), each read from its
    # slot: a scenario may change its value between batches
    overrides = [f"    {_values(execution.by_name[inst], slot[0], bind)}[{slot[1]}] = "
                 f"{bind(slot, f'{inst}_{var}_override')}[2]  # the override of {comment(f'{inst}.{var}')}"
                 for per_unit in execution.overrides.values() for (inst, var), slot in per_unit.items()]
    inline = []
    for obs in execution.observers:
        if isinstance(obs, InlineObserver):
            first, each, last = obs.inline_observe(execution, bind)
            before += first
            after += last
            inline.append((None, each))
        else:
            observe = bind(obs.observe, f"{type(obs).__name__}_observe")
            inline.append((obs.every, f"{observe}(execution, k + {{j}}, t)"))
    body: list[str] = []
    for j in range(cycle):
        body += [f"    # base step k + {j}: phase {j} of the cycle", f"    execution.step_index = k + {j + 1}"]
        body += algorithm.phase_lines(execution, j, bind,
                                      lambda i, status, j=j: f"fail = (k + {j}, {i}, {status}); break",
                                      local_stats, batched=True)
        body += overrides
        body.append(f"    t = (start + (k + {j + 1}) * base) / scale")
        if inline:
            body.append("    # the observers")
        for every, each in inline:
            if every is None:
                body += each
            elif cycle % every:  # its steps fall at other phases in each cycle
                body.append(f"    if (k + {j + 1}) % {every} == 0: " + each.format(j=j + 1))
            elif (j + 1) % every == 0:  # a batch starts at a cycle boundary
                body.append("    " + each.format(j=j + 1))
    body += [f"    k += {cycle}", "    if execution.stop_reason is not None: break  # honoured once a cycle"]
    lines = before + ["    fail = None", "    t = (start + k * base) / scale", "    try:",
                      f"        while k < end:  # whole cycles of {cycle} base steps"]
    lines += ["        " + line for line in body]
    lines += ["    finally:"] + ["    " + line for line in after]
    lines += ["    return fail"]
    return code.function("batch", ["k", "end"], lines)
