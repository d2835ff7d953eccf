"""cranesim orchestrator: SSP systems, the co-simulation master, scenarios, results, CLI
(docs/architecture.md, "Layers")."""

from importlib.metadata import PackageNotFoundError, version

try:
    # one source: pyproject.toml, through the installed package's metadata
    __version__ = version("cranesim")
except PackageNotFoundError:  # a copy of the code outside any installation (inside a system FMU)
    __version__ = "0+unknown"
