"""IdealActuators with actuator bandwidth: a first-order lag per demanded velocity (issue 25, item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from units.hydraulics.ideal import ActuatorInputs, IdealActuatorsModel, IdealActuatorsParams

DT = 0.001


def _residual_of_a_perfect_winch_compensator(tau: float, period: float) -> float:
    """Amplitude of (paid-out length - heave) / heave amplitude, in steady state: the winch is
    asked for exactly the heave rate, and only its lag keeps it from following."""
    omega = 2.0 * math.pi / period
    model = IdealActuatorsModel(IdealActuatorsParams(wire_lag=tau, wire_length0=10.0))
    state = model.make_state()
    inputs = ActuatorInputs()
    n = round(12 * period / DT)
    error = np.empty(n)
    for k in range(n):
        t = k * DT
        # the demand held over the step is the heave rate at the step's middle (a 1 ms ZOH)
        inputs.wire_speed_ref = omega * math.cos(omega * (t + 0.5 * DT))
        model.step(state, inputs, DT)
        error[k] = (state.wire_length - 10.0) - math.sin(omega * (t + DT))
    steady = error[-round(4 * period / DT):]  # the lag's start-up transient has died out
    return 0.5 * float(np.ptp(steady))


@pytest.mark.slow
@pytest.mark.parametrize("tau, period", [(0.1, 10.0), (0.5, 10.0), (1.0, 6.0), (0.3, 2.0)])
def test_a_perfect_compensator_behind_a_lag_leaves_the_analytic_residual(tau, period):
    omega = 2.0 * math.pi / period
    expected = omega * tau / math.sqrt(1.0 + (omega * tau) ** 2)
    # 0.5 %: the 1 ms hold of the demand is a delay of half a step, w dt / 2 < 2e-3 rad of phase
    assert _residual_of_a_perfect_winch_compensator(tau, period) == pytest.approx(expected, rel=5e-3)


def test_no_lag_is_the_ideal_actuator_bit_for_bit():
    plain, lagged = IdealActuatorsModel(), IdealActuatorsModel(IdealActuatorsParams(boom_lag=0.0, wire_lag=0.0))
    a, b = plain.make_state(), lagged.make_state()
    inputs = ActuatorInputs(boom_cyl_velocity_ref=0.1, wire_speed_ref=-0.3, boom_cyl_velocity=0.05,
                            boom_cyl_stroke=1.0)
    for _ in range(100):
        plain.step(a, inputs, DT)
        lagged.step(b, inputs, DT)
    assert a.boom.effort == b.boom.effort and a.wire_length == b.wire_length


def test_a_cylinder_lag_delays_its_loop_s_reference_by_its_time_constant():
    tau = 0.2
    model = IdealActuatorsModel(IdealActuatorsParams(boom_lag=tau))
    state = model.make_state()
    inputs = ActuatorInputs(boom_cyl_velocity_ref=0.3, boom_cyl_stroke=1.0)
    for _ in range(round(tau / DT)):
        model.step(state, inputs, DT)
    # one time constant after a step of the demand, the lagged reference is 1 - 1/e of it
    assert state.lagged[1] == pytest.approx(0.3 * (1.0 - math.exp(-1.0)), rel=1e-9)


def test_a_negative_lag_is_refused():
    with pytest.raises(ValueError, match="wire_lag"):
        IdealActuatorsParams(wire_lag=-0.1)
