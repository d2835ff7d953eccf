"""Observers that record a run: a streamed CSV file and in-memory arrays."""

from __future__ import annotations

import csv
import fnmatch
import io
import os
import threading
import time as _time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.engine.aligned import AlignedValues
from orchestrator.errors import InputError, SimulationError

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution


def select_columns(execution: Execution, patterns: list[str] | None) -> list[tuple[str, Any, int]]:
    """(column name, value buffer, index) for every variable matching one of the glob patterns.

    Patterns match ``instance.variable``; with no patterns every output is recorded.
    Inputs are recorded when a pattern names them.
    """
    columns: list[tuple[str, Any, int]] = []
    kinds = {"Real": 0, "Integer": 1, "Boolean": 2}
    for rt in execution.runtimes:
        # the master orders its buffers by how often it moves them; columns keep the model's order
        position = {name: i for i, name in enumerate(rt.unit.variables)}
        for table in (rt.out_index, rt.in_index):
            for name in sorted(table, key=lambda n, t=table: (kinds[t[n][0].type_name], position[n])):
                buf, index = table[name]
                columns.append((f"{rt.name}.{name}", buf.values, index))
    outputs = {f"{rt.name}.{n}" for rt in execution.runtimes for n in rt.out_index}
    if not patterns:
        return [c for c in columns if c[0] in outputs]
    chosen = []
    for pattern in patterns:
        hits = [c for c in columns if fnmatch.fnmatchcase(c[0], pattern) and c not in chosen]
        if not hits and not any(fnmatch.fnmatchcase(c[0], pattern) for c in columns):
            raise InputError(f"output pattern {pattern!r} matches no variable", place="outputs",
                             expected="a glob over instance.variable, e.g. 'crane.load.*'")
        chosen.extend(hits)
    return chosen


class _Sampler:
    """Rows every ``interval``: each value is its unit's from the last step it completed at or
    before the row's time (libcosim's last-value reading; see :mod:`orchestrator.engine.aligned`)."""

    def __init__(self, patterns: list[str] | None, interval: float | None) -> None:
        self.patterns = patterns
        self.interval = interval
        self.every = 1
        self.row_every = 1
        self.columns: list[tuple[str, Any, int]] = []
        self._aligned: AlignedValues | None = None

    def _setup(self, execution: Execution) -> None:
        self.columns = select_columns(execution, self.patterns)
        if self.interval:
            ratio = self.interval / execution.base_step
            self.row_every = max(1, round(ratio))
            if abs(ratio - self.row_every) > 1e-9 * max(1.0, ratio):
                raise InputError(f"output interval {self.interval} is not a multiple of the base step "
                                 f"{execution.base_step}", place="outputs.interval",
                                 expected=f"a multiple of {execution.base_step} s")
        self._aligned = AlignedValues(execution, [(name.partition(".")[0], buf, i) for name, buf, i in self.columns],
                                      self.row_every)
        # called at the rows and at the step boundaries of the units latched between them
        self.every = self._aligned.cadence
        for pos, (name, _, _) in enumerate(self.columns):
            instance, _, variable = name.partition(".")
            # fetched only when read: at the rows, or at every step of a unit latched between them
            period = self._aligned.periods[pos] if self._aligned.latched[pos] else self.row_every
            execution.expose(instance, variable, every=period)

    def _row(self, step_index: int) -> list[Any] | None:
        """The row at ``step_index`` (None between rows); latches at every call."""
        aligned = self._aligned
        aligned.latch(step_index)
        return aligned.read() if step_index % self.row_every == 0 else None


_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def header_cell(name: str) -> str:
    """A column name as a spreadsheet will not run it: one that opens like a formula gets a
    leading apostrophe (the csv module's quoting then keeps commas and newlines in their cell)."""
    return "'" + name if name.startswith(_FORMULA_STARTS) else name


def header_line(names: list[str]) -> str:
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow([header_cell(n) for n in names])
    return out.getvalue()


class CsvRecorder(_Sampler):
    """Streams rows to ``results.csv`` as the run goes; every written line is complete.

    Rows go to the file every ``flush_rows`` rows and when one has waited ``flush_seconds`` of
    wall time: the master's thread writes at the next row, and the run's
    :class:`orchestrator.engine.watchdog.Watchdog` calls :meth:`flush_older_than` between rows (a unit
    that hangs, a slow step), both under one lock; all rows at any end the process lives to
    see. A write the disk refuses is undone back to the last whole line and ends the run (see
    docs/architecture.md, results on disk).
    """

    def __init__(self, path: Path, patterns: list[str] | None = None, interval: float | None = None,
                 flush_rows: int = 200, flush_seconds: float = 1.0) -> None:
        super().__init__(patterns, interval)
        self.path = Path(path)
        self.flush_rows = flush_rows
        self.flush_seconds = flush_seconds
        self._file: io.RawIOBase | None = None
        self._pending: list[str] = []
        self._pending_rows = 0
        self._flushed_at = 0.0
        self._good = 0  # bytes of whole lines on disk
        self.write_error: str | None = None
        self.rows = 0  # rows in the file
        self.last_time: float | None = None  # time of the file's last row
        self._pending_last: float | None = None
        self._pending_since = 0.0  # when the oldest waiting row was recorded
        # re-entrant: a signal handler's emergency write may interrupt the master's thread inside it
        self._lock = threading.RLock()

    def start(self, execution: Execution) -> None:
        self._setup(execution)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # unbuffered: each write below is one system call of whole lines, undone if the disk refuses it
        self._file = open(self.path, "wb", buffering=0)  # noqa: SIM115 - held open for the run
        self._write(header_line(["time"] + [c[0] for c in self.columns]))
        self._flushed_at = _time.monotonic()

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        if step_index % self.every:
            return
        values = self._row(step_index)
        if values is None:
            return
        row = [repr(time)]
        row.extend([repr(float(v)) for v in values])
        line = ",".join(row) + "\n"
        with self._lock:
            now = _time.monotonic()
            if not self._pending:
                self._pending_since = now
            self._pending.append(line)
            self._pending_rows += 1
            self._pending_last = time
            if len(self._pending) >= self.flush_rows or now - self._flushed_at >= self.flush_seconds:
                self._write_pending()

    def flush_older_than(self, age: float) -> None:
        """Write the waiting rows if the oldest has waited ``age`` seconds (from the watchdog's
        thread; never raises: a refused write is the master's to report at its next row)."""
        if not self._pending or _time.monotonic() - self._pending_since < age:
            return
        if not self._lock.acquire(blocking=False):
            return  # the master's thread is writing them now
        try:
            self._write_pending()
        except Exception:  # noqa: BLE001 - write_error holds the reason
            pass
        finally:
            self._lock.release()

    def _write(self, text: str) -> None:
        data = memoryview(text.encode("utf-8"))
        done = 0
        try:
            while done < len(data):
                n = self._file.write(data[done:])
                done += n or 0
        except OSError as exc:
            # back to the last whole line: the disk may refuse a write after taking part of it
            try:
                os.ftruncate(self._file.fileno(), self._good)
                self._file.seek(self._good)
            except OSError:
                pass
            self.write_error = exc.strerror or str(exc)
            raise SimulationError(f"cannot write {self.path.name}: {self.write_error}", detail=str(exc)) from None
        self._good += len(data)

    def _write_pending(self) -> None:
        if self._file is not None and self._pending and self.write_error is not None:
            # the watchdog's write met the full disk: the run ends at the master's next write
            raise SimulationError(f"cannot write {self.path.name}: {self.write_error}")
        if self._file is not None and self._pending:
            rows = self._pending_rows
            text = "".join(self._pending)
            self._pending.clear()
            self._pending_rows = 0
            try:
                self._write(text)
            finally:
                self._flushed_at = _time.monotonic()
            # what the summary reports is what the file holds
            self.rows += rows
            self.last_time = self._pending_last

    def flush_now(self) -> None:
        """Write the pending rows and close, never raising (a signal handler's or the watchdog's
        last act; the lock waits for a write the master's thread is in the middle of)."""
        if not self._lock.acquire(timeout=2.0):
            return  # a write that never ends (a hung disk): a second writer would only tear its line
        try:
            self._write_pending()
        except Exception:  # noqa: BLE001 - the file ends at its last whole line all the same
            pass
        finally:
            self._close()
            self._lock.release()

    def _close(self) -> None:
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
            self._file = None

    def finish(self, execution: Execution) -> None:
        with self._lock:
            try:
                self._write_pending()
            finally:
                self._close()


class MemoryRecorder(_Sampler):
    """Keeps the recorded values as numpy arrays (the Python API's view of a run)."""

    def __init__(self, patterns: list[str] | None = None, interval: float | None = None) -> None:
        super().__init__(patterns, interval)
        self._rows: list[list[float]] = []

    def start(self, execution: Execution) -> None:
        self._setup(execution)

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        if step_index % self.every == 0:
            values = self._row(step_index)
            if values is not None:
                self._rows.append([time] + [float(v) for v in values])

    def finish(self, execution: Execution) -> None:
        pass

    @property
    def names(self) -> list[str]:
        return ["time"] + [c[0] for c in self.columns]

    def arrays(self) -> dict[str, np.ndarray]:
        data = np.array(self._rows, dtype=float).reshape(-1, len(self.columns) + 1)
        return {name: data[:, i] for i, name in enumerate(self.names)}


def read_header(path: Path) -> tuple[list[str], int]:
    """The column names of a results.csv (the csv module's quoting undone) and the lines the
    header spans (a quoted name may hold a newline)."""
    with open(path, encoding="utf-8", newline="") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        return header, reader.line_num


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a results.csv back into arrays by column name."""
    path = Path(path)
    with open(path, encoding="utf-8", newline="") as f:
        # the csv module's quoting: a name with a comma or a newline is one quoted cell
        header = next(csv.reader(f), [])
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    if data.size == 0:
        return {name: np.zeros(0) for name in header}
    return {name: data[:, i] for i, name in enumerate(header)}
