"""The master algorithms: Jacobi, Gauss-Seidel, ECCO (docs/architecture.md#one-base-step)."""

from orchestrator.engine.algorithms.ecco import EccoAlgorithm, EccoParameters
from orchestrator.engine.algorithms.gauss_seidel import GaussSeidelAlgorithm
from orchestrator.engine.algorithms.jacobi import JacobiAlgorithm

__all__ = ["EccoAlgorithm", "EccoParameters", "GaussSeidelAlgorithm", "JacobiAlgorithm"]
