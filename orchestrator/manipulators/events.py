"""Manipulators: the operator's timelines and scenario events acting on a running execution.

Time events use libcosim's vocabulary (override / bias / reset an input at a time);
condition events fire once when an expression over the system's signals becomes true.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from orchestrator.engine.aligned import AlignedValues
from orchestrator.formats.expressions import Expression

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution

ACTIONS = ("override", "bias", "reset")
_EPS = 1e-9


@dataclass
class Timeline:
    """Piecewise-linear input over time (held constant before the first and after the last
    point); Integer and Boolean inputs step at each point instead of ramping."""

    instance: str
    variable: str
    times: list[float]
    values: list[float]
    stepwise: bool = False
    line: int | None = None  # where the scenario file gives it

    def steady_until(self, t: float) -> float:
        """A time T such that the value is the same at every time in [t, T) (inf: for ever)."""
        for j in range(max(bisect.bisect_right(self.times, t), 1), len(self.times)):
            if self.values[j] != self.values[j - 1]:
                # a ramp leaves its first point at once; a step happens at its point
                return self.times[j] if self.stepwise else self.times[j - 1]
        return math.inf

    def value_at(self, t: float) -> float:
        i = bisect.bisect_right(self.times, t)
        if i == 0:
            return self.values[0]
        if i >= len(self.times) or self.stepwise:
            return self.values[i - 1]
        t0, t1 = self.times[i - 1], self.times[i]
        v0, v1 = self.values[i - 1], self.values[i]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0) if t1 > t0 else v1


class TimelineManipulator:
    """Drives operator inputs (joystick, modes) along their timelines, as overrides."""

    def __init__(self, timelines: list[Timeline]) -> None:
        self.timelines = timelines
        self._applied: list[float | None] = [None] * len(timelines)
        self._seen = -1
        self._execution: Execution | None = None

    def before_step(self, execution: Execution, step_index: int, time: float) -> None:
        # An override stays in force until changed: a timeline re-applies only a new value,
        # or every value after anything else has acted on the inputs since its last pass.
        fresh = execution.manipulations != self._seen or execution is not self._execution
        self._execution = execution
        applied = self._applied
        for i, tl in enumerate(self.timelines):
            value = tl.value_at(time)
            if fresh or value != applied[i]:
                execution.override_input(tl.instance, tl.variable, value)
                applied[i] = value
        self._seen = execution.manipulations

    def next_action_step(self, execution: Execution) -> int | None:
        """The first base step from now at which :meth:`before_step` may act (None: never):
        the steps before it can run without calling it (see Execution.simulate_until)."""
        k = execution.step_index
        if execution is not self._execution or execution.manipulations != self._seen:
            return k
        t = execution.time
        until = math.inf
        for tl, applied in zip(self.timelines, self._applied, strict=True):
            if tl.value_at(t) != applied:
                return k
            until = min(until, tl.steady_until(t))
        return _last_step_before(execution, until)


def _last_step_before(execution: Execution, time: float) -> int | None:
    """A step index s (at least the current one) such that every step before s starts before
    ``time``, one step to spare against rounding; None for an infinite time."""
    if time == math.inf:
        return None
    return max(execution.step_index, math.floor((time - execution.start_time) / execution.base_step) - 1)


@dataclass
class Action:
    instance: str
    variable: str
    action: str
    value: Any = None
    line: int | None = None

    def apply(self, execution: Execution) -> None:
        if self.action == "override":
            execution.override_input(self.instance, self.variable, self.value)
        elif self.action == "bias":
            execution.bias_input(self.instance, self.variable, float(self.value))
        else:
            execution.reset_input(self.instance, self.variable)


@dataclass
class TimeEvent:
    time: float
    action: Action


@dataclass
class ConditionEvent:
    when: Expression
    actions: list[Action]
    fired_at: float | None = None


@dataclass
class EventLog:
    fired: list[dict[str, Any]] = field(default_factory=list)


class EventManipulator:
    """Applies time events when their time comes and condition events when they first hold."""

    def __init__(self, time_events: list[TimeEvent], condition_events: list[ConditionEvent],
                 log: EventLog | None = None) -> None:
        self.time_events = sorted(time_events, key=lambda e: e.time)
        self.condition_events = condition_events
        self.log = log or EventLog()
        self._next = 0
        self._slots: dict[str, tuple[Any, int]] | None = None
        self._values: dict[str, float] = {}

    def _bind(self, execution: Execution) -> None:
        self._slots = {}
        for ev in self.condition_events:
            for name in ev.when.names:
                instance, _, variable = name.partition(".")
                rt = execution.by_name[instance]
                execution.expose(instance, variable)
                buf, index = rt.out_index[variable] if variable in rt.out_index else rt.in_index[variable]
                self._slots[name] = (buf.values, index)
        # a condition compares values of one time: a slower unit's as of its last completed step
        self._aligned = AlignedValues(execution, [(name.partition(".")[0], buf, index)
                                                  for name, (buf, index) in self._slots.items()])

    def next_action_step(self, execution: Execution) -> int | None:
        """The first base step from now at which :meth:`before_step` may act (None: never)."""
        if any(ev.fired_at is None for ev in self.condition_events):
            return execution.step_index  # a condition is looked at every step
        if self._next >= len(self.time_events):
            return None
        return _last_step_before(execution, self.time_events[self._next].time - _EPS)

    def before_step(self, execution: Execution, step_index: int, time: float) -> None:
        while self._next < len(self.time_events) and self.time_events[self._next].time <= time + _EPS:
            event = self.time_events[self._next]
            event.action.apply(execution)
            self.log.fired.append({"time": time, "kind": "time", "instance": event.action.instance,
                                   "variable": event.action.variable, "action": event.action.action,
                                   "value": event.action.value})
            self._next += 1
        if not self.condition_events:
            return
        if self._slots is None:
            self._bind(execution)
        values = self._values
        self._aligned.latch(step_index)
        for name, value in zip(self._slots, self._aligned.read(), strict=True):
            values[name] = value
        for ev in self.condition_events:
            if ev.fired_at is None and ev.when(values):
                ev.fired_at = time
                for action in ev.actions:
                    action.apply(execution)
                self.log.fired.append({"time": time, "kind": "condition", "when": ev.when.source,
                                       "actions": [(a.instance, a.variable, a.action, a.value) for a in ev.actions]})
