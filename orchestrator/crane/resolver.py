"""The project's units as an :class:`orchestrator.model.system.FmuResolver`: a system that names
``CraneMultibody.fmu`` with no such file beside it gets the FMU built from ``units/`` (cached by
content; docs/architecture.md, "Layers")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from orchestrator.crane.build import ensure_fmu
from orchestrator.crane.catalog import project_units
from orchestrator.model.system import LoadedSystem
from orchestrator.model.system import load_system as model_load_system


class ProjectUnits:
    """The units of :mod:`orchestrator.crane.catalog`, built on first use by :func:`ensure_fmu`."""

    def names(self) -> list[str]:
        return sorted(project_units())

    def fmu(self, name: str) -> Path:
        return ensure_fmu(name)


PROJECT_UNITS = ProjectUnits()


def load_system(path: str | Path, overrides: dict[str, Any] | None = None, **options: Any) -> LoadedSystem:
    """:func:`orchestrator.model.system.load_system` with the project's units as its resolver:
    the public ``cranesim.load_system``, for which the shipped systems just work."""
    options.setdefault("resolver", PROJECT_UNITS)
    return model_load_system(path, overrides, **options)
