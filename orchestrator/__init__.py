"""cranesim orchestrator: SSP systems, the co-simulation master, scenarios, results, CLI."""

__version__ = "0.1.0"
