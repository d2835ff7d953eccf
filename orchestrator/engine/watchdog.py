"""A thread beside a run: rows on disk within a second, and an end for a unit stuck in C.

Python runs signal handlers only in the main thread and only between bytecodes, so a unit
that never returns from a C call (a native FMU's ``fmi2DoStep`` looping, a PythonFMU unit
blocked in a ctypes call) never lets :class:`orchestrator.engine.interrupts.StopHandlers` run. The
C-level handler Python installs still runs and, with :func:`signal.set_wakeup_fd`, writes the
signal's number to a pipe. :class:`Watchdog` reads that pipe on its own thread (a C call that
releases the GIL, as ctypes does for native code, lets it run) and, when the main thread has
not handled a second SIGINT within ``SECOND_SIGNAL_GRACE_S``, or a SIGTERM within
``interrupts.SIGTERM_GRACE_S`` while the run's time stands still, ends the run itself: the
whole rows under the recorder's lock, ``summary.json`` naming the instance and the call read
from the main thread's frames (:func:`orchestrator.engine.interrupts.unit_in_call`), exit 130.

The same thread writes rows that wait in the recorder's buffer: a recorded row reaches the
file at most ``FLUSH_SECONDS`` after it was recorded even when no further row comes (a unit
that hangs, a slow step). A C call that keeps the GIL (a C extension looping without
releasing it) stops this thread too; nothing in the process can reach it then. See
docs/architecture.md (ending a run) and README.md (what is on disk).
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from orchestrator.slaves.process import QUIET_THREAD

FLUSH_SECONDS = 1.0  # the bound on a recorded row's wait for the disk
TICK_SECONDS = 0.2  # the thread's wake-up period; rows are written at FLUSH_SECONDS - TICK_SECONDS of age
SECOND_SIGNAL_GRACE_S = 0.5  # the main thread handles a signal within microseconds when it runs bytecodes
SIGNAL_NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}
# a supervisor's SIGTERM gets a stop at the end of the step; a run still inside one unit call
# this much later is stuck there (a step of a real-time model takes milliseconds)
SIGTERM_GRACE_S = 1.0


class Watchdog:
    """Started and stopped around one run by :class:`orchestrator.scenario.simulation.Simulation`.

    ``flush``: writes the recorder's waiting rows older than a given age (never raising);
    ``handlers``: the run's signal handlers (how many requests the main thread has seen, and
    the end they give); ``progress``: the run's simulated time (a run that advances is slow,
    not stuck)."""

    def __init__(self, flush: Callable[[float], None] | None, handlers: Any,
                 progress: Callable[[], float]) -> None:
        self.flush = flush
        self.handlers = handlers
        self.progress = progress
        self._read_fd = -1
        self._write_fd = -1
        self._previous_fd: int | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._signals: list[tuple[int, float]] = []  # (signal, monotonic time) as the pipe gave them
        self._term_seen: tuple[float, float] | None = None  # (when, simulated time then)

    def start(self) -> Watchdog:
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)  # the C handler must never block on a full pipe
        try:
            self._previous_fd = signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)
        except ValueError:  # not the main thread: whoever runs us handles signals; rows still get out
            self._previous_fd = None
        self._thread = threading.Thread(target=self._run, name=QUIET_THREAD, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._previous_fd is not None:
            with contextlib.suppress(ValueError):
                signal.set_wakeup_fd(self._previous_fd)
            self._previous_fd = None
        with contextlib.suppress(OSError):
            os.write(self._write_fd, b"\0")  # wakes the thread at once
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for fd in (self._read_fd, self._write_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._read_fd = self._write_fd = -1

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._read_fd], [], [], TICK_SECONDS)
                if ready:
                    now = time.monotonic()
                    for signum in os.read(self._read_fd, 512):
                        if signum in (signal.SIGINT, signal.SIGTERM):
                            self._signals.append((signum, now))
                if self._stop.is_set():
                    return
                if self.flush is not None:
                    self.flush(FLUSH_SECONDS - TICK_SECONDS)
                self._check()
            except Exception as exc:  # noqa: BLE001 - the watchdog must never take the run down
                print(f"cranesim: watchdog: {type(exc).__name__}: {exc}", file=sys.stderr)
                return

    def _check(self) -> None:
        if not self._signals:
            return
        now = time.monotonic()
        unhandled = len(self._signals) - self.handlers.requests
        last_sig, last_at = self._signals[-1]
        if len(self._signals) >= 2 and unhandled > 0 and now - last_at >= SECOND_SIGNAL_GRACE_S:
            # the main thread never ran the handler of a second stop request: stuck in a C call
            self.handlers.end_from_watchdog(SIGNAL_NAMES.get(last_sig, f"signal {last_sig}"), "a second stop request",
                                            only_in_call=False)
            return
        terms = [at for sig, at in self._signals if sig == signal.SIGTERM]
        if terms:
            if self._term_seen is None:
                self._term_seen = (terms[0], self.progress())
            since, seen = self._term_seen
            if now - since >= SIGTERM_GRACE_S:
                if self.progress() != seen:
                    self._term_seen = (now, self.progress())  # busy, not stuck: it stops on its own
                    return
                first = SIGNAL_NAMES.get(self._signals[0][0], "SIGTERM")
                self.handlers.end_from_watchdog(first, "the stop did not come", only_in_call=True)


def main_thread_frame() -> Any:
    """The main thread's innermost Python frame (where it is stuck, seen from another thread)."""
    return sys._current_frames().get(threading.main_thread().ident)  # the only way to see another thread
