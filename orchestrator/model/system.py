"""A system ready to run: SSD read, FMUs resolved, every connection and value checked."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from orchestrator.errors import InputError, InputErrors
from orchestrator.formats.ssp import (
    Component,
    Connection,
    SumConnection,
    SystemStructure,
    parse_xml_bytes,
    read_ssd,
    safe_extract,
)
from orchestrator.model.load_progress import LoadProgress


@dataclass(frozen=True)
class VariableInfo:
    name: str
    vr: int
    type_name: str
    causality: str
    variability: str
    unit: str | None
    start: Any
    minimum: float | None = None  # the model description's min/max (declared type's when the variable has none)
    maximum: float | None = None
    description: str = ""
    enumeration: tuple[tuple[int, str, str], ...] = ()  # (value, name, description) of an Enumeration type


@dataclass
class UnitInstance:
    """A component of the system with its FMU's description."""

    name: str
    fmu_path: Path
    model_description: ModelDescription
    unzip_dir: Path
    variables: dict[str, VariableInfo]
    step_size: float
    decimation: int
    start_values: dict[str, Any] = field(default_factory=dict)  # name -> value set before initialization

    @property
    def model_name(self) -> str:
        return self.model_description.modelName


@dataclass
class ResolvedConnection:
    source: str
    source_variable: str
    target: str
    target_variable: str
    type_name: str
    factor: float
    offset: float
    line: int | None


@dataclass
class ResolvedBond:
    """A power bond: ``effort_side`` gives the effort and receives the flow; ``flow_side`` the opposite."""

    name: str
    effort_side: str
    effort_output: str  # on effort_side
    flow_input: str  # on effort_side
    flow_side: str
    flow_output: str  # on flow_side
    effort_input: str  # on flow_side


@dataclass
class LoadedSystem:
    structure: SystemStructure
    units: dict[str, UnitInstance]
    connections: list[ResolvedConnection]
    base_step: float
    file: str
    warnings: list[str] = field(default_factory=list)
    sums: list[SumConnection] = field(default_factory=list)
    bonds: list[ResolvedBond] = field(default_factory=list)


# Keyed by path, size and modification time: a long-lived process (a Dask worker) must not
# run a stale copy of an FMU rebuilt at the same path.
_UNPACKED: dict[tuple[Path, int, int], tuple[ModelDescription, Path]] = {}


def _unpack_dir(fmu_path: Path) -> Path:
    """Unpack an FMU once into the cache, keyed by its content: later runs reuse the folder
    (and the Python bytecode its PythonFMU slave compiled there)."""
    import hashlib
    import os

    from orchestrator.formats.archive import cache_dir

    digest = hashlib.sha256(fmu_path.read_bytes()).hexdigest()[:20]
    target = cache_dir().parent / "unpacked" / f"{fmu_path.stem}-{digest}"
    if (target / "modelDescription.xml").is_file():
        return target
    import shutil

    from orchestrator.formats.archive import forget_temporary, temporary_dir

    target.parent.mkdir(parents=True, exist_ok=True)
    # beside the target (one file system, so the move is atomic), and removed at exit unless moved
    partial = temporary_dir(f".partial-{fmu_path.stem}-", parent=target.parent)
    try:
        safe_extract(fmu_path, partial)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)  # a refused FMU leaves nothing behind
        raise
    try:
        os.replace(partial, target)  # atomic: a concurrent run sees the whole folder or none
        forget_temporary(partial)
    except OSError:
        shutil.rmtree(partial, ignore_errors=True)  # another process won the race
    return target


def _unit_of(md: ModelDescription, var) -> str | None:  # fmpy ScalarVariable
    if var.unit:
        return var.unit
    if var.declaredType is not None and getattr(var.declaredType, "unit", None):
        return var.declaredType.unit
    return None


def describe_fmu(fmu_path: Path) -> tuple[ModelDescription, Path]:
    """Model description and unpacked folder of an FMU (unpacked once per process)."""
    fmu_path = Path(fmu_path).resolve()
    if not fmu_path.is_file():
        raise InputError("FMU file not found", file=str(fmu_path))
    stat = fmu_path.stat()
    key = (fmu_path, stat.st_size, stat.st_mtime_ns)
    if key not in _UNPACKED:
        unzip = _unpack_dir(fmu_path)
        try:
            _UNPACKED[key] = _read_unpacked(fmu_path, unzip)
        except InputError:
            import shutil

            shutil.rmtree(unzip, ignore_errors=True)  # a refused FMU leaves nothing in the unpack cache
            raise
    return _UNPACKED[key]


def _read_unpacked(fmu_path: Path, unzip: Path) -> tuple[ModelDescription, Path]:
    """The checks of an unpacked FMU, before anything runs it."""
    md_file = unzip / "modelDescription.xml"
    if not md_file.is_file():
        raise InputError("cannot read its modelDescription.xml: the FMU has none", file=str(fmu_path),
                         expected="an FMU with modelDescription.xml at its top level")
    # Our safe parser first: no entities, no DTD; and the FMI version before fmpy reads it.
    root = parse_xml_bytes(md_file.read_bytes(), f"{fmu_path}!modelDescription.xml")
    version = root.get("fmiVersion")
    # FMI 1.0 co-simulation declares itself by an <Implementation> (CoSimulation_StandAlone/_Tool)
    cosim = root.find("CoSimulation") is not None if version == "2.0" else root.find("Implementation") is not None
    if version not in ("1.0", "2.0") or not cosim:
        kind = "co-simulation" if cosim else "model exchange only"
        raise InputError(f"is FMI {version} {kind}", file=str(fmu_path),
                         expected="an FMI 2.0 or FMI 1.0 co-simulation FMU")
    try:
        md = read_model_description(str(unzip / "modelDescription.xml"), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions for bad files
        raise InputError(f"cannot read its modelDescription.xml: {exc}", file=str(fmu_path)) from None
    if md.fmiVersion not in ("1.0", "2.0") or md.coSimulation is None:
        raise InputError(f"is FMI {md.fmiVersion} {'co-simulation' if md.coSimulation else 'model exchange'}",
                         file=str(fmu_path), expected="an FMI 2.0 or FMI 1.0 co-simulation FMU")
    return md, unzip


def _limit(var, which: str) -> float | None:  # fmpy ScalarVariable
    for source in (var, var.declaredType):
        raw = getattr(source, which, None) if source is not None else None
        if raw not in (None, ""):
            try:
                value = float(raw)
            except (TypeError, ValueError):
                return None
            return value if math.isfinite(value) else None
    return None


def variables_of(md: ModelDescription) -> dict[str, VariableInfo]:
    out = {}
    for v in md.modelVariables:
        if v.type not in ("Real", "Integer", "Boolean", "String", "Enumeration"):
            continue
        type_name = "Integer" if v.type == "Enumeration" else v.type
        causality, variability = v.causality, v.variability
        if md.fmiVersion == "1.0" and variability == "parameter":
            # FMI 1.0 marks a parameter by its variability; FMI 2.0 by its causality
            causality, variability = "parameter", "fixed"
        items: tuple[tuple[int, str, str], ...] = ()
        if v.type == "Enumeration" and v.declaredType is not None:
            items = tuple((int(i.value), i.name, i.description or "") for i in getattr(v.declaredType, "items", []))
        out[v.name] = VariableInfo(v.name, v.valueReference, type_name, causality, variability,
                                   _unit_of(md, v), v.start, _limit(v, "min"), _limit(v, "max"),
                                   v.description or "", items)
    return out


def check_limits(value: Any, var: VariableInfo, where: str, file: str | None, line: int | None,
                 place: str | None = None) -> None:
    """A value outside the variable's declared ``min``/``max`` is an input error naming the limit
    (the FMU would refuse it at set-up, or discard the first step, with no detail)."""
    if var.type_name not in ("Real", "Integer") or isinstance(value, bool):
        return
    unit = f" {var.unit}" if var.unit else ""
    if var.minimum is not None and value < var.minimum:
        raise InputError(f"{where}: {value:g}{unit} is below the minimum {var.minimum:g}{unit} that "
                         f"{var.name!r} declares", file=file, line=line, place=place,
                         expected=f"a value >= {var.minimum:g}{unit}")
    if var.maximum is not None and value > var.maximum:
        raise InputError(f"{where}: {value:g}{unit} is above the maximum {var.maximum:g}{unit} that "
                         f"{var.name!r} declares", file=file, line=line, place=place,
                         expected=f"a value <= {var.maximum:g}{unit}")


class FmuResolver(Protocol):
    """Where the FMU of a unit named by its model (``source="CraneMultibody.fmu"``) is when no
    such file lies beside the system file. Loading a system is pure: it builds nothing itself;
    the caller hands it a resolver, :data:`orchestrator.crane.resolver.PROJECT_UNITS` for the
    project's units (docs/architecture.md, "Layers")."""

    def names(self) -> list[str]:
        """The model names this resolver knows."""
        ...

    def fmu(self, name: str) -> Path:
        """The FMU of ``name`` (one of :meth:`names`), built first if need be."""
        ...


def resolve_source(comp: Component, base_dir: Path, file: str, resolver: FmuResolver | None = None) -> Path:
    """The FMU a component names: a file beside the SSD, else the resolver's unit of that name."""
    source = comp.source or ""
    if source.startswith("file:"):
        source = source[5:].lstrip("/") if source.startswith("file:///") is False else source[7:]
    if "://" in source:
        raise InputError(f"component {comp.name!r} source {comp.source!r} is a URL", file=file, line=comp.line,
                         expected="a relative path to an .fmu file")
    candidate = (base_dir / source) if not Path(source).is_absolute() else Path(source)
    if candidate.is_file():
        return candidate
    stem = Path(source).stem
    units = resolver.names() if resolver is not None else []
    if Path(source).suffix.lower() == ".fmu" and stem in units:
        return resolver.fmu(stem)
    raise InputError(f"component {comp.name!r}: FMU {comp.source!r} not found next to the system file",
                     file=file, line=comp.line,
                     expected="an existing .fmu path" + (" or one of the project units: " + ", ".join(sorted(units))
                                                         if units else ""))


def _describe_simulator(comp: Component, base_dir: Path, file: str, resolver: FmuResolver | None = None
                        ) -> tuple[Path, str, dict[str, VariableInfo]]:
    """An OSP ``<Simulator>``'s FMU, modelName and variables
    (see :class:`orchestrator.formats.osp.DescribeSimulator`)."""
    fmu = resolve_source(comp, base_dir, file, resolver)
    md, _ = describe_fmu(fmu)
    return fmu, md.modelName, variables_of(md)


def _coerce(value: Any, var: VariableInfo, where: str, file: str, line: int | None) -> Any:
    try:
        if var.type_name == "Real":
            if isinstance(value, bool):
                raise ValueError
            out = float(value)
            if not math.isfinite(out):
                raise ValueError
            return out
        if var.type_name == "Integer":
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            out = int(value)
            if not INT32_MIN <= out <= INT32_MAX:
                # fmi2Integer is a C int: the unit would see the value cut to 32 bits
                raise InputError(f"{where}: value {_short(value)} is beyond the 32-bit range of Integer variable "
                                 f"{var.name!r}", file=file, line=line,
                                 expected=f"an integer from {INT32_MIN} to {INT32_MAX}")
            return out
        if var.type_name == "Boolean":
            if isinstance(value, str):
                if value.lower() in ("true", "1"):
                    return True
                if value.lower() in ("false", "0"):
                    return False
                raise ValueError
            if value not in (0, 1, True, False):
                raise ValueError
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError):
        expected = {"Real": "a finite number", "Integer": "an integer", "Boolean": "true or false"}.get(
            var.type_name, "text")
        raise InputError(f"{where}: value {_short(value)} does not fit {var.type_name} variable {var.name!r}",
                         file=file, line=line, expected=expected) from None


INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def _short(value: Any) -> str:
    """A value for a message: a huge integer by its size (its repr may even be refused)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= 80 else text[:60] + f"... ({len(text)} characters)"


def _is_multiple(step: float, base: float) -> int | None:
    ratio = step / base
    n = round(ratio)
    if n >= 1 and abs(ratio - n) <= 1e-9 * max(1.0, ratio):
        return n
    return None


def load_system(path: str | Path, overrides: dict[str, Any] | None = None,
                base_step: float | None = None, step_sizes: dict[str, float] | None = None,
                override_source: str = "--set",
                override_origins: dict[str, tuple[str, int | None]] | None = None,
                parameter_set: str | None = None, resolver: FmuResolver | None = None) -> LoadedSystem:
    """Read and check a system (``.ssd``, ``.ssp`` or ``OspSystemStructure.xml``);
    ``overrides`` maps ``instance.variable`` to a value. A wrong override is blamed on
    ``override_origins[key]`` (file, line) when given (``(None, None)``: the command line), else
    on ``override_source``; ``parameter_set``: see :meth:`orchestrator.formats.ssp.Component.parameter_values`.
    A component naming a unit by its model (``CraneMultibody.fmu``) with no such file beside the
    system finds it through ``resolver`` (see :class:`FmuResolver`); without one, only files count."""
    path = Path(path)
    if path.suffix.lower() == ".xml" and path.name != "SystemStructure.ssd":
        from orchestrator.formats.osp import read_osp_system

        structure, sums = read_osp_system(path, functools.partial(_describe_simulator, resolver=resolver))
        system = check_structure(structure, overrides, base_step, step_sizes, override_source,
                                 round_step_sizes=True, override_origins=override_origins,
                                 parameter_set=parameter_set, resolver=resolver)
        system.sums = sums
        _check_sums(system)
        return system
    structure = read_ssd(path)
    if path.suffix.lower() == ".ssp":
        # inside a package, a source may not leave it; an .ssd on disk may name FMUs elsewhere
        # (libcosim's own test systems use ../fmi2/X.fmu)
        _check_sources(structure)
    if structure.label is None:
        return check_structure(structure, overrides, base_step, step_sizes, override_source,
                               override_origins=override_origins, parameter_set=parameter_set, resolver=resolver)
    from orchestrator.formats.ssp import package_names

    with package_names(path, structure.path.parent):
        return check_structure(structure, overrides, base_step, step_sizes, override_source,
                               override_origins=override_origins, parameter_set=parameter_set, resolver=resolver)


def _check_sources(structure: SystemStructure) -> None:
    """A packaged SSD's component sources stay inside its package: no absolute paths, no ``..``."""
    for comp in structure.components:
        source = comp.source or ""
        plain = source[5:] if source.startswith("file:") else source
        if plain.startswith(("/", "\\")) or (len(plain) > 1 and plain[1] == ":") or ".." in Path(plain).parts \
                or ".." in plain.replace("\\", "/").split("/"):
            raise InputError(f"component {comp.name!r} source {source!r} points outside the package",
                             file=structure.label or str(structure.path), line=comp.line,
                             expected="a relative path inside the .ssp package")


def check_structure(structure: SystemStructure, overrides: dict[str, Any] | None = None,
                    base_step: float | None = None, step_sizes: dict[str, float] | None = None,
                    override_source: str = "--set", round_step_sizes: bool = False,
                    override_origins: dict[str, tuple[str, int | None]] | None = None,
                    parameter_set: str | None = None, resolver: FmuResolver | None = None) -> LoadedSystem:
    """Resolve the FMUs of a read system and check everything that can be checked before a run.

    ``round_step_sizes`` follows libcosim for OSP configurations: a step size that is not a
    multiple of the base step is rounded to the nearest multiple, with a warning.
    """
    file = structure.label or str(structure.path)
    _check_size(structure, file)
    base_dir = structure.path.parent
    warnings: list[str] = []
    units: dict[str, UnitInstance] = {}
    step_sizes = dict(step_sizes or {})
    names = {c.name for c in structure.components}
    for name in step_sizes:
        if name not in names:
            raise InputError(f"step size given for unknown instance {name!r}", file=override_source,
                             expected="one of " + ", ".join(c.name for c in structure.components))
    _check_parameter_set(structure, parameter_set, file, "--parameter-set" if override_source == "--set"
                         else override_source)
    hinted = [step_sizes.get(c.name, c.step_size) for c in structure.components]
    base = base_step or structure.base_step or min((h for h in hinted if h), default=None)
    if base is None or not (base > 0 and math.isfinite(base)):
        raise InputError("no base step: neither osp:FixedStepAlgorithm baseStepSize nor step size hints",
                         file=file, expected="a baseStepSize annotation in DefaultExperiment")
    # Every problem of the file is reported, not only the first: each check below appends its
    # error and the next one runs; the checks that need a complete unit table run only with one.
    problems: list[InputError] = []
    progress = LoadProgress(f"loading {file}", len(structure.components))
    for done, comp in enumerate(structure.components):
        progress.tick(done)
        try:
            unit = _load_component(comp, base_dir, file, base, step_sizes, round_step_sizes, warnings, resolver)
        except InputError as exc:
            problems.append(exc)
            continue
        for c in comp.connectors:
            _collect(problems, _check_connector, comp, c, unit, file)
        files = _parameter_files(comp, file)
        for pname, param in comp.parameter_values(parameter_set).items():
            _collect(problems, _bind_parameter, comp, pname, param, unit, files.get(pname, file))
        units[comp.name] = unit
    progress.tick(len(structure.components))

    origins = override_origins or {}
    for key, value in (overrides or {}).items():
        origin = origins.get(key)
        if origin is not None and origin[0] is not None:
            where = {"file": origin[0], "line": origin[1]}
        elif override_source == "--set" or origin is not None:  # (None, None): the command line
            where = {"place": "command line, --set"}
        else:
            where = {"file": override_source}
        _collect(problems, _apply_override, key, value, units, where, structure)
    if problems:
        raise problems[0] if len(problems) == 1 else InputErrors(problems)
    connections = _check_connections(structure, units, file)
    idle = _check_inputs_fed(structure, units, connections, file)
    if idle:
        warnings.append("inputs neither connected nor given a value run with their FMU's start value: "
                        + ", ".join(idle))
    bonds = _check_power_bonds(structure, units, connections, file)
    return LoadedSystem(structure, units, connections, base, file, warnings, bonds=bonds)


# a sanity bound: 10,000 trivial PythonFMU units load and start in about a minute (benchmarks/system_load.py)
MAX_COMPONENTS = 100_000


def _check_size(structure: SystemStructure, file: str) -> None:
    """Refuse a system with more components than a run can start in reasonable time."""
    import os

    raw = os.environ.get("CRANESIM_MAX_COMPONENTS", "")
    try:
        limit = int(raw) if raw.strip() else MAX_COMPONENTS
    except ValueError:
        limit = 0
    if limit < 1:
        raise InputError(f"CRANESIM_MAX_COMPONENTS={raw!r} is not a positive integer", place="environment",
                         expected=f"a number of components (default {MAX_COMPONENTS})")
    if len(structure.components) > limit:
        raise InputError(f"the system has {len(structure.components)} components", file=file,
                         line=structure.components[limit].line,
                         expected=f"at most {limit} (CRANESIM_MAX_COMPONENTS)")
def _check_parameter_set(structure: SystemStructure, name: str | None, file: str, source: str) -> None:
    if not name:
        return
    names = sorted({b.values.name for c in structure.components for b in c.bindings if b.values.name})
    if name not in names:
        raise InputError(f"parameter set {name!r} is named by no ParameterBinding of {file}",
                         file=source, expected="one of " + (", ".join(repr(n) for n in names) or "(no named sets)"))


def _collect(problems: list[InputError], check: Any, *args: Any) -> None:
    try:
        check(*args)
    except InputError as exc:
        problems.append(exc)


def _load_component(comp: Component, base_dir: Path, file: str, base: float, step_sizes: dict[str, float],
                    round_step_sizes: bool, warnings: list[str], resolver: FmuResolver | None) -> UnitInstance:
    fmu_path = resolve_source(comp, base_dir, file, resolver)
    md, unzip = describe_fmu(fmu_path)
    variables = variables_of(md)
    step = step_sizes.get(comp.name, comp.step_size) or base
    decimation = _is_multiple(step, base)
    if decimation is None and round_step_sizes:
        decimation = max(1, round(step / base))
        warnings.append(f"step size {step} of {comp.name!r} rounded to {decimation * base:g} "
                        f"({decimation} x base step {base})")
        step = decimation * base
    if decimation is None:
        raise InputError(f"step size {step} of {comp.name!r} is not an integer multiple of the base step "
                         f"{base}", file=file, line=comp.line,
                         expected=f"a multiple of {base} s")
    return UnitInstance(comp.name, fmu_path, md, unzip, variables, step, decimation)


def _check_connector(comp: Component, c: Any, unit: UnitInstance, file: str) -> None:
    variables = unit.variables
    var = variables.get(c.name)
    if var is None:
        raise InputError(f"connector {comp.name}.{c.name} is not a variable of {unit.fmu_path.name}",
                         file=file, line=c.line, expected=_close_names(c.name, variables))
    if c.type_name != var.type_name:
        raise InputError(f"connector {comp.name}.{c.name} is declared {c.type_name} but the FMU has "
                         f"{var.type_name}", file=file, line=c.line, expected=var.type_name)
    if c.unit and var.unit and not _same_unit(c.unit, var.unit, unit.model_description):
        raise InputError(f"connector {comp.name}.{c.name} has unit {c.unit!r} but the FMU says "
                         f"{var.unit!r}", file=file, line=c.line, expected=repr(var.unit))


def _parameter_files(comp: Component, file: str) -> dict[str, str]:
    """Which file each bound value comes from: an ``.ssv`` file's own lines are in that file."""
    out: dict[str, str] = {}
    for binding in comp.bindings:
        source = str(binding.values.source) if binding.values.source is not None else file
        for p in binding.values.parameters:
            prefix = binding.prefix
            out[p.name[len(prefix):] if prefix and p.name.startswith(prefix) else p.name] = source
    return out


def _bind_parameter(comp: Component, pname: str, param: Any, unit: UnitInstance, file: str) -> None:
    variables = unit.variables
    var = variables.get(pname)
    if var is None:
        raise InputError(f"parameter binding for {comp.name}.{pname}: no such variable in {unit.fmu_path.name}",
                         file=file, line=param.line, expected=_close_names(pname, variables))
    if var.causality not in ("parameter", "input") or var.variability == "constant":
        raise InputError(f"parameter binding for {comp.name}.{pname}: it is a {var.variability} "
                         f"{var.causality} and cannot be set", file=file, line=param.line,
                         expected="a parameter or an input")
    if param.type_name != var.type_name:
        raise InputError(f"parameter binding for {comp.name}.{pname} is {param.type_name} but the "
                         f"variable is {var.type_name}", file=file, line=param.line, expected=var.type_name)
    if param.unit and var.unit and not _same_unit(param.unit, var.unit, unit.model_description):
        raise InputError(f"parameter binding for {comp.name}.{pname} has unit {param.unit!r}, the "
                         f"variable {var.unit!r}", file=file, line=param.line, expected=repr(var.unit))
    value = _coerce(param.value, var, f"parameter {comp.name}.{pname}", file, param.line)
    check_limits(value, var, f"parameter {comp.name}.{pname}", file, param.line)
    unit.start_values[pname] = value


def _apply_override(key: str, value: Any, units: dict[str, UnitInstance], where: dict[str, Any],
                    structure: SystemStructure) -> None:
    instance, _, var_name = key.partition(".")
    if instance not in units and structure.component(instance) is not None:
        return  # its component failed to load: that problem is reported already
    if instance not in units or not var_name:
        known = [c.name for c in structure.components]
        raise InputError(f"{key!r} does not name instance.variable", **where,
                         expected="one of the instances " + ", ".join(known))
    var = units[instance].variables.get(var_name)
    if var is None:
        raise InputError(f"{instance!r} has no variable {var_name!r}", **where,
                         expected=_close_names(var_name, units[instance].variables))
    if var.causality not in ("parameter", "input"):
        raise InputError(f"{key} is a {var.causality} and cannot be set", **where,
                         expected="a parameter or an input")
    try:
        coerced = _coerce(value, var, key, where.get("file"), where.get("line"))
    except InputError as exc:
        raise InputError(exc.message, **where, expected=exc.expected) from None
    check_limits(coerced, var, key, where.get("file"), where.get("line"), where.get("place"))
    units[instance].start_values[var_name] = coerced


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def unit_exponents(md: ModelDescription) -> dict[str, dict[str, int]]:
    """The FMI 2.0 base-unit exponents of each unit an FMU defines (``<UnitDefinitions>``), for
    the units that are a plain product of base units (factor 1, offset 0): what the checks of
    connections and power bonds compare (docs/architecture.md, "Layers": the model knows units
    from the FMUs, not from the project's table)."""
    out = {}
    for definition in md.unitDefinitions:
        base = definition.baseUnit
        if base is None or base.factor != 1.0 or base.offset != 0.0:
            continue
        out[definition.name] = {k: int(getattr(base, k)) for k in _BASE_UNITS}
    return out


def _same_unit(a: str, b: str, *mds: ModelDescription) -> bool:
    """Equal names, or the same base-unit exponents in the definitions of the FMUs ``mds``."""
    if a == b:
        return True
    table = {name: exps for md in mds for name, exps in unit_exponents(md).items()}
    ea, eb = table.get(a), table.get(b)
    return ea is not None and ea == eb


def _close_names(name: str, variables: dict[str, Any]) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(variables), n=3)
    return ("one of " + ", ".join(close)) if close else "a variable of the FMU (see `cranesim inspect`)"


def _check_connections(structure: SystemStructure, units: dict[str, UnitInstance],
                       file: str) -> list[ResolvedConnection]:
    fed: dict[tuple[str, str], int | None] = {}
    out: list[ResolvedConnection] = []
    # looked up by name, not scanned: 10,000 connections would otherwise cost 10^8 comparisons
    by_name: dict[str, Component] = {}
    for comp in structure.components:
        by_name.setdefault(comp.name, comp)
    for c in structure.connections:
        src, dst = _end(c, "start", structure, units, file, by_name), _end(c, "end", structure, units, file, by_name)
        (src_unit, src_var, src_conn), (dst_unit, dst_var, dst_conn) = src, dst
        if src_var.causality not in ("output",) or (src_conn and src_conn.kind not in ("output",)):
            raise InputError(f"connection starts at {c.start_element}.{c.start_connector}, a "
                             f"{src_var.causality}", file=file, line=c.line, expected="an output at the start")
        if dst_var.causality != "input" or (dst_conn and dst_conn.kind != "input"):
            raise InputError(f"connection ends at {c.end_element}.{c.end_connector}, a {dst_var.causality}",
                             file=file, line=c.line, expected="an input at the end")
        if src_var.type_name != dst_var.type_name:
            raise InputError(f"connection {c.start_element}.{c.start_connector} -> {c.end_element}."
                             f"{c.end_connector} joins {src_var.type_name} to {dst_var.type_name}", file=file,
                             line=c.line, expected="the same type at both ends")
        if c.has_transformation and src_var.type_name != "Real":
            raise InputError("ssc:LinearTransformation on a non-Real connection", file=file, line=c.line,
                             expected="LinearTransformation only between Real connectors")
        src_unit_name = (src_conn.unit if src_conn and src_conn.unit else src_var.unit)
        dst_unit_name = (dst_conn.unit if dst_conn and dst_conn.unit else dst_var.unit)
        if src_unit_name and dst_unit_name and not c.has_transformation \
                and not _same_unit(src_unit_name, dst_unit_name, src_unit.model_description,
                                   dst_unit.model_description):
            raise InputError(f"connection {c.start_element}.{c.start_connector} [{src_unit_name}] -> "
                             f"{c.end_element}.{c.end_connector} [{dst_unit_name}] joins different units",
                             file=file, line=c.line,
                             expected="matching units, or an ssc:LinearTransformation that converts them")
        key = (c.end_element, c.end_connector)
        if key in fed:
            raise InputError(f"input {c.end_element}.{c.end_connector} is connected twice (first at line "
                             f"{fed[key]})", file=file, line=c.line, expected="one connection per input")
        fed[key] = c.line
        out.append(ResolvedConnection(c.start_element, c.start_connector, c.end_element, c.end_connector,
                                      src_var.type_name, c.factor, c.offset, c.line))
    return out


def _end(c: Connection, which: str, structure: SystemStructure, units: dict[str, UnitInstance], file: str,
         by_name: dict[str, Component]):
    element = c.start_element if which == "start" else c.end_element
    connector = c.start_connector if which == "start" else c.end_connector
    if not element:
        raise InputError(f"connection {which}s at the system boundary ({connector!r}); system connectors are "
                         "not supported", file=file, line=c.line, expected="startElement and endElement")
    comp = by_name.get(element)
    if comp is None:
        raise InputError(f"connection {which}Element {element!r} is not a component", file=file, line=c.line,
                         expected="one of " + ", ".join(x.name for x in structure.components))
    conn = comp.connector(connector)
    if conn is None:
        raise InputError(f"connection {which}Connector {element}.{connector} is not a connector of the "
                         "component", file=file, line=c.line,
                         expected=_close_names(connector, {x.name: x for x in comp.connectors}))
    return units[element], units[element].variables[connector], conn


def _check_inputs_fed(structure: SystemStructure, units: dict[str, UnitInstance],
                      connections: list[ResolvedConnection], file: str) -> list[str]:
    """Declared inputs that are neither connected nor given a value, as ``instance.input``: they
    run with the FMU's start value, as in libcosim. One without a start value is refused."""
    fed = {(c.target, c.target_variable) for c in connections}
    idle = []
    for comp in structure.components:
        for conn in comp.connectors:
            if conn.kind != "input":
                continue
            if (comp.name, conn.name) not in fed and conn.name not in units[comp.name].start_values:
                if units[comp.name].variables[conn.name].start is None:
                    raise InputError(f"input {comp.name}.{conn.name} is neither connected nor given a value, "
                                     "and its FMU gives it no start value", file=file, line=conn.line,
                                     expected="a connection ending at it or a parameter binding")
                idle.append(f"{comp.name}.{conn.name}")
    return idle


def _check_sums(system: LoadedSystem) -> None:
    fed = {(c.target, c.target_variable) for c in system.connections}
    for total in system.sums:
        key = (total.target, total.target_variable)
        if key in fed:
            raise InputError(f"input {total.target}.{total.target_variable} is fed by a Sum and a connection",
                             file=system.file, line=total.line, expected="one source per input")
        fed.add(key)
        target = system.units[total.target].variables.get(total.target_variable)
        if target is None or target.causality != "input" or target.type_name != "Real":
            raise InputError(f"Sum output goes to {total.target}.{total.target_variable}, not a Real input",
                             file=system.file, line=total.line, expected="a Real input")
        for inst, var, _, _ in total.sources:
            source = system.units[inst].variables.get(var)
            if source is None or source.causality != "output" or source.type_name != "Real":
                raise InputError(f"Sum input {inst}.{var} is not a Real output", file=system.file,
                                 line=total.line, expected="a Real output")


def _power_exponents(unit: str | None, md: ModelDescription) -> dict[str, int] | None:
    table = unit_exponents(md)
    if unit is None or unit not in table:
        return None
    return {k: v for k, v in table[unit].items() if k != "rad" and v}


def _check_power_bonds(structure: SystemStructure, units: dict[str, UnitInstance],
                       connections: list[ResolvedConnection], file: str) -> list[ResolvedBond]:
    """Each declared bond must be an effort one way and a flow the other way between two units,
    with effort x flow a power (W; radians count as dimensionless)."""
    bonds = []
    names: set[str] = set()
    for bond in structure.power_bonds:
        (ea, ev), (fb, fv) = bond.effort_from, bond.flow_from
        if bond.name in names:
            raise InputError(f"power bond {bond.name!r} is declared twice", file=file, line=bond.line)
        names.add(bond.name)
        for inst, var in ((ea, ev), (fb, fv)):
            info = units.get(inst) and units[inst].variables.get(var)
            if not info or info.causality != "output" or info.type_name != "Real":
                raise InputError(f"power bond {bond.name!r}: {inst}.{var} is not a Real output", file=file,
                                 line=bond.line, expected="effort and flow given as component.output")
        if ea == fb:
            raise InputError(f"power bond {bond.name!r} joins {ea} to itself", file=file, line=bond.line,
                             expected="effort from one component, flow from the other")
        effort_in = [c for c in connections if (c.source, c.source_variable) == (ea, ev) and c.target == fb]
        flow_in = [c for c in connections if (c.source, c.source_variable) == (fb, fv) and c.target == ea]
        if len(effort_in) != 1 or len(flow_in) != 1:
            raise InputError(f"power bond {bond.name!r}: {ea}.{ev} must feed {fb} and {fb}.{fv} must feed {ea}",
                             file=file, line=bond.line, expected="an effort one way and a flow the other way")
        ue, uf = units[ea].variables[ev].unit, units[fb].variables[fv].unit
        pe = _power_exponents(ue, units[ea].model_description)
        pf = _power_exponents(uf, units[fb].model_description)
        if pe is not None and pf is not None:
            product = {k: pe.get(k, 0) + pf.get(k, 0) for k in set(pe) | set(pf)}
            if {k: v for k, v in product.items() if v} != {"kg": 1, "m": 2, "s": -3}:
                raise InputError(f"power bond {bond.name!r}: {ue} x {uf} is not a power", file=file,
                                 line=bond.line, expected="an effort and a flow whose product is W")
        bonds.append(ResolvedBond(bond.name, ea, ev, flow_in[0].target_variable, fb, fv,
                                  effort_in[0].target_variable))
    return bonds
