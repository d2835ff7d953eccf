"""The one step interface: inputs held, state kept, stop at the step end, stiff graphs, independence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from units.bondgraph import METHODS, IntegrationError, Stepper
from units.bondgraph.examples import hydraulic_bench, mass_spring_damper


def _piecewise_reference(model, x0: np.ndarray, us: list[list[float]], h: float) -> np.ndarray:
    """Exact zero-order-hold solution: a fresh tight solve on every interval."""
    x = np.array(x0, dtype=float)
    for i, u in enumerate(us):
        sol = solve_ivp(lambda t, y, u=u: model.rhs(t, y, u), (i * h, (i + 1) * h), x, method="LSODA",
                        rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
    return x


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_inputs_are_held_over_each_step(method: str) -> None:
    # a force switching every step: the stepper must integrate each step with its own input
    model = mass_spring_damper().compile()
    us = [[10.0 if i % 2 else -10.0] for i in range(200)]
    s = Stepper(model, method, rtol=1e-9, atol=1e-12)
    for u in us:
        s.advance(1e-2, u)
    ref = _piecewise_reference(model, model.x0, us, 1e-2)
    # 200 input jumps: the multistep methods restart their order at each, error ~1e-7 of the
    # ~0.05 m state; TR-BDF2 (2nd order) ~1e-6
    assert s.x == pytest.approx(ref, abs=5e-6 if method == "trbdf2" else 1e-6)


@pytest.mark.parametrize("method", ["lsoda", "vode-bdf"])
def test_scipy_integrators_never_step_past_the_step_end(method: str) -> None:
    model = mass_spring_damper().compile()
    s = Stepper(model, method)
    assert s._impl.tstop_supported
    seen = []
    orig = model.rhs

    def spy(t, x, u):
        seen.append((t, u[0]))
        return orig(t, x, u)

    s._impl.ode.f = spy
    for i in range(50):
        t_end = s.t + 0.01
        seen.clear()
        s.advance(0.01, [float(i)])
        assert seen and max(t for t, _ in seen) <= t_end + 1e-15
        assert all(u == float(i) for _, u in seen)


def test_state_is_kept_between_calls() -> None:
    model = mass_spring_damper().compile()
    a = Stepper(model, rtol=1e-10, atol=1e-13)
    b = Stepper(model, rtol=1e-10, atol=1e-13)
    for _ in range(100):
        a.advance(1e-3, [1.0])
    b.advance(0.1, [1.0])
    assert a.t == pytest.approx(0.1) and b.t == pytest.approx(0.1)
    assert a.x == pytest.approx(b.x, rel=1e-8, abs=1e-11)


def test_two_steppers_interleaved_are_independent() -> None:
    # two units in one process (e.g. crane and winch hydraulics) share scipy: their solver
    # states must not mix
    m1 = mass_spring_damper(k=100.0).compile()
    m2 = mass_spring_damper(k=400.0).compile()
    for method in ("lsoda", "vode-bdf"):
        a, b = Stepper(m1, method), Stepper(m2, method)
        a_alone, b_alone = Stepper(m1, method), Stepper(m2, method)
        for _ in range(100):
            a.advance(1e-2, [1.0])
            b.advance(1e-2, [2.0])
        for _ in range(100):
            a_alone.advance(1e-2, [1.0])
        for _ in range(100):
            b_alone.advance(1e-2, [2.0])
        assert np.array_equal(a.x, a_alone.x) and np.array_equal(b.x, b_alone.x)


@pytest.mark.parametrize("method", [m for m in METHODS if m != "rk4"])
def test_stiff_hydraulic_graph_agrees_across_methods(method: str) -> None:
    model = hydraulic_bench().compile()
    u = [0.01, 0.3, -0.2, 0.1]
    s = Stepper(model, method, rtol=1e-7)
    for _ in range(100):
        s.advance(1e-3, u)
    ref = Stepper(model, "lsoda", rtol=1e-11, atol=np.where(np.isnan(model.state_atol), 1e-12,
                                                            model.state_atol * 1e-4))
    ref.advance(0.1, u)
    atol = model.state_atol
    # pressures within ~1e-4 bar * 100 and positions/momenta within their declared atol * 100:
    # the error a rtol 1e-7 run may accumulate over 100 steps
    assert np.all(np.abs(s.x - ref.x) <= 1e-4 * np.abs(ref.x) + 100 * atol)


def test_explicit_rk4_fails_where_the_stiff_default_does_not() -> None:
    # pump flow into a 10 mL supply volume against closed valves: the relief valve then
    # gives an eigenvalue ~ -2e5 1/s, far outside RK4's stability region at 10 substeps of
    # 0.1 ms. RK4 oscillates between absurd pressures; the stiff default holds the relief
    # pressure (350 bar cracking + Q / gain = 400 bar, minus the 4 % of the flow the
    # valve leakage passes)
    model = hydraulic_bench(supply_volume=1e-5).compile()
    u = [0.01, 0.0, 0.0, 0.0]
    rk4 = Stepper(model, "rk4", substeps=10)
    stiff = Stepper(model)
    p_rk4 = []
    for _ in range(50):
        p_rk4.append(rk4.advance(1e-3, u)[0])
        p = stiff.advance(1e-3, u)[0]
    assert min(p_rk4) < 0.0  # negative absolute pressure: numerical garbage
    assert 350e5 < p < 400e5


def test_get_and_set_state_roll_back() -> None:
    model = mass_spring_damper().compile()
    s = Stepper(model, rtol=1e-10, atol=1e-13)
    for _ in range(10):
        s.advance(1e-2, [1.0])
    saved = s.get_state()
    first = [s.advance(1e-2, [2.0]).copy() for _ in range(5)]
    s.set_state(saved)
    again = [s.advance(1e-2, [2.0]).copy() for _ in range(5)]
    # a restore restarts the integrator: same result within the tolerance, not bit for bit
    assert np.allclose(first, again, rtol=1e-8, atol=1e-11)
    assert s.t == pytest.approx(0.15)


def test_bad_inputs_and_non_finite_states_raise() -> None:
    model = mass_spring_damper().compile()
    s = Stepper(model)
    with pytest.raises(ValueError, match="expected 1 inputs"):
        s.advance(1e-3, [1.0, 2.0])
    with pytest.raises(ValueError, match="positive"):
        s.advance(0.0, [1.0])
    with pytest.raises(IntegrationError):
        Stepper(model, "rk4").advance(1e-3, [math.nan])
    assert s.advance(1e-3, {"force": 1.0}).shape == (2,)


def test_restart_option_restarts_on_input_change() -> None:
    model = mass_spring_damper().compile()
    s = Stepper(model, restart=True)
    for i in range(10):
        s.advance(1e-2, [float(i % 2)])
    st = s.stats()
    assert st["steps"] > 0 and st["rhs_evals"] > 0


def test_per_state_tolerances_from_elements_and_overrides() -> None:
    model = hydraulic_bench().compile()
    s = Stepper(model, atol={"boom.x": 1e-9})
    atol = s._impl.ode._integrator.atol
    names = model.state_names
    assert atol[names.index("supply_volume.e")] == 10.0  # declared by the element: 10 Pa
    assert atol[names.index("boom.x")] == 1e-9  # overridden by name
    with pytest.raises(ValueError, match="unknown states"):
        Stepper(model, atol={"nope": 1.0})


def _bench_inputs(k: int) -> list[float]:
    # inputs jumping every step: at nsteps 50 and rtol 1e-9 the kept history fails now and
    # then and the stepper restarts (17 times in these 300 steps)
    return [0.01 * (k % 3), 0.3 * math.sin(k), -0.2 * (k % 2), 0.1]


def _direct_and_generic(**opts) -> tuple[Stepper, Stepper]:
    model = hydraulic_bench().compile()
    direct, generic = Stepper(model, **opts), Stepper(model, **opts)
    if direct._impl._direct is None:
        pytest.skip("this scipy's VODE layout is not the one the direct call knows")
    generic._impl.direct_call = False
    generic.reset()
    assert generic._impl._direct is None
    return direct, generic


@pytest.mark.slow
def test_direct_vode_call_is_bit_identical_to_ode_integrate_through_restarts() -> None:
    direct, generic = _direct_and_generic(rtol=1e-9, nsteps=50)
    for k in range(300):
        u = _bench_inputs(k)
        assert np.array_equal(direct.advance(1e-3, u), generic.advance(1e-3, u))
        assert np.array_equal(direct.x, generic.x)
        if k == 150:  # a restart from outside the stepper: the direct call binds the new work arrays
            for s in (direct, generic):
                s._impl.ode.set_initial_value(s.x, s.t)
    assert direct.stats() == generic.stats()
    assert direct.stats()["restarts"] > 0


def test_direct_vode_call_fails_where_ode_integrate_fails() -> None:
    direct, generic = _direct_and_generic(rtol=1e-9, nsteps=20)
    messages = []
    for s in (direct, generic):
        with pytest.raises(IntegrationError) as err:
            for k in range(300):
                s.advance(1e-3, _bench_inputs(k))
        messages.append((k, str(err.value)))
    assert messages[0] == messages[1]
    assert np.array_equal(direct.x, generic.x) and direct.stats() == generic.stats()


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_advance_list_is_advance_without_the_arrays(method: str) -> None:
    model = hydraulic_bench().compile()
    a, b = Stepper(model, method), Stepper(model, method)
    for k in range(50):
        u = _bench_inputs(k)
        y = b.advance_list(1e-3, list(u))
        assert isinstance(y, list) and np.array_equal(a.advance(1e-3, u), np.array(y))
    assert np.array_equal(a.x, b.x) and a.t == b.t and a.u == b.u
    with pytest.raises(ValueError, match="positive"):
        b.advance_list(0.0, list(u))
