"""Causality assignment (SCAP): derivative causality, conflicts, algebraic loops, named in messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.bondgraph import (
    AlgebraicLoopError,
    BondGraph,
    CausalConflictError,
    DerivativeCausalityError,
    Stepper,
    StructureError,
)
from units.bondgraph.elements import C, FlowSensor, I, Junction0, Junction1, MSf, R, Se, Sf
from units.bondgraph.examples import winch_chain
from units.bondgraph.laws import orifice


def test_flow_source_on_inertia_is_derivative_causality_named() -> None:
    g = BondGraph("driven_mass")
    g.add(Sf("drive", 1.0), Junction1("v"), I("load", m=3.0))
    g.connect("drive", "v")
    g.connect("v", "load", "load_bond")
    with pytest.raises(DerivativeCausalityError) as exc:
        g.compile()
    msg = str(exc.value)
    assert "I 'load'" in msg and "'load_bond'" in msg and "Sf 'drive'" in msg
    assert exc.value.elements == ("load",)


def test_rigidly_coupled_inertias_name_the_second_one() -> None:
    # two masses on one 1-junction: SCAP gives the first integral causality, the second
    # is forced into derivative causality and must be the one named
    g = BondGraph("two_masses")
    g.add(Se("F", 1.0), Junction1("v"), I("m1", m=1.0), I("m2", m=2.0))
    for n in ("F", "m1", "m2"):
        g.connect(n, "v") if n == "F" else g.connect("v", n)
    with pytest.raises(DerivativeCausalityError) as exc:
        g.compile()
    assert "I 'm2'" in str(exc.value) and "m1" in str(exc.value)
    assert exc.value.elements == ("m2",)
    # non-strict assignment still completes, for drawing
    assert g.assign_causality(strict=False).derivative == ("m2",)


def test_winch_flow_drive_without_line_volume_is_derivative_causality_on_drum() -> None:
    # the paper's reason for its "ControlVolume": a flow source through TFs onto the drum inertia
    g = winch_chain(drive="flow")
    bare = BondGraph("no_control_volume")
    for el in g.elements.values():
        if el.name not in ("line_volume", "motor.dp"):
            bare.add(el)
    for b in g.bonds:
        if b.head not in ("line_volume", "motor.dp"):
            bare.connect(b.tail, b.head, b.name)
    with pytest.raises(DerivativeCausalityError) as exc:
        bare.compile()
    assert "I 'drum'" in str(exc.value)


def test_two_effort_sources_on_a_zero_junction_is_a_conflict_naming_both() -> None:
    g = BondGraph("two_pumps")
    g.add(Se("pump_a", 1e5), Se("pump_b", 2e5), Junction0("p"), C("volume", c=1e-12))
    g.connect("pump_a", "p", "a")
    g.connect("pump_b", "p", "b")
    g.connect("p", "volume")
    with pytest.raises(CausalConflictError) as exc:
        g.compile()
    msg = str(exc.value)
    assert "0-junction 'p'" in msg and "Se 'pump_a'" in msg and "Se 'pump_b'" in msg
    assert set(exc.value.bonds) == {"a", "b"}
    assert {"p", "pump_a", "pump_b"} <= set(exc.value.elements)


def test_two_flow_sources_in_series_conflict() -> None:
    g = BondGraph("two_flows")
    g.add(Sf("q1", 1.0), Sf("q2", 2.0), Junction1("j"), R("r", r=1.0))
    g.connect("q1", "j")
    g.connect("q2", "j")
    g.connect("j", "r")
    with pytest.raises(CausalConflictError, match=r"1-junction 'j'.*Sf 'q1'.*Sf 'q2'"):
        g.compile()


def test_orifice_has_fixed_conductance_causality() -> None:
    # volume -> orifice -> volume: the orifice only has Q = f(dp) and gets it
    g = BondGraph("two_volumes")
    g.add(Junction0("a"), Junction0("b"), Junction1("dp"), R("orifice", flow_law=orifice(0.61, 1e-4, 870.0)),
          C("va", c=1e-3 / 1e9, state="e", x0=10e5), C("vb", c=1e-3 / 1e9, state="e", x0=0.0))
    g.connect("a", "va")
    g.connect("b", "vb")
    g.connect("a", "dp")
    g.connect("dp", "b")
    g.connect("dp", "orifice", "orifice_bond")
    model = g.compile()
    assert model.causality.effort_by["orifice_bond"] == "dp"  # the junction gives it the effort (dp)
    q = orifice(0.61, 1e-4, 870.0)(10e5)
    # chamber A empties, chamber B fills at beta/V * Q
    assert model.rhs(0.0, np.array([10e5, 0.0]), []) == pytest.approx([-1e12 * q, 1e12 * q], rel=1e-12)


def test_orifice_in_flow_imposing_position_puts_the_inertia_in_derivative_causality() -> None:
    # an orifice (fixed: takes effort) on a 1-junction with an I: the orifice wins, and the
    # message traces the imposed flow back to it
    g = BondGraph("orifice_and_mass")
    g.add(Se("p", 1e5), Junction1("j"), R("orifice", flow_law=orifice(0.61, 1e-4, 870.0)), I("fluid", m=1e6))
    g.connect("p", "j")
    g.connect("j", "orifice")
    g.connect("j", "fluid")
    with pytest.raises(DerivativeCausalityError, match=r"I 'fluid'.*R 'orifice'"):
        g.compile()


def test_resistive_loop_is_reported_and_solved_only_when_asked() -> None:
    g = BondGraph("divider")
    g.add(Se("E", 10.0), Junction1("j"), R("R1", r=2.0), R("R2", effort_law=lambda f: 3.0 * f + f ** 3,
                                                            flow_law=None), FlowSensor("i"))
    g.connect("E", "j")
    g.connect("j", "R1", "r1_bond")
    g.connect("j", "R2", "r2_bond")
    g.connect("j", "i")
    with pytest.raises(AlgebraicLoopError) as exc:
        g.compile()
    msg = str(exc.value)
    assert "R 'R1'" in msg and "R 'R2'" in msg and "'r1_bond'" in msg and "solve_algebraic_loops" in msg
    model = g.compile(solve_algebraic_loops=True)
    (i,) = model.outputs(0.0, [], [])
    # 10 = 2 i + 3 i + i^3 -> i = 1.423...; Newton stops at 1e-12 relative residual
    assert 5 * i + i ** 3 == pytest.approx(10.0, rel=1e-10)
    assert len(model.loops) == 1


def test_loop_solution_inside_a_dynamic_graph_integrates() -> None:
    # a mass on two dampers in series (same force, velocities add: a 0-junction) with no
    # mass at the node between them: a loop between the dampers. Solved numerically, the
    # mass must decay as exp(-c t / m) with c = c1 c2 / (c1 + c2).
    g = BondGraph("series_dampers")
    g.add(Junction1("v"), I("m", m=1.0, x0=1.0), Junction0("n"), R("c1", r=2.0), R("c2", r=6.0))
    g.connect("v", "m")
    g.connect("v", "n")
    g.connect("n", "c1")
    g.connect("n", "c2")
    with pytest.raises(AlgebraicLoopError, match="R 'c1'"):
        g.compile()
    model = g.compile(solve_algebraic_loops=True)
    s = Stepper(model, rtol=1e-10, atol=1e-12)
    for _ in range(100):
        s.advance(1e-2)
    # rtol 1e-10 and a loop residual of 1e-12: 1e-8 relative is a safe bound
    assert s.x[0] == pytest.approx(math.exp(-1.5), rel=1e-8)


def test_structure_errors_name_the_element() -> None:
    g = BondGraph("bad")
    g.add(Junction1("j"), I("lonely", m=1.0))
    with pytest.raises(StructureError, match="duplicate element name 'j'"):
        g.add(Junction0("j"))
    with pytest.raises(StructureError, match="I 'lonely' needs exactly 1 bond"):
        g.compile()
    with pytest.raises(StructureError, match="no element named 'nope'"):
        g.connect("j", "nope")


def test_modulated_flow_source_and_storage_signals_become_inputs() -> None:
    g = BondGraph("inputs")
    g.add(MSf("q", "pump.flow"), Junction0("p"), C("v", law=lambda q, k: k * q, signals="stiffness"))
    g.connect("q", "p")
    g.connect("p", "v")
    assert g.inputs == ("pump.flow", "stiffness")
    model = g.compile()
    assert model.rhs(0.0, np.array([0.5]), [2.0, 7.0]) == pytest.approx([2.0])
