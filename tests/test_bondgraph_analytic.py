"""Generated equations against closed-form solutions: mass-spring-damper, series RLC, TF/GY ratios."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.bondgraph import Stepper
from units.bondgraph.elements import C, I, Junction0, Junction1, R, Se
from units.bondgraph.examples import mass_spring_damper, series_rlc, tf_gy_chain
from units.bondgraph.graph import BondGraph
from units.bondgraph.integrate import METHODS


def _underdamped(t: np.ndarray, wn: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit free response x(0)=1, x'(0)=0 of x'' + 2 zeta wn x' + wn^2 x = 0, and its derivative."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    a = zeta * wn
    x = np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    v = -np.exp(-a * t) * (wn ** 2 / wd) * np.sin(wd * t)
    return x, v


@pytest.mark.slow
@pytest.mark.parametrize("method", [m for m in METHODS if m != "rk4"] + ["rk4"])
def test_mass_spring_damper_free_vibration_matches_analytic(method: str) -> None:
    m, k, c, x0 = 2.0, 200.0, 2.0, 0.1
    model = mass_spring_damper(m=m, k=k, c=c, x0=x0).compile()
    stepper = Stepper(model, method, rtol=1e-9, atol=1e-12)
    h, n = 1e-3, 2000
    t = np.arange(1, n + 1) * h
    y = np.array([stepper.advance(h, [0.0]) for _ in range(n)])
    x_ref, v_ref = _underdamped(t, math.sqrt(k / m), c / (2 * math.sqrt(k * m)))
    pos = y[:, model.output_names.index("position")]
    vel = y[:, model.output_names.index("velocity")]
    # rtol 1e-9 per step over 2000 steps and 3 periods: the global error stays below ~1e-7
    # of the 0.1 m amplitude for the 4-5th order methods. TR-BDF2 is second order with
    # error-per-step control: 1e-5 of the amplitude is what it delivers at this tolerance.
    tol = 1e-6 if method == "trbdf2" else 1e-8
    assert np.max(np.abs(pos - x0 * x_ref)) < tol
    assert np.max(np.abs(vel - x0 * v_ref)) < tol * 10  # velocity amplitude is wn = 10x larger
    # the spring's state (q) and the integrated position sensor are the same quantity
    assert stepper.x[model.state_names.index("spring.q")] == pytest.approx(pos[-1], abs=tol)


def test_series_rlc_step_response_matches_analytic() -> None:
    r_, l_, c_, v = 10.0, 0.5, 1e-3, 12.0
    model = series_rlc(r_, l_, c_).compile()
    stepper = Stepper(model, rtol=1e-10, atol=1e-13)
    h, n = 2e-4, 2500
    t = np.arange(1, n + 1) * h
    y = np.array([stepper.advance(h, [v]) for _ in range(n)])
    w0 = 1 / math.sqrt(l_ * c_)
    zeta = r_ / 2 * math.sqrt(c_ / l_)
    xr, _ = _underdamped(t, w0, zeta)
    wd = w0 * math.sqrt(1 - zeta ** 2)
    vc_ref = v * (1 - xr)
    i_ref = v / (l_ * wd) * np.exp(-zeta * w0 * t) * np.sin(wd * t)
    # rtol 1e-10 over 0.5 s: 1e-7 V of 12 V and 1e-8 A of ~0.5 A leave a 100x margin
    assert np.max(np.abs(y[:, model.output_names.index("v_c")] - vc_ref)) < 1e-6
    assert np.max(np.abs(y[:, model.output_names.index("current")] - i_ref)) < 1e-7


def test_tf_gy_chain_ratio_with_effort_ports_both_directions() -> None:
    r_tf, r_gy = 2.5, 0.4
    model = tf_gy_chain(r_tf, r_gy, drive="effort").compile()
    # effort at A gives flow at B and effort at B gives flow at A, both through r_tf * r_gy;
    # signs from the port rule (flow out of a port into the graph) and bond orientation A -> B
    y = model.outputs(0.0, [], [3.0, 0.0])
    assert y == pytest.approx([0.0, -3.0 / (r_tf * r_gy)], rel=1e-15)
    y = model.outputs(0.0, [], [0.0, 5.0])
    assert y == pytest.approx([5.0 / (r_tf * r_gy), 0.0], rel=1e-15)
    cz = model.causality
    assert cz.effort_by["bond_mid"] == "tf"  # the TF computes e2 = e1 / r
    assert cz.effort_by["bond_a"] == "A"


def test_tf_gy_chain_ratio_with_flow_ports_both_directions() -> None:
    r_tf, r_gy = 2.5, 0.4
    model = tf_gy_chain(r_tf, r_gy, drive="flow").compile()
    y = model.outputs(0.0, [], [3.0, 0.0])
    assert y == pytest.approx([0.0, 3.0 * r_tf * r_gy], rel=1e-15)
    y = model.outputs(0.0, [], [0.0, 5.0])
    assert y == pytest.approx([-5.0 * r_tf * r_gy, 0.0], rel=1e-15)
    cz = model.causality
    assert cz.effort_by["bond_a"] == "tf"  # the other TF causality: e1 = r e2
    assert cz.effort_by["bond_mid"] == "gy" and cz.effort_by["bond_b"] == "gy"


def test_tf_gy_chain_conserves_power() -> None:
    model = tf_gy_chain(drive="effort").compile()
    u = [3.0, -2.0]
    p = model.bond_power(0.0, [], u)
    assert p["bond_a"] == pytest.approx(p["bond_mid"], rel=1e-14)
    assert p["bond_mid"] == pytest.approx(p["bond_b"], rel=1e-14)


def test_nonlinear_resistor_takes_either_causality() -> None:
    # e = f^3 (resistance) or f = cbrt(e) (conductance): one R, both laws, placed once where
    # an I imposes its flow and once where a C imposes its effort.
    def cube(f: float) -> float:
        return f ** 3

    def cbrt(e: float) -> float:
        return math.copysign(abs(e) ** (1 / 3), e)

    g1 = BondGraph("Rseries")
    g1.add(Junction1("j"), I("m", m=1.0, x0=2.0), R("r", effort_law=cube, flow_law=cbrt))
    g1.connect("j", "m")
    g1.connect("j", "r")
    m1 = g1.compile()
    assert m1.causality.effort_by["j->r"] == "r"
    assert m1.rhs(0.0, np.array([2.0]), []) == pytest.approx([-8.0])  # dp/dt = -(p/m)^3

    g2 = BondGraph("Rparallel")
    g2.add(Junction0("n"), C("c", c=1.0, x0=8.0), R("r", effort_law=cube, flow_law=cbrt))
    g2.connect("n", "c")
    g2.connect("n", "r")
    m2 = g2.compile()
    assert m2.causality.effort_by["n->r"] == "n"
    assert m2.rhs(0.0, np.array([8.0]), []) == pytest.approx([-2.0])  # dq/dt = -cbrt(q/c)


def test_first_order_rc_charges_with_time_constant() -> None:
    # Se -> 0 (C) via a 1-junction R: v_c(t) = V (1 - exp(-t / RC)); a one-state graph
    g = BondGraph("RC")
    g.add(Se("V", 5.0), Junction1("j"), R("R", r=100.0), Junction0("n"), C("C", c=1e-3))
    g.connect("V", "j")
    g.connect("j", "R")
    g.connect("j", "n")
    g.connect("n", "C")
    model = g.compile()
    s = Stepper(model, rtol=1e-10, atol=1e-14)
    for _ in range(100):
        s.advance(1e-3)
    # q = C V (1 - exp(-t/RC)) at t = 0.1 s = RC; rtol 1e-10 -> 1e-9 relative margin
    assert s.x[0] == pytest.approx(1e-3 * 5.0 * (1 - math.exp(-1.0)), rel=1e-8)
