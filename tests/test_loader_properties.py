"""Property-based tests of the scenario and SSD loaders: for any generated document they
return a valid object or raise the project's own error type, nothing else."""

from __future__ import annotations

import string

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.errors import CranesimError
from orchestrator.formats.ssp import parse_ssd, parse_xml_bytes
from orchestrator.scenario.scenario import Scenario

_names = st.text(alphabet=string.ascii_letters + "._-", min_size=0, max_size=12)
_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True),
                     _names)
_values = st.recursive(_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                         st.dictionaries(_names, inner, max_size=4)), max_leaves=12)
_fields = st.sampled_from(["system", "stop_time", "base_step", "step_sizes", "parameters", "initial", "operator",
                           "events", "outputs", "kpis", "assert", "algorithm", "bogus"])
_scenario_docs = st.dictionaries(_fields, _values, max_size=8)

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(doc=_scenario_docs)
def test_scenario_loader_returns_a_scenario_or_its_own_error(tmp_path, doc):
    (tmp_path / "sys.ssd").write_text("<x/>")
    if "system" in doc and isinstance(doc["system"], str):
        doc["system"] = "sys.ssd"
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        scenario = Scenario.load(path)
    except CranesimError:
        return
    assert isinstance(scenario, Scenario) and scenario.stop_time > 0


@SETTINGS
@given(text=st.text(max_size=300))
def test_scenario_loader_survives_arbitrary_text(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        Scenario.load(path)
    except CranesimError:
        pass


_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
       'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')
_attr = st.text(alphabet=string.ascii_letters + string.digits + ".-_ ", max_size=8)
_component = st.builds(
    lambda name, source, kind, conn, step: (
        f'<ssd:Component name="{name}" source="{source}"><ssd:Connectors>'
        f'<ssd:Connector name="{conn}" kind="{kind}"><ssc:Real/></ssd:Connector></ssd:Connectors>'
        f'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="{step}"/>'
        f'</ssc:Annotation></ssd:Annotations></ssd:Component>'),
    _attr, _attr, st.sampled_from(["input", "output", "parameter", "weird"]), _attr,
    st.one_of(_attr, st.floats(allow_nan=True).map(str)))
_connection = st.builds(
    lambda a, b, c, d, f: (f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                           f'endConnector="{d}"><ssc:LinearTransformation factor="{f}" offset="0"/></ssd:Connection>'),
    _attr, _attr, _attr, _attr, st.one_of(_attr, st.floats().map(str)))


@SETTINGS
@given(components=st.lists(_component, max_size=3), connections=st.lists(_connection, max_size=3),
       base=st.one_of(_attr, st.floats().map(str)), truncate=st.integers(0, 40))
def test_ssd_parser_returns_a_system_or_its_own_error(tmp_path, components, connections, base, truncate):
    doc = (f'<?xml version="1.0"?><ssd:SystemStructureDescription {_NS} version="1.0" name="s">'
           f'<ssd:System name="s"><ssd:Elements>{"".join(components)}</ssd:Elements>'
           f'<ssd:Connections>{"".join(connections)}</ssd:Connections></ssd:System>'
           f'<ssd:DefaultExperiment startTime="0"><ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
           f'<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{base}"/></osp:Algorithm></ssc:Annotation>'
           f'</ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>')
    if truncate:
        doc = doc[:-truncate]
    try:
        root = parse_xml_bytes(doc.encode(), "gen.ssd")
        system = parse_ssd(root, "gen.ssd", tmp_path)
    except CranesimError:
        return
    assert system.system_name == "s"
    for comp in system.components:
        assert comp.step_size is None or comp.step_size > 0
