"""Open Simulation Platform configurations: ``OspSystemStructure.xml`` and
``<model>_OspModelDescription.xml`` (OSP-IS variable groups), read and written.

Reading turns an OSP configuration into the same checked system an SSD gives, so OSP
users bring their systems as they are: Simulators with ``stepSize`` and ``InitialValues``,
``VariableConnection``, ``VariableGroupConnection`` (through the model descriptions beside
the FMUs), ``LinearTransformation`` and ``Sum`` functions, the ``fixedStep`` algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from lxml import etree

from orchestrator.errors import InputError
from orchestrator.formats.ssp import (
    Component,
    Connection,
    Connector,
    Parameter,
    ParameterBinding,
    ParameterSet,
    PowerBond,
    SumConnection,
    SystemStructure,
    parse_xml_bytes,
)

OSP_SS_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OSP_MD_NS = "https://open-simulation-platform.com/OspModelDescription/1.0.0"
_VALUE_TYPES = ("Real", "Integer", "Boolean", "String")


def _q(tag: str) -> str:
    return f"{{{OSP_SS_NS}}}{tag}"


def _local(el: etree._Element) -> str:
    return etree.QName(el).localname


@dataclass
class VariableGroup:
    """A named OSP-IS group (e.g. LinearMechanicalPort) and its variables in document order."""

    kind: str
    name: str
    variables: list[str] = field(default_factory=list)
    children: list[VariableGroup] = field(default_factory=list)

    def flat(self) -> list[str]:
        out = list(self.variables)
        for child in self.children:
            out.extend(child.flat())
        return out


def read_model_groups(path: Path) -> dict[str, VariableGroup]:
    """Variable groups of an ``<model>_OspModelDescription.xml``, by name (nested ones too)."""
    root = parse_xml_bytes(Path(path).read_bytes(), str(path))
    groups: dict[str, VariableGroup] = {}

    def walk(el: etree._Element) -> VariableGroup:
        group = VariableGroup(_local(el), el.get("name", ""))
        for child in el:
            if not isinstance(child.tag, str):
                continue
            if _local(child) == "Variable":
                group.variables.append(child.get("ref"))
            else:
                sub = walk(child)
                group.children.append(sub)
        if group.name:
            groups[group.name] = group
        return group

    container = next((c for c in root if isinstance(c.tag, str) and _local(c) == "VariableGroups"), None)
    if container is not None:
        for el in container:
            if isinstance(el.tag, str):
                walk(el)
    return groups


class DescribeSimulator(Protocol):
    """What the model layer tells this reader about a ``<Simulator>``'s FMU: where it is, its
    modelName and its variables by name (formats never describe FMUs themselves: they sit below
    the model layer, docs/architecture.md "Layers")."""

    def __call__(self, comp: Component, base_dir: Path, file: str) -> tuple[Path, str, dict[str, Any]]: ...


def read_osp_system(path: str | Path, describe: DescribeSimulator) -> tuple[SystemStructure, list[SumConnection]]:
    """Read an OSP system structure into a :class:`SystemStructure` plus its Sum functions."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise InputError("OSP system structure not found", file=file)
    root = parse_xml_bytes(path.read_bytes(), file)
    if root.tag != _q("OspSystemStructure"):
        raise InputError(f"root element is <{root.tag}>", file=file, line=root.sourceline,
                         expected=f"<OspSystemStructure xmlns=\"{OSP_SS_NS}\">")

    def text(tag: str) -> etree._Element | None:
        return root.find(_q(tag))

    def number(el: etree._Element | None, what: str) -> float | None:
        if el is None or el.text is None:
            return None
        try:
            return float(el.text)
        except ValueError:
            raise InputError(f"{what} {el.text!r} is not a number", file=file, line=el.sourceline) from None

    algorithm = text("Algorithm")
    if algorithm is not None and (algorithm.text or "").strip() not in ("fixedStep", "ecco"):
        raise InputError(f"algorithm {algorithm.text!r} is not supported", file=file, line=algorithm.sourceline,
                         expected="fixedStep or ecco")
    structure = SystemStructure(name=path.stem, system_name=path.parent.name or "osp")
    if algorithm is not None and algorithm.text.strip() == "ecco":
        structure.algorithm = "ecco"
        structure.ecco = _ecco_configuration(root.find(_q("EccoConfiguration")), algorithm, file)
    structure.path = path
    structure.start_time = number(text("StartTime"), "StartTime") or 0.0
    structure.stop_time = number(text("EndTime"), "EndTime")
    structure.base_step = number(text("BaseStepSize"), "BaseStepSize")

    described: dict[str, dict] = {}
    fmu_of: dict[str, tuple[Path, str]] = {}
    for sim in root.iterfind(f"{_q('Simulators')}/{_q('Simulator')}"):
        name, source = sim.get("name"), sim.get("source")
        if not name or not source:
            raise InputError("<Simulator> needs name and source", file=file, line=sim.sourceline)
        if name in described:
            raise InputError(f"simulator {name!r} is defined twice", file=file, line=sim.sourceline)
        comp = Component(name, source, line=sim.sourceline)
        step = sim.get("stepSize")
        if step is not None:
            try:
                comp.step_size = float(step)
            except ValueError:
                raise InputError(f"stepSize {step!r} is not a number", file=file, line=sim.sourceline) from None
            if not comp.step_size > 0:
                raise InputError(f"stepSize {step!r} must be positive", file=file, line=sim.sourceline)
        fmu, model_name, variables = describe(comp, path.parent, file)
        fmu_of[name] = (fmu, model_name)
        described[name] = variables
        params = []
        for iv in sim.iterfind(f"{_q('InitialValues')}/{_q('InitialValue')}"):
            var = iv.get("variable")
            value_el = next((c for c in iv if isinstance(c.tag, str) and _local(c) in _VALUE_TYPES), None)
            if var is None or value_el is None:
                raise InputError("<InitialValue> needs variable= and one value element", file=file,
                                 line=iv.sourceline, expected="<Real value=\"...\"/> or Integer/Boolean/String")
            params.append(Parameter(var, _local(value_el), _osp_value(value_el, file), line=iv.sourceline))
        if params:
            comp.bindings.append(ParameterBinding(ParameterSet(f"{name}_initial", params)))
        structure.components.append(comp)

    functions: dict[str, tuple[str, etree._Element]] = {}
    for fn in root.iterfind(f"{_q('Functions')}/*"):
        if not isinstance(fn.tag, str):
            continue
        kind = _local(fn)
        if kind not in ("LinearTransformation", "Sum"):
            raise InputError(f"function <{kind}> is not supported", file=file, line=fn.sourceline,
                             expected="LinearTransformation or Sum")
        functions[fn.get("name")] = (kind, fn)

    connectors: dict[str, dict[str, Connector]] = {c.name: {} for c in structure.components}

    def declare(sim: str, var: str, line: int | None) -> str:
        if sim not in described:
            raise InputError(f"simulator {sim!r} is not defined", file=file, line=line,
                             expected="one of " + ", ".join(described))
        info = described[sim].get(var)
        if info is None:
            raise InputError(f"{sim} has no variable {var!r}", file=file, line=line)
        if var not in connectors[sim]:
            connectors[sim][var] = Connector(var, info.causality, info.type_name, info.unit)
        return info.causality

    def directed(a: tuple[str, str], b: tuple[str, str], line: int | None) -> tuple[tuple[str, str], tuple[str, str]]:
        ca, cb = declare(*a, line), declare(*b, line)
        if ca == "output" and cb == "input":
            return a, b
        if cb == "output" and ca == "input":
            return b, a
        raise InputError(f"connection {a[0]}.{a[1]} ({ca}) - {b[0]}.{b[1]} ({cb}) joins no output to an input",
                         file=file, line=line, expected="one output and one input")

    bond_connections: dict[str, list[tuple[tuple[str, str], tuple[str, str], int | None]]] = {}
    lt_in: dict[str, tuple[str, str]] = {}
    lt_out: dict[str, list[tuple[str, str, int | None]]] = {}
    sum_in: dict[str, dict[int, tuple[str, str]]] = {}
    sum_out: dict[str, list[tuple[str, str, int | None]]] = {}
    for conn in root.iterfind(f"{_q('Connections')}/*"):
        if not isinstance(conn.tag, str):
            continue
        kind = _local(conn)
        line = conn.sourceline
        if kind == "VariableConnection":
            ends = [(v.get("simulator"), v.get("name")) for v in conn.iterfind(_q("Variable"))]
            if len(ends) != 2:
                raise InputError("<VariableConnection> needs two <Variable>s", file=file, line=line)
            src, dst = directed(ends[0], ends[1], line)
            structure.connections.append(Connection(src[0], src[1], dst[0], dst[1], line=line))
            if conn.get("powerBond"):
                bond_connections.setdefault(conn.get("powerBond"), []).append((src, dst, line))
        elif kind == "VariableGroupConnection":
            ends = [(g.get("simulator"), g.get("name")) for g in conn.iterfind(_q("VariableGroup"))]
            if len(ends) != 2:
                raise InputError("<VariableGroupConnection> needs two <VariableGroup>s", file=file, line=line)
            flats = [_group_variables(fmu_of, sim, group, file, line) for sim, group in ends]
            if len(flats[0]) != len(flats[1]):
                raise InputError(f"variable groups {ends[0][1]!r} and {ends[1][1]!r} have {len(flats[0])} and "
                                 f"{len(flats[1])} variables", file=file, line=line, expected="groups of one shape")
            for va, vb in zip(flats[0], flats[1], strict=True):
                src, dst = directed((ends[0][0], va), (ends[1][0], vb), line)
                structure.connections.append(Connection(src[0], src[1], dst[0], dst[1], line=line))
        elif kind == "SignalConnection":
            children = [c for c in conn if isinstance(c.tag, str)]
            if len(children) != 2:
                raise InputError("<SignalConnection> needs a <Variable> and a <Signal>", file=file, line=line)
            first, second = children
            if _local(first) == "Variable" and _local(second) == "Signal":
                var, sig, into_function = first, second, True
            elif _local(first) == "Signal" and _local(second) == "Variable":
                sig, var, into_function = first, second, False
            else:
                raise InputError("<SignalConnection> joins a <Variable> and a <Signal>", file=file, line=line)
            fname, signal = sig.get("function"), sig.get("name", "")
            if fname not in functions:
                raise InputError(f"function {fname!r} is not defined", file=file, line=line)
            fkind = functions[fname][0]
            end = (var.get("simulator"), var.get("name"))
            causality = declare(*end, line)
            if into_function:
                if causality != "output":
                    raise InputError(f"{end[0]}.{end[1]} feeds function {fname!r} but is a {causality}", file=file,
                                     line=line, expected="an output")
                if fkind == "LinearTransformation":
                    lt_in[fname] = end
                else:
                    sum_in.setdefault(fname, {})[_signal_index(signal, file, line)] = end
            else:
                if causality != "input":
                    raise InputError(f"function {fname!r} feeds {end[0]}.{end[1]}, a {causality}", file=file,
                                     line=line, expected="an input")
                (lt_out if fkind == "LinearTransformation" else sum_out).setdefault(fname, []).append(
                    (end[0], end[1], line))
        else:
            raise InputError(f"<{kind}> is not supported", file=file, line=line,
                             expected="VariableConnection, VariableGroupConnection or SignalConnection")
    for fname, targets in lt_out.items():
        _, fn = functions[fname]
        if fname not in lt_in:
            raise InputError(f"function {fname!r} has no input connection", file=file, line=fn.sourceline)
        factor, offset = float(fn.get("factor", 1.0)), float(fn.get("offset", 0.0))
        for inst, var, line in targets:
            structure.connections.append(Connection(lt_in[fname][0], lt_in[fname][1], inst, var, factor, offset, line))
    sums = []
    for fname, targets in sum_out.items():
        _, fn = functions[fname]
        count = int(fn.get("inputCount", 0))
        inputs = sum_in.get(fname, {})
        if sorted(inputs) != list(range(count)):
            raise InputError(f"Sum {fname!r} has inputs {sorted(inputs)} connected", file=file, line=fn.sourceline,
                             expected=f"in[0] .. in[{count - 1}] each connected once")
        for inst, var, line in targets:
            sums.append(SumConnection(inst, var, [(i, v, 1.0, 0.0) for i, v in (inputs[n] for n in range(count))],
                                      line))
    structure.power_bonds = _power_bonds(bond_connections, file)
    for comp in structure.components:
        sum_targets = {(s.target, s.target_variable) for s in sums}
        comp.connectors = [c for name, c in connectors[comp.name].items() if (comp.name, name) not in sum_targets]
    return structure, sums


# <EccoConfiguration> element -> orchestrator.engine.master.EccoParameters field
_ECCO_ELEMENTS = {"SafetyFactor": "safety_factor", "StepSize": "initial_step", "MinimumStepSize": "min_step",
                  "MaximumStepSize": "max_step", "MinimumChangeRate": "min_change_rate",
                  "MaximumChangeRate": "max_change_rate", "ProportionalGain": "p_gain", "IntegralGain": "i_gain",
                  "RelativeTolerance": "rel_tolerance", "AbsoluteTolerance": "abs_tolerance"}


def _ecco_configuration(config: etree._Element | None, algorithm: etree._Element, file: str) -> dict[str, float]:
    """ECCO parameters of an OSP file, read as libcosim reads them (``libcosim``: its error
    estimate and nanosecond steps, see :mod:`orchestrator.engine.ecco_osp`)."""
    if config is None:
        raise InputError("algorithm ecco needs an <EccoConfiguration>", file=file, line=algorithm.sourceline,
                         expected="<EccoConfiguration> with " + ", ".join(_ECCO_ELEMENTS))
    out: dict[str, float] = {"libcosim": 1.0}
    for tag, key in _ECCO_ELEMENTS.items():
        el = config.find(_q(tag))
        if el is None:
            raise InputError(f"<EccoConfiguration> has no <{tag}>", file=file, line=config.sourceline,
                             expected="each of " + ", ".join(_ECCO_ELEMENTS))
        try:
            value = float((el.text or "").strip())
        except ValueError:
            raise InputError(f"<{tag}> {el.text!r} is not a number", file=file, line=el.sourceline) from None
        if not value > 0 or value != value or value == float("inf"):
            raise InputError(f"<{tag}> is {el.text.strip()}", file=file, line=el.sourceline,
                             expected="a positive number")
        out[key] = value
    return out


def _power_bonds(connections: dict[str, list[tuple[tuple[str, str], tuple[str, str], int | None]]],
                 file: str) -> list[PowerBond]:
    """Each ``powerBond`` name joins two connections going opposite ways between two simulators:
    the second's source gives the effort, the first's the flow (libcosim pairs the first
    connection's input with the second's output)."""
    bonds = []
    for name, pair in connections.items():
        if len(pair) != 2:
            raise InputError(f"power bond {name!r} has {len(pair)} connection(s)", file=file, line=pair[0][2],
                             expected="two VariableConnections with this powerBond, one each way")
        (src1, dst1, line), (src2, dst2, _) = pair
        if not (src1[0] == dst2[0] and src2[0] == dst1[0] and src1[0] != src2[0]):
            raise InputError(f"power bond {name!r} does not join two simulators both ways", file=file, line=line,
                             expected="one connection from A to B and one from B to A")
        bonds.append(PowerBond(name, src2, src1, line))
    return bonds


def _signal_index(signal: str, file: str, line: int | None) -> int:
    if signal.startswith("in[") and signal.endswith("]"):
        try:
            return int(signal[3:-1])
        except ValueError:
            pass
    raise InputError(f"signal {signal!r} of a Sum", file=file, line=line, expected="in[0], in[1], ... or out")


def osp_model_description(fmu: Path, model_name: str, config: Path) -> Path | None:
    """Where libcosim finds an FMU's variable groups: ``<modelName>_OspModelDescription.xml``
    beside the FMU, else beside the ``OspSystemStructure.xml`` (None: in neither place)."""
    name = f"{model_name}_OspModelDescription.xml"
    for folder in (fmu.parent, config.parent):
        if (folder / name).is_file():
            return folder / name
    return None


def _group_variables(fmu_of: dict[str, tuple[Path, str]], sim: str, group: str, file: str,
                     line: int | None) -> list[str]:
    if sim not in fmu_of:
        raise InputError(f"simulator {sim!r} is not defined", file=file, line=line)
    fmu, model_name = fmu_of[sim]
    md_path = osp_model_description(fmu, model_name, Path(file))
    if md_path is None:
        name = f"{model_name}_OspModelDescription.xml"
        raise InputError(f"variable group {group!r} of {sim!r} needs {name} (named after the FMU's modelName)",
                         file=file, line=line, expected=f"it beside {fmu} or beside {file}")
    groups = read_model_groups(md_path)
    if group not in groups:
        raise InputError(f"{md_path.name} has no variable group {group!r}", file=file, line=line,
                         expected="one of " + ", ".join(groups))
    return groups[group].flat()


def _osp_value(el: etree._Element, file: str):
    raw = el.get("value")
    kind = _local(el)
    try:
        if kind == "Real":
            return float(raw)
        if kind == "Integer":
            return int(raw)
        if kind == "Boolean":
            if raw not in ("true", "false", "1", "0"):
                raise ValueError
            return raw in ("true", "1")
        return raw
    except (TypeError, ValueError):
        raise InputError(f"initial value {raw!r} is not a valid {kind}", file=file, line=el.sourceline) from None


# ---------------------------------------------------------------------------------- writing
PORT_KINDS = {
    # OSP-IS: (group element, effort quantity, flow quantity)
    "linear": ("LinearMechanicalPort", "Force", "LinearVelocity"),
    "angular": ("AngularMechanicalPort", "Torque", "AngularVelocity"),
}


@dataclass
class PortSpec:
    name: str
    kind: str  # "linear" or "angular"
    effort: str  # variable name
    flow: str


def model_description_xml(ports: list[PortSpec], units: dict[str, str | None],
                          exponents: dict[str, dict[str, int]]) -> bytes:
    """An ``_OspModelDescription.xml`` declaring power-bond ports as OSP-IS variable groups;
    ``exponents`` gives each unit's FMI base-unit exponents."""
    root = etree.Element(f"{{{OSP_MD_NS}}}OspModelDescription", nsmap={None: OSP_MD_NS}, version="1.0")
    used = sorted({u for p in ports for u in (units.get(p.effort), units.get(p.flow)) if u})
    if used:
        defs = etree.SubElement(root, f"{{{OSP_MD_NS}}}UnitDefinitions")
        for unit in used:
            u = etree.SubElement(defs, f"{{{OSP_MD_NS}}}Unit", name=unit)
            exps = exponents[unit]
            etree.SubElement(u, f"{{{OSP_MD_NS}}}BaseUnit", **{k: str(exps.get(k, 0)) for k in
                                                                 ("kg", "m", "s", "A", "K", "mol", "cd", "rad")},
                             factor="1.0", offset="0.0")
    groups = etree.SubElement(root, f"{{{OSP_MD_NS}}}VariableGroups")
    for port in ports:
        group_tag, effort_tag, flow_tag = PORT_KINDS[port.kind]
        g = etree.SubElement(groups, f"{{{OSP_MD_NS}}}{group_tag}", name=port.name)
        for tag, var, qty in ((effort_tag, port.effort, "effort"), (flow_tag, port.flow, "flow")):
            q = etree.SubElement(g, f"{{{OSP_MD_NS}}}{tag}", name=f"{port.name}.{qty}")
            attrs = {"ref": var}
            if units.get(var):
                attrs["unit"] = units[var]
            etree.SubElement(q, f"{{{OSP_MD_NS}}}Variable", **attrs)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8")


def system_structure_xml(structure: SystemStructure, group_connections: list[tuple[str, str, str, str]],
                         skip: set[tuple[str, str, str, str]]) -> bytes:
    """``OspSystemStructure.xml`` for a system: simulators with step sizes and initial values,
    group connections for the power-bond ports, plain variable connections for the rest."""
    root = etree.Element(_q("OspSystemStructure"), nsmap={None: OSP_SS_NS}, version="0.1")
    etree.SubElement(root, _q("StartTime")).text = repr(structure.start_time)
    if structure.stop_time is not None:
        etree.SubElement(root, _q("EndTime")).text = repr(structure.stop_time)
    if structure.base_step is not None:
        etree.SubElement(root, _q("BaseStepSize")).text = repr(structure.base_step)
    etree.SubElement(root, _q("Algorithm")).text = "fixedStep"
    sims = etree.SubElement(root, _q("Simulators"))
    for comp in structure.components:
        attrs = {"name": comp.name, "source": Path(comp.source).name}
        if comp.step_size is not None:
            attrs["stepSize"] = repr(comp.step_size)
        sim = etree.SubElement(sims, _q("Simulator"), **attrs)
        values = comp.parameter_values()
        if values:
            ivs = etree.SubElement(sim, _q("InitialValues"))
            for name, p in values.items():
                iv = etree.SubElement(ivs, _q("InitialValue"), variable=name)
                text = ("true" if p.value else "false") if p.type_name == "Boolean" else (
                    repr(float(p.value)) if p.type_name == "Real" else str(p.value))
                etree.SubElement(iv, _q(p.type_name), value=text)
    conns = etree.SubElement(root, _q("Connections"))
    for c in structure.connections:
        if (c.start_element, c.start_connector, c.end_element, c.end_connector) in skip:
            continue
        if c.has_transformation:
            raise InputError("LinearTransformation connections are not exported to OSP yet",
                             place=f"{c.start_element}.{c.start_connector}")
        vc = etree.SubElement(conns, _q("VariableConnection"))
        etree.SubElement(vc, _q("Variable"), simulator=c.start_element, name=c.start_connector)
        etree.SubElement(vc, _q("Variable"), simulator=c.end_element, name=c.end_connector)
    for sim_a, group_a, sim_b, group_b in group_connections:
        gc = etree.SubElement(conns, _q("VariableGroupConnection"))
        etree.SubElement(gc, _q("VariableGroup"), simulator=sim_a, name=group_a)
        etree.SubElement(gc, _q("VariableGroup"), simulator=sim_b, name=group_b)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8")
