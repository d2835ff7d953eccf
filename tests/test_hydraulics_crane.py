"""CraneHydraulics model against simple loads: speeds, compensation, stall, cavitation, oil springs.

The model takes flows and gives efforts (docs/architecture.md#power-bonds), so each test closes the loop
with its own load, co-simulated the way the master does it (1 ms steps, the force of the
last step held): a mass per actuator, a constant load force and, where a steady state is
wanted, a viscous damper that settles the oil-spring mode within the run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from units.bondgraph import BondGraph, Stepper
from units.bondgraph.elements import I, Se
from units.common.crane_geometry import DEFAULT_GEOMETRY
from units.hydraulics.components import CylinderParams, Fluid, add_cylinder, load_sense_pressure, pump_set_pressure
from units.hydraulics.crane_circuit import (
    DEFAULT_BOOM_FORCE0,
    DEFAULT_JIB_FORCE0,
    CraneHydraulicsModel,
    CraneHydraulicsParams,
    CraneInputs,
    crane_hydraulics_graph,
)

H = 1e-3
P_LIMIT = 350e5 * 1.02  # the brief: no pressure above 350 bar + 2 %
BOOM = DEFAULT_GEOMETRY.boom_cylinder


@dataclass
class Load:
    """One actuator's load: m a = F_actuator - force - damping v (or a prescribed velocity)."""

    mass: float
    force: float = 0.0
    damping: float = 0.0
    x: float = 0.0
    v: float = 0.0
    prescribed: float | None = None

    def step(self, effort: float, h: float) -> None:
        if self.prescribed is not None:
            self.v = self.prescribed
        else:
            self.v += (effort - self.force - self.damping * self.v) / self.mass * h
        self.x += self.v * h


@dataclass
class Rig:
    model: CraneHydraulicsModel
    boom: Load
    jib: Load
    slew: Load
    log: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.state = self.model.make_state(self.inputs(0.0, 0.0, 0.0))

    def inputs(self, boom_ref: float, jib_ref: float, slew_ref: float) -> CraneInputs:
        return CraneInputs(slew_rate_ref=slew_ref, boom_cyl_velocity_ref=boom_ref, jib_cyl_velocity_ref=jib_ref,
                           slew_rate=self.slew.v, boom_cyl_stroke=self.boom.x, boom_cyl_velocity=self.boom.v,
                           jib_cyl_stroke=self.jib.x, jib_cyl_velocity=self.jib.v)

    def run(self, seconds: float, boom_ref: float = 0.0, jib_ref: float = 0.0, slew_ref: float = 0.0) -> None:
        for _ in range(int(round(seconds / H))):
            o = self.state.outputs
            efforts = (o.boom_cyl_force, o.jib_cyl_force, o.slew_torque)
            out = self.model.step(self.state, self.inputs(boom_ref, jib_ref, slew_ref), H)
            for load, effort in zip((self.boom, self.jib, self.slew), efforts, strict=True):
                load.step(effort, H)
            self.log.append((self.boom.v, self.jib.v, self.slew.v, out.pressure_max, out.pressure_min,
                             out.cavitation, out.boom_cyl_p_a, out.jib_cyl_p_a))

    def column(self, i: int, last: int | None = None) -> np.ndarray:
        rows = self.log[-last:] if last else self.log
        return np.array([r[i] for r in rows], dtype=float)


def rig(boom_force: float = 0.0, jib_force: float = 0.0, damping: float = 1.0e6, params: CraneHydraulicsParams | None
        = None, boom_x: float = 1.5, jib_x: float = 1.2) -> Rig:
    """Light, damped loads (2e4 kg per cylinder): the oil springs settle in a fraction of a second."""
    p = params or CraneHydraulicsParams(boom_force0=boom_force, jib_force0=jib_force)
    return Rig(CraneHydraulicsModel(p), Load(2e4, boom_force, damping, boom_x), Load(2e4, jib_force, damping, jib_x),
               Load(1e5, 0.0, 2e7))


def _bond_flow(r: Rig, bond: str) -> float:
    t, x, u = r.state.stepper.get_state()
    return r.model.compiled.bond_variables(t, x, u)[bond][1]


def test_steady_cylinder_speed_equals_valve_flow_over_area():
    r = rig(boom_force=1.5e6)
    r.run(2.5, boom_ref=0.1)
    v = r.column(0, last=500).mean()
    q = _bond_flow(r, "boom_cyl.valve.PA->boom_cyl.valve.edge_PA")
    # steady: compressibility adds nothing; leakage 2e-14 * 150 bar is 3e-5 of the flow;
    # what is left of the damped mode after 2.5 s (peak to peak 0.2 % of the speed over the
    # 0.5 s average, measured 0.05 % off) sets the tolerance
    assert v == pytest.approx(q / BOOM.area_piston, rel=3e-3)
    # and the valve gives the demanded flow: spool 1/3 of the rated 0.3 m/s, within the
    # pump's droop (3 bar of its 20 bar margin at 68 % flow cost 0.5 %)
    assert q == pytest.approx(0.1 * BOOM.area_piston, rel=1e-2)


def _steady_speed(boom_force: float, jib_force: float, ref: float, both: bool) -> tuple[float, float]:
    r = rig(boom_force=boom_force, jib_force=jib_force)
    r.run(1.5, boom_ref=ref, jib_ref=ref if both else 0.0)
    return r.column(0, last=300).mean(), r.column(1, last=300).mean()


def test_compensated_speed_changes_less_than_5_percent_between_no_load_and_80_percent_load():
    full = 350e5 * BOOM.area_piston
    v_free, _ = _steady_speed(0.0, 0.0, 0.1, both=False)
    v_loaded, _ = _steady_speed(0.8 * full, 0.0, 0.1, both=False)
    assert abs(v_loaded / v_free - 1.0) < 0.05
    assert v_free == pytest.approx(0.1, rel=0.02)


def test_compensators_share_flow_between_a_loaded_and_a_free_cylinder():
    # the pump follows the heavily loaded boom (80 % load, ~300 bar): without its compensator
    # the free jib valve would see ~290 bar and pass ~5x its rated flow; 0.06 m/s each keeps
    # the total (656 L/min) inside the 900 L/min pump
    full = 350e5 * BOOM.area_piston
    boom_alone, _ = _steady_speed(0.8 * full, 0.0, 0.06, both=False)
    _, jib_alone = _steady_speed(0.0, 0.0, 0.06, both=True)
    boom_both, jib_both = _steady_speed(0.8 * full, 0.0, 0.06, both=True)
    assert abs(jib_both / jib_alone - 1.0) < 0.05
    assert abs(boom_both / boom_alone - 1.0) < 0.05


def test_stalled_cylinder_builds_pressure_to_the_relief_and_no_further():
    # the end stop lives in the multibody unit: here the rod is held at full stroke (velocity
    # 0) while the valve demands full speed; the pump's compensator and the port relief
    # both sit at 350 bar
    r = rig(boom_force=1.0e6, boom_x=BOOM.stroke)
    r.boom.prescribed = 0.0
    r.run(2.0, boom_ref=0.3)  # the drivers' pressure feedback slows the last bar of the rise
    p_max = r.column(3).max()
    assert p_max <= P_LIMIT
    assert r.column(6)[-1] > 340e5  # it does reach the relief level, as the paper's Fig. 11(a)


def test_cylinder_pushed_against_a_closed_valve_is_held_at_the_relief_pressure():
    # the crane forces the rod in at 0.3 m/s (the cylinder's rated flow) with the valve centred:
    # the port relief passes the displaced oil within 2 % of 350 bar
    r = rig(boom_force=2.0e6)
    r.boom.prescribed = -0.3
    r.run(0.5)
    assert r.column(3).max() <= P_LIMIT
    assert r.column(6)[-1] > 345e5


def test_cavitation_is_reported_when_the_crane_pulls_a_cylinder_faster_than_oil_can_follow():
    r = rig(boom_force=1.0e6)
    r.boom.prescribed = 0.5  # 0.051 m3/s out of a closed A side: more than its make-up check passes
    r.run(0.3)
    assert r.state.outputs.cavitation
    assert r.column(4).min() < 0.1e5
    calm = rig(boom_force=1.0e6)
    calm.boom.prescribed = 0.1  # 0.01 m3/s: the make-up check refills A at 0.06 bar below tank
    calm.run(0.3)
    assert not any(calm.column(5) > 0) and calm.column(4).min() > 0.5e5


def test_no_pressure_below_zero_absolute_goes_unreported():
    rng = np.random.default_rng(3)
    r = rig(boom_force=1.0e6, jib_force=5e5)
    r.boom.prescribed = 1.0  # one segment sure to cavitate: the closed A side pulled at 0.1 m3/s
    r.run(0.2)
    for _ in range(12):
        r.boom.prescribed = float(rng.uniform(-1.0, 1.0)) if rng.uniform() < 0.5 else None
        r.jib.prescribed = float(rng.uniform(-1.0, 1.0)) if rng.uniform() < 0.5 else None
        r.run(0.1, boom_ref=float(rng.uniform(-0.3, 0.3)), jib_ref=float(rng.uniform(-0.3, 0.3)),
              slew_ref=float(rng.uniform(-0.2, 0.2)))
    p_min, flagged = r.column(4), r.column(5) > 0
    assert (p_min < 0.0).any()  # the sequence does cavitate somewhere, so the check means something
    assert np.all(flagged[p_min < 0.0])
    # (no 350 bar + 2 % check here: forcing a rod at 1 m/s is 3x its rated flow, more than a
    # relief sized for the rated flow passes within 7 bar; the stall tests check the limit)


def test_lowering_an_overrunning_load_runs_at_the_demanded_speed_without_running_away():
    # gravity pulls the boom in; the meter-out edge holds it to the demand (+5 % margin)
    r = rig(boom_force=2.5e6)
    r.run(1.5, boom_ref=-0.1)
    v = r.column(0, last=300).mean()
    assert -0.11 < v < -0.095
    assert r.column(3).max() <= P_LIMIT


def test_crane_holds_its_start_load_without_sagging():
    r = rig(boom_force=DEFAULT_BOOM_FORCE0, jib_force=DEFAULT_JIB_FORCE0, damping=0.0)
    x0 = r.boom.x
    r.run(1.0)
    # start pressures carry the load: only leakage creep (2e-14 m3/(s.Pa) across ~250 bar)
    assert abs(r.boom.x - x0) < 1e-4
    assert abs(r.state.outputs.boom_cyl_force - DEFAULT_BOOM_FORCE0) < 5e3


def test_natural_frequency_of_a_cylinder_against_a_mass_at_mid_stroke():
    # the check in docs/physics.md#hydraulics: bore 350 / rod 250 mm, stroke 2 m, 5 L dead volume per side,
    # 200 t, beta 1 GPa: omega_h = sqrt(beta / m (A_A^2 / V_A + A_B^2 / V_B)) = 25.9 rad/s
    fluid = Fluid(bulk_modulus=1.0e9)
    a_a = math.pi / 4 * 0.35 ** 2
    a_b = a_a - math.pi / 4 * 0.25 ** 2
    cyl = CylinderParams(a_a, a_b, 2.0, dead_volume=5e-3, leakage=0.0)
    m = 200e3
    v_a, v_b = 5e-3 + a_a * 1.0, 5e-3 + a_b * 1.0
    omega_h = math.sqrt(fluid.bulk_modulus / m * (a_a ** 2 / v_a + a_b ** 2 / v_b))
    assert omega_h == pytest.approx(25.9, abs=0.05)
    g = BondGraph("CylinderMass")
    p_a = 100e5
    _, _, piston = add_cylinder(g, "cyl", fluid, cyl, "x", p_a, p_a * a_a / a_b)  # no net force at rest
    from units.bondgraph.elements import FlowSensor

    v0 = 1e-3
    g.add(I("mass", m=m, x0=m * v0, atol=m * 1e-9), FlowSensor("x", integrate=True, x0=1.0, atol=1e-9),
          FlowSensor("v"), Se("nothing", 0.0))
    for el in ("mass", "x", "v", "nothing"):
        g.connect(piston, el)
    model = g.compile()
    s = Stepper(model, rtol=1e-9)
    vs = []
    for _ in range(1000):
        vs.append(s.advance(1e-3)[list(model.output_names).index("v")])
    vs = np.array(vs)
    t = np.arange(1, len(vs) + 1) * 1e-3
    # zero crossings, linearly interpolated: half periods of the oscillation
    idx = np.where(np.sign(vs[:-1]) != np.sign(vs[1:]))[0]
    crossings = t[idx] - vs[idx] * (t[idx + 1] - t[idx]) / (vs[idx + 1] - vs[idx])
    period = 2.0 * np.mean(np.diff(crossings))
    assert 2 * math.pi / period == pytest.approx(omega_h, rel=0.05)
    # much closer in fact: the amplitude (0.04 mm) keeps it linear
    assert 2 * math.pi / period == pytest.approx(omega_h, rel=5e-3)


def test_default_start_forces_are_the_static_forces_of_the_default_crane():
    from units.mechanics.params import MultibodyParams
    from units.mechanics.statics import static_cylinder_forces

    _, boom, jib = static_cylinder_forces(MultibodyParams(), (0.0, math.pi / 4, -math.pi / 3), 10_000.0 * 9.81)
    assert DEFAULT_BOOM_FORCE0 == pytest.approx(boom, rel=1e-6)
    assert DEFAULT_JIB_FORCE0 == pytest.approx(jib, rel=1e-6)
    p = CraneHydraulicsParams()
    assert (p.boom.area_a, p.boom.area_b, p.boom.stroke) == (BOOM.area_piston, BOOM.area_annulus, BOOM.stroke)


def test_graph_is_drawable_with_integral_causality_everywhere():
    g = crane_hydraulics_graph()
    dot = g.to_dot()
    assert "color=red" not in dot and "MSf: pump" in dot
    cz = g.assign_causality()
    model = g.compile()
    assert len(model.state_names) == 7  # pump line, four chambers, two slew lines: all pressures
    assert cz is not None


def test_checkpoint_and_restore_continue_identically():
    r = rig(boom_force=1.0e6)
    r.run(0.2, boom_ref=0.1, slew_ref=0.05)
    saved = r.model.checkpoint(r.state)
    first = [dataclasses.astuple(r.model.step(r.state, r.inputs(0.1, 0.0, 0.05), H)) for _ in range(50)]
    state = r.model.restore(saved)
    again = [dataclasses.astuple(r.model.step(state, r.inputs(0.1, 0.0, 0.05), H)) for _ in range(50)]
    assert again == first


def test_set_pressure_output_is_the_pump_laws_set_point_whichever_section_senses():
    # the step writes load sensing out instead of calling the functions the pump law shares
    r = rig(boom_force=1.0e6, jib_force=3.0e5)
    p = r.model.params
    senses = set()
    for refs in ((0.1, -0.05, 0.05), (0.0, 0.0, 0.0), (-0.1, 0.05, -0.05), (0.0, 0.1, 0.0), (0.0, 0.0, -0.1)):
        for _ in range(300):
            r.run(H, *refs)
            o = r.state.outputs
            sections = [(o.boom_cyl_spool, o.boom_cyl_p_a, o.boom_cyl_p_b), (o.jib_cyl_spool, o.jib_cyl_p_a,
                        o.jib_cyl_p_b), (o.slew_spool, o.slew_p_a, o.slew_p_b)]
            assert o.pump_set_pressure == pump_set_pressure(p.pump, load_sense_pressure(p.fluid.tank_pressure,
                                                                                        sections))
            loads = [(pa if s > 0.0 else pb if s < 0.0 else 0.0) for s, pa, pb in sections]
            senses.add(int(np.argmax(loads)) if max(loads) > 0.0 else -1)
    assert senses == {-1, 0, 1, 2}  # standby, and each section the highest once
