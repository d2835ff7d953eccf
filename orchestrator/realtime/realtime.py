"""Real-time mode: the master paced to the wall clock, an operator on a joystick or keyboard,
a live view in the browser.

Three plug-ins on the master's observer/manipulator interfaces, nothing in the master itself:

* :class:`RealTimePacer` (observer): after every base step it waits until the wall clock
  reaches ``time / rtf`` (sleep, then a short spin for sub-millisecond accuracy). A step
  that ends after its deadline is a *deadline miss*; the run then simply does not wait
  until it has caught up, against the same reference clock, so a slow step costs no
  drift. Only when the lag exceeds ``max_lag`` is the reference moved (a *resync*, which
  is reported: the run then ends that much later than ``stop_time / rtf``).
  :meth:`RealTimePacer.summary` gives lag statistics and, per unit, its step costs against
  its real-time budget (its step size / rtf).
* :class:`orchestrator.realtime.input.OperatorManipulator`: a joystick, gamepad, keyboard or
  scripted device mapped onto the operator inputs by a mapping file
  (``orchestrator/crane/operator_mapping.yaml``).
* :class:`orchestrator.realtime.live.LiveServer` (observer): a page on 127.0.0.1 with the
  live numbers and a 3-D view of the crane, fed over a websocket at about 20 Hz.

:func:`realtime_plugins` builds them from command-line style settings and
:func:`orchestrator.cli.realtime_args.add_realtime_arguments` adds those settings to a command line.
"""

from __future__ import annotations

import gc
import heapq
import logging
import math
import sys
import time as _time
from array import array
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from orchestrator.errors import InputError

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765
_MAX_LAG_SAMPLES = 1 << 20
"""Lag samples kept for the statistics; past this the record is thinned to every other
sample (and then only every other new one is kept), so memory stays bounded on long runs
while the median stays that of a uniform sample."""
_TOP_EPISODES = 20


class _LateEpisode:
    """Consecutive base steps that ended after their deadline."""

    __slots__ = ("start", "end", "steps", "peak_lag", "unit", "unit_cost")

    def __init__(self, start: float) -> None:
        self.start = start
        self.end = start
        self.steps = 0
        self.peak_lag = 0.0
        self.unit: str | None = None
        self.unit_cost = 0.0

    def as_dict(self, budgets: dict[str, float]) -> dict[str, Any]:
        budget = budgets.get(self.unit) if self.unit else None
        # A late step whose costliest unit stayed within its own budget was made late by
        # something else: the master, an observer, or the OS not scheduling the process.
        cause = "unit over its budget" if budget is not None and self.unit_cost > budget else "outside the unit steps"
        return {"start_time": self.start, "end_time": self.end, "steps": self.steps, "peak_lag_s": self.peak_lag,
                "costliest_unit": self.unit, "costliest_step_s": self.unit_cost, "costliest_budget_s": budget,
                "cause": cause}


class RealTimePacer:
    """Observer pacing a run at ``rtf`` simulated seconds per wall-clock second.

    ``max_lag``: lag (s) past which the reference clock is moved instead of catching up.
    ``warn_lag``: a late episode whose lag reaches this is logged (at most once a second).
    ``freeze_gc``: move the objects that exist at the start out of the garbage collector's
    reach for the run (``gc.freeze``). ``clock``/``sleep`` are injectable for tests.
    """

    def __init__(self, rtf: float = 1.0, max_lag: float = 1.0, warn_lag: float = 0.01,
                 clock: Callable[[], float] = _time.perf_counter, sleep: Callable[[float], None] = _time.sleep,
                 freeze_gc: bool = True) -> None:
        if not (isinstance(rtf, (int, float)) and math.isfinite(rtf) and rtf > 0):
            raise InputError(f"real-time factor must be positive and finite, got {rtf!r}", place="--rtf",
                             expected="e.g. --rtf 1 (real time) or --rtf 0.5 (half speed)")
        if not (math.isfinite(max_lag) and max_lag > 0):
            raise InputError(f"max lag must be positive, got {max_lag!r}", place="--max-lag", expected="seconds > 0")
        self.rtf = float(rtf)
        self.max_lag = float(max_lag)
        self.warn_lag = float(warn_lag)
        self.freeze_gc = freeze_gc
        self._clock = clock
        self._sleep = sleep
        self._reset()

    def _reset(self) -> None:
        self._t0_wall: float | None = None  # the reference; moved only by a resync
        self._start_wall = 0.0
        self._last_wall = 0.0
        self._t0_sim = 0.0
        self._last_time = 0.0
        self._end_wall: float | None = None
        self._lags = array("f")
        self._keep_every = 1
        self._seen = 0
        self.max_lag_seen = 0.0
        self.last_lag: float | None = None
        self._lag_sum = 0.0
        self.paced_steps = 0
        self.deadline_misses = 0
        self.waited_s = 0.0
        # Sleep overshoot estimate: sleep that much less than needed and spin the rest.
        self._slack = 2e-4
        self.resyncs: list[dict[str, float]] = []
        self.dropped_s = 0.0
        self._episode: _LateEpisode | None = None
        self.episodes = 0
        self._top: list[tuple[float, int, _LateEpisode]] = []
        self._last_warning = -math.inf
        self._suppressed = 0
        self._units: list[Any] = []
        self._budgets: dict[str, float] = {}
        self._last_seconds: list[float] = []
        self._unit_stats: dict[str, dict[str, Any]] = {}

    # ------------------------------------------------------------------ observer
    def start(self, execution: Execution) -> None:
        self._reset()
        if self.freeze_gc:
            # Everything loaded so far (numpy, scipy, MuJoCo, the units) lives for the whole
            # run: keep it out of the collector, so a full collection during the run scans
            # only what the run allocated (tens of milliseconds less, a lag spike less).
            gc.freeze()
        base = execution.base_step
        self._units = list(execution.runtimes)
        for rt in self._units:
            self._budgets[rt.name] = rt.decimation * base / self.rtf
            self._unit_stats[rt.name] = {"steps": 0, "over_budget_steps": 0, "worst_step_s": 0.0,
                                         "worst_at_time": None, "costliest_in_late_steps": 0}
        self._last_seconds = [rt.stats.seconds for rt in self._units]

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        now = self._clock()
        if self._t0_wall is None:
            # The reference is the first observation (after initialization), not the start of
            # start(): instantiating and initializing the units is not simulated time.
            self._t0_wall, self._t0_sim, self._last_time = now, time, time
            self._start_wall = self._last_wall = now
            self._last_seconds = [rt.stats.seconds for rt in self._units]
            return
        costliest, cost_max = self._account_units(time)
        target = self._t0_wall + (time - self._t0_sim) / self.rtf
        lag = now - target
        if lag > 0.0:
            self.deadline_misses += 1
            if lag > self.max_lag:
                self._resync(time, lag)
                lag = 0.0
            else:
                self._late(time, lag, costliest, cost_max)
        else:
            self._end_episode()
            self._wait_until(target, now)
            now = self._clock()
            lag = now - target
        self._record_lag(lag)
        self._last_time = time
        self._last_wall = now

    def finish(self, execution: Execution) -> None:
        self._end_episode()
        # The run's end is its last paced step, not this call: observers finished before
        # this one (a server closing its connections) are not the simulation's time.
        self._end_wall = self._last_wall
        if self.freeze_gc:
            gc.unfreeze()

    # ------------------------------------------------------------------ pacing
    def _wait_until(self, target: float, now: float) -> None:
        remaining = target - now
        if remaining > self._slack:
            requested = remaining - self._slack
            self._sleep(requested)
            woke = self._clock()
            overshoot = max(0.0, (woke - now) - requested)
            # Track the OS's sleep overshoot (timer slack, scheduling) with a margin; a wrong
            # guess costs only spinning time or a few tens of microseconds of lag.
            self._slack = min(2e-3, max(3e-5, 0.9 * self._slack + 0.1 * (1.5 * overshoot + 2e-5)))
        clock = self._clock
        while clock() < target:
            pass
        self.waited_s += max(0.0, target - now)

    def _account_units(self, time: float) -> tuple[str | None, float]:
        """Step cost of each unit in this base step (from the master's per-unit stats)."""
        costliest, cost_max = None, 0.0
        last = self._last_seconds
        for i, rt in enumerate(self._units):
            spent = rt.stats.seconds - last[i]
            if spent <= 0.0:
                continue
            last[i] = rt.stats.seconds
            st = self._unit_stats[rt.name]
            st["steps"] += 1
            if spent > self._budgets[rt.name]:
                st["over_budget_steps"] += 1
            if spent > st["worst_step_s"]:
                st["worst_step_s"] = spent
                st["worst_at_time"] = time
            if spent > cost_max:
                costliest, cost_max = rt.name, spent
        return costliest, cost_max

    def _late(self, time: float, lag: float, unit: str | None, cost: float) -> None:
        ep = self._episode
        if ep is None:
            ep = self._episode = _LateEpisode(self._last_time)
        ep.steps += 1
        ep.end = time
        if lag > ep.peak_lag:
            ep.peak_lag = lag
        if unit is not None:
            self._unit_stats[unit]["costliest_in_late_steps"] += 1
            if cost > ep.unit_cost:
                ep.unit, ep.unit_cost = unit, cost

    def _end_episode(self) -> None:
        ep = self._episode
        if ep is None:
            return
        self._episode = None
        self.episodes += 1
        item = (ep.peak_lag, self.episodes, ep)
        if len(self._top) < _TOP_EPISODES:
            heapq.heappush(self._top, item)
        else:
            heapq.heappushpop(self._top, item)
        if ep.peak_lag >= self.warn_lag:
            self._warn(f"real time: {ep.steps} step(s) late from t={ep.start:.3f} s, lag up to "
                       f"{1e3 * ep.peak_lag:.1f} ms" + (
                           f"; costliest unit {ep.unit} ({1e3 * ep.unit_cost:.2f} ms for a "
                           f"{1e3 * self._budgets[ep.unit]:.2f} ms real-time budget)" if ep.unit else ""))

    def _resync(self, time: float, lag: float) -> None:
        # Catching up more than max_lag would fast-forward what the operator sees: give the
        # lag up instead, and say so.
        self._t0_wall += lag
        self.dropped_s += lag
        if len(self.resyncs) < 100:
            self.resyncs.append({"time": time, "dropped_s": lag})
        self._end_episode()
        self._warn(f"real time: {1e3 * lag:.0f} ms behind at t={time:.3f} s (more than the {self.max_lag:g} s "
                   "bound): the wall clock reference was moved, the run ends that much later", force=True)

    def _warn(self, message: str, force: bool = False) -> None:
        now = self._clock()
        if not force and now - self._last_warning < 1.0:
            self._suppressed += 1
            return
        if self._suppressed:
            message += f" ({self._suppressed} more late episode(s) not shown)"
            self._suppressed = 0
        self._last_warning = now
        log.warning(message)

    def _record_lag(self, lag: float) -> None:
        self.paced_steps += 1
        self.last_lag = lag
        self._lag_sum += lag
        if lag > self.max_lag_seen:
            self.max_lag_seen = lag
        self._seen += 1
        if self._seen % self._keep_every:
            return
        lags = self._lags
        lags.append(lag)
        if len(lags) >= _MAX_LAG_SAMPLES:
            self._lags = array("f", lags[::2])
            self._keep_every *= 2

    # ------------------------------------------------------------------ results
    @property
    def lag_samples(self) -> array:
        return self._lags

    def live_figures(self, time: float, now: float) -> tuple[float | None, float | None]:
        """(latest lag in s, real-time factor achieved since the reference) for a live display."""
        if self._t0_wall is None:
            return None, None
        wall = now - self._t0_wall
        return self.last_lag, ((time - self._t0_sim) / wall if wall > 0.5 else None)

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` gets under ``"realtime"``: lag statistics, deadline misses and
        resyncs, per-unit step costs against their real-time budgets."""
        lags = sorted(self._lags)
        n = len(lags)

        def q(p: float) -> float | None:
            return float(lags[min(n - 1, int(p * n))]) if n else None

        simulated = self._last_time - self._t0_sim
        wall = (self._end_wall if self._end_wall is not None else self._clock()) - self._start_wall \
            if self._t0_wall is not None else 0.0
        expected = simulated / self.rtf
        units = {}
        for name, st in self._unit_stats.items():
            budget = self._budgets[name]
            units[name] = dict(st, budget_s=budget,
                               worst_over_budget=st["worst_step_s"] / budget if budget > 0 else None)
        return {
            "rtf": self.rtf,
            "paced_steps": self.paced_steps,
            "simulated_s": simulated,
            "wall_s": wall,
            "achieved_rtf": simulated / wall if wall > 0 else None,
            # Positive: the run ended after stop_time / rtf. Includes what resyncs gave up.
            "end_time_error_s": wall - expected - self.dropped_s if self._t0_wall is not None else None,
            "end_time_error_with_resyncs_s": wall - expected if self._t0_wall is not None else None,
            "lag_s": {"median": q(0.5), "p95": q(0.95), "p99": q(0.99), "max": self.max_lag_seen if n else None,
                      "mean": self._lag_sum / self.paced_steps if self.paced_steps else None},
            "waiting_share": self.waited_s / wall if wall > 0 else None,
            "deadline_misses": self.deadline_misses,
            "late_episodes": self.episodes,
            "worst_late_episodes": [ep.as_dict(self._budgets) for _, _, ep in sorted(self._top, reverse=True)],
            "max_lag_bound_s": self.max_lag,
            "resyncs": len(self.resyncs),
            "resync_dropped_s": self.dropped_s,
            "resync_events": list(self.resyncs),
            "units": units,
        }

# ---------------------------------------------------------------------- wiring


class RealtimePlugins(NamedTuple):
    """What :func:`realtime_plugins` returns; unpacks as ``observers, manipulators, summary``."""

    observers: list[Any]
    manipulators: list[Any]
    summary: Callable[[], dict[str, Any]]


def announce_on_stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def realtime_plugins(rtf: float | None = 1.0, device: str | None = None, mapping: Path | str | None = None,
                     live: bool = False, port: int = DEFAULT_PORT, *, max_lag: float = 1.0,
                     record: Path | str | None = None, announce: Callable[[str], None] = announce_on_stderr,
                     live_token: str | None = None) -> RealtimePlugins:
    """Observers, manipulators and a summary function for a real-time run.

    ``rtf`` None: no pacing (a live view of a run at full speed). ``device``: None,
    ``"keyboard"`` (a pygame window if a display is there, else the terminal),
    ``"joystick"``/``"joystick:N"``, ``"terminal"`` or ``"script:FILE"``. ``mapping``: a
    mapping file, default the shipped ``operator_mapping.yaml``. ``live``: serve the live
    page on 127.0.0.1:``port`` (0: any free port). ``record``: write the device's states
    there when the run ends, a scripted-device file that replays the session
    (``--device script:FILE``). ``announce`` gets one-line messages for the user (the
    page's address, the device's keys).

    The pacer is the last observer: put the returned observers after the recorders, and the
    manipulators after a scenario's own, so the operator has the last word on the inputs the
    mapping names. Merge ``summary()`` into the run's summary after the run.
    """
    observers: list[Any] = []
    manipulators: list[Any] = []
    pacer = RealTimePacer(rtf, max_lag=max_lag) if rtf is not None else None
    operator = None
    server = None
    if device is not None:
        from orchestrator.realtime.input import OperatorManipulator, load_mapping, open_device

        operator_mapping = load_mapping(mapping)
        dev = open_device(device, operator_mapping)
        operator = OperatorManipulator(dev, operator_mapping, record=record)
        manipulators.append(operator)
        observers.append(operator)  # its finish() closes the device
        help_text = getattr(dev, "help", None)
        if help_text:
            announce(help_text)
    elif mapping is not None or record is not None:
        raise InputError(f"{'--mapping' if mapping is not None else '--record-operator'} needs --device",
                         place="command line", expected="--device joystick|keyboard|script:FILE")
    if live:
        from orchestrator.realtime.live import LiveServer

        server = LiveServer(port=port, pacer=pacer, announce=announce, token=live_token)
        observers.append(server)
    if pacer is not None:
        observers.append(pacer)

    def summary() -> dict[str, Any]:
        out: dict[str, Any] = {"paced": pacer is not None}
        if pacer is not None:
            out.update(pacer.summary())
        if operator is not None:
            out["operator"] = operator.summary()
        if server is not None:
            out["live"] = server.summary()
        return {"realtime": out}

    return RealtimePlugins(observers, manipulators, summary)
