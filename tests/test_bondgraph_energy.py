"""Energy bookkeeping: d/dt(stored energy) = source power - dissipated power."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.bondgraph import Stepper
from units.bondgraph.codegen import CompiledModel
from units.bondgraph.examples import hydraulic_bench, mass_spring_damper, series_rlc, winch_chain, winch_static


def _random_states(model: CompiledModel, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    scale = np.where(model.x0 != 0, np.abs(model.x0), 1.0)
    return [model.x0 + 0.3 * scale * rng.standard_normal(model.n_states) for _ in range(n)]


@pytest.mark.parametrize("graph", [mass_spring_damper(), series_rlc(), winch_chain(), winch_chain("flow"),
                                   hydraulic_bench()], ids=lambda g: g.name + str(len(g.elements)))
def test_bond_powers_balance_at_every_state(graph) -> None:
    # junctions, TF and GY are power-conserving by construction of the equations: the
    # identity holds to rounding (1e-12 of the largest term) at any state and input
    model = graph.compile()
    rng = np.random.default_rng(7)
    for x in _random_states(model, rng, 50):
        u = list(rng.uniform(-1, 1, len(model.input_names)) * 1e6)
        pb = model.power_balance(0.0, x, u)
        size = max(abs(pb.source), abs(pb.dissipated), abs(pb.stored_rate), 1e-300)
        assert abs(pb.residual) <= 1e-12 * size


def _trajectory(model: CompiledModel, u: list[float], n: int = 20, h: float = 0.02) -> list[np.ndarray]:
    """Realistic states: samples of a short simulation (random states mix magnitudes that never
    occur together and make the finite differences below meaningless)."""
    s = Stepper(model, rtol=1e-8)
    out = []
    for _ in range(n):
        s.advance(h, u)
        out.append(s.x)
    return out


HOLD = winch_static()["holding_pressure"]


@pytest.mark.parametrize("graph, u", [
    (mass_spring_damper(), [3.0]),
    (series_rlc(), [12.0]),
    (winch_chain(variable_length=False), [1.3 * HOLD]),
    (winch_chain("flow", variable_length=False), [5e-3]),
], ids=["msd", "rlc", "winch-pressure", "winch-flow"])
def test_stored_energy_rate_equals_source_minus_dissipated(graph, u) -> None:
    # chain rule through the elements' energy functions, dE/dt = grad E . dx/dt, by a central
    # difference along dx/dt: checks that the generated equations and the constitutive
    # energies agree. A central difference is exact for quadratic energies; with a 1e-5 s
    # "time step" rounding stays below 1e-9 of dE/dt for these magnitudes, so the brief's
    # 1e-6 relative bound has margin.
    model = graph.compile()
    for x in _trajectory(model, u):
        dx = np.array(model.rhs(0.0, x, u))
        eps = 1e-5
        de = (model.stored_energy(0.0, x + eps * dx, u) - model.stored_energy(0.0, x - eps * dx, u)) / (2 * eps)
        pb = model.power_balance(0.0, x, u)
        assert de == pytest.approx(pb.source - pb.dissipated, rel=1e-6, abs=1e-9 * abs(pb.source))


@pytest.mark.slow
def test_energy_balance_over_a_winch_run() -> None:
    # pressure-driven winch (fixed wire length: an unmodulated C conserves energy) with a
    # varying motor pressure; source and dissipated energy integrated as extra states
    graph = winch_chain(variable_length=False)
    model = graph.compile(energy_states=True)
    assert model.state_names[-2:] == ("energy.source", "energy.dissipated")
    st = winch_static()
    x0 = model.x0.copy()
    x0[model.state_names.index("wire.q")] = 0.5 * st["stretch"]  # start away from equilibrium
    # a vector atol overrides the tolerances the elements declare (1 um/s etc.), which would
    # otherwise dominate the energy error
    s = Stepper(model, rtol=1e-10, atol=np.full(model.n_states, 1e-10), x0=x0)
    e0 = model.stored_energy(0.0, x0, [0.0])
    for i in range(3000):
        t = i * 1e-3
        s.advance(1e-3, [st["holding_pressure"] * (1.0 + 0.3 * math.sin(2 * math.pi * 0.7 * t))])
    e1 = model.stored_energy(s.t, s.x, s.u)
    e_src, e_diss = s.x[-2], s.x[-1]
    assert e_diss > 0 and abs(e_src) > 0
    # rtol 1e-10 keeps the integration error ~1e-8 of the energies moved: 100x margin
    assert (e1 - e0) == pytest.approx(e_src - e_diss, rel=1e-6, abs=1e-6 * max(abs(e_src), e_diss))


@pytest.mark.slow
def test_energy_balance_over_an_rlc_run() -> None:
    model = series_rlc().compile(energy_states=True)
    s = Stepper(model, rtol=1e-10, atol=np.full(model.n_states, 1e-14))
    for i in range(2000):
        s.advance(2e-4, [12.0 * math.cos(30.0 * i * 2e-4)])
    e1 = model.stored_energy(s.t, s.x, s.u)
    e_src, e_diss = s.x[-2], s.x[-1]
    assert e1 == pytest.approx(e_src - e_diss, rel=1e-6)
    # the dissipated energy is the resistor's i^2 R integrated: positive and sizeable
    assert e_diss > 0.1 * e_src
