"""Generated source: printable, valid Python, the documented f(t, x, u) interface, inlining, feedthrough."""

from __future__ import annotations

import ast
import dataclasses
import math

import numpy as np
import pytest

from units.bondgraph import BondGraph
from units.bondgraph.elements import GY, MGY, MTF, C, EffortSensor, FlowPort, FlowSensor, I, Junction0, Junction1, R
from units.bondgraph.examples import hydraulic_bench, mass_spring_damper
from units.bondgraph.laws import Law
from units.catalog import GRAPHS


@pytest.mark.parametrize("name", sorted(GRAPHS))
def test_generated_source_is_printable_valid_python(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    model = GRAPHS[name]().compile()
    print(model.source)
    out = capsys.readouterr().out
    assert out.strip() == model.source.strip()
    tree = ast.parse(model.source)  # raises on invalid Python
    funcs = {n.name: [a.arg for a in n.args.args] for n in tree.body if isinstance(n, ast.FunctionDef)}
    for fn in ("f", "rhs", "outputs", "aux"):
        assert funcs[fn] == ["t", "x", "u"]
    # the source stands alone given the documented globals
    compile(model.source, "<check>", "exec")


def test_f_returns_derivatives_and_outputs_as_arrays() -> None:
    model = mass_spring_damper(m=2.0, k=200.0, c=2.0, x0=0.1).compile()
    dx, y = model.f(0.0, model.x0, np.array([4.0]))
    assert isinstance(dx, np.ndarray) and isinstance(y, np.ndarray)
    # states (mass.p, spring.q, position): dp/dt = F - k q - c p/m; dq/dt = v
    assert dx == pytest.approx([4.0 - 200.0 * 0.1, 0.0, 0.0])
    assert y == pytest.approx([0.0, 0.1])  # velocity, position
    assert model.rhs(0.0, list(model.x0), [4.0]) == pytest.approx(list(dx))


def test_f_accepts_floats_for_a_single_state_and_input() -> None:
    g = BondGraph("tank")
    g.add(FlowPort("inlet", input="q_in", output="p_out"), Junction0("p"),
          C("tank", c=2.0), R("drain", r=4.0))
    g.connect("inlet", "p")
    g.connect("p", "tank")
    g.connect("p", "drain")
    model = g.compile()
    dx, y = model.f(0.0, 1.0, 3.0)  # q = 1 -> p = 0.5; dq/dt = 3 - 0.5 / 4
    assert dx == pytest.approx([3.0 - 0.125]) and y == pytest.approx([0.5])
    assert model.f(0.0, np.array([1.0]), [3.0])[0] == pytest.approx(dx)


def test_laws_are_inlined_when_they_have_a_template_and_called_otherwise() -> None:
    graph = hydraulic_bench()
    model = graph.compile()
    assert "sqrt(sqrt(" in model.source and "_fn_" not in model.source
    opaque = BondGraph("opaque")
    for el in graph.elements.values():
        ch = {f.name: Law(getattr(el, f.name).fn) for f in dataclasses.fields(el)
              if isinstance(getattr(el, f.name), Law)}
        opaque.add(dataclasses.replace(el, **ch))
    for b in graph.bonds:
        opaque.connect(b.tail, b.head, b.name)
    m2 = opaque.compile()
    assert "_fn_" in m2.source
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = model.x0 * (1 + 0.2 * rng.standard_normal(model.n_states))
        u = [0.01, *rng.uniform(-1, 1, 3)]
        # identical arithmetic up to the order of operations in the templates
        assert model.rhs(0, x, u) == pytest.approx(m2.rhs(0, x, u), rel=1e-12, abs=1e-9)


def test_trivial_equations_are_eliminated() -> None:
    # junction copies and zero sensor flows do not appear as assignments
    model = mass_spring_damper().compile()
    body = model.source.split("def rhs")[1].split("def f")[0]
    assignments = [ln for ln in body.splitlines() if " = " in ln and not ln.strip().startswith("#")]
    # unpack x, unpack u, spring effort, mass flow, damper effort, junction sum = 6
    assert len(assignments) == 6


def test_modulated_transformer_and_gyrator_use_their_signals() -> None:
    g = BondGraph("modulated")
    g.add(FlowPort("in", input="v", output="F"), MTF("lever", law=lambda a: math.cos(a), signals="angle"),
          MGY("motor", law=Law(lambda k: 2.0 * k, template="2.0 * {0}"), signals="field"),
          Junction1("w"), R("load", r=3.0))
    g.chain("in", "lever", "motor", "w")
    g.connect("w", "load")
    model = g.compile()
    v, a, k = 2.0, 0.3, 1.5
    (force,) = model.outputs(0.0, [], [v, a, k])
    # f2 = cos(a) v; GY: e2 = r f1 -> e at the load = R * f_load, f_load = e_mid / r ...
    r_tf, r_gy = math.cos(a), 2.0 * k
    f_mid = r_tf * v
    e_load = r_gy * f_mid  # GY computes e2 = r f1 (flow in on port 1)
    f_load = e_load / 3.0
    e_mid = r_gy * f_load
    assert force == pytest.approx(r_tf * e_mid, rel=1e-14)
    assert model.input_names == ("v", "angle", "field")
    assert model.feedthrough["F"] == ("v", "angle", "field")


def test_gyrator_with_constant_ratio() -> None:
    g = BondGraph("dc_motor")
    g.add(FlowPort("volt", input="i", output="u"), GY("km", r=0.5), Junction1("shaft"), I("rotor", m=0.01),
          R("friction", r=1e-3), FlowSensor("speed"))
    g.chain("volt", "km", "shaft")
    g.connect("shaft", "rotor")
    g.connect("shaft", "friction")
    g.connect("shaft", "speed")
    model = g.compile()
    dx = model.rhs(0.0, [0.02], [4.0])  # omega = 2; torque = 0.5 * 4 = 2; friction 2e-3
    assert dx == pytest.approx([2.0 - 2e-3])
    y = model.outputs(0.0, [0.02], [4.0])
    assert y == pytest.approx([0.5 * 2.0, 2.0])  # back-emf u = km omega; speed


def test_feedthrough_lists_direct_input_dependencies() -> None:
    g = BondGraph("cylinder_port")
    g.add(FlowPort("rod", input="velocity", output="force"), Junction1("v"), R("friction", r=10.0),
          Junction0("p"), C("chamber", c=1e-3), EffortSensor("pressure"))
    g.connect("rod", "v")
    g.connect("v", "friction")
    g.connect("v", "p")
    g.connect("p", "chamber")
    g.connect("p", "pressure")
    model = g.compile()
    assert model.feedthrough == {"force": ("velocity",), "pressure": ()}


def test_pack_inputs_by_name() -> None:
    model = hydraulic_bench().compile()
    assert model.pack_inputs({"boom.spool": 0.5}, **{"pump.flow": 0.01}) == [0.01, 0.5, 0.0, 0.0]
    with pytest.raises(KeyError, match="boom.spoo"):
        model.pack_inputs({"boom.spoo": 1.0})


def test_sensor_output_can_modulate_another_element() -> None:
    # an MSe fed back from a velocity sensor, F = -5 v, is the same as a damper r = 5
    from units.bondgraph.elements import MSe

    def build(feedback: bool) -> BondGraph:
        g = BondGraph("fb" if feedback else "damper")
        g.add(Junction1("v"), I("m", m=2.0), C("k", c=0.01), FlowSensor("speed"))
        g.add(MSe("ctrl", "speed", law=lambda v: -5.0 * v) if feedback else R("ctrl", r=5.0))
        for n in ("m", "k", "speed"):
            g.connect("v", n)
        g.connect("ctrl", "v") if feedback else g.connect("v", "ctrl")
        return g

    a, b = build(True).compile(), build(False).compile()
    assert a.input_names == ()  # the signal is produced inside the graph
    for x in ([1.0, 0.1], [-3.0, 0.02]):
        assert a.rhs(0.0, x, []) == pytest.approx(b.rhs(0.0, x, []), rel=1e-15)
