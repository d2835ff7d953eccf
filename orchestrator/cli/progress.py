"""What a run prints while it goes and when it ends: the progress line on a terminal, the completion
line and the exit code of a finished run (docs/architecture.md, "Layers")."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution
    from orchestrator.scenario.simulation import RunResult


class Progress:
    """Progress on a terminal: simulated time, real-time factor, remaining wall time."""

    def __init__(self, stop_time: float, stream: TextIO = sys.stderr) -> None:
        import time

        self._clock = time.perf_counter
        self.stop_time = stop_time
        self.stream = stream
        self._started = 0.0
        self._last = 0.0
        self.every = 1  # base steps between calls (the master batches the steps between them)

    def start(self, execution: Execution) -> None:
        self._started = self._last = self._clock()
        # it redraws at most every 0.25 s of wall time: a look every 10 ms simulated is enough
        self.every = max(1, round(0.01 / execution.base_step))

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        now = self._clock()
        if now - self._last < 0.25:
            return
        self._last = now
        self._draw(execution, time, now)

    def _draw(self, execution: Execution, time: float, now: float) -> None:
        elapsed = max(now - self._started, 1e-9)
        simulated = time - execution.start_time
        total = self.stop_time - execution.start_time
        rtf = simulated / elapsed
        remaining = (total - simulated) / rtf if rtf > 0 else float("inf")
        frac = simulated / total if total > 0 else 1.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r[{bar:<30}] t={time:8.2f}/{self.stop_time:g} s  RTF {rtf:6.1f}x  "
                          f"left {remaining:5.1f} s ")
        self.stream.flush()

    def finish(self, execution: Execution) -> None:
        self._draw(execution, execution.time, self._clock())
        self.stream.write("\n")
        self.stream.flush()


def report_run(result: RunResult) -> int:
    """Print how the run ended (the completion line, or the reason on stderr); its exit code."""
    s = result.summary
    if result.ok:
        print(completion_line(s, result.out_dir))
        return 0
    err = s.get("error") or {}
    where = ", ".join(f"{k}={err[k]}" for k in ("instance", "variable", "time") if err.get(k) is not None)
    print(f"cranesim: run {result.status}: {err.get('message')}" + (f" ({where})" if where else "")
          + f"; results so far in {result.out_dir}", file=sys.stderr)
    return 1 if result.status == "failed" else 130


def completion_line(summary: dict[str, Any], out_dir: Any) -> str:
    """``completed: 47 s simulated; stepping 9.05 s wall (real-time factor 5.2); run 9.73 s wall with
    start-up; command 17.2 s wall; results in DIR``: the factor counts the stepping loop only, so
    the line names each time it states (the run adds loading and initializing the units, the
    command the interpreter, imports, plots and the replay page)."""
    from orchestrator.slaves.process import process_wall_seconds

    simulated = summary["end_time"] - summary.get("start_time", 0.0)
    parts = [f"completed: {simulated:g} s simulated"]
    loop, rtf = summary.get("loop_wall_time_s"), summary.get("real_time_factor")
    if loop is not None:
        parts.append(f"stepping {loop:.2f} s wall" + (f" (real-time factor {rtf:.1f})" if rtf else ""))
    parts.append(f"run {summary['wall_time_s']:.2f} s wall with start-up")
    whole = process_wall_seconds()
    if whole is not None:
        parts.append(f"command {whole:.1f} s wall")
    return "; ".join(parts) + f"; results in {out_dir}"
