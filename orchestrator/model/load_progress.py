"""Progress lines on stderr while a big system loads and instantiates.

A system of thousands of components takes tens of seconds before its first step (reading and
checking each one, then one FMU instance each); without a sign of life that looks like a hang.
Systems of at least ``BIG_SYSTEM`` components get a line at most every ``EVERY_S`` seconds and
one at the end; smaller ones stay quiet. See docs/architecture.md (one base step, set-up).
"""

from __future__ import annotations

import sys
import time

BIG_SYSTEM = 1000
EVERY_S = 2.0


class LoadProgress:
    """``tick(done)`` after each of ``total`` items of the phase ``what``."""

    def __init__(self, what: str, total: int) -> None:
        self.what = what
        self.total = total
        self.on = total >= BIG_SYSTEM
        self.started = self._last = time.monotonic()

    def tick(self, done: int) -> None:
        if not self.on:
            return
        now = time.monotonic()
        if done >= self.total or now - self._last >= EVERY_S:
            self._last = now
            print(f"cranesim: {self.what}: {done} of {self.total} ({now - self.started:.1f} s)", file=sys.stderr,
                  flush=True)
