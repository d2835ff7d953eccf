"""Compose SSD systems from the project's units by the naming contract.

A signal keeps its variable name on both ends of a connection (docs/architecture.md#wiring), so a
system is the list of instances: every input is wired to the one instance whose output
has the same name. Ambiguous or missing sources are errors unless stated explicitly.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.formats.ssp import (
    Component,
    Connection,
    Connector,
    Parameter,
    ParameterBinding,
    ParameterSet,
    PowerBond,
    SystemStructure,
    write_ssd,
)
from orchestrator.model.system import FmuResolver, describe_fmu, variables_of


@dataclass
class InstanceSpec:
    name: str
    model: str  # project unit name, e.g. "CraneMultibody"
    step_size: float | None = None
    parameters: dict[str, Any] = field(default_factory=dict)


def compose(name: str, instances: list[InstanceSpec], base_step: float, stop_time: float | None = None,
            sources: dict[str, str] | None = None, unconnected_ok: tuple[str, ...] = (),
            power_bonds: list[PowerBond] | None = None, *, resolver: FmuResolver) -> SystemStructure:
    """A system wiring every input to the same-named output of another instance.

    ``sources`` settles ambiguities: ``{"control.wire.length": "winch"}``. Inputs listed
    in ``unconnected_ok`` (``instance.variable``) keep their start value (operator inputs).
    ``resolver`` gives each model's FMU (:data:`orchestrator.crane.resolver.PROJECT_UNITS`).
    """
    sources = dict(sources or {})
    described = {}
    for spec in instances:
        md, _ = describe_fmu(resolver.fmu(spec.model))
        described[spec.name] = variables_of(md)
    outputs_by_name: dict[str, list[str]] = {}
    for inst, variables in described.items():
        for v in variables.values():
            if v.causality == "output":
                outputs_by_name.setdefault(v.name, []).append(inst)
    components, connections = [], []
    used_outputs: dict[str, set[str]] = {s.name: set() for s in instances}
    for spec in instances:
        variables = described[spec.name]
        for v in variables.values():
            if v.causality != "input":
                continue
            key = f"{spec.name}.{v.name}"
            if key in sources:
                src = sources[key]
                if src is None:
                    continue
                if src not in described or v.name not in described[src] or \
                        described[src][v.name].causality != "output":
                    raise InputError(f"{key}: instance {src!r} has no output {v.name!r}", place="sources")
                candidates = [src]
            else:
                candidates = [c for c in outputs_by_name.get(v.name, []) if c != spec.name]
            if len(candidates) > 1:
                raise InputError(f"input {key} could come from {', '.join(candidates)}", place="sources",
                                 expected=f"sources={{'{key}': one of them}}")
            if not candidates:
                if key in unconnected_ok:
                    continue
                raise InputError(f"input {key} has no same-named output in the system", place="instances",
                                 expected="an instance providing it, or list it in unconnected_ok")
            connections.append(Connection(candidates[0], v.name, spec.name, v.name))
            used_outputs[candidates[0]].add(v.name)
    for spec in instances:
        variables = described[spec.name]
        comp = Component(spec.name, f"{spec.model}.fmu", step_size=spec.step_size)
        fed = {c.end_connector for c in connections if c.end_element == spec.name}
        for v in variables.values():
            # Unconnected inputs (operator inputs) get no connector: they keep their start value
            # until a scenario's timeline or event sets them.
            if v.type_name != "String" and (v.causality == "output" or (v.causality == "input" and v.name in fed)):
                comp.connectors.append(Connector(v.name, v.causality, v.type_name, v.unit))
        if spec.parameters:
            params = []
            for pname, value in spec.parameters.items():
                var = variables.get(pname)
                if var is None:
                    raise InputError(f"{spec.model} has no variable {pname!r}", place=f"{spec.name}.parameters")
                params.append(Parameter(pname, var.type_name, value, var.unit if var.type_name == "Real" else None))
            comp.bindings.append(ParameterBinding(ParameterSet(f"{spec.name}_parameters", params)))
        components.append(comp)
    return SystemStructure(name, name, components, connections, 0.0, stop_time, base_step,
                           power_bonds=list(power_bonds or []))


def write_system(system: SystemStructure, folder: Path, copy_fmus: FmuResolver | None = None) -> Path:
    """Write ``SystemStructure.ssd`` (and, with ``copy_fmus``, the FMUs that resolver gives beside it)."""
    folder.mkdir(parents=True, exist_ok=True)
    if copy_fmus is not None:
        for comp in system.components:
            shutil.copy2(copy_fmus.fmu(Path(comp.source).stem), folder / comp.source)
    path = folder / "SystemStructure.ssd"
    write_ssd(system, path)
    return path
