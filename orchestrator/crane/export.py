"""``cranesim export``: the units and shipped systems packaged for other tools.

    OUT/fmus/<Unit>.fmu, <Unit>_OspModelDescription.xml, <Unit>.requirements.txt
    OUT/<system>.ssp                     SystemStructure.ssd, resources/*.fmu, resources/*.ssv
    OUT/<system>/OspSystemStructure.xml  + the FMUs and their OSP model descriptions
    OUT/<system>/scenarios/<name>.json   libcosim scenario files from scenario time events
"""

from __future__ import annotations

import ast
import copy
import importlib.metadata
import shutil
import sys
import zipfile
from pathlib import Path

from orchestrator.crane.build import bundled_packages, ensure_fmu
from orchestrator.crane.catalog import UNITS_ROOT, project_units
from orchestrator.formats.osp import PortSpec, model_description_xml, system_structure_xml
from orchestrator.formats.ssp import ParameterBinding, SystemStructure, read_ssd, ssd_element, validate_schema
from units.common.si_units import UNIT_EXPONENTS

REPO_ROOT = UNITS_ROOT.parent
SYSTEMS_DIR = REPO_ROOT / "scenarios" / "systems"


def third_party_requirements(script: Path) -> list[str]:
    """``package==version`` lines for what a unit's bundled code imports from outside the stdlib."""
    modules: set[str] = set()
    files = [script] + [f for pkg in bundled_packages(script) for f in (UNITS_ROOT / pkg).rglob("*.py")]
    for file in files:
        for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                modules.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules.add(node.module.split(".")[0])
    modules -= set(sys.stdlib_module_names) | {"units", "pythonfmu", "__future__"}
    dists = importlib.metadata.packages_distributions()
    lines = set()
    for module in modules:
        candidates = dists.get(module, [module])
        exact = [d for d in candidates if d.lower().replace("-", "_") == module.lower()]
        for dist in exact or candidates:
            try:
                lines.add(f"{dist}=={importlib.metadata.version(dist)}")
            except importlib.metadata.PackageNotFoundError:
                lines.add(dist)
    return sorted(lines, key=str.lower)


def _unit_of_component(system: SystemStructure) -> dict[str, str]:
    return {c.name: Path(c.source).stem for c in system.components}


def port_group_connections(system: SystemStructure) -> tuple[list[tuple[str, str, str, str]], set]:
    """Pairs of ports joined in the system (every variable of both connected), as OSP group connections."""
    units = project_units()
    model_of = _unit_of_component(system)
    by_pair: dict[tuple[str, str], list] = {}
    for c in system.connections:
        by_pair.setdefault((c.start_element, c.end_element), []).append(c)
    groups, covered = [], set()
    names = list(model_of)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ports_a = {p.name: p for p in units[model_of[a]].ports} if model_of[a] in units else {}
            ports_b = {p.name: p for p in units[model_of[b]].ports} if model_of[b] in units else {}
            for name in sorted(set(ports_a) & set(ports_b)):
                pa = ports_a[name]
                links = {(c.start_element, c.start_connector, c.end_element, c.end_connector)
                         for c in by_pair.get((a, b), []) + by_pair.get((b, a), []) if not c.has_transformation}
                wanted = set()
                for var in (pa.effort, pa.flow):
                    for x, y in ((a, b), (b, a)):
                        wanted.add((x, var, y, var))
                hits = links & wanted
                if len(hits) == 2:
                    groups.append((a, name, b, name))
                    covered |= hits
    return groups, covered


def write_ssp_members(system: SystemStructure, fmus: dict[str, Path], label: str) -> dict[str, bytes | Path]:
    """The members of a self-contained ``.ssp`` of ``system`` (changed in place): the SSD with
    its FMUs under ``resources/`` and each component's parameter values in an ``.ssv`` file.
    ``fmus`` maps a component source's stem to the FMU file to pack."""
    from lxml import etree

    from orchestrator.formats.ssp import ParameterSet, ssv_element

    members: dict[str, bytes | Path] = {}
    ssv_files: dict[str, bytes] = {}
    for comp in system.components:
        model = Path(comp.source).stem
        comp.source = f"resources/{model}.fmu"
        merged = comp.parameter_values()
        if merged:
            pset = ParameterSet(f"{comp.name}_parameters", list(merged.values()))
            ssv_files[f"resources/{comp.name}.ssv"] = etree.tostring(ssv_element(pset), pretty_print=True,
                                                                     xml_declaration=True, encoding="UTF-8")
            comp.bindings = [ParameterBinding(pset, source=f"resources/{comp.name}.ssv")]
    root = ssd_element(system)
    validate_schema(root, "SystemStructureDescription.xsd", label)
    members["SystemStructure.ssd"] = etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    for comp in system.components:
        model = Path(comp.source).stem
        members.setdefault(f"resources/{model}.fmu", fmus[model])
    members.update(ssv_files)
    return members


def export_system(ssd: Path, out: Path, fmus: dict[str, Path]) -> dict[str, Path]:
    """Write ``<name>.ssp`` and the OSP folder of one system; returns what was written."""
    system = read_ssd(ssd)
    name = ssd.parent.name
    written: dict[str, Path] = {}
    ssp_path = out / f"{name}.ssp"
    with zipfile.ZipFile(ssp_path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for arc, data in write_ssp_members(copy.deepcopy(system), fmus, f"{name}.ssp").items():
            if isinstance(data, Path):
                zf.write(data, arc)
            else:
                zf.writestr(arc, data)
    written["ssp"] = ssp_path
    # OSP: the system structure, the FMUs and their variable groups side by side.
    osp_dir = out / name
    osp_dir.mkdir(parents=True, exist_ok=True)
    groups, covered = port_group_connections(system)
    (osp_dir / "OspSystemStructure.xml").write_bytes(system_structure_xml(system, groups, covered))
    for model in {Path(c.source).stem for c in system.components}:
        shutil.copy2(fmus[model], osp_dir / f"{model}.fmu")
        shutil.copy2(fmus[model].parent / f"{model}_OspModelDescription.xml", osp_dir)
    written["osp"] = osp_dir / "OspSystemStructure.xml"
    return written


def unit_fmu_files(fmu_dir: Path, overrides: dict[str, Path] | None = None) -> dict[str, Path]:
    """Every project unit's FMU copied into ``fmu_dir`` with its OSP model description (and, for a
    PythonFMU one, the Python packages it needs); ``overrides`` gives an FMU to use instead of the
    unit's PythonFMU build (a native FMU of orchestrator.crane.native_export)."""
    from orchestrator.model.system import describe_fmu, variables_of

    fmus: dict[str, Path] = {}
    for name, unit in project_units().items():
        target = fmu_dir / f"{name}.fmu"
        given = (overrides or {}).get(name)
        shutil.copy2(given or ensure_fmu(name), target)
        fmus[name] = target
        md, _ = describe_fmu(target)
        variables = variables_of(md)
        ports = [PortSpec(p.name, p.kind, p.effort, p.flow) for p in unit.ports
                 if p.effort in variables and p.flow in variables]
        units = {v: variables[v].unit for p in ports for v in (p.effort, p.flow)}
        description = model_description_xml(ports, units, UNIT_EXPONENTS)
        (fmu_dir / f"{name}_OspModelDescription.xml").write_bytes(description)
        if given is None:
            reqs = third_party_requirements(unit.script)
            (fmu_dir / f"{name}.requirements.txt").write_text(
                f"# Python packages {name}.fmu imports; the host interpreter must have them.\n" + "\n".join(reqs)
                + "\n")
    return fmus


def export_all(out: Path, systems_dir: Path = SYSTEMS_DIR) -> dict[str, object]:
    """The project's FMUs with their OSP model descriptions and requirements, and every shipped
    system as an .ssp and an OSP configuration (the scenarios:
    :func:`orchestrator.scenario.libcosim_scenario.export_scenarios`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmu_dir = out / "fmus"
    fmu_dir.mkdir(exist_ok=True)
    fmus = unit_fmu_files(fmu_dir)
    result: dict[str, object] = {"fmus": fmus, "systems": {}}
    for ssd in sorted(Path(systems_dir).glob("*/SystemStructure.ssd")):
        result["systems"][ssd.parent.name] = export_system(ssd, out, fmus)
    return result
