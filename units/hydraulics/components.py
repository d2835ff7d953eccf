"""Hydraulic components for the bond graph kernel: laws, graph builders, the valve driver.

Both hydraulic units (CraneHydraulics, WinchHydraulics) are assembled from these pieces,
so a check of one component (orifice, chamber, relief) holds for every place it is used.

Pressures are **absolute** (Pa): the tank is at :attr:`Fluid.tank_pressure` (1 bar), so
"below zero absolute" means below 0 Pa, the point where oil cannot follow any more.

Modelling choices worth knowing (each with its reason):

* **Chamber** (e-state C, docs/physics.md#hydraulics, the chamber equation exactly): ``dp/dt = beta phi(p) /
  V(x) * Q``. ``phi`` is 1 above :attr:`Fluid.aeration_pressure` (1 bar absolute),
  falls to :attr:`Fluid.aeration_floor` at 0 Pa (dissolved gas comes out of solution, the
  mixture gets soft) and decays exponentially below (a vacuum cannot be drawn): a chamber
  emptied faster than it is filled stays within a fraction of a bar of zero absolute
  instead of reaching the thousands of negative bar a constant bulk modulus gives (which
  would make a cylinder pull on its load). Above 1 bar it is
  the constant-beta equation, so the analytic checks of docs/physics.md#hydraulics hold unchanged.
* **Metering edges** use the orifice law with a laminar core
  (``Q = K y / (y^2 + dp_l^2)^(1/4)``, turbulent for ``|y| >> dp_l``).
* **Pressure-compensated meter-in edges**: the compensator (hydrostat) upstream of the
  metering edge throttles so the edge sees at most ``dp_comp``; modelled as a saturation
  of the pressure drop the edge sees, ``y = dp_comp * r / (1 + r^4)^(1/4)``,
  ``r = dp / dp_comp``, and no reverse flow (the load-holding check of every LS section).
  ``K`` is set so the edge passes its rated flow at full opening when the supply is the
  load-sensing margin above the load: the driver's ``spool = v / v_rated`` then holds.
* **Independent metering of the return edges** (as the electro-hydraulic valves of
  modern cranes do): the driver opens the meter-out edge by its own command, for the
  demanded flow at the outlet line's pressure (low-pass filtered, 0.5 s) with 5 % to
  spare. A resisting load sees a fully open return as usual; an overrunning load (lowering
  the boom, paying out the winch) runs at the demanded speed plus at most those 5 %
  instead of running away, and the make-up check feeds the inlet side. Counterbalance
  valves, the hydro-mechanical alternative, were tried first: piloted by the inlet line
  alone they limit-cycle, and with a pilot ratio above 1 the loop is unstable unless the
  orifice's own pressure feedback beats ``(ratio - 1)`` times the valve's (Routh on the
  drum, line A and line B), which a 10 t payload on the winch defeats even with pilot
  damping. The filter keeps the orifice's pressure feedback (its damping) at the
  frequencies of the oil springs.
* **Dynamic pressure feedback** in the driver (the "active damping" of electro-hydraulic
  crane valves): the commands change in proportion to ``p - p_filtered``, less inflow and
  more outflow when a line's pressure rises above its slow mean.
  A compensated meter-in edge is a flow source and a meter-out orifice on a 250 L piston
  chamber damps its oil spring with a pole of about 1/s, so without it the boom's
  6-9 rad/s mode on the 1.5e6 kg it carries rings at a damping ratio of a few per cent.
* **Port valves**: every work port has a relief valve to tank (cracking at the relief
  pressure, sized to pass the port's rated flow within 5 bar) and an anti-cavitation
  make-up check from tank (the "shock and suction" valve of mobile valve blocks); both
  open over a small pressure span, not with a kink (see ``RELIEF_SPAN``).
* **Pump** (MSf): pressure-compensated variable pump with load sensing. Its set point is
  ``min(max(load pressures) + margin, p_max)`` (the paper's "max" block); the load pressure
  of a section is its A line for a positive spool, its B line for a negative one, none
  (0 Pa) when centred, so the standby pressure is the margin. The flow is
  ``Q_max * clamp((p_set - p) / band, 0, 1)``, optionally also limited to ``P_max / p``
  (a power-limited pump, the winch's).
* **Spools** are first-order lags (docs/physics.md#hydraulics: 0.03 s) integrated exactly by the slave
  between steps (signal blocks, as the paper's "low pass signal filters" are): the graph
  receives the spool's mean over the step as an input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from units.bondgraph.elements import TF, C, EffortSensor, FlowSensor, Junction0, Junction1, MSf, R, Se
from units.bondgraph.graph import BondGraph
from units.bondgraph.laws import Law, coulomb_viscous_friction

P_ATOL = 10.0  # Pa: integration tolerance of a pressure (1e-4 bar), see units.bondgraph.examples
BAR = 1.0e5


def _r(value: float) -> str:
    """Literal for a template (repr round-trips; negatives in parentheses)."""
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


# ----------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Fluid:
    """Oil and tank: docs/physics.md#reference-crane defaults."""

    bulk_modulus: float = 1.0e9
    """Effective bulk modulus, hoses included (Pa)."""
    density: float = 870.0
    """Oil density (kg/m3)."""
    discharge_coefficient: float = 0.61
    """Orifice discharge coefficient Cd."""
    tank_pressure: float = 1.0e5
    """Tank (reservoir) pressure, absolute (Pa)."""
    laminar_pressure: float = 3.0e4
    """Pressure drop below which an orifice turns laminar (linear), dp_l (Pa)."""
    aeration_pressure: float = 1.0e5
    """Absolute pressure below which gas comes out of solution and the bulk modulus falls (Pa)."""
    aeration_floor: float = 1.0e-3
    """Fraction of the bulk modulus left at 0 Pa absolute."""
    vacuum_scale: float = 1.0e4
    """Below 0 Pa what stiffness is left decays as ``exp(p / scale)`` (Pa): a vacuum cannot be
    drawn, so an emptied chamber approaches 0 Pa (0.24 bar below it after a second of
    draining 10 % of its volume per second), it does not run away."""

    def __post_init__(self) -> None:
        for name in ("bulk_modulus", "density", "discharge_coefficient", "laminar_pressure", "aeration_pressure",
                     "aeration_floor", "vacuum_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not self.aeration_floor < 1.0:
            raise ValueError(f"aeration_floor must be below 1, got {self.aeration_floor!r}")
        if not (math.isfinite(self.tank_pressure) and self.tank_pressure >= 0.0):
            raise ValueError(f"tank_pressure must be non-negative, got {self.tank_pressure!r}")


@dataclass(frozen=True)
class PumpParams:
    """Pressure-compensated, load-sensing variable pump with its line volume and relief."""

    flow_max: float = 900.0 / 60000.0
    """Largest flow (m3/s): docs/physics.md#reference-crane, 900 L/min."""
    pressure_max: float = 350.0e5
    """Pressure compensator setting, absolute (Pa): the pump never builds more."""
    ls_margin: float = 20.0e5
    """Load-sensing margin: pump pressure above the highest load pressure (Pa)."""
    band: float = 3.0e5
    """Pressure span over which the compensator strokes the pump from full flow to zero (Pa)."""
    power_max: float = math.inf
    """Largest hydraulic power (W); inf: no power limit."""
    line_volume: float = 5.0e-3
    """Oil volume of the pump line: the paper's "ControlVolume" C element (m3)."""
    relief_pressure: float = 350.0e5
    """Main relief valve cracking pressure, absolute (Pa)."""

    def __post_init__(self) -> None:
        for name in ("flow_max", "pressure_max", "band", "power_max", "line_volume", "relief_pressure"):
            value = getattr(self, name)
            if not (value > 0.0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not (math.isfinite(self.ls_margin) and self.ls_margin > 0.0):
            raise ValueError(f"ls_margin must be positive, got {self.ls_margin!r}")


@dataclass(frozen=True)
class ValveParams:
    """One proportional 4/3 directional valve section (closed centre, LS, compensated)."""

    flow_rated_a: float
    """Flow P->A (and A->T) at full opening (m3/s)."""
    flow_rated_b: float
    """Flow P->B (and B->T) at full opening (m3/s): A_B / A_A of the A flow for a
    differential cylinder (a 2:1 spool), so both directions meter the same speed."""
    rated_drop: float = 10.0e5
    """Pressure drop of the return edges' rating, and the compensator setting of the
    meter-in edges (Pa): docs/physics.md#hydraulics rates valves at 10 bar."""
    overrun_margin: float = 0.05
    """The meter-out command passes this fraction more than the demanded flow, so the
    outlet never throttles a resisting load and an overrunning one runs at most this fast."""
    pressure_filter_time: float = 0.5
    """Time constant of the line pressures the driver's corrections use (s)."""
    pressure_feedback: float = 0.0
    """Dynamic pressure feedback (1/Pa): the driver scales the inlet command by
    ``1 - k (p - p_filtered)`` and the outlet command by ``1 + k (p - p_filtered)``, a leak
    at the oil springs' frequencies only, in proportion to the flow (the meter-in edge is
    compensated, so without it the inlet chamber has no damping)."""
    spool_time_constant: float = 0.03
    """First-order lag of the spool (s): docs/physics.md#hydraulics."""

    def __post_init__(self) -> None:
        for name in ("flow_rated_a", "flow_rated_b", "rated_drop", "spool_time_constant", "pressure_filter_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (math.isfinite(self.overrun_margin) and self.overrun_margin >= 0.0):
            raise ValueError(f"overrun_margin must be non-negative, got {self.overrun_margin!r}")


@dataclass(frozen=True)
class PortValveParams:
    """Relief and anti-cavitation make-up of one work port."""

    relief_pressure: float = 350.0e5
    """Cracking pressure, absolute (Pa): docs/physics.md#reference-crane, 350 bar."""
    relief_flow: float = 0.03
    """Flow the relief passes 5 bar above cracking (m3/s): the port's rated flow."""
    makeup_flow: float = 0.03
    """Flow the make-up check passes with the port 0.5 bar below tank (m3/s)."""


@dataclass(frozen=True)
class CylinderParams:
    """A differential cylinder with its hoses: areas, stroke, dead volumes, leakage, friction."""

    area_a: float
    """Piston side area (m2)."""
    area_b: float
    """Rod side (annulus) area (m2)."""
    stroke: float
    """Full stroke (m); the end stops (in the multibody unit) are at 0 and this."""
    dead_volume: float = 5.0e-3
    """Oil volume of one side at its end of stroke, hoses included (m3): the check in docs/physics.md#hydraulics."""
    leakage: float = 2.0e-14
    """Internal leakage across the piston (m3/(s.Pa)): 0.03 L/min at 250 bar, a held boom creeps
    about 0.5 mm per minute."""
    friction_coulomb: float = 0.0
    """Seal friction (N), smoothed over friction_velocity."""
    friction_viscous: float = 0.0
    """Viscous friction (N.s/m)."""
    friction_velocity: float = 5.0e-3
    """Velocity over which the Coulomb friction builds up (m/s): keeps the Jacobian finite."""

    def __post_init__(self) -> None:
        if not (0.0 < self.area_b < self.area_a):
            raise ValueError(f"need 0 < area_b < area_a, got {self.area_b!r}, {self.area_a!r}")
        for name in ("stroke", "dead_volume", "friction_velocity"):
            if not (getattr(self, name) > 0.0):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("leakage", "friction_coulomb", "friction_viscous"):
            if not (getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")

    @property
    def volume_a(self) -> float:
        """Largest piston-side volume (full stroke), m3."""
        return self.dead_volume + self.area_a * self.stroke


# ----------------------------------------------------------------------------- laws
def aeration_factor(fluid: Fluid, p: float) -> float:
    """``phi(p)``: the fraction of the bulk modulus at absolute pressure p (1 above ``p_c``).

    ``phi = f + (1 - f)(2 r - r^2)``, ``r = p / p_c`` on ``0 < p < p_c``: smooth (C1) at
    ``p_c``; ``f exp(p / vacuum_scale)`` at and below 0 Pa.
    """
    pc, fm = fluid.aeration_pressure, fluid.aeration_floor
    if p >= pc:
        return 1.0
    if p <= 0.0:
        return fm * math.exp(max(p / fluid.vacuum_scale, -700.0))
    r = p / pc
    return fm + (1.0 - fm) * (2.0 * r - r * r)


def _phi_template(fluid: Fluid, var: str) -> str:
    pc, fm = fluid.aeration_pressure, fluid.aeration_floor
    a = 1.0 - fm
    vac = f"{_r(fm)} * exp(max({var} * {_r(1.0 / fluid.vacuum_scale)}, -700.0))"
    return (f"(1.0 if {var} >= {_r(pc)} else ({_r(fm)} + {var} * ({_r(2.0 * a / pc)} - {var} * {_r(a / pc ** 2)})"
            f" if {var} > 0.0 else {vac}))")


def compression_energy_density(fluid: Fluid, p: float) -> float:
    """``G(p) = integral_0^p s / phi(s) ds`` (Pa^2): a chamber stores ``V G(p) / beta``.

    Closed form on the three pieces of :func:`aeration_factor`; ``p^2 / 2`` plus a
    constant above ``p_c``, so it is the usual ``V p^2 / (2 beta)`` up to a constant there.
    """
    pc, fm = fluid.aeration_pressure, fluid.aeration_floor
    if p <= 0.0:
        # (1/f) integral_0^p s exp(-s / v) ds, v the vacuum scale
        v = fluid.vacuum_scale
        e = math.exp(min(-p / v, 700.0))
        return (v * v - v * (p + v) * e) / fm

    def quad_piece(s: float) -> float:
        # integral_0^s t / (fm + a (2 t / pc - t^2 / pc^2)) dt by partial fractions: the
        # denominator is -(a / pc^2) (t - t1)(t - t2) with t1 < 0 < pc < t2
        a = 1.0 - fm
        root = math.sqrt(1.0 + fm / a)
        t1, t2 = pc * (1.0 - root), pc * (1.0 + root)

        # prim(s) - prim(0) with log1p: no cancellation for small s
        diff = (t1 * math.log1p(-s / t1) - t2 * math.log1p(-s / t2)) / (t1 - t2)
        return -(pc * pc / a) * diff

    if p < pc:
        return quad_piece(p)
    return quad_piece(pc) + 0.5 * (p * p - pc * pc)


def chamber_stiffness(fluid: Fluid, v0: float, area: float = 0.0) -> Law:
    """``dp/dV = beta phi(p) / (v0 + area x)`` for an e-state C; signal 1 is the piston stroke x.

    ``area`` < 0 for a rod side (the volume shrinks as the stroke grows); 0 for a fixed
    volume (then the law takes no signal). Energy ``V(x) G(p) / beta``.
    """
    b, v, a = float(fluid.bulk_modulus), float(v0), float(area)
    if v <= 0.0:
        raise ValueError(f"chamber volume must be positive, got {v!r}")
    phi = _phi_template(fluid, "{0}")
    if a == 0.0:
        return Law(lambda p, *_: b * aeration_factor(fluid, p) / v, template=f"{_r(b / v)} * {phi}",
                   energy=lambda p, *_: v * compression_energy_density(fluid, p) / b,
                   description=f"hydraulic volume V={v:g}")
    return Law(lambda p, x, *_: b * aeration_factor(fluid, p) / (v + a * x),
               template=f"{_r(b)} * {phi} / ({_r(v)} + {_r(a)} * {{1}})",
               energy=lambda p, x, *_: (v + a * x) * compression_energy_density(fluid, p) / b,
               description=f"hydraulic chamber V0={v:g} A={a:g}")


def _orifice_gain(fluid: Fluid) -> float:
    """``Cd sqrt(2 / rho)``: the orifice flow per unit area and sqrt(Pa)."""
    return fluid.discharge_coefficient * math.sqrt(2.0 / fluid.density)


def orifice_flow(fluid: Fluid, area: float, dp: float) -> float:
    """Orifice flow with the laminar core: ``Cd A sqrt(2/rho) dp / (dp^2 + dp_l^2)^(1/4)`` (m3/s)."""
    return _orifice_gain(fluid) * area * dp / math.sqrt(math.sqrt(dp * dp + fluid.laminar_pressure ** 2))


def _sqrt_l(fluid: Fluid, y: float) -> float:
    return y / math.sqrt(math.sqrt(y * y + fluid.laminar_pressure ** 2))


def compensated_drop(dp: float, dp_comp: float) -> float:
    """Pressure drop a compensated metering edge sees: ``dp_comp r / (1 + r^4)^(1/4)``, 0 for dp <= 0."""
    if dp <= 0.0:
        return 0.0
    r = dp / dp_comp
    return dp_comp * r / math.sqrt(math.sqrt(1.0 + r ** 4))


def meter_in_law(fluid: Fluid, flow_rated: float, dp_comp: float, ls_margin: float, sign: float) -> Law:
    """Pressure-compensated meter-in edge P->A (``sign`` +1) or P->B (-1); signal 1 is the spool.

    ``Q = K o sqrt_l(y)``, ``o = max(sign s, 0)``, ``y`` from :func:`compensated_drop`; K gives
    ``flow_rated`` at ``o = 1`` with the LS margin across the section.
    """
    k = flow_rated / _sqrt_l(fluid, compensated_drop(ls_margin, dp_comp))
    d2 = fluid.laminar_pressure ** 2
    sg = float(sign)

    def fn(dp: float, s: float, *_: float) -> float:
        o = sg * s
        if o <= 0.0 or dp <= 0.0:
            return 0.0
        return k * o * _sqrt_l(fluid, compensated_drop(dp, dp_comp))

    o = "{1}" if sg > 0 else "(-{1})"
    cond = "{1} > 0.0" if sg > 0 else "{1} < 0.0"
    inv = 1.0 / dp_comp
    # y = dp_comp * r / (1 + r^4)^(1/4); written out twice (templates take atoms only): cheap arithmetic
    y = f"({{0}} / sqrt(sqrt(1.0 + ({{0}} * {_r(inv)}) ** 4)))"
    template = f"({_r(k)} * {o} * {y} / sqrt(sqrt({y} * {y} + {_r(d2)})) if {cond} and {{0}} > 0.0 else 0.0)"
    return Law(fn, template=template, description=f"compensated meter-in Q_rated={flow_rated:g} sign={sg:g}")


def return_law(fluid: Fluid, flow_rated: float, rated_drop: float, sign: float) -> Law:
    """Return (meter-out) edge A->T (``sign`` -1: opens for negative commands) or B->T (+1).

    Signal 1 is the meter-out command; rated flow at ``rated_drop`` at full opening.
    """
    k = flow_rated / _sqrt_l(fluid, rated_drop)
    d2 = fluid.laminar_pressure ** 2
    sg = float(sign)

    def fn(dp: float, s: float, *_: float) -> float:
        o = sg * s
        return k * o * _sqrt_l(fluid, dp) if o > 0.0 else 0.0

    o = "{1}" if sg > 0 else "(-{1})"
    cond = "{1} > 0.0" if sg > 0 else "{1} < 0.0"
    template = f"({_r(k)} * {o} * {{0}} / sqrt(sqrt({{0}} * {{0}} + {_r(d2)})) if {cond} else 0.0)"
    return Law(fn, template=template, description=f"return edge Q_rated={flow_rated:g} sign={sg:g}")


# Valves that crack open (reliefs, make-up checks) do so over a small pressure span: the
# flow then has a continuous derivative where they crack. A kink there stalls the stiff
# integrator whenever a line sits on it (measured: a slew inlet line held on its make-up
# check took 120-220 right-hand sides per 1 ms step instead of 15).
RELIEF_SPAN = 1.0e5  # Pa
MAKEUP_SPAN = 0.1e5  # Pa


def _cracking(d: float, span: float) -> float:
    """``d^2 / (d + span)`` for d > 0, else 0: C1 at 0, tends to ``d - span`` beyond."""
    return d * d / (d + span) if d > 0.0 else 0.0


def port_valve_law(fluid: Fluid, pv: PortValveParams) -> Law:
    """Flow from a work port to tank, effort = p_port - p_tank: relief above cracking, make-up below tank.

    Relief ``g c(dp - dp_r)``, make-up ``-K c(-dp)/(-dp) sqrt_l(-dp)`` with the cracking
    function c of :func:`_cracking`; g and K give the rated flows at 5 bar over cracking
    and 0.5 bar under tank.
    """
    dpr = pv.relief_pressure - fluid.tank_pressure
    g = pv.relief_flow / _cracking(5.0e5, RELIEF_SPAN)
    k_mu = pv.makeup_flow / (_cracking(0.5e5, MAKEUP_SPAN) / 0.5e5 * _sqrt_l(fluid, 0.5e5))
    d2 = fluid.laminar_pressure ** 2
    rs, ms = RELIEF_SPAN, MAKEUP_SPAN

    def fn(dp: float, *_: float) -> float:
        if dp > dpr:
            return g * _cracking(dp - dpr, rs)
        if dp < 0.0:
            # -dp / (-dp + span) is the opening; times the orifice law of the drop
            return k_mu * (-dp) / (ms - dp) * _sqrt_l(fluid, dp)
        return 0.0

    template = (f"({_r(g)} * ({{0}} - {_r(dpr)}) * ({{0}} - {_r(dpr)}) / ({{0}} - {_r(dpr)} + {_r(rs)})"
                f" if {{0}} > {_r(dpr)} else "
                f"({_r(k_mu)} * (-{{0}}) / ({_r(ms)} - {{0}}) * {{0}} / sqrt(sqrt({{0}} * {{0}} + {_r(d2)}))"
                f" if {{0}} < 0.0 else 0.0))")
    return Law(fn, template=template, description=f"relief {pv.relief_pressure / BAR:g} bar + make-up")


def relief_law(fluid: Fluid, relief_pressure: float, flow_at_5bar: float) -> Law:
    """Relief to tank only (effort = p - p_tank): the pump line's main relief."""
    dpr = relief_pressure - fluid.tank_pressure
    g = flow_at_5bar / _cracking(5.0e5, RELIEF_SPAN)
    rs = RELIEF_SPAN
    return Law(lambda dp, *_: g * _cracking(dp - dpr, rs),
               template=(f"({_r(g)} * ({{0}} - {_r(dpr)}) * ({{0}} - {_r(dpr)}) / ({{0}} - {_r(dpr)} + {_r(rs)})"
                         f" if {{0}} > {_r(dpr)} else 0.0)"),
               description=f"relief {relief_pressure / BAR:g} bar")


def load_sense_pressure(p_tank: float, sections: list[tuple[float, float, float]]) -> float:
    """Highest load pressure: per section (spool, p_a, p_b) the line the spool connects to P.

    A centred section contributes 0 Pa, not the tank pressure: an inlet line held by its
    make-up check sits just below tank, and a ``max`` switching branches there is a kink
    the integrator keeps tripping over (measured: 3x the right-hand sides per step).
    ``p_tank`` is kept in the signature for the callers' symmetry with the graph law.
    """
    best = 0.0
    for s, pa, pb in sections:
        p = pa if s > 0.0 else (pb if s < 0.0 else 0.0)
        best = max(best, p)
    return best


def pump_set_pressure(pump: PumpParams, p_ls: float) -> float:
    """The compensator's set point: the LS pressure plus the margin, at most the maximum."""
    return min(p_ls + pump.ls_margin, pump.pressure_max)


def pump_law(fluid: Fluid, pump: PumpParams, n_sections: int) -> Law:
    """MSf flow: signal 0 the pump pressure, then (spool, p_a, p_b) per section."""
    pt = fluid.tank_pressure
    inv_band = 1.0 / pump.band
    limited = math.isfinite(pump.power_max)

    def fn(p: float, *sig: float) -> float:
        sections = [(sig[3 * i], sig[3 * i + 1], sig[3 * i + 2]) for i in range(n_sections)]
        p_set = pump_set_pressure(pump, load_sense_pressure(pt, sections))
        q_max = min(pump.flow_max, pump.power_max / max(p, 1.0e5)) if limited else pump.flow_max
        return q_max * min(max((p_set - p) * inv_band, 0.0), 1.0)

    ls = [f"({{{3 * i + 2}}} if {{{3 * i + 1}}} > 0.0 else ({{{3 * i + 3}}} if {{{3 * i + 1}}} < 0.0 else 0.0))"
          for i in range(n_sections)]
    load = f"max({', '.join(ls)}, 0.0)"
    p_set = f"min({load} + {_r(pump.ls_margin)}, {_r(pump.pressure_max)})"
    q_max = (f"min({_r(pump.flow_max)}, {_r(pump.power_max)} / max({{0}}, 100000.0))" if limited
             else _r(pump.flow_max))
    template = f"{q_max} * min(max(({p_set} - {{0}}) * {_r(inv_band)}, 0.0), 1.0)"
    return Law(fn, template=template, description="load-sensing pressure-compensated pump")


# ----------------------------------------------------------------------------- graph builders
def add_tank(g: BondGraph, fluid: Fluid, name: str = "tank") -> str:
    """Tank: a 0-junction held at the tank pressure by an Se. Returns the junction name."""
    g.add(Junction0(name), Se(f"{name}.pressure", fluid.tank_pressure))
    g.connect(name, f"{name}.pressure")  # return flow goes into the source: it absorbs p_tank * Q
    return name


def add_volume(g: BondGraph, node: str, fluid: Fluid, law: Law, p0: float, signals: tuple[str, ...] = (),
               sensor: str | None = None) -> None:
    """A hydraulic node: 0-junction with its compressible volume (e-state C) and a pressure sensor."""
    g.add(Junction0(node), C(f"{node}.volume", law=law, signals=signals, state="e", x0=p0, atol=P_ATOL))
    g.connect(node, f"{node}.volume")
    if sensor:
        g.add(EffortSensor(f"{node}.sensor", output=sensor))
        g.connect(node, f"{node}.sensor")


def add_path(g: BondGraph, name: str, src: str, dst: str, resistor: R) -> None:
    """A resistor between two 0-junctions: src -> 1-junction -> dst, the resistor on the 1-junction.

    The resistor's effort is ``p_src - p_dst`` and its flow goes from src to dst.
    """
    g.add(Junction1(name), resistor)
    g.connect(src, name)
    g.connect(name, resistor.name)
    g.connect(name, dst)


def add_pump(g: BondGraph, name: str, fluid: Fluid, pump: PumpParams, tank: str,
             sections: list[tuple[str, str, str]], p0: float) -> str:
    """Pump (MSf) -> flow sensor -> pump line (C, "ControlVolume") with main relief.

    ``sections``: (spool signal, A pressure signal, B pressure signal) per valve, for load
    sensing. Outputs ``{name}.pressure`` and ``{name}.flow``. Returns the supply node.
    """
    supply = f"{name}.line"
    signals = [f"{name}.pressure"]
    for sec in sections:
        signals.extend(sec)
    g.add(MSf(name, signals=tuple(signals), law=pump_law(fluid, pump, len(sections))),
          Junction1(f"{name}.out"), FlowSensor(f"{name}.flow_sensor", output=f"{name}.flow"))
    add_volume(g, supply, fluid, chamber_stiffness(fluid, pump.line_volume), p0, sensor=f"{name}.pressure")
    g.connect(name, f"{name}.out")
    g.connect(f"{name}.out", f"{name}.flow_sensor")
    g.connect(f"{name}.out", supply)
    add_path(g, f"{name}.relief_path", supply, tank,
             R(f"{name}.relief", flow_law=relief_law(fluid, pump.relief_pressure, pump.flow_max)))
    return supply


def add_valve(g: BondGraph, name: str, fluid: Fluid, valve: ValveParams, pump: PumpParams, supply: str,
              tank: str, a: str, b: str, spool: str, spool_out: str) -> None:
    """4/3 closed-centre valve with independently metered edges: the meter-in command
    ``spool`` opens P->A (> 0) or P->B (< 0), the meter-out command ``spool_out`` (same
    sign) opens B->T or A->T."""
    edges = (
        ("PA", supply, a, meter_in_law(fluid, valve.flow_rated_a, valve.rated_drop, pump.ls_margin, 1.0), spool),
        ("PB", supply, b, meter_in_law(fluid, valve.flow_rated_b, valve.rated_drop, pump.ls_margin, -1.0), spool),
        ("AT", a, tank, return_law(fluid, valve.flow_rated_a, valve.rated_drop, -1.0), spool_out),
        ("BT", b, tank, return_law(fluid, valve.flow_rated_b, valve.rated_drop, 1.0), spool_out),
    )
    for edge, src, dst, law, signal in edges:
        add_path(g, f"{name}.{edge}", src, dst, R(f"{name}.edge_{edge}", flow_law=law, signals=(signal,)))


def add_port_valve(g: BondGraph, name: str, fluid: Fluid, pv: PortValveParams, node: str, tank: str) -> None:
    """Relief and make-up between a work port and tank."""
    add_path(g, f"{name}.path", node, tank, R(name, flow_law=port_valve_law(fluid, pv)))


def add_leak(g: BondGraph, name: str, a: str, b: str, coefficient: float) -> None:
    """Laminar leakage ``Q = coefficient (p_a - p_b)`` from a to b (internal leakage)."""
    if coefficient > 0.0:
        add_path(g, f"{name}.path", a, b, R(name, r=1.0 / coefficient))


def add_cylinder(g: BondGraph, name: str, fluid: Fluid, cyl: CylinderParams, stroke: str, p_a0: float,
                 p_b0: float, sensor_a: str | None = None, sensor_b: str | None = None) -> tuple[str, str, str]:
    """Differential cylinder: chambers A and B (volumes following the stroke signal), the
    two area TFs, internal leakage and seal friction on the piston 1-junction.

    Returns (A node, B node, piston 1-junction). The caller attaches the rod to the piston
    junction: a FlowPort in the unit (the multibody unit gives the velocity), a mass in
    tests. Extending is positive: oil into A and out of B.
    """
    a_node, b_node, piston = f"{name}.A", f"{name}.B", f"{name}.piston"
    add_volume(g, a_node, fluid, chamber_stiffness(fluid, cyl.dead_volume, cyl.area_a), p_a0, (stroke,), sensor_a)
    add_volume(g, b_node, fluid, chamber_stiffness(fluid, cyl.dead_volume + cyl.area_b * cyl.stroke, -cyl.area_b),
               p_b0, (stroke,), sensor_b)
    g.add(TF(f"{name}.area_A", r=1.0 / cyl.area_a),  # e1 = p_A = F_A / A_A, f2 = v = Q_A / A_A
          TF(f"{name}.area_B", r=cyl.area_b),  # e1 = F_B = A_B p_B, f2 = Q_B = A_B v
          Junction1(piston))
    g.connect(a_node, f"{name}.area_A")
    g.connect(f"{name}.area_A", piston)
    g.connect(piston, f"{name}.area_B")
    g.connect(f"{name}.area_B", b_node)
    if cyl.friction_coulomb or cyl.friction_viscous:
        g.add(R(f"{name}.friction", effort_law=coulomb_viscous_friction(cyl.friction_viscous, cyl.friction_coulomb,
                                                                       cyl.friction_velocity)))
        g.connect(piston, f"{name}.friction")
    add_leak(g, f"{name}.leakage", a_node, b_node, cyl.leakage)
    return a_node, b_node, piston


def add_motor(g: BondGraph, name: str, a: str, b: str, displacement: float, gear_ratio: float) -> str:
    """Hydraulic motor (TF, paper eq. 9) and gear (TF, eq. 11) between lines a and b.

    ``displacement`` in m3/rad of the motor shaft (D / (2 pi) of a motor of D m3/rev);
    oil from a to b turns it forwards. Returns the output shaft's 1-junction, at speed
    ``Q / displacement / gear_ratio``.
    """
    g.add(Junction1(f"{name}.dp"), TF(f"{name}.motor", r=1.0 / displacement),
          TF(f"{name}.gear", r=1.0 / gear_ratio), Junction1(f"{name}.shaft"))
    g.connect(a, f"{name}.dp")
    g.connect(f"{name}.dp", b)
    g.connect(f"{name}.dp", f"{name}.motor", f"{name}.hydraulic")
    g.connect(f"{name}.motor", f"{name}.gear", f"{name}.motor_shaft")
    g.connect(f"{name}.gear", f"{name}.shaft", f"{name}.gear_out")
    return f"{name}.shaft"


# ----------------------------------------------------------------------------- valve driver
@dataclass
class SpoolLag:
    """First-order lag ``tau ds/dt = s_ref - s``, integrated exactly over a step with s_ref held."""

    tau: float
    position: float = 0.0
    closed_below: float = 1.0e-3
    """A spool commanded to (within this of) centre closes once it is within this of it: the
    driver's deadband. Without it an exponential decay would keep a section selected by
    load sensing for ever."""
    _decay: tuple[float, float] = field(default=(math.nan, math.nan), init=False, repr=False, compare=False)
    """(h, exp(-h / tau)) of the last step: the step size repeats, the exponential need not."""

    def advance(self, reference: float, h: float) -> float:
        """Advance by h; returns the spool's mean over the step (what the graph holds)."""
        s0 = self.position
        last_h, e = self._decay
        if h != last_h:
            e = math.exp(-h / self.tau)
            self._decay = (h, e)
        self.position = reference + (s0 - reference) * e
        # mean of reference + (s0 - reference) exp(-t / tau) over [0, h]
        mean = reference + (s0 - reference) * self.tau / h * (1.0 - e)
        if abs(reference) < self.closed_below:  # commanded closed: snap shut near centre
            if abs(self.position) < self.closed_below:
                self.position = 0.0
            if abs(mean) < self.closed_below:
                mean = 0.0
        return mean


def meter_out_command(spool: float, outlet_drop: float, rated_drop: float, margin: float) -> float:
    """Meter-out opening for a meter-in command: the demanded flow at the outlet's drop, plus the margin.

    ``(1 + margin) s sqrt(rated_drop / outlet_drop)`` for a drop above the rating, else
    ``(1 + margin) s``; at most fully open.
    """
    if spool == 0.0:
        return 0.0
    scale = (1.0 + margin) * (math.sqrt(rated_drop / outlet_drop) if outlet_drop > rated_drop else 1.0)
    return math.copysign(min(1.0, abs(spool) * scale), spool)


@dataclass
class ValveDriver:
    """Valve driver of one section: spool lags for both commands and the filtered line pressures."""

    valve: ValveParams
    p_tank: float
    meter_in: SpoolLag | None = None
    meter_out: SpoolLag | None = None
    p_a: float = 0.0
    """Low-pass filtered pressure of line A (Pa)."""
    p_b: float = 0.0
    now_a: float = 0.0
    """Pressure of line A at the end of the last step (Pa)."""
    now_b: float = 0.0
    _filter: tuple[float, float] = field(default=(math.nan, math.nan), init=False, repr=False, compare=False)
    """(h, 1 - exp(-h / filter time)) of the last step (see SpoolLag._decay)."""

    def __post_init__(self) -> None:
        tau = self.valve.spool_time_constant
        self.meter_in = self.meter_in or SpoolLag(tau)
        self.meter_out = self.meter_out or SpoolLag(tau)

    def advance(self, reference: float, h: float) -> tuple[float, float]:
        """Commands for the next step from a spool reference in [-1, 1]: (meter-in, meter-out) means."""
        meter_in, meter_out = self.meter_in, self.meter_out
        if reference == 0.0 and meter_in.position == 0.0 and meter_out.position == 0.0:  # type: ignore[union-attr]
            # a closed section held closed, what the lags below give exactly (both commands 0,
            # nothing to decay): a crane holding still skips their arithmetic
            meter_in.position = meter_out.position = 0.0  # type: ignore[union-attr]
            return 0.0, 0.0
        v = self.valve
        if reference > 0.0:
            inlet, inlet_now, outlet, outlet_now = self.p_a, self.now_a, self.p_b, self.now_b
        else:
            inlet, inlet_now, outlet, outlet_now = self.p_b, self.now_b, self.p_a, self.now_a
        in_ref, out_ref = reference, meter_out_command(reference, outlet - self.p_tank, v.rated_drop, v.overrun_margin)
        k = v.pressure_feedback
        if k and reference != 0.0:
            # relative to the command, so a small demand gets a small correction: an absolute
            # one turned the slow load change of a heaving ship into double the demanded speed
            in_ref *= max(0.0, 1.0 - k * (inlet_now - inlet))
            out_ref = math.copysign(min(1.0, abs(out_ref) * max(0.0, 1.0 + k * (outlet_now - outlet))), out_ref)
        return meter_in.advance(in_ref, h), meter_out.advance(out_ref, h)  # type: ignore[union-attr]

    def observe(self, p_a: float, p_b: float, h: float) -> None:
        """Update the filtered line pressures with the pressures at the end of a step."""
        last_h, a = self._filter
        if h != last_h:
            a = 1.0 - math.exp(-h / self.valve.pressure_filter_time)
            self._filter = (h, a)
        self.p_a += a * (p_a - self.p_a)
        self.p_b += a * (p_b - self.p_b)
        self.now_a, self.now_b = p_a, p_b

    def to_dict(self) -> dict[str, float]:
        return {"in": self.meter_in.position, "out": self.meter_out.position,  # type: ignore[union-attr]
                "p_a": self.p_a, "p_b": self.p_b, "now_a": self.now_a, "now_b": self.now_b}

    def load(self, data: dict[str, float]) -> None:
        self.meter_in.position = float(data["in"])  # type: ignore[union-attr]
        self.meter_out.position = float(data["out"])  # type: ignore[union-attr]
        self.p_a, self.p_b = float(data["p_a"]), float(data["p_b"])
        self.now_a, self.now_b = float(data["now_a"]), float(data["now_b"])


def spool_reference(demand: float, rated: float) -> float:
    """The valve driver: spool command for a demanded speed, ``demand / rated`` within [-1, 1]."""
    if not math.isfinite(demand):
        return 0.0
    return max(-1.0, min(1.0, demand / rated))
