"""Loading a system is pure: the model layer builds no FMU itself; a component that names a project
unit by its model is found through the resolver the caller passes (docs/architecture.md, "Layers")."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import REPO

import cranesim
from orchestrator.crane.resolver import PROJECT_UNITS
from orchestrator.errors import InputError, InputErrors
from orchestrator.formats.ssp import read_ssd
from orchestrator.model.system import load_system
from orchestrator.model.wiring import write_system

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


class CountingResolver:
    """The project's units, remembering what the loader asked for."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def names(self) -> list[str]:
        return PROJECT_UNITS.names()

    def fmu(self, name: str) -> Path:
        self.asked.append(name)
        return PROJECT_UNITS.fmu(name)


def test_without_a_resolver_a_unit_named_by_its_model_is_not_found_and_nothing_is_built(tmp_path):
    ssd = write_system(read_ssd(IDEAL), tmp_path)  # the SSD alone, no FMU beside it
    with pytest.raises(InputErrors) as exc:
        load_system(ssd)
    # one problem per component, each at its line, none offering project units
    assert len(exc.value.problems) == len(read_ssd(IDEAL).components)
    for problem in exc.value.problems:
        assert "not found next to the system file" in str(problem) and problem.file == str(ssd)
        assert problem.expected == "an existing .fmu path" and problem.line is not None


def test_with_a_resolver_the_loader_asks_it_for_each_model_the_system_names(tmp_path):
    ssd = write_system(read_ssd(IDEAL), tmp_path)
    resolver = CountingResolver()
    system = load_system(ssd, resolver=resolver)
    assert sorted(set(resolver.asked)) == sorted({u.model_name for u in system.units.values()})
    structure = read_ssd(IDEAL)
    structure.components[0].source = "NoSuchUnit.fmu"
    with pytest.raises(InputError) as exc:  # a model the resolver does not know: its names are offered
        load_system(write_system(structure, tmp_path / "other"), resolver=resolver)
    assert exc.value.expected == "an existing .fmu path or one of the project units: " + ", ".join(resolver.names())


def test_the_public_load_system_passes_the_project_units():
    system = cranesim.load_system(IDEAL)
    assert {u.model_name for u in system.units.values()} >= {"CraneMultibody", "CraneController"}
