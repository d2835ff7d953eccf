"""CraneHydraulics model: the paper's Fig. 7 as a bond graph, plain Python (no FMI).

One load-sensing, pressure-compensated pump feeds three proportional valve sections: the
boom and jib cylinders and the slew motor with its gear. Efforts out, flows in
(docs/architecture.md#power-bonds): the multibody unit gives the cylinder velocities, strokes and the slew
rate; this model gives back the forces, the slew torque and every pressure. The crane's
masses live in the multibody unit, so the graph has pressure states only (7: pump line,
4 cylinder chambers, 2 slew motor lines).

Sizing (docs/physics.md#reference-crane defaults, and where it leaves a choice, the choice and its reason):

* cylinders from :mod:`units.common.crane_geometry` (bore 360/rod 250/stroke 3.0 m and
  320/220/2.5 m), so the hydraulics and the mechanics are the same cylinders; 5 L dead
  volume per side (the check in docs/physics.md#hydraulics), seal friction 1 % of the force at 350 bar;
* valves rated for the controller's largest demands (0.3 m/s per cylinder, 0.2 rad/s
  slew; ``units.control.kinematics.KinematicLimits``): the driver maps a demand to the
  spool linearly, ``spool = v_ref / v_rated``. Rated flows are 1832 L/min boom, 1447 L/min
  jib, 401 L/min slew against a 900 L/min pump: one cylinder at full demand saturates
  the pump (boom 0.147 m/s alone), and then the pump, not the valve, sets the speed, as
  the paper's "until the pump reached its maximum" describes;
* slew drive: 0.5 L/rev (two 250 cc motors as one) through a 420:1 gear, 0.0334 m3/rad
  at the ring: 1.0 MN.m at 300 bar, 0.2 rad/s at 401 L/min (802 rpm at the motor);
* start pressures: the rod sides at 20 bar, the piston sides so the cylinders carry
  ``force0`` at t = 0 (defaults: the static forces of the default crane with its 10 t
  payload, boom 45 deg and jib -60 deg, ``units.mechanics.statics``), so the crane
  neither sags nor rings when a run starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from operator import itemgetter
from typing import Any

import numpy as np

from units.bondgraph import BondGraph, CompiledModel, Stepper
from units.bondgraph.cache import BoundedCache
from units.bondgraph.elements import FlowPort, R
from units.bondgraph.laws import coulomb_viscous_friction
from units.bondgraph.native import COMPILE_CACHE_SIZE, NativeStepper
from units.common.crane_geometry import DEFAULT_GEOMETRY
from units.hydraulics.circuit_solver import CircuitSolver
from units.hydraulics.components import (
    CylinderParams,
    Fluid,
    PortValveParams,
    PumpParams,
    ValveDriver,
    ValveParams,
    add_cylinder,
    add_leak,
    add_motor,
    add_port_valve,
    add_pump,
    add_tank,
    add_valve,
    add_volume,
    chamber_stiffness,
    spool_reference,
)
from units.hydraulics.native_unit import NativeCircuitModel, NativeUnit, UnitLayout

# Static cylinder forces of the default crane (units.mechanics.statics.static_cylinder_forces
# with MultibodyParams() defaults, theta = (0, 45 deg, -60 deg), 10 t hook load); a test
# checks they still agree with the mechanics.
DEFAULT_BOOM_FORCE0 = 2.582349e6
DEFAULT_JIB_FORCE0 = 1.085024e6

P_MAX = 350.0e5
DAMPING_PRESSURE = 100.0e5  # the pressure swing the dynamic pressure feedback answers with a 100 % command change


def _cylinder_from_geometry(cyl: Any) -> CylinderParams:
    f_max = P_MAX * cyl.area_piston
    return CylinderParams(area_a=cyl.area_piston, area_b=cyl.area_annulus, stroke=cyl.stroke,
                          friction_coulomb=0.01 * f_max, friction_viscous=1.0e5)


def _default_boom() -> CylinderParams:
    return _cylinder_from_geometry(DEFAULT_GEOMETRY.boom_cylinder)


def _default_jib() -> CylinderParams:
    return _cylinder_from_geometry(DEFAULT_GEOMETRY.jib_cylinder)


@dataclass(frozen=True)
class SlewDriveParams:
    """Slew motor and gear, with the oil in its two lines."""

    displacement: float = 0.5e-3 / (2.0 * math.pi)
    """Motor displacement (m3/rad of the motor shaft): 0.5 L/rev."""
    gear_ratio: float = 420.0
    """Motor turns per slewing ring turn."""
    line_volume: float = 5.0e-3
    """Oil in each motor line, hoses and motor included (m3)."""
    leakage: float = 1.0e-11
    """Conductance A to B (m3/(s.Pa)): motor leakage plus a cross-port damping bleed, 18 L/min
    at 300 bar. Without it the slew's oil-spring mode (13.6 rad/s with the default crane's
    2.4e6 kg.m2) rings undamped after every stop; this gives it a damping ratio of about
    0.15 (``zeta = beta G / (V omega_n)``)."""
    friction_coulomb: float = 1.2e4
    """Slewing ring and gear friction (N.m): 1 % of the torque at 350 bar."""
    friction_viscous: float = 1.0e5
    """(N.m.s/rad)"""
    friction_rate: float = 5.0e-3
    """Rate over which the Coulomb friction builds up (rad/s)."""

    @property
    def ring_displacement(self) -> float:
        """Oil per radian of the slewing ring (m3/rad)."""
        return self.displacement * self.gear_ratio


@dataclass(frozen=True)
class CraneHydraulicsParams(CircuitSolver):
    """Everything fixed for a run (SI units, pressures absolute)."""

    fluid: Fluid = field(default_factory=Fluid)
    pump: PumpParams = field(default_factory=PumpParams)
    boom: CylinderParams = field(default_factory=_default_boom)
    jib: CylinderParams = field(default_factory=_default_jib)
    slew: SlewDriveParams = field(default_factory=SlewDriveParams)
    boom_velocity_rated: float = 0.3
    """Boom cylinder speed at full spool (m/s): the valve driver's scale."""
    jib_velocity_rated: float = 0.3
    """Jib cylinder speed at full spool (m/s)."""
    slew_rate_rated: float = 0.2
    """Slew rate at full spool (rad/s)."""
    spool_time_constant: float = 0.03
    """Spool first-order lag (s)."""
    relief_pressure: float = P_MAX
    """Port relief valves' cracking pressure, absolute (Pa)."""
    boom_force0: float = DEFAULT_BOOM_FORCE0
    """Boom cylinder force at t = 0 (N): sets the start pressures."""
    jib_force0: float = DEFAULT_JIB_FORCE0
    """Jib cylinder force at t = 0 (N)."""
    slew_torque0: float = 0.0
    """Slew torque at t = 0 (N.m)."""
    rod_pressure0: float = 20.0e5
    """Rod-side (and slew low-side) pressure at t = 0, absolute (Pa)."""
    cavitation_pressure: float = 0.1e5
    """A pressure below this (absolute, Pa) raises the cavitation warning: below it gas
    comes out of the oil, and it lies above 0 Pa, so no pressure reaches zero unreported."""
    damping_gain: float = 1.0
    """Dynamic pressure feedback of the cylinder valves' drivers: the relative change of a
    command per 100 bar of a line's pressure above its 0.5 s mean; 0 switches it off. With
    the default crane's boom (1.5e6 kg at the cylinder) it halves the speed error left
    0.8 s after a ramped 0.1 m/s start (0.65 to 0.37 of the demand, raising)."""
    def __post_init__(self) -> None:
        self.check_solver()
        if not (math.isfinite(self.damping_gain) and self.damping_gain >= 0.0):
            raise ValueError(f"damping_gain must be non-negative, got {self.damping_gain!r}")
        for name in ("boom_velocity_rated", "jib_velocity_rated", "slew_rate_rated", "spool_time_constant",
                     "relief_pressure", "rod_pressure0"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in ("boom_force0", "jib_force0", "slew_torque0", "cavitation_pressure"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")

    def valve(self, section: str) -> ValveParams:
        """The valve section sized for its actuator at its rated speed."""
        if section == "slew":
            q = self.slew.ring_displacement * self.slew_rate_rated
            # no pressure feedback: the slew's cross-port bleed damps its oil spring, and the
            # feedback made its inertia overshoot more (0.28 against 0.25 of a 0.1 rad/s demand)
            return ValveParams(q, q, spool_time_constant=self.spool_time_constant)
        cyl, v = (self.boom, self.boom_velocity_rated) if section == "boom_cyl" else (self.jib, self.jib_velocity_rated)
        return ValveParams(cyl.area_a * v, cyl.area_b * v, spool_time_constant=self.spool_time_constant,
                           pressure_feedback=self.damping_gain / DAMPING_PRESSURE)

    def start_pressures(self) -> dict[str, float]:
        """Pressures at t = 0 (Pa): cylinders and slew carry their start efforts."""
        p0 = self.rod_pressure0
        out = {"pump": self.pump.ls_margin}  # standby: nothing to sense
        for name, cyl, f0 in (("boom_cyl", self.boom, self.boom_force0), ("jib_cyl", self.jib, self.jib_force0)):
            out[f"{name}.p_a"] = (f0 + p0 * cyl.area_b) / cyl.area_a
            out[f"{name}.p_b"] = p0
        dp = self.slew_torque0 / self.slew.ring_displacement
        out["slew.p_a"], out["slew.p_b"] = p0 + max(dp, 0.0), p0 + max(-dp, 0.0)
        return out


SECTIONS = ("boom_cyl", "jib_cyl", "slew")


def crane_hydraulics_graph(params: CraneHydraulicsParams | None = None) -> BondGraph:
    """The bond graph of Fig. 7: pump, "ControlVolume", three valves, two cylinders, slew motor.

    Inputs: ``{boom_cyl,jib_cyl}.velocity`` and ``.stroke``, ``slew.rate`` (flows from the
    multibody unit; strokes clamped to the end stops by the caller) and per valve the
    meter-in and meter-out commands ``{boom_cyl,jib_cyl,slew}.spool`` and ``.spool_out`` in
    [-1, 1]. Outputs: every pressure (``pump.pressure``,
    ``{boom_cyl,jib_cyl,slew}.p_a`` and ``.p_b``), ``pump.flow`` and the port efforts
    ``{boom_cyl,jib_cyl}.reaction`` (N) and ``slew.reaction`` (N.m): the effort the crane
    exerts on the actuator in the direction of its input flow, i.e. minus the force the
    actuator delivers.
    """
    p = params or CraneHydraulicsParams()
    fluid = p.fluid
    p0 = p.start_pressures()
    g = BondGraph("CraneHydraulics", "load-sensing pump, three compensated valves, boom and jib cylinders, "
                                     "slew motor and gear (paper Fig. 7)")
    tank = add_tank(g, fluid)
    supply = add_pump(g, "pump", fluid, p.pump, tank,
                      [(f"{s}.spool", f"{s}.p_a", f"{s}.p_b") for s in SECTIONS], p0["pump"])
    for name, cyl in (("boom_cyl", p.boom), ("jib_cyl", p.jib)):
        a, b, piston = add_cylinder(g, name, fluid, cyl, f"{name}.stroke", p0[f"{name}.p_a"], p0[f"{name}.p_b"],
                                    f"{name}.p_a", f"{name}.p_b")
        g.add(FlowPort(f"{name}.rod", input=f"{name}.velocity", output=f"{name}.reaction"))
        g.connect(f"{name}.rod", piston)
        valve = p.valve(name)
        add_valve(g, f"{name}.valve", fluid, valve, p.pump, supply, tank, a, b, f"{name}.spool", f"{name}.spool_out")
        for side, node, q in (("A", a, valve.flow_rated_a), ("B", b, valve.flow_rated_b)):
            add_port_valve(g, f"{name}.port_{side}", fluid, PortValveParams(p.relief_pressure, q, q), node, tank)
    # slew: two lines, motor and gear, the ring's friction, the rate from the multibody unit
    sd = p.slew
    valve = p.valve("slew")
    for side in ("A", "B"):
        add_volume(g, f"slew.{side}", fluid, chamber_stiffness(fluid, sd.line_volume), p0[f"slew.p_{side.lower()}"],
                   sensor=f"slew.p_{side.lower()}")
        add_port_valve(g, f"slew.port_{side}", fluid, PortValveParams(p.relief_pressure, valve.flow_rated_a,
                                                                      valve.flow_rated_a), f"slew.{side}", tank)
    add_leak(g, "slew.leakage", "slew.A", "slew.B", sd.leakage)
    shaft = add_motor(g, "slew", "slew.A", "slew.B", sd.displacement, sd.gear_ratio)
    g.add(R("slew.friction", effort_law=coulomb_viscous_friction(sd.friction_viscous, sd.friction_coulomb,
                                                                 sd.friction_rate)),
          FlowPort("slew.ring", input="slew.rate", output="slew.reaction"))
    g.connect(shaft, "slew.friction")
    g.connect("slew.ring", shaft)
    add_valve(g, "slew.valve", fluid, valve, p.pump, supply, tank, "slew.A", "slew.B", "slew.spool", "slew.spool_out")
    return g


# ----------------------------------------------------------------------------- model and state
_COMPILED: dict[tuple[CraneHydraulicsParams, bool], CompiledModel] = BoundedCache(COMPILE_CACHE_SIZE)


def compile_crane_hydraulics(params: CraneHydraulicsParams, energy_states: bool = False) -> CompiledModel:
    """Compiled graph, cached per parameter set (generated functions are pure: instances share them)."""
    key = (params, energy_states)
    hit = _COMPILED.get(key)
    if hit is None:
        hit = _COMPILED[key] = crane_hydraulics_graph(params).compile(energy_states=energy_states)
    return hit


@dataclass
class CraneInputs:
    """The unit's inputs (attribute names as the FMU's, dots as underscores)."""

    slew_rate_ref: float = 0.0
    boom_cyl_velocity_ref: float = 0.0
    jib_cyl_velocity_ref: float = 0.0
    slew_rate: float = 0.0
    boom_cyl_stroke: float = 0.0
    boom_cyl_velocity: float = 0.0
    jib_cyl_stroke: float = 0.0
    jib_cyl_velocity: float = 0.0


@dataclass
class CraneOutputs:
    slew_torque: float = 0.0
    boom_cyl_force: float = 0.0
    jib_cyl_force: float = 0.0
    pump_pressure: float = 0.0
    pump_flow: float = 0.0
    pump_power: float = 0.0
    boom_cyl_p_a: float = 0.0
    boom_cyl_p_b: float = 0.0
    jib_cyl_p_a: float = 0.0
    jib_cyl_p_b: float = 0.0
    slew_p_a: float = 0.0
    slew_p_b: float = 0.0
    pump_set_pressure: float = 0.0
    boom_cyl_spool: float = 0.0
    jib_cyl_spool: float = 0.0
    slew_spool: float = 0.0
    pressure_min: float = 0.0
    pressure_max: float = 0.0
    pump_energy: float = 0.0
    cavitation: bool = False


# the fields of CraneOutputs by construction: the slave publishes an outputs object's attribute dict as is
OUTPUT_NAMES = tuple(f.name for f in fields(CraneOutputs))


def _c_constants(p: CraneHydraulicsParams, _model: CompiledModel) -> dict[str, float | tuple[float, ...]]:
    """The constants of the C logic (csrc/crane_unit.c's P_*), from the parameters as the Python model reads them."""
    def driver(section: str) -> tuple[float, ...]:
        v = p.valve(section)
        return (v.spool_time_constant, v.rated_drop, v.overrun_margin, v.pressure_feedback, v.pressure_filter_time)

    return {"TANK": p.fluid.tank_pressure, "LS_MARGIN": p.pump.ls_margin, "PRESSURE_MAX": p.pump.pressure_max,
            "CAVITATION": p.cavitation_pressure, "BOOM_RATED": p.boom_velocity_rated,
            "JIB_RATED": p.jib_velocity_rated, "SLEW_RATED": p.slew_rate_rated, "BOOM_STROKE": p.boom.stroke,
            "JIB_STROKE": p.jib.stroke, "DRV_BOOM": driver("boom_cyl"), "DRV_JIB": driver("jib_cyl"),
            "DRV_SLEW": driver("slew"), "BOOM_AREA_A": p.boom.area_a, "BOOM_AREA_B": p.boom.area_b,
            "JIB_AREA_A": p.jib.area_a, "JIB_AREA_B": p.jib.area_b, "SLEW_RING": p.slew.ring_displacement,
            "ROD_P0": p.rod_pressure0, "BOOM_F0": p.boom_force0, "JIB_F0": p.jib_force0, "SLEW_T0": p.slew_torque0}


C_LAYOUT = UnitLayout("CraneHydraulics", "crane_unit.c", tuple(f.name for f in fields(CraneInputs)), OUTPUT_NAMES,
                      _c_constants, (("DRV", 3 * 6),))
"""The C logic's tables (units.hydraulics.native_unit): inputs in CraneInputs' order, outputs in CraneOutputs'."""


@dataclass
class CraneHydraulicsState:
    """What changes during a run (MuJoCo's MjData side): integrator, spools, accumulated energy.

    On the C kernel all of it lives in ``native``'s one array (drivers stay empty) and
    ``stepper`` views its circuit part.
    """

    stepper: Stepper | NativeStepper
    drivers: dict[str, ValveDriver]
    outputs: CraneOutputs = field(default_factory=CraneOutputs)
    native: NativeUnit | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.native is not None:
            return {"t": self.stepper.t, "block": self.native.block()}
        t, x, u = self.stepper.get_state()
        h = [self.stepper.h_next] if isinstance(self.stepper, NativeStepper) else []
        return {"t": t, "x": [float(v) for v in x], "u": [float(v) for v in u],
                "drivers": {k: d.to_dict() for k, d in self.drivers.items()},
                "outputs": {k: getattr(self.outputs, k) for k in OUTPUT_NAMES}, "h": [float(v) for v in h]}


class CraneHydraulicsModel(NativeCircuitModel):
    """Compiled crane circuit plus the valve driver; :meth:`step` advances one co-simulation step."""

    C_LAYOUT = C_LAYOUT

    def __init__(self, params: CraneHydraulicsParams | None = None, energy_states: bool = False,
                 logic: str = "c") -> None:
        self.params = params or CraneHydraulicsParams()
        self.compiled = compile_crane_hydraulics(self.params, energy_states)
        self.logic = logic
        """``"c"``: on the C kernel the whole step runs in C (csrc/crane_unit.c); ``"python"``: the
        Python logic around the C kernel, the reference the C logic is tested against."""
        self._native_failed = self.params.kernel != "c" or logic != "c"
        self.kernel_notes: list[str] = []
        """One line per fallback from the C kernel to Python (a unit logs them)."""
        m = self.compiled
        p = self.params
        self._u_index = {name: i for i, name in enumerate(m.input_names)}
        self._y_index = {name: i for i, name in enumerate(m.output_names)}
        self._rated = {"boom_cyl": p.boom_velocity_rated, "jib_cyl": p.jib_velocity_rated, "slew": p.slew_rate_rated}
        # index tables for the step loop, which then builds no dict and looks up no name
        ix = self._u_index
        self._n_u = len(m.input_names)
        self._u_slots = tuple(ix[n] for n in (
            "boom_cyl.velocity", "jib_cyl.velocity", "slew.rate", "boom_cyl.stroke", "jib_cyl.stroke",
            "boom_cyl.spool", "boom_cyl.spool_out", "jib_cyl.spool", "jib_cyl.spool_out", "slew.spool",
            "slew.spool_out"))
        self._pick_y = itemgetter(*(self._y_index[n] for n in (
            "boom_cyl.reaction", "jib_cyl.reaction", "slew.reaction", "pump.pressure", "pump.flow", "boom_cyl.p_a",
            "boom_cyl.p_b", "jib_cyl.p_a", "jib_cyl.p_b", "slew.p_a", "slew.p_b")))
        self._spool_slots = tuple(ix[f"{s}.spool"] for s in SECTIONS)
        self._strokes = (p.boom.stroke, p.jib.stroke)
        self._set_point = (p.pump.ls_margin, p.pump.pressure_max)

    def _native_state(self, unit: NativeUnit) -> CraneHydraulicsState:
        st = CraneHydraulicsState(unit.stepper, {}, native=unit)
        return st

    def make_state(self, inputs: CraneInputs | None = None) -> CraneHydraulicsState:
        unit = self._native_unit()
        if unit is not None:
            if unit.start_state() != list(self.compiled.x0):
                raise RuntimeError(f"{self.compiled.name}: the C start state {unit.start_state()} differs from the "
                                   f"graph's {list(self.compiled.x0)} (csrc/crane_unit.c start_state)")
            st = self._native_state(unit)
            i = inputs or CraneInputs()
            out = unit.start([getattr(i, n) for n in C_LAYOUT.inputs])
            self._publish_c(st.outputs, out)
            return st
        st = CraneHydraulicsState(self._stepper(), self._drivers())
        p0 = self.params.start_pressures()
        for s, d in st.drivers.items():
            d.p_a, d.p_b = p0[f"{s}.p_a"], p0[f"{s}.p_b"]
        inp = inputs or CraneInputs()
        u = self._graph_inputs(inp.boom_cyl_velocity, inp.jib_cyl_velocity, inp.slew_rate, inp.boom_cyl_stroke,
                               inp.jib_cyl_stroke, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        st.stepper.set_state((0.0, self.compiled.x0, u))
        self._update_outputs(st, st.stepper.outputs(u).tolist(), u, 0.0)
        return st

    def _stepper(self) -> Stepper | NativeStepper:
        return self.params.stepper(self.compiled, self.kernel_notes)  # type: ignore[return-value]

    def _drivers(self) -> dict[str, ValveDriver]:
        pt = self.params.fluid.tank_pressure
        return {s: ValveDriver(self.params.valve(s), pt) for s in SECTIONS}

    def _graph_inputs(self, boom_velocity: float, jib_velocity: float, slew_rate: float, boom_stroke: float,
                      jib_stroke: float, boom_spools: tuple[float, float], jib_spools: tuple[float, float],
                      slew_spools: tuple[float, float]) -> list[float]:
        i_bv, i_jv, i_sr, i_bs, i_js, i_b, i_bo, i_j, i_jo, i_s, i_so = self._u_slots
        boom_max, jib_max = self._strokes
        u = [0.0] * self._n_u
        u[i_bv] = boom_velocity
        u[i_jv] = jib_velocity
        u[i_sr] = slew_rate
        # the multibody end stops are soft (millimetres of overshoot): the oil volume stops at the stop
        u[i_bs] = min(max(boom_stroke, 0.0), boom_max)
        u[i_js] = min(max(jib_stroke, 0.0), jib_max)
        u[i_b], u[i_bo] = boom_spools
        u[i_j], u[i_jo] = jib_spools
        u[i_s], u[i_so] = slew_spools
        return u

    def step(self, st: CraneHydraulicsState, inp: CraneInputs, dt: float) -> CraneOutputs:
        """Advance by dt with the inputs held; returns the outputs at the end of the step."""
        return self.step_values(st, inp.slew_rate_ref, inp.boom_cyl_velocity_ref, inp.jib_cyl_velocity_ref,
                                inp.slew_rate, inp.boom_cyl_stroke, inp.boom_cyl_velocity, inp.jib_cyl_stroke,
                                inp.jib_cyl_velocity, dt)

    def step_values(self, st: CraneHydraulicsState, slew_rate_ref: float, boom_cyl_velocity_ref: float,
                    jib_cyl_velocity_ref: float, slew_rate: float, boom_cyl_stroke: float, boom_cyl_velocity: float,
                    jib_cyl_stroke: float, jib_cyl_velocity: float, dt: float) -> CraneOutputs:
        """:meth:`step` with the inputs as arguments (CraneInputs' order), for the FMU's step loop."""
        native = st.native
        if native is not None:  # the whole step in one C call
            o = st.outputs
            out = native.step((slew_rate_ref, boom_cyl_velocity_ref, jib_cyl_velocity_ref, slew_rate, boom_cyl_stroke,
                               boom_cyl_velocity, jib_cyl_stroke, jib_cyl_velocity), dt)
            o.__dict__.update(zip(OUTPUT_NAMES, out, strict=True))
            o.cavitation = out[-1] != 0.0
            return o
        rated = self._rated
        drivers = st.drivers
        boom, jib, slew = drivers["boom_cyl"], drivers["jib_cyl"], drivers["slew"]
        boom_spools = boom.advance(spool_reference(boom_cyl_velocity_ref, rated["boom_cyl"]), dt)
        jib_spools = jib.advance(spool_reference(jib_cyl_velocity_ref, rated["jib_cyl"]), dt)
        slew_spools = slew.advance(spool_reference(slew_rate_ref, rated["slew"]), dt)
        u = self._graph_inputs(boom_cyl_velocity, jib_cyl_velocity, slew_rate, boom_cyl_stroke, jib_cyl_stroke,
                               boom_spools, jib_spools, slew_spools)
        o = self._update_outputs(st, st.stepper.advance_list(dt, u), u, dt)
        boom.observe(o.boom_cyl_p_a, o.boom_cyl_p_b, dt)
        jib.observe(o.jib_cyl_p_a, o.jib_cyl_p_b, dt)
        slew.observe(o.slew_p_a, o.slew_p_b, dt)
        return o

    def _update_outputs(self, st: CraneHydraulicsState, y: list[float], u: list[float], dt: float) -> CraneOutputs:
        o = st.outputs
        boom_r, jib_r, slew_r, pp, q, bpa, bpb, jpa, jpb, spa, spb = self._pick_y(y)
        i_b, i_j, i_s = self._spool_slots
        ls_margin, p_max = self._set_point
        o.boom_cyl_force = -boom_r
        o.jib_cyl_force = -jib_r
        o.slew_torque = -slew_r
        o.pump_pressure = pp
        o.pump_flow = q
        power = pp * q
        o.pump_energy += 0.5 * (o.pump_power + power) * dt
        o.pump_power = power
        o.boom_cyl_p_a, o.boom_cyl_p_b = bpa, bpb
        o.jib_cyl_p_a, o.jib_cyl_p_b = jpa, jpb
        o.slew_p_a, o.slew_p_b = spa, spb
        sb, sj, ss = u[i_b], u[i_j], u[i_s]
        o.boom_cyl_spool, o.jib_cyl_spool, o.slew_spool = sb, sj, ss
        o.pressure_min = p_min = min(pp, bpa, bpb, jpa, jpb, spa, spb)
        o.pressure_max = max(pp, bpa, bpb, jpa, jpb, spa, spb)
        o.cavitation = p_min < self.params.cavitation_pressure
        # pump_set_pressure(pump, load_sense_pressure(p_tank, sections)) written out (tested)
        ls = max(max(max(0.0, bpa if sb > 0.0 else (bpb if sb < 0.0 else 0.0)),
                     jpa if sj > 0.0 else (jpb if sj < 0.0 else 0.0)),
                 spa if ss > 0.0 else (spb if ss < 0.0 else 0.0))
        o.pump_set_pressure = min(ls + ls_margin, p_max)
        return o

    # ------------------------------------------------------------------ FMU state
    def restore(self, data: dict[str, Any]) -> CraneHydraulicsState:
        if "block" in data:
            return self._restore_native(data)
        st = CraneHydraulicsState(self._stepper(), self._drivers())
        for s, d in st.drivers.items():
            d.load(data["drivers"][s])
        st.stepper.set_state((float(data["t"]), np.array(data["x"], dtype=float), list(data["u"]),
                              *data.get("h", ())))
        for k in OUTPUT_NAMES:
            setattr(st.outputs, k, data["outputs"][k])
        return st

