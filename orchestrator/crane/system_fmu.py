"""``cranesim export --system-fmu SYSTEM``: a whole system as one FMI 2.0 co-simulation FMU.

    cranesim export --system-fmu hydraulic --out export/
    -> export/OffshoreCrane_hydraulic.fmu

The FMU carries the system file with its unit FMUs, an ``interface.json`` naming the inner
variables it shows, and cranesim's master (the ``orchestrator`` and ``units`` packages); its
slave is :mod:`orchestrator.crane.system_fmu_slave`, whose docstring gives the FMI semantics.

The interface defaults serve an operator: the controller's joystick, winch and mode inputs;
the tip, payload, sway, wire tension, every pressure and the ship's motion as outputs; the
sea state, payload mass, wire length and start attitude as parameters. ``--expose
instance.variable`` adds any other inner variable with its own causality (an input stays an
input, a parameter a parameter, anything else is shown as an output). Names, units,
descriptions, limits and start values come from the inner model descriptions; an outer
variable keeps its inner ``instance.variable`` name.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from orchestrator.errors import BuildError, InputError

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parents[1]
SLAVE_TEMPLATE = PACKAGE_ROOT / "system_fmu_slave.py"
TEMPLATE_CLASS = "OffshoreCrane"

DEFAULT_INPUTS = ("control.cmd.vx", "control.cmd.vy", "control.cmd.vz", "control.cmd.winch_speed",
                  "control.mode.ahc", "control.mode.antisway")
DEFAULT_OUTPUTS = ("crane.tip.x", "crane.tip.y", "crane.tip.z", "crane.load.x", "crane.load.y", "crane.load.z",
                   "crane.sway.x", "crane.sway.y", "crane.wire.tension", "crane.wire.length",
                   "ship.heave", "ship.roll", "ship.pitch", "ship.wave_elevation")
DEFAULT_PARAMETERS = ("crane.load.mass", "crane.slew.angle0", "crane.boom.angle0", "crane.jib.angle0",
                      "crane.sway.x0", "crane.sway.y0", "winch.wire.length0", "actuators.wire.length0")
SEA_STATE_PREFIXES = ("sea.", "heave.", "roll.", "pitch.", "ramp_time")
PRESSURE_UNIT = "Pa"


@dataclass(frozen=True)
class InterfaceVariable:
    """One variable of the system FMU: an inner ``instance.variable`` shown outside."""

    name: str
    instance: str
    variable: str
    causality: str  # input, output or parameter (outside)
    type: str
    unit: str | None
    description: str
    start: Any
    min: float | None = None
    max: float | None = None


def resolve_system_argument(system: str) -> Path:
    """``ideal``/``hydraulic`` (a shipped system) or a path to an ``.ssd``, ``.ssp`` or OSP file."""
    from orchestrator.crane.shipped import SYSTEMS_DIR

    shipped = SYSTEMS_DIR / system / "SystemStructure.ssd"
    if "/" not in system and "." not in system:
        if shipped.is_file():
            return shipped
        names = sorted(p.parent.name for p in SYSTEMS_DIR.glob("*/SystemStructure.ssd"))
        raise InputError(f"no shipped system named {system!r}", place="command line",
                         expected="one of " + ", ".join(names) + ", or a path to an .ssd, .ssp or "
                         "OspSystemStructure.xml file")
    path = Path(system)
    if not path.exists():
        raise InputError("system file not found", file=str(path),
                         expected="an existing .ssd, .ssp or OspSystemStructure.xml file")
    return path


def _starting(md_var: Any, info: Any) -> Any:
    start = info.start
    if start is None:
        start = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[info.type_name]
    if info.type_name == "Real":
        return float(start)
    if info.type_name == "Integer":
        return int(start)
    if info.type_name == "Boolean":
        return start in (True, 1, "true", "1")
    return str(start)


def _limit(value: Any) -> float | None:
    if value in (None, ""):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def choose_interface(system: Any, expose: list[str] | tuple[str, ...] = ()) -> list[InterfaceVariable]:
    """The default operator interface of a loaded system plus the ``expose``d variables."""
    wanted: dict[str, str | None] = {}  # instance.variable -> outside causality (None: its own)
    for name in DEFAULT_PARAMETERS:
        wanted[name] = "parameter"
    for unit in system.units.values():
        for var in unit.variables.values():
            full = f"{unit.name}.{var.name}"
            if unit.model_name == "ShipMotion" and var.causality == "parameter" \
                    and var.name.startswith(SEA_STATE_PREFIXES):
                wanted[full] = "parameter"
            elif var.causality == "output" and var.unit == PRESSURE_UNIT:
                wanted[full] = "output"
    for name in DEFAULT_INPUTS:
        wanted[name] = "input"
    for name in DEFAULT_OUTPUTS:
        wanted[name] = "output"
    chosen: dict[str, InterfaceVariable] = {}
    for name, causality in wanted.items():
        found = _inner(system, name)
        if found is not None:
            chosen[name] = _interface_variable(name, *found, causality)
    for name in expose:
        found = _inner(system, name)
        if found is None:
            raise InputError(f"--expose {name}: the system has no such variable", place="command line",
                             expected="instance.variable of the system, e.g. "
                             + ", ".join(sorted(f"{u}.{v}" for u, v in _some_names(system))))
        chosen[name] = _interface_variable(name, *found, None)
    if not any(v.causality == "output" for v in chosen.values()):
        raise InputError("the system FMU would have no outputs", place="command line",
                         expected="a system with a crane, or --expose instance.variable for the outputs wanted")
    return list(chosen.values())


def _some_names(system: Any, limit: int = 5) -> list[tuple[str, str]]:
    names = [(u.name, v.name) for u in system.units.values() for v in u.variables.values()
             if v.causality in ("output", "input", "parameter")]
    return names[:limit]


def _inner(system: Any, name: str) -> tuple[Any, Any, Any] | None:
    instance, _, variable = name.partition(".")
    unit = system.units.get(instance)
    if unit is None or variable not in unit.variables:
        return None
    md_var = next(v for v in unit.model_description.modelVariables if v.name == variable)
    return unit, unit.variables[variable], md_var


def _interface_variable(name: str, unit: Any, info: Any, md_var: Any, causality: str | None) -> InterfaceVariable:
    inner = info.causality
    if causality is None:
        causality = inner if inner in ("input", "parameter") else "output"
    if causality == "input" and inner != "input":
        raise InputError(f"{name} is a {inner} of {unit.name}, not an input", place="command line",
                         expected="an inner input to show as an input")
    if causality == "parameter" and inner != "parameter":
        raise InputError(f"{name} is a {inner} of {unit.name}, not a parameter", place="command line",
                         expected="an inner parameter to show as a parameter")
    start = unit.start_values.get(info.name, None)
    start = _starting(md_var, info) if start is None else start
    if info.type_name == "Real":
        start = float(start)
    return InterfaceVariable(name, unit.name, info.name, causality, info.type_name, info.unit,
                             md_var.description or "", start, _limit(getattr(md_var, "min", None)),
                             _limit(getattr(md_var, "max", None)))


def _class_name(system_name: str) -> str:
    cleaned = re.sub(r"\W", "_", system_name).strip("_") or "system"
    return f"{TEMPLATE_CLASS}_{cleaned}"


def _stage_system(system: Any, ssd: Path, folder: Path) -> str:
    """The system as a self-contained folder (SSD, FMUs, .ssv) inside the FMU; its SSD path."""
    from orchestrator.crane.export import write_ssp_members
    from orchestrator.formats.ssp import read_ssd

    structure = read_ssd(ssd)
    fmus = {Path(comp.source).stem: system.units[comp.name].fmu_path for comp in structure.components}
    for name, data in write_ssp_members(copy.deepcopy(structure), fmus, ssd.name).items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, Path):
            shutil.copy2(data, target)
        else:
            target.write_bytes(data)
    return "system/SystemStructure.ssd"


def _copy_package(name: str, target: Path) -> None:
    shutil.copytree(REPO_ROOT / name, target / name,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "replay_assets"))


def export_system_fmu(system_argument: str, out_dir: Path, expose: list[str] | tuple[str, ...] = (),
                      stop_time: float | None = None) -> Path:
    """Build the system FMU of ``system_argument`` into ``out_dir``; returns its path."""
    from orchestrator.crane.resolver import load_system

    ssd = resolve_system_argument(system_argument)
    system = load_system(ssd)
    if ssd.suffix.lower() == ".xml" and ssd.name != "SystemStructure.ssd":
        raise InputError("an OSP configuration cannot be packed into a system FMU yet", file=str(ssd),
                         expected="a SystemStructure.ssd or an .ssp package")
    system_name = system_argument if ssd.name == "SystemStructure.ssd" and ssd.parent.name == system_argument \
        else (ssd.parent.name if ssd.name == "SystemStructure.ssd" else ssd.stem)
    variables = choose_interface(system, expose)
    decimations = [u.decimation for u in system.units.values()]
    cycle = math.lcm(*decimations) if decimations else 1
    class_name = _class_name(system_name)
    structure_stop = system.structure.stop_time
    interface = {
        "description": f"cranesim system {system_name!r} as one co-simulation FMU: "
                       + ", ".join(f"{u.name} ({u.model_name}, {u.step_size:g} s)" for u in system.units.values()),
        "system": "system/SystemStructure.ssd",
        "base_step": system.base_step,
        "default_step": system.base_step * cycle,
        "stop_time": stop_time if stop_time is not None else (structure_stop or 60.0),
        "variables": [asdict(v) for v in variables],
    }
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{class_name}.fmu"
    with tempfile.TemporaryDirectory(prefix="cranesim_system_fmu_") as tmp:
        staging = Path(tmp) / "project"
        staging.mkdir()
        _stage_system(system, ssd, staging / "system")
        (staging / "interface.json").write_text(json.dumps(interface, indent=1), encoding="utf-8")
        _copy_package("orchestrator", staging)
        _copy_package("units", staging)
        script = Path(tmp) / f"cranesim_system_{class_name.lower()}.py"
        text = SLAVE_TEMPLATE.read_text(encoding="utf-8")
        script.write_text(text.replace(f"class {TEMPLATE_CLASS}(", f"class {class_name}(", 1), encoding="utf-8")
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        proc = subprocess.run([sys.executable, "-m", "orchestrator.crane.system_fmu", str(script), str(staging),
                               str(target)], capture_output=True, text=True, env=env, cwd=str(REPO_ROOT))
        if proc.returncode != 0 or not target.is_file():
            raise BuildError(f"building {target.name} failed:\n{proc.stderr.strip()[-4000:]}", file=str(ssd))
    return target


def _build_in_this_process(script: Path, staging: Path, target: Path) -> None:
    """PythonFMU's builder imports the slave module: run in a child process (see build.py)."""
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="cranesim_system_fmu_out_") as out:
        project = [p for p in staging.iterdir()]
        built = FmuBuilder.build_FMU(script, dest=Path(out), project_files=project,
                                     canGetAndSetFMUstate="true", canSerializeFMUstate="false",
                                     needsExecutionTool="false")
        partial = target.with_suffix(f".{os.getpid()}.partial")
        shutil.copy2(built, partial)
        os.replace(partial, target)


if __name__ == "__main__":
    _build_in_this_process(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]))
