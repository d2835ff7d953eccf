"""Energy balance of both hydraulic graphs over a run: stored change = source - dissipated.

The kernel integrates the source and dissipated power as two extra states
(``compile(energy_states=True)``) and the storage elements give their energies (chambers
``V(x) G(p) / beta``, the drum ``p^2 / (2 J)``). The cylinder chambers' volumes follow
the stroke *input*, held over each step: when it changes at a step boundary the stored
energy changes with no power through any bond. That modulation work is booked at each
boundary (``E(x, u_new) - E(x, u_old)``); the winch has no modulated storage.

The runs use rtol 1e-9: the integrator's relative tolerance also applies to the two
energy states, whose values grow to 1e6 J, and at the units' 1e-6 they are good to about
1 J per internal step (measured: residuals of 1.4e-4 and 3e-4 of the throughput).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.hydraulics.crane_circuit import CraneHydraulicsModel, CraneHydraulicsParams, CraneInputs
from units.hydraulics.winch_circuit import WinchHydraulicsModel, WinchHydraulicsParams, WinchInputs

H = 1e-3


def _balance(model, state, step_inputs, n: int) -> tuple[float, float, float, float, float]:
    """(stored change, source, dissipated, modulation work, bond-identity residual) over n steps."""
    c = model.compiled
    t0, x0, u0 = state.stepper.get_state()
    e0, s0, d0 = c.stored_energy(t0, x0, u0), x0[-2], x0[-1]
    w_mod, worst = 0.0, 0.0
    for k in range(n):
        t, x_old, u_old = state.stepper.get_state()
        model.step(state, step_inputs(k), H)
        t1, x1, u_new = state.stepper.get_state()
        w_mod += c.stored_energy(t, x_old, u_new) - c.stored_energy(t, x_old, u_old)
        pb = c.power_balance(t1, x1, u_new)
        worst = max(worst, abs(pb.residual) / max(abs(pb.source), abs(pb.dissipated), 1.0))
    t1, x1, u1 = state.stepper.get_state()
    return c.stored_energy(t1, x1, u1) - e0, x1[-2] - s0, x1[-1] - d0, w_mod, worst


@pytest.mark.slow
def test_crane_graph_energy_balance_over_a_run():
    model = CraneHydraulicsModel(CraneHydraulicsParams(boom_force0=1.5e6, jib_force0=6e5, rtol=1e-9),
                                 energy_states=True)
    state = model.make_state(CraneInputs(boom_cyl_stroke=1.5, jib_cyl_stroke=1.2))
    # the crane's motion as a prescribed velocity history (the balance holds for any flows in)
    pos = {"boom": 1.5, "jib": 1.2}

    def inputs(k: int) -> CraneInputs:
        t = k * H
        vb, vj, w = 0.08 * math.sin(2.0 * t), -0.06 * math.sin(3.0 * t), 0.05 * math.sin(1.5 * t)
        pos["boom"] += vb * H
        pos["jib"] += vj * H
        return CraneInputs(slew_rate_ref=w, boom_cyl_velocity_ref=vb, jib_cyl_velocity_ref=vj, slew_rate=0.9 * w,
                           boom_cyl_stroke=pos["boom"], boom_cyl_velocity=vb, jib_cyl_stroke=pos["jib"],
                           jib_cyl_velocity=vj)

    stored, source, dissipated, w_mod, worst = _balance(model, state, inputs, 2000)
    throughput = abs(source) + abs(dissipated)
    assert throughput > 1e5  # a run that does work (J)
    # junctions, TFs and sensors conserve power at every instant (rounding only)
    assert worst < 1e-9
    # over the run, to the integrator's accuracy
    assert stored - w_mod == pytest.approx(source - dissipated, abs=1e-5 * throughput)
    assert abs(w_mod) < 0.05 * throughput  # the bookkeeping term is small, not the balance's fudge


@pytest.mark.slow
def test_winch_graph_energy_balance_over_hoisting_paying_out_and_braking():
    model = WinchHydraulicsModel(WinchHydraulicsParams(rtol=1e-9), energy_states=True)
    state = model.make_state(WinchInputs(0.0, 98.1e3))
    model.step(state, WinchInputs(0.0, 98.1e3), H)  # the first step charges line A (see the model)
    phases = [(-1.5, 98.1e3)] * 1500 + [(0.0, 98.1e3)] * 800 + [(1.0, 98.1e3)] * 1500 + [(0.0, 98.1e3)] * 500

    def inputs(k: int) -> WinchInputs:
        return WinchInputs(*phases[k])

    stored, source, dissipated, w_mod, worst = _balance(model, state, inputs, len(phases))
    throughput = abs(source) + abs(dissipated)
    assert throughput > 1e5
    assert worst < 1e-9
    assert w_mod == 0.0  # fixed volumes, the wire's stiffness lives in the multibody unit
    assert stored == pytest.approx(source - dissipated, abs=1e-5 * throughput)
    assert np.isfinite(stored)
