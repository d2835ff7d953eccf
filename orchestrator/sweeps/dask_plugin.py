"""The workers of a Dask LocalCluster that a sweep starts die with the sweep.

distributed's worker watches its parent from a thread, which a case holding the GIL in a C call
starves; :class:`DieWithSweep` also has the kernel kill each worker when the sweep's process
ends, even by SIGKILL (:mod:`orchestrator.slaves.lifeline`). Its own module: it imports distributed,
which only a Dask sweep needs. See docs/architecture.md (processes).
"""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin


class DieWithSweep(WorkerPlugin):
    """Runs ``setup`` in every worker of the cluster, restarted ones too."""

    def __init__(self, parent_pid: int) -> None:
        self.parent_pid = parent_pid

    def setup(self, worker: Any) -> None:
        from orchestrator.slaves.lifeline import die_with_parent

        die_with_parent(self.parent_pid)
