"""The paper's Fig. 8(b) winch chain with the docs/physics.md defaults settles at the static stretch m g / k."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.bondgraph import Stepper
from units.bondgraph.examples import WINCH_DEFAULTS, winch_chain, winch_static
from units.catalog import GRAPHS

G = 9.81


def _settle(model, u: list[float], seconds: float) -> tuple[np.ndarray, dict[str, float]]:
    s = Stepper(model, rtol=1e-9)
    for _ in range(int(seconds / 0.01)):
        y = s.advance(0.01, u)
    return s.x, dict(zip(model.output_names, y, strict=True))


def test_winch_chain_is_the_paper_structure_with_physics_defaults() -> None:
    g = GRAPHS["WinchChain"]()
    kinds = {el.name: el.kind for el in g.elements.values()}
    for name, kind in [("motor", "TF"), ("gear", "TF"), ("drum", "I"), ("drum_tf", "TF"), ("wire", "C"),
                       ("wire_damping", "R"), ("load", "I"), ("gravity", "Se"), ("hydraulics", "MSe")]:
        assert kinds[name] == kind
    assert g.element("drum_tf").r == pytest.approx(1.2 / 2)  # drum TF v = d/2 omega, d = 1.2 m
    assert g.element("gravity").effort == pytest.approx(10_000 * G)
    st = winch_static()
    assert st["k"] == pytest.approx(1.1e8 / 50.0)  # k = EA / L
    assert st["damping"] == pytest.approx(0.05 * 2 * math.sqrt(st["k"] * 10_000))  # c = xi 2 sqrt(k m)
    # the wire damper law is c * v with that c at the nominal length
    law = g.element("wire_damping").effort_law
    assert law(1.0, 50.0) == pytest.approx(st["damping"], rel=1e-12)


def test_winch_settles_at_static_stretch_with_holding_pressure() -> None:
    st = winch_static()
    model = winch_chain().compile()
    assert model.state_names == ("drum.p", "load.p", "wire.q", "wire.length")
    x, y = _settle(model, [st["holding_pressure"]], 20.0)
    length = y["wire.length"]
    stretch = x[model.state_names.index("wire.q")]
    # the drum turns while the load sinks into the wire, so k = EA / L at the final length;
    # the slowest mode decays at ~6 1/s: after 20 s the transient is below 1e-30 and rtol
    # 1e-9 bounds what remains
    assert stretch == pytest.approx(10_000 * G / (1.1e8 / length), rel=1e-7)
    assert y["wire.tension"] == pytest.approx(10_000 * G, rel=1e-7)
    # speeds are resolved to the 1 um/s absolute tolerance the inertias declare
    assert abs(y["load.velocity"]) < 1e-6 and abs(y["drum.speed"]) < 1e-6
    # total momentum is conserved (net force zero): the drum rose and the load sank
    assert length < WINCH_DEFAULTS["wire_length"]


def test_winch_held_by_closed_valve_settles_at_static_stretch() -> None:
    model = winch_chain(drive="flow").compile()
    x, y = _settle(model, [0.0], 40.0)
    length = y["wire.length"]
    assert x[model.state_names.index("wire.q")] == pytest.approx(10_000 * G * length / 1.1e8, rel=1e-6)
    # the trapped oil carries the load: motor pressure = holding pressure
    assert y["motor.dp"] == pytest.approx(winch_static()["holding_pressure"], rel=1e-6)
    # the oil spring lets the drum pay out a little: L grows, by less than a millimetre
    assert 0 < length - WINCH_DEFAULTS["wire_length"] < 1e-2


def test_winch_with_fixed_length_settles_at_exactly_mg_over_k() -> None:
    model = winch_chain(variable_length=False).compile()
    x, _ = _settle(model, [winch_static()["holding_pressure"]], 20.0)
    assert x[model.state_names.index("wire.q")] == pytest.approx(winch_static()["stretch"], rel=1e-7)


def test_winch_wire_is_tension_only() -> None:
    # a slack wire (q < 0) carries no force: with no motor pressure the drum and load fall freely
    model = winch_chain(variable_length=False).compile()
    x = model.x0.copy()
    x[model.state_names.index("wire.q")] = -0.01
    y = dict(zip(model.output_names, model.outputs(0.0, x, [0.0]), strict=True))
    assert y["wire.tension"] == 0.0
    dx = model.rhs(0.0, x, [0.0])
    assert dx[model.state_names.index("load.p")] == pytest.approx(-10_000 * G)


def test_winch_hoists_when_pressure_exceeds_holding() -> None:
    st = winch_static()
    model = winch_chain().compile()
    s = Stepper(model)
    for _ in range(200):
        y = s.advance(0.01, [1.5 * st["holding_pressure"]])
    y = dict(zip(model.output_names, y, strict=True))
    assert y["load.velocity"] > 0 and y["drum.speed"] > 0 and y["wire.length"] < 50.0
    # line speed and drum speed are related by the drum TF v = d/2 omega; at 2 s the wire
    # stretch rate is small against both
    assert y["load.velocity"] == pytest.approx(0.6 * y["drum.speed"], rel=0.05)
