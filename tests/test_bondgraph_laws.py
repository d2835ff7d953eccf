"""Constitutive laws against the check values of docs/physics.md#hydraulics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.bondgraph import BondGraph, Stepper
from units.bondgraph.elements import C, Junction0, MSf
from units.bondgraph.laws import (
    Law,
    coulomb_viscous_friction,
    hydraulic_stiffness,
    orifice,
    relief_valve,
    spool_orifice,
    tension_only_spring,
    wire_damper,
    wire_spring,
)

LAWS = [orifice(0.61, 1e-4, 870.0), spool_orifice(0.61, 1e-4, 870.0), spool_orifice(0.61, 1e-4, 870.0, sign=-1.0),
        spool_orifice(0.61, 1e-4, 870.0, sign=0.5, leak=0.01), relief_valve(350e5, 2e-9), tension_only_spring(2e6),
        wire_spring(1.1e8), wire_damper(1.1e8, 0.05, 1e4), hydraulic_stiffness(1e9, 0.01, 0.1),
        coulomb_viscous_friction(10.0, 100.0)]


def test_orifice_check_value() -> None:
    # Cd 0.61, A 1 cm2, dp 10 bar -> 175.5 L/min (turbulent law; laminar core made negligible)
    q = orifice(0.61, 1e-4, 870.0, dp_laminar=1.0)(10e5)
    assert q * 60_000 == pytest.approx(175.5, abs=0.05)
    # default laminar core (0.3 bar) changes the 10 bar flow by (0.3/10)^2/4 ~ 2e-4
    assert orifice(0.61, 1e-4, 870.0)(10e5) == pytest.approx(q, rel=3e-4)
    # odd and with a finite slope through zero
    law = orifice(0.61, 1e-4, 870.0)
    assert law(-10e5) == -law(10e5)
    assert math.isfinite((law(1.0) - law(-1.0)) / 2.0)


def test_chamber_check_value() -> None:
    # closed 10 L volume filled at 1 L/s with beta 1.5 GPa -> 1500 bar/s
    g = BondGraph("chamber")
    g.add(MSf("fill", "q"), Junction0("p"), C("oil", law=hydraulic_stiffness(1.5e9, 10e-3), state="e"))
    g.connect("fill", "p")
    g.connect("p", "oil")
    model = g.compile()
    assert model.rhs(0.0, [0.0], [1e-3])[0] / 1e5 == pytest.approx(1500.0, rel=1e-12)
    s = Stepper(model)
    s.advance(0.1, [1e-3])
    assert s.x[0] == pytest.approx(150e5, rel=1e-9)  # linear: exact up to the integrator


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.description)
def test_templates_equal_their_functions(law: Law) -> None:
    assert law.template is not None
    import units.bondgraph.codegen as cg

    ns = {m: getattr(math, m) for m in cg._GLOBALS_MATH}
    rng = np.random.default_rng(5)
    for _ in range(50):
        args = [float(rng.uniform(-2e6, 2e6)), float(rng.uniform(0.1, 60.0))]
        n = law.template.count("{1}") and 2 or 1
        expr = law.template.format(*(repr(a) if a >= 0 else f"({a!r})" for a in args[:n]))
        assert eval(expr, ns) == pytest.approx(law.fn(*args[:n]), rel=1e-13, abs=1e-300)  # noqa: S307 - our own template


def test_spool_edges_open_on_their_side_only() -> None:
    pa = spool_orifice(0.61, 1e-4, 870.0)
    at = spool_orifice(0.61, 1e-4, 870.0, sign=-1.0)
    assert pa(1e6, 0.5) > 0 and pa(1e6, -0.5) == 0.0
    assert at(1e6, -0.5) > 0 and at(1e6, 0.5) == 0.0
