"""Messages the units log through the FMI logger, with the simulated time they came at
(docs/architecture.md, "Unit messages").

Warnings and errors (a cavitating circuit, an angle clipped at its end stop, a failed set-up)
go to the ``cranesim.units`` logger, which Python prints on stderr unless the program
configures logging otherwise, and into ``summary.json`` (``unit_messages``). Ordinary
messages are counted only: a unit may log one per step.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from orchestrator.slaves.fmi import LogRecord

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
KEEP = 500  # messages kept for summary.json; a unit that warns every step must not fill it

_LOGGER = logging.getLogger("cranesim.units")


class UnitLog:
    """The log sink of every unit of one execution."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self.entries: list[dict[str, Any]] = []
        self.counts: dict[str, int] = {}
        self.dropped = 0

    def __call__(self, record: LogRecord) -> None:
        status = STATUS_NAMES.get(record.status, str(record.status))
        self.counts[status] = self.counts.get(status, 0) + 1
        if record.status < 1:
            return
        try:
            time = float(self._clock())
        except Exception:  # noqa: BLE001 - a message during set-up, before the clock exists
            time = None
        message = record.message.strip()
        if len(self.entries) < KEEP:
            self.entries.append({"time": time, "instance": record.instance, "status": status,
                                 "category": record.category, "message": message})
        else:
            self.dropped += 1
        first_line = message.splitlines()[0] if message else ""
        at = f" at t={time:g} s" if time is not None else ""
        level = logging.WARNING if record.status == 1 else logging.ERROR
        _LOGGER.log(level, "%s %s%s: %s", record.instance, status, at, first_line)

    def summary(self) -> dict[str, Any]:
        return {"unit_messages": self.entries, "unit_message_counts": dict(self.counts),
                "unit_messages_dropped": self.dropped}
