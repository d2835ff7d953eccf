"""A bounded, least-recently-used cache for the kernel's module-level memos (compiled graphs,
generated C texts, loaded libraries): a sweep over many parameter sets would otherwise keep
every compiled model of every case alive for the life of the process (issue 24)."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any


class BoundedCache(OrderedDict):
    """A dict that keeps its ``limit`` most recently used entries (reads count as use)."""

    def __init__(self, limit: int) -> None:
        super().__init__()
        if limit < 1:
            raise ValueError(f"limit must be at least 1, got {limit!r}")
        self.limit = limit

    def get(self, key: Any, default: Any = None) -> Any:
        if key in self:
            self.move_to_end(key)
            return super().__getitem__(key)
        return default

    def __setitem__(self, key: Any, value: Any) -> None:
        super().__setitem__(key, value)
        self.move_to_end(key)
        while len(self) > self.limit:
            self.popitem(last=False)
