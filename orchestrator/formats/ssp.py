"""SSP 1.0 system structure files: reading, checking against the XSD, writing.

The file is the system's single description, runnable by libcosim too: per-component
step sizes and the base step use the Open Simulation Platform annotations, whose literal
``ssd:``/``ssc:``/``ssv:``/``osp:`` prefixes libcosim matches, so the writer keeps them.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from orchestrator.errors import InputError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "cs": "https://cranesim.org/SSP/PowerBonds",
}
OSP_ANNOTATION = "com.opensimulationplatform"
CRANESIM_ANNOTATION = "org.cranesim.powerbonds"
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")

MAX_XML_BYTES = 20 * 1024 * 1024


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# ---------------------------------------------------------------------------- model
@dataclass
class Connector:
    name: str
    kind: str  # input, output, parameter, calculatedParameter, inout
    type_name: str = "Real"
    unit: str | None = None
    line: int | None = None


@dataclass
class Parameter:
    name: str
    type_name: str
    value: Any
    unit: str | None = None
    line: int | None = None


@dataclass
class ParameterSet:
    name: str
    parameters: list[Parameter] = field(default_factory=list)
    source: Path | None = None


@dataclass
class ParameterBinding:
    """Inline values, or values from an ``.ssv`` file (``source``), with an optional prefix."""

    values: ParameterSet
    source: str | None = None
    prefix: str = ""
    line: int | None = None


@dataclass
class Component:
    name: str
    source: str
    connectors: list[Connector] = field(default_factory=list)
    bindings: list[ParameterBinding] = field(default_factory=list)
    step_size: float | None = None
    line: int | None = None
    fmu_path: Path | None = None  # resolved at load

    def connector(self, name: str) -> Connector | None:
        for c in self.connectors:
            if c.name == name:
                return c
        return None

    def parameter_values(self, parameter_set: str | None = None) -> dict[str, Parameter]:
        """Bound parameter values by variable name.

        ``None`` reads the bindings as SSP 1.0 says: all of them apply, a later binding's
        value taking priority. A name reads them as libcosim does: only the bindings whose
        parameter set has that name; the empty name is libcosim's default set, each
        component's first binding (see README, "System files")."""
        values: dict[str, Parameter] = {}
        if parameter_set is None:
            bindings = self.bindings
        elif parameter_set == "":
            bindings = self.bindings[:1]
        else:
            bindings = [b for b in self.bindings if b.values.name == parameter_set]
        for binding in bindings:
            for p in binding.values.parameters:
                name = p.name[len(binding.prefix):] if binding.prefix and p.name.startswith(binding.prefix) else p.name
                values[name] = p
        return values


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    line: int | None = None

    @property
    def has_transformation(self) -> bool:
        return self.factor != 1.0 or self.offset != 0.0


@dataclass
class SumConnection:
    """An input fed by the sum of several outputs, each scaled (an OSP ``Sum`` function)."""

    target: str
    target_variable: str
    sources: list[tuple[str, str, float, float]]  # (instance, variable, factor, offset)
    line: int | None = None


@dataclass
class PowerBond:
    """An effort/flow pair between two components, e.g. a cylinder force and velocity."""

    name: str
    effort_from: tuple[str, str]  # (component, connector) giving the effort
    flow_from: tuple[str, str]  # (component, connector) giving the flow
    line: int | None = None


@dataclass
class SystemStructure:
    name: str
    system_name: str
    components: list[Component] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)
    start_time: float = 0.0
    stop_time: float | None = None
    base_step: float | None = None
    power_bonds: list[PowerBond] = field(default_factory=list)
    path: Path | None = None
    # what messages call the file when ``path`` is a temporary copy (``X.ssp!SystemStructure.ssd``)
    label: str | None = None
    # the master algorithm the file asks for (an OSP <Algorithm>) and its ECCO parameters
    # (orchestrator.engine.master.EccoParameters fields, from an OSP <EccoConfiguration>)
    algorithm: str | None = None
    ecco: dict[str, float] = field(default_factory=dict)

    def component(self, name: str) -> Component | None:
        for c in self.components:
            if c.name == name:
                return c
        return None


# ---------------------------------------------------------------------------- parsing
def safe_parser() -> etree.XMLParser:
    """An lxml parser that resolves no entities, loads no DTD and touches no network."""
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
                           huge_tree=False, remove_comments=True)


def parse_xml_bytes(data: bytes, file: str) -> etree._Element:
    """Parse untrusted XML; DOCTYPEs (entity tricks) and oversize documents are refused."""
    if len(data) > MAX_XML_BYTES:
        raise InputError(f"XML file is {len(data)} bytes", file=file, expected=f"at most {MAX_XML_BYTES} bytes")
    try:
        root = etree.fromstring(data, safe_parser())
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if exc.lineno else None
        raise InputError(f"not well-formed XML: {exc.msg}", file=file, line=line) from None
    doc = root.getroottree().docinfo
    if doc.doctype or doc.internalDTD is not None:
        raise InputError("XML with a DOCTYPE is refused (entities could expand or reach outside)", file=file,
                         line=1, expected="a document without <!DOCTYPE>")
    return root


def _float_attr(el: etree._Element, name: str, file: str, default: float | None = None) -> float | None:
    raw = el.get(name)
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        raise InputError(f"attribute {name}={raw!r} of <{etree.QName(el).localname}> is not a number",
                         file=file, line=el.sourceline, expected="a decimal number") from None
    if not math.isfinite(value):
        raise InputError(f"attribute {name}={raw!r} of <{etree.QName(el).localname}> is not finite",
                         file=file, line=el.sourceline, expected="a finite number")
    return value


def _parse_value(el: etree._Element, file: str, what: str) -> tuple[str, Any, str | None]:
    tag = etree.QName(el).localname
    raw = el.get("value")
    if tag not in VALUE_TYPES:
        raise InputError(f"{what} has value type <{tag}>", file=file, line=el.sourceline,
                         expected="one of " + ", ".join(VALUE_TYPES))
    if raw is None:
        raise InputError(f"{what} has no value attribute", file=file, line=el.sourceline)
    try:
        if tag == "Real":
            value: Any = float(raw)
            if not math.isfinite(value):
                raise ValueError
        elif tag == "Integer":
            value = int(raw)
        elif tag == "Boolean":
            if raw not in ("true", "false", "1", "0"):
                raise ValueError
            value = raw in ("true", "1")
        else:
            value = raw
    except ValueError:
        raise InputError(f"{what} value {raw!r} is not a valid {tag}", file=file, line=el.sourceline,
                         expected={"Real": "a finite number", "Integer": "an integer",
                                   "Boolean": "true or false"}.get(tag, "text")) from None
    return tag, value, el.get("unit")


def read_ssv_element(root: etree._Element, file: str) -> ParameterSet:
    if root.tag != _q("ssv", "ParameterSet"):
        raise InputError(f"root element is <{etree.QName(root).localname}>", file=file, line=root.sourceline,
                         expected="<ssv:ParameterSet> in namespace " + NS["ssv"])
    pset = ParameterSet(name=root.get("name", ""))
    seen: set[str] = set()
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        if not name:
            raise InputError("<ssv:Parameter> without a name", file=file, line=p.sourceline)
        if name in seen:
            raise InputError(f"parameter {name!r} is given twice", file=file, line=p.sourceline)
        seen.add(name)
        children = [c for c in p if isinstance(c.tag, str) and c.tag != _q("ssc", "Annotations")]
        if len(children) != 1:
            raise InputError(f"parameter {name!r} has {len(children)} value elements", file=file,
                             line=p.sourceline, expected="exactly one of <ssv:Real>, <ssv:Integer>, ...")
        tag, value, unit = _parse_value(children[0], file, f"parameter {name!r}")
        pset.parameters.append(Parameter(name, tag, value, unit, p.sourceline))
    return pset


def read_ssv(path: Path) -> ParameterSet:
    path = Path(path)
    if not path.is_file():
        raise InputError("parameter values file not found", file=str(path))
    root = parse_xml_bytes(path.read_bytes(), str(path))
    validate_schema(root, "SystemStructureParameterValues.xsd", str(path))
    pset = read_ssv_element(root, str(path))
    pset.source = path
    return pset


_SCHEMAS: dict[str, etree.XMLSchema] = {}


def _schema(name: str) -> etree.XMLSchema:
    if name not in _SCHEMAS:
        import fmpy

        schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
        doc = etree.parse(str(schema_dir / name), etree.XMLParser(no_network=True, resolve_entities=False))
        _SCHEMAS[name] = etree.XMLSchema(doc)
    return _SCHEMAS[name]


def validate_schema(root: etree._Element, schema_name: str, file: str) -> None:
    """Check a document against the SSP 1.0 XSD (shipped with fmpy)."""
    schema = _schema(schema_name)
    if not schema.validate(root):
        err = schema.error_log.last_error
        raise InputError(f"does not conform to the SSP 1.0 schema: {err.message}", file=file,
                         line=err.line)


def _step_hint(component_el: etree._Element, file: str) -> float | None:
    for hint in component_el.iterfind(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:StepSizeHint",
                                      NS):
        value = _float_attr(hint, "value", file)
        if value is None or value <= 0:
            raise InputError(f"step size hint {hint.get('value')!r} must be positive", file=file,
                             line=hint.sourceline, expected="a step size in seconds > 0")
        return value
    return None


def parse_ssd(root: etree._Element, file: str, base_dir: Path) -> SystemStructure:
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise InputError(f"root element is <{root.tag}>", file=file, line=root.sourceline,
                         expected="<ssd:SystemStructureDescription> in namespace " + NS["ssd"])
    validate_schema(root, "SystemStructureDescription.xsd", file)
    system_el = root.find("ssd:System", NS)
    system = SystemStructure(name=root.get("name", ""), system_name=system_el.get("name", ""))
    seen_components: set[str] = set()  # a set, not a scan of the list: big systems load in linear time
    for el in system_el.iterfind("ssd:Elements/*", NS):
        local = etree.QName(el).localname
        if local != "Component":
            raise InputError(f"<ssd:{local}> elements are not supported", file=file, line=el.sourceline,
                             expected="a flat system of <ssd:Component> elements")
        name = el.get("name")
        if name in seen_components:
            raise InputError(f"component {name!r} is defined twice", file=file, line=el.sourceline,
                             expected="unique component names")
        seen_components.add(name)
        comp = Component(name=name, source=el.get("source"), line=el.sourceline,
                         step_size=_step_hint(el, file))
        seen_connectors: set[str] = set()
        for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
            cname = c.get("name")
            if cname in seen_connectors:
                raise InputError(f"connector {name}.{cname} is defined twice", file=file, line=c.sourceline)
            seen_connectors.add(cname)
            type_el = next((t for t in c if isinstance(t.tag, str) and etree.QName(t).namespace == NS["ssc"]
                            and etree.QName(t).localname in VALUE_TYPES + ("Enumeration", "Binary")), None)
            type_name = etree.QName(type_el).localname if type_el is not None else "Real"
            unit = type_el.get("unit") if type_el is not None else None
            comp.connectors.append(Connector(cname, c.get("kind"), type_name, unit, c.sourceline))
        for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            comp.bindings.append(_parse_binding(b, file, base_dir))
        system.components.append(comp)
    for c in system_el.iterfind("ssd:Connections/ssd:Connection", NS):
        conn = Connection(c.get("startElement", ""), c.get("startConnector"), c.get("endElement", ""),
                          c.get("endConnector"), line=c.sourceline)
        lt = c.find("ssc:LinearTransformation", NS)
        if lt is not None:
            conn.factor = _float_attr(lt, "factor", file, 1.0)
            conn.offset = _float_attr(lt, "offset", file, 0.0)
        for other in c:
            if isinstance(other.tag, str) and etree.QName(other).localname in ("BooleanMappingTransformation",
                                                                               "IntegerMappingTransformation",
                                                                               "EnumerationMappingTransformation"):
                raise InputError(f"<{etree.QName(other).localname}> is not supported", file=file,
                                 line=other.sourceline, expected="no transformation or ssc:LinearTransformation")
        system.connections.append(conn)
    _parse_power_bonds(system_el, system, file)
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        system.start_time = _float_attr(exp, "startTime", file, 0.0)
        system.stop_time = _float_attr(exp, "stopTime", file, None)
        algo = exp.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/"
                        "osp:FixedStepAlgorithm", NS)
        if algo is not None:
            system.base_step = _float_attr(algo, "baseStepSize", file)
            if system.base_step is None or system.base_step <= 0:
                raise InputError(f"baseStepSize {algo.get('baseStepSize')!r} must be positive", file=file,
                                 line=algo.sourceline, expected="a base step in seconds > 0")
    return system


def _parse_binding(b: etree._Element, file: str, base_dir: Path) -> ParameterBinding:
    source = b.get("source")
    prefix = b.get("prefix", "")
    if source is not None:
        if "://" in source or source.startswith("/") or ".." in Path(source).parts:
            raise InputError(f"parameter binding source {source!r} points outside the system folder",
                             file=file, line=b.sourceline, expected="a relative path inside the system folder")
        ssv_path = base_dir / source
        if not ssv_path.is_file():
            raise InputError(f"parameter values file {source!r} not found (looked in {base_dir})", file=file,
                             line=b.sourceline)
        return ParameterBinding(read_ssv(ssv_path), source, prefix, b.sourceline)
    inline = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
    if inline is None:
        raise InputError("parameter binding has neither a source nor inline values", file=file,
                         line=b.sourceline, expected="source=\"x.ssv\" or <ssd:ParameterValues>")
    return ParameterBinding(read_ssv_element(inline, file), None, prefix, b.sourceline)


def _parse_power_bonds(system_el: etree._Element, system: SystemStructure, file: str) -> None:
    for bond in system_el.iterfind(f"ssd:Annotations/ssc:Annotation[@type='{CRANESIM_ANNOTATION}']/cs:PowerBonds/"
                                   "cs:PowerBond", NS):
        try:
            effort = tuple(bond.get("effort").split(".", 1))
            flow = tuple(bond.get("flow").split(".", 1))
            if len(effort) != 2 or len(flow) != 2:
                raise ValueError
        except (AttributeError, ValueError):
            raise InputError("power bond needs effort=\"component.connector\" and flow=\"component.connector\"",
                             file=file, line=bond.sourceline) from None
        system.power_bonds.append(PowerBond(bond.get("name", ""), effort, flow, bond.sourceline))


def safe_extract(archive: Path, dest: Path) -> None:
    """Extract an .ssp/.fmu zip, refusing traversal, absolute paths, links and bombs before writing
    (see :mod:`orchestrator.formats.archive`)."""
    from orchestrator.formats.archive import safe_extract as extract

    extract(archive, dest)


@contextlib.contextmanager
def package_names(package: Path, folder: Path) -> Iterator[None]:
    """Errors about files extracted from ``package`` into ``folder`` name them as
    ``package!inner/path``, not by the temporary folder the user never saw."""
    try:
        yield
    except InputError as exc:
        inside = str(folder)

        def renamed(error: InputError) -> InputError:
            texts = [getattr(error, a) for a in ("file", "message", "expected")]
            texts = [t.replace(inside + "/", f"{package}!").replace(inside, str(package)) if t else t
                     for t in texts]
            return InputError(texts[1], file=texts[0], line=error.line, place=error.place, expected=texts[2])

        from orchestrator.errors import InputErrors

        if isinstance(exc, InputErrors):
            raise InputErrors([renamed(p) for p in exc.problems]) from None
        raise renamed(exc) from None


def read_ssd(path: str | Path, extract_dir: Path | None = None) -> SystemStructure:
    """Read a ``SystemStructure.ssd`` file, or an ``.ssp`` package (extracted to ``extract_dir``)."""
    path = Path(path)
    if not path.exists():
        raise InputError("system file not found", file=str(path), expected="an .ssd file or an .ssp package")
    if path.suffix.lower() == ".ssp":
        from orchestrator.formats.archive import temporary_dir

        dest = extract_dir or temporary_dir("cranesim_ssp_")
        safe_extract(path, dest)
        ssd_path = dest / "SystemStructure.ssd"
        if not ssd_path.is_file():
            raise InputError("package has no SystemStructure.ssd at its top level", file=str(path))
        with package_names(path, dest):
            system = read_ssd(ssd_path)
        system.path = ssd_path
        system.label = f"{path}!SystemStructure.ssd"
        return system
    if path.is_dir():
        path = path / "SystemStructure.ssd"
        if not path.is_file():
            raise InputError("folder has no SystemStructure.ssd", file=str(path.parent))
    root = parse_xml_bytes(path.read_bytes(), str(path))
    system = parse_ssd(root, str(path), path.parent)
    system.path = path
    return system


# ---------------------------------------------------------------------------- writing
def _fmt(value: float) -> str:
    return repr(float(value))


def _value_element(parent: etree._Element, prefix: str, p: Parameter) -> None:
    el = etree.SubElement(parent, _q(prefix, p.type_name))
    if p.type_name == "Real":
        el.set("value", _fmt(p.value))
    elif p.type_name == "Boolean":
        el.set("value", "true" if p.value else "false")
    else:
        el.set("value", str(p.value))
    if p.unit and p.type_name == "Real":
        el.set("unit", p.unit)


def ssv_element(pset: ParameterSet) -> etree._Element:
    root = etree.Element(_q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version="1.0", name=pset.name or "parameters")
    params = etree.SubElement(root, _q("ssv", "Parameters"))
    for p in pset.parameters:
        pel = etree.SubElement(params, _q("ssv", "Parameter"), name=p.name)
        _value_element(pel, "ssv", p)
    return root


def write_ssv(pset: ParameterSet, path: Path) -> None:
    Path(path).write_bytes(etree.tostring(ssv_element(pset), pretty_print=True, xml_declaration=True,
                                          encoding="UTF-8"))


def ssd_element(system: SystemStructure) -> etree._Element:
    nsmap = {k: v for k, v in NS.items() if k != "cs" or system.power_bonds}
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=nsmap, version="1.0",
                         name=system.name or system.system_name or "system")
    sys_el = etree.SubElement(root, _q("ssd", "System"), name=system.system_name or "system")
    elements = etree.SubElement(sys_el, _q("ssd", "Elements"))
    for comp in system.components:
        cel = etree.SubElement(elements, _q("ssd", "Component"), name=comp.name, source=comp.source,
                               type="application/x-fmu-sharedlibrary")
        if comp.connectors:
            conns = etree.SubElement(cel, _q("ssd", "Connectors"))
            for c in comp.connectors:
                kel = etree.SubElement(conns, _q("ssd", "Connector"), name=c.name, kind=c.kind)
                tel = etree.SubElement(kel, _q("ssc", c.type_name))
                if c.unit and c.type_name == "Real":
                    tel.set("unit", c.unit)
        if comp.bindings:
            bindings = etree.SubElement(cel, _q("ssd", "ParameterBindings"))
            for b in comp.bindings:
                bel = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
                if b.prefix:
                    bel.set("prefix", b.prefix)
                if b.source:
                    bel.set("source", b.source)
                else:
                    values = etree.SubElement(bel, _q("ssd", "ParameterValues"))
                    values.append(ssv_element(b.values))
        if comp.step_size is not None:
            ann = etree.SubElement(etree.SubElement(cel, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                                   type=OSP_ANNOTATION)
            etree.SubElement(ann, _q("osp", "StepSizeHint"), value=_fmt(comp.step_size))
    if system.connections:
        conns = etree.SubElement(sys_el, _q("ssd", "Connections"))
        for c in system.connections:
            cel = etree.SubElement(conns, _q("ssd", "Connection"), startElement=c.start_element,
                                   startConnector=c.start_connector, endElement=c.end_element,
                                   endConnector=c.end_connector)
            if c.has_transformation:
                etree.SubElement(cel, _q("ssc", "LinearTransformation"), factor=_fmt(c.factor),
                                 offset=_fmt(c.offset))
    if system.power_bonds:
        ann = etree.SubElement(etree.SubElement(sys_el, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                               type=CRANESIM_ANNOTATION)
        # An ssc:Annotation holds one element: the bonds go into one container.
        bonds_el = etree.SubElement(ann, _q("cs", "PowerBonds"))
        for bond in system.power_bonds:
            etree.SubElement(bonds_el, _q("cs", "PowerBond"), name=bond.name, effort=".".join(bond.effort_from),
                             flow=".".join(bond.flow_from))
    exp = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=_fmt(system.start_time))
    if system.stop_time is not None:
        exp.set("stopTime", _fmt(system.stop_time))
    if system.base_step is not None:
        ann = etree.SubElement(etree.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                               type=OSP_ANNOTATION)
        algo = etree.SubElement(ann, _q("osp", "Algorithm"))
        etree.SubElement(algo, _q("osp", "FixedStepAlgorithm"), baseStepSize=_fmt(system.base_step))
    return root


def write_ssd(system: SystemStructure, path: Path) -> None:
    """Write a system structure; a ``read_ssd`` of the result gives the same system back."""
    root = ssd_element(system)
    validate_schema(root, "SystemStructureDescription.xsd", str(path))
    Path(path).write_bytes(etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
