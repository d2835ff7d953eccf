"""Hydraulic components: the orifice and chamber checks of docs/physics.md#hydraulics, the laws' inlined templates,
the aeration model's energy, the valve driver."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from units.bondgraph import BondGraph, Stepper
from units.bondgraph.elements import C, EffortSensor, Junction0, MSf
from units.hydraulics.components import (
    Fluid,
    PortValveParams,
    PumpParams,
    SpoolLag,
    ValveDriver,
    ValveParams,
    aeration_factor,
    chamber_stiffness,
    compensated_drop,
    compression_energy_density,
    meter_in_law,
    meter_out_command,
    orifice_flow,
    port_valve_law,
    pump_law,
    return_law,
)
from units.hydraulics.winch_circuit import brake_law

FLUID = Fluid()


def test_orifice_cd_061_one_cm2_10_bar_passes_175_5_l_per_min():
    # docs/physics.md#hydraulics: Q = Cd A sqrt(2 dp / rho) = 175.48 L/min; the laminar core changes it by
    # (1 + (dp_l/dp)^2)^(-1/4) - 1 = -2.2e-4 at 10 bar, hence the 1e-3 tolerance
    q = orifice_flow(FLUID, 1.0e-4, 10.0e5) * 60000.0
    assert q == pytest.approx(175.5, rel=1e-3)
    assert orifice_flow(FLUID, 1.0e-4, -10.0e5) == -orifice_flow(FLUID, 1.0e-4, 10.0e5)


def _filled_chamber(beta: float, volume: float, flow: float, p0: float) -> BondGraph:
    fluid = Fluid(bulk_modulus=beta)
    g = BondGraph("FilledChamber")
    g.add(MSf("fill", "q"), Junction0("node"),
          C("chamber", law=chamber_stiffness(fluid, volume), state="e", x0=p0, atol=10.0), EffortSensor("p"))
    g.connect("fill", "node")
    g.connect("node", "chamber")
    g.connect("node", "p")
    return g


def test_closed_10_l_chamber_filled_at_1_l_per_s_with_1_5_gpa_rises_1500_bar_per_s():
    model = _filled_chamber(1.5e9, 10e-3, 1e-3, 50e5).compile()
    dxdt, _ = model.f(0.0, model.x0, [1e-3])
    assert dxdt[0] == pytest.approx(1500e5, rel=1e-12)  # beta Q / V exactly, above the aeration range
    s = Stepper(model)
    for _ in range(100):
        s.advance(1e-3, [1e-3])
    # 0.1 s at 1500 bar/s: 150 bar; rtol 1e-6 integration
    assert s.x[0] - 50e5 == pytest.approx(150e5, rel=1e-6)


def test_chamber_emptied_faster_than_filled_stays_near_zero_absolute():
    # a constant bulk modulus would reach -1000 bar after a second; gas coming out of
    # solution below 1 bar absolute and the vacuum limit keep the pressure within
    # v ln(1 + t beta f |Q| / (V v)) = 0.24 bar of 0 Pa (v = 0.1 bar, f = 1e-3)
    model = _filled_chamber(1.0e9, 10e-3, -1e-3, 5e5).compile()
    s = Stepper(model)
    for _ in range(1000):
        s.advance(1e-3, [-1e-3])
    assert -0.3e5 < s.x[0] < -0.1e5


@pytest.mark.parametrize("p", [-3e4, -1.0, 0.0, 5.0, 2e3, 5e4, 9.99e4, 1e5, 1.0001e5, 3e5, 250e5])
def test_compression_energy_density_is_the_integral_of_p_over_phi(p):
    # closed form of integral_0^p s / phi(s) ds against adaptive quadrature (1e-9 relative)
    points = [x for x in (0.0, FLUID.aeration_pressure) if min(0.0, p) < x < max(0.0, p)]
    ref, _ = quad(lambda s: s / aeration_factor(FLUID, s), 0.0, p, points=points or None, limit=200,
                  epsabs=0.0, epsrel=1e-12)
    assert compression_energy_density(FLUID, p) == pytest.approx(ref, rel=1e-9, abs=1e-6)


def test_aeration_factor_is_continuous_and_one_above_one_bar():
    pc, fm = FLUID.aeration_pressure, FLUID.aeration_floor
    assert aeration_factor(FLUID, pc) == 1.0 and aeration_factor(FLUID, 350e5) == 1.0
    assert aeration_factor(FLUID, 0.0) == fm and aeration_factor(FLUID, -1e5) == pytest.approx(fm * math.exp(-10))
    eps = 1e-3
    assert aeration_factor(FLUID, pc - eps) == pytest.approx(1.0, abs=1e-12)  # C1 at p_c
    assert aeration_factor(FLUID, eps) == pytest.approx(fm, abs=1e-7)


def _template_value(law, args):
    ns = {name: getattr(math, name) for name in ("sqrt", "exp", "log", "tanh", "sin", "cos", "fabs", "copysign",
                                                  "pi")}
    return eval(law.template.format(*[repr(float(a)) for a in args]), ns)  # noqa: S307 - our own template


_PUMP = PumpParams(power_max=320e3)
LAWS = {
    "chamber": (chamber_stiffness(FLUID, 5e-3, 0.1), [(-2e4, 1.0), (3e4, 2.0), (1.5e5, 0.3), (250e5, 1.7)]),
    "chamber_rod": (chamber_stiffness(FLUID, 0.16, -0.05), [(80e5, 0.5), (5e3, 2.9)]),
    "volume": (chamber_stiffness(FLUID, 5e-3), [(2e7,), (-1.0,), (4e4,)]),
    "meter_in_pa": (meter_in_law(FLUID, 0.03, 10e5, 20e5, 1.0), [(20e5, 0.5), (2e5, 1.0), (-1e5, 0.8),
                                                                  (90e5, -0.4), (1e5, 0.0)]),
    "meter_in_pb": (meter_in_law(FLUID, 0.02, 10e5, 20e5, -1.0), [(20e5, -0.5), (20e5, 0.5), (3e5, -1.0)]),
    "return_at": (return_law(FLUID, 0.03, 10e5, -1.0), [(250e5, -0.1), (-1e4, -1.0), (5e5, 0.3)]),
    "return_bt": (return_law(FLUID, 0.02, 10e5, 1.0), [(8e5, 0.7), (8e5, -0.7)]),
    "port": (port_valve_law(FLUID, PortValveParams(350e5, 0.03, 0.03)), [(360e5, ), (349e5, ), (-0.3e5, ),
                                                                        (1e5, )]),
    "pump": (pump_law(FLUID, _PUMP, 2), [(50e5, 0.3, 80e5, 20e5, 0.0, 10e5, 10e5),
                                         (150e5, -0.3, 80e5, 140e5, 0.5, 60e5, 10e5),
                                         (349e5, 1.0, 345e5, 1e5, -1.0, 1e5, 300e5),
                                         (20e5, 0.0, 80e5, 20e5, 0.0, 10e5, 10e5)]),
    "brake": (brake_law(4.4e5, 1e-3), [(1e-4, 1.0), (-0.5, 0.3), (0.0, 0.0)]),
}


@pytest.mark.parametrize("name", sorted(LAWS))
def test_inlined_template_equals_the_law(name):
    # the generated code uses the templates, tests and bookkeeping the functions: they must agree
    law, points = LAWS[name]
    for args in points:
        assert _template_value(law, args) == pytest.approx(law.fn(*args), rel=1e-12, abs=1e-300)


def test_compensated_meter_in_passes_rated_flow_at_the_margin_and_at_most_1_5_percent_more():
    law = meter_in_law(FLUID, 0.03, 10e5, 20e5, 1.0)
    assert law.fn(20e5, 1.0) == pytest.approx(0.03, rel=1e-12)  # the driver's spool = v / v_rated holds
    assert law.fn(20e5, 0.25) == pytest.approx(0.0075, rel=1e-12)
    # a load 300 bar below the supply gets what the compensator allows, not 5x the flow
    assert 1.0 < law.fn(300e5, 1.0) / 0.03 < 1.015
    assert law.fn(-5e5, 1.0) == 0.0  # load-holding check: no flow back to the pump
    assert compensated_drop(1e9, 10e5) == pytest.approx(10e5, rel=1e-9)


def test_spool_lag_mean_and_end_follow_the_exact_first_order_response():
    lag = SpoolLag(0.03)
    h, ref = 1e-3, 0.6
    mean = lag.advance(ref, h)
    assert lag.position == pytest.approx(ref * (1 - math.exp(-h / 0.03)), rel=1e-12)
    assert mean == pytest.approx(ref * (1 - 0.03 / h * (1 - math.exp(-h / 0.03))), rel=1e-12)
    for _ in range(400):
        lag.advance(0.0, h)
    assert lag.position == 0.0  # within the deadband: closed, so load sensing deselects the section


def test_meter_out_command_opens_for_the_demanded_flow_plus_margin():
    assert meter_out_command(0.5, 5e5, 10e5, 0.05) == pytest.approx(0.525)  # resisting load: open
    assert meter_out_command(-0.5, 250e5, 10e5, 0.05) == pytest.approx(-0.525 * math.sqrt(10 / 250))
    assert meter_out_command(1.0, 1e5, 10e5, 0.05) == 1.0
    assert meter_out_command(0.0, 250e5, 10e5, 0.05) == 0.0


@pytest.mark.parametrize("reference", [0.0, -0.0, 1e-4, 0.3])
@pytest.mark.parametrize("positions", [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (5e-4, 0.0), (0.0, -2e-4)])
def test_valve_driver_held_closed_gives_exactly_what_its_lags_give(reference, positions):
    # the driver skips the lags' arithmetic for a closed section held closed: same numbers, same signs
    valve = ValveParams(0.03, 0.02, pressure_feedback=1e-7)
    d = ValveDriver(valve, 1e5, p_a=150e5, p_b=20e5, now_a=151e5, now_b=19e5)
    d.meter_in.position, d.meter_out.position = positions
    lag_in, lag_out = SpoolLag(0.03, positions[0]), SpoolLag(0.03, positions[1])
    if reference > 0.0:  # inlet A, outlet B, with the pressure feedback
        in_ref = reference * max(0.0, 1.0 - 1e-7 * (151e5 - 150e5))
        out_ref = meter_out_command(reference, 20e5 - 1e5, valve.rated_drop, valve.overrun_margin)
        out_ref = math.copysign(min(1.0, abs(out_ref) * max(0.0, 1.0 + 1e-7 * (19e5 - 20e5))), out_ref)
    else:  # centred: no feedback, no meter-out opening
        in_ref, out_ref = reference, 0.0
    expected = (lag_in.advance(in_ref, 1e-3), lag_out.advance(out_ref, 1e-3), lag_in.position, lag_out.position)
    got = (*d.advance(reference, 1e-3), d.meter_in.position, d.meter_out.position)
    assert [repr(v) for v in got] == [repr(v) for v in expected]


def test_valve_driver_state_round_trips():
    d = ValveDriver(ValveParams(0.03, 0.02, pressure_feedback=1e-7), 1e5)
    d.observe(200e5, 20e5, 1e-3)
    d.advance(-0.4, 1e-3)
    e = ValveDriver(ValveParams(0.03, 0.02, pressure_feedback=1e-7), 1e5)
    e.load(d.to_dict())
    assert e.to_dict() == d.to_dict()
    assert d.advance(0.3, 1e-3) == e.advance(0.3, 1e-3)


def test_pump_delivers_full_flow_below_the_set_point_and_none_above():
    law = pump_law(FLUID, PumpParams(), 1)
    q_max = PumpParams().flow_max
    assert law.fn(100e5, 0.5, 150e5, 1e5) == q_max  # set point 170 bar
    assert law.fn(171e5, 0.5, 150e5, 1e5) == 0.0
    assert law.fn(21e5, 0.0, 150e5, 1e5) == 0.0  # centred: standby at tank + margin
    assert law.fn(349e5, 1.0, 345e5, 1e5) == pytest.approx(q_max / 3.0)  # capped at 350 bar
    limited = pump_law(FLUID, PumpParams(flow_max=0.035, power_max=320e3), 1)
    assert limited.fn(300e5, 1.0, 300e5, 1e5) == pytest.approx(320e3 / 300e5)


def test_fluid_rejects_impossible_values():
    with pytest.raises(ValueError):
        Fluid(bulk_modulus=-1.0)
    with pytest.raises(ValueError):
        Fluid(aeration_floor=1.5)
    assert np.isfinite(FLUID.bulk_modulus)
