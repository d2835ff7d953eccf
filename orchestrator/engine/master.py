"""The co-simulation master, as one import. The execution, the algorithms and their parts live
in their own modules of ``orchestrator.engine`` (docs/architecture.md#layers): ``execution``,
``runtime``, ``transfers``, ``phases``, ``batching``, ``initialization``, ``codegen``,
``capabilities`` and ``algorithms/``; this module keeps their names importable from where they
always were."""

from __future__ import annotations

from orchestrator.engine.algorithms.ecco import EccoAlgorithm, EccoParameters
from orchestrator.engine.algorithms.gauss_seidel import GaussSeidelAlgorithm
from orchestrator.engine.algorithms.jacobi import JacobiAlgorithm
from orchestrator.engine.capabilities import Algorithm, Manipulator, Observer
from orchestrator.engine.execution import Execution, SlaveFactory
from orchestrator.engine.initialization import InitReport
from orchestrator.engine.runtime import UnitRuntime, UnitStats
from orchestrator.engine.transfers import SumTransfer, Transfer, compile_transfers

__all__ = [
    "Algorithm",
    "EccoAlgorithm",
    "EccoParameters",
    "Execution",
    "GaussSeidelAlgorithm",
    "InitReport",
    "JacobiAlgorithm",
    "Manipulator",
    "Observer",
    "SlaveFactory",
    "SumTransfer",
    "Transfer",
    "UnitRuntime",
    "UnitStats",
    "compile_transfers",
]
