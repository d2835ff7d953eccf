"""WinchHydraulics model: the paper's Fig. 8 as a bond graph, plain Python (no FMI).

Fig. 8(a)'s pump and valve and Fig. 8(b)'s motor (TF), gear (TF), drum inertia (I) and
drum (TF), ending in a power port to the wire: the multibody unit gives the wire tension
(effort in), this model gives back the paid-out length rate (flow out) and integrates the
paid-out length. A brake on the drum shaft holds the load when nothing is demanded.

Sign conventions: the drum shaft, motor and line are positive **hoisting** inside the
graph (oil from line A to line B turns the motor to pay in, so ``motor.p_a`` is the
load-holding side); the unit's outputs ``wire.length_rate`` and ``drum.speed`` are
positive **paying out** (docs/architecture.md#frames-and-signs, and the controller's ``2 v / d``);
``motor.torque`` is the motor's shaft torque ``D (p_a - p_b)``, positive hoisting. Holding
or lowering a hanging load keeps ``p_a > p_b`` (the meter-out edge holds the load on line
A while paying out); ``p_a - p_b`` turns negative when the motor drives the drum
outwards, i.e. paying out a load lighter than the drum's friction and inertia need.

Sizing (the reasons, since docs/physics.md#reference-crane fixes only the drum and the 2 m/s line speed):

* motor 1.23 L/rev through a 50:1 gear (the kernel's ``WINCH_DEFAULTS``): 0.00981 m3/rad
  at the drum, so the 50 t SWL on the first layer needs 300 bar and 2 m/s needs
  1962 L/min (1592 rpm at the motor);
* the winch has its own pump (Fig. 8(a)): load-sensing, pressure-compensated, 2100 L/min
  and **power-limited to 320 kW**. It winds the default 10 t payload in at the rated
  2 m/s (measured 1.99 m/s, pump at 96 bar and 310 kW) and the 50 t SWL at the speed
  320 kW allows at 307 bar, 0.64 m/s, as offshore winches with constant-power pumps do;
  the crane's 900 L/min pump could not feed 2 m/s with any load. Above 58 t (350 bar at
  the motor) line A's relief lets the load slip out: there is no load-moment limiter
  keeping the brake on for an overload;
* valve rated 1962 L/min at full spool (the driver: ``spool = -v_ref / 2 m/s``);
* brake 441 kN.m at the drum (1.5 x the SWL torque), applied when the demand is below
  0.01 m/s (0.3 s, after the valve), released when there is demand (0.005 s, the valve
  waiting for it); its torque saturates over 2e-4 rad/s of slip (the held load creeps at
  most 0.1 mm/s, at the SWL); line A starts charged to hold the first tension;
* drum inertia 500 kg.m2 at the drum shaft (shell plus motor and gear reflected), 10 L
  of oil per motor line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from operator import itemgetter
from typing import Any

import numpy as np

from units.bondgraph import TF, BondGraph, CompiledModel, EffortPort, FlowSensor, I, Junction1, R, Stepper
from units.bondgraph.cache import BoundedCache
from units.bondgraph.laws import Law, coulomb_viscous_friction
from units.bondgraph.native import COMPILE_CACHE_SIZE, NativeStepper
from units.hydraulics.circuit_solver import CircuitSolver
from units.hydraulics.components import (
    Fluid,
    PortValveParams,
    PumpParams,
    ValveDriver,
    ValveParams,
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

G = 9.81


def _winch_pump() -> PumpParams:
    return PumpParams(flow_max=2100.0 / 60000.0, power_max=320.0e3)


@dataclass(frozen=True)
class WinchHydraulicsParams(CircuitSolver):
    """Everything fixed for a run (SI units, pressures absolute)."""

    fluid: Fluid = field(default_factory=Fluid)
    pump: PumpParams = field(default_factory=_winch_pump)
    drum_diameter: float = 1.2
    """Drum diameter on the working layer (m): docs/physics.md#reference-crane."""
    gear_ratio: float = 50.0
    """Motor turns per drum turn."""
    motor_displacement: float = 1.233e-3 / (2.0 * math.pi)
    """Motor displacement (m3/rad of the motor shaft): 1.233 L/rev."""
    drum_inertia: float = 500.0
    """Drum, gear and motor inertia at the drum shaft (kg.m2)."""
    line_volume: float = 10.0e-3
    """Oil in each motor line, hoses and motor included (m3)."""
    motor_leakage: float = 1.0e-12
    """Motor internal leakage A to B (m3/(s.Pa)): 1.8 L/min at 300 bar."""
    friction_coulomb: float = 3.0e3
    """Drum bearing and gear friction at the drum shaft (N.m): 1 % of the SWL torque."""
    friction_viscous: float = 1.0e3
    """(N.m.s/rad)"""
    brake_torque: float = 1.5 * 50.0e3 * G * 0.6
    """Brake holding torque at the drum (N.m): 1.5 x the 50 t SWL torque."""
    brake_slip_speed: float = 2.0e-4
    """Drum speed over which the brake torque builds up (rad/s): the held load creeps at
    ``slip atanh(T_load / T_brake)``, 0.02 mm/s with 10 t and 0.1 mm/s at the SWL."""
    brake_apply_time: float = 0.3
    """Time constant of the brake closing when the demand stops (s): slower than the spool,
    so the valve stops the drum and the brake then holds it (a brake closing on a still
    open valve would trap pump pressure in the motor line)."""
    brake_release_time: float = 0.005
    """Time constant of the brake opening on demand (s). The valve waits until the brake is
    (90 %) open, and line A takes the load after compressing by a few bar (millimetres of
    line). A brake still closed while the valve opens lets line A build towards the pump's
    350 bar against the locked drum (about 9 bar/ms) and throws the load when it lets go
    (measured: 3.1x the static tension with a 0.05 s release and no wait)."""
    speed_deadband: float = 0.01
    """Demanded wire speed below which the brake holds (m/s)."""
    speed_rated: float = 2.0
    """Line speed at full spool (m/s): docs/physics.md#reference-crane, the controller's winch_max_speed."""
    spool_time_constant: float = 0.03
    """Spool first-order lag (s)."""
    relief_pressure: float = 350.0e5
    """Port relief valves' cracking pressure, absolute (Pa)."""
    line_pressure0: float = 20.0e5
    """Motor line pressures at t = 0, absolute (Pa)."""
    wire_length0: float = 10.0
    """Paid-out wire length at t = 0 (m)."""
    wire_length_min: float = 0.5
    """Shortest length: the winch stops paying in there (limit switch)."""
    wire_length_max: float = 300.0
    """Longest length: the winch stops paying out there (drum capacity)."""
    cavitation_pressure: float = 0.1e5
    """A pressure below this (absolute, Pa) raises the cavitation warning."""
    def __post_init__(self) -> None:
        self.check_solver()
        for name in ("drum_diameter", "gear_ratio", "motor_displacement", "drum_inertia", "line_volume",
                     "brake_torque", "brake_slip_speed", "brake_apply_time", "brake_release_time", "speed_rated",
                     "spool_time_constant", "relief_pressure", "line_pressure0", "wire_length_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (self.wire_length_min <= self.wire_length0 <= self.wire_length_max):
            raise ValueError(f"wire_length0 {self.wire_length0!r} must lie within "
                             f"[{self.wire_length_min!r}, {self.wire_length_max!r}]")

    @property
    def drum_displacement(self) -> float:
        """Oil per radian of the drum (m3/rad)."""
        return self.motor_displacement * self.gear_ratio

    @property
    def flow_rated(self) -> float:
        """Motor flow at the rated line speed (m3/s)."""
        return self.drum_displacement * self.speed_rated / (0.5 * self.drum_diameter)

    def valve(self) -> ValveParams:
        q = self.flow_rated
        return ValveParams(q, q, spool_time_constant=self.spool_time_constant)

    def holding_pressure(self, tension: float) -> float:
        """Motor pressure difference that holds a wire tension (Pa)."""
        return tension * 0.5 * self.drum_diameter / self.drum_displacement


def brake_law(torque: float, slip_speed: float) -> Law:
    """Brake torque ``b T_max tanh(omega / omega_s)``; signal 1 is the engagement b in [0, 1]."""
    t, inv = float(torque), 1.0 / float(slip_speed)
    return Law(lambda w, b, *_: b * t * math.tanh(w * inv), template=f"{{1}} * {t!r} * tanh({{0}} * {inv!r})",
               description=f"brake {t:g} N.m")


def winch_hydraulics_graph(params: WinchHydraulicsParams | None = None) -> BondGraph:
    """Fig. 8: pump, valve, motor lines, motor and gear, drum with brake, drum TF, wire port.

    Inputs: ``wire.tension`` (N), the valve's meter-in and meter-out commands
    ``winch.spool`` and ``winch.spool_out`` in [-1, 1] (positive pays in) and ``brake``
    (engagement 0..1). Outputs: ``pump.pressure``, ``pump.flow``,
    ``motor.p_a``, ``motor.p_b``, ``drum.speed`` (rad/s, paying out), ``wire.length_rate``
    (m/s, paying out, the port's flow) and ``wire.length`` (m, integrated).
    """
    p = params or WinchHydraulicsParams()
    fluid = p.fluid
    g = BondGraph("WinchHydraulics", "own load-sensing pump, independently metered valve, motor, gear, drum with brake "
                                     "(paper Fig. 8)")
    tank = add_tank(g, fluid)
    supply = add_pump(g, "pump", fluid, p.pump, tank, [("winch.spool", "motor.p_a", "motor.p_b")],
                      p.pump.ls_margin)
    valve = p.valve()
    for side in ("A", "B"):
        node = f"motor.{side}"
        add_volume(g, node, fluid, chamber_stiffness(fluid, p.line_volume), p.line_pressure0,
                   sensor=f"motor.p_{side.lower()}")
        add_port_valve(g, f"motor.port_{side}", fluid, PortValveParams(p.relief_pressure, valve.flow_rated_a,
                                                                       valve.flow_rated_a), node, tank)
    add_valve(g, "winch.valve", fluid, valve, p.pump, supply, tank, "motor.A", "motor.B", "winch.spool",
              "winch.spool_out")
    add_leak(g, "motor.leakage", "motor.A", "motor.B", p.motor_leakage)
    shaft = add_motor(g, "motor", "motor.A", "motor.B", p.motor_displacement, p.gear_ratio)
    j = p.drum_inertia
    g.add(I("drum", m=j, atol=j * 1.0e-6),
          R("brake", effort_law=brake_law(p.brake_torque, p.brake_slip_speed), signals=("brake",)),
          R("drum.friction", effort_law=coulomb_viscous_friction(p.friction_viscous, p.friction_coulomb, 1.0e-2)),
          FlowSensor("drum.speed_sensor", output="drum.speed", gain=-1.0),
          TF("drum.tf", r=0.5 * p.drum_diameter),  # T = d/2 F, v = d/2 omega (paper eqs. 14-15)
          Junction1("line"),
          EffortPort("wire", input="wire.tension", output="wire.length_rate"),
          FlowSensor("wire.length_sensor", output="wire.length", integrate=True, gain=-1.0, x0=p.wire_length0,
                     atol=1.0e-7))
    for el in ("drum", "brake", "drum.friction", "drum.speed_sensor"):
        g.connect(shaft, el)
    g.connect(shaft, "drum.tf", "drum.torque")
    g.connect("drum.tf", "line", "line.pull")
    g.connect("line", "wire", "wire.power")  # power out to the wire when hoisting
    g.connect("line", "wire.length_sensor")
    return g


_COMPILED: dict[tuple[WinchHydraulicsParams, bool], CompiledModel] = BoundedCache(COMPILE_CACHE_SIZE)


def compile_winch_hydraulics(params: WinchHydraulicsParams, energy_states: bool = False) -> CompiledModel:
    """Compiled graph, cached per parameter set."""
    key = (params, energy_states)
    hit = _COMPILED.get(key)
    if hit is None:
        hit = _COMPILED[key] = winch_hydraulics_graph(params).compile(energy_states=energy_states)
    return hit


@dataclass
class WinchInputs:
    wire_speed_ref: float = 0.0
    wire_tension: float = 0.0


@dataclass
class WinchOutputs:
    wire_length: float = 0.0
    wire_length_rate: float = 0.0
    drum_speed: float = 0.0
    motor_torque: float = 0.0
    motor_p_a: float = 0.0
    motor_p_b: float = 0.0
    pump_pressure: float = 0.0
    pump_flow: float = 0.0
    pump_power: float = 0.0
    pump_set_pressure: float = 0.0
    valve_spool: float = 0.0
    brake_engaged: float = 1.0
    pressure_min: float = 0.0
    pressure_max: float = 0.0
    pump_energy: float = 0.0
    cavitation: bool = False


# the fields of WinchOutputs by construction: the slave publishes an outputs object's attribute dict as is
OUTPUT_NAMES = tuple(f.name for f in fields(WinchOutputs))


@dataclass
class BrakeState:
    """Brake engagement 0..1, a first-order lag towards 1 (no demand) or 0 (demand)."""

    engagement: float = 1.0

    def advance(self, target: float, h: float, apply_time: float, release_time: float) -> float:
        """Advance by h; returns the mean engagement over the step."""
        b0 = self.engagement
        if b0 == target:
            # held fully applied (or released): the lag below gives exactly the target
            self.engagement = target
            return target
        tau = apply_time if target > b0 else release_time
        e = math.exp(-h / tau)
        self.engagement = target + (b0 - target) * e
        return target + (b0 - target) * tau / h * (1.0 - e)


def _c_constants(p: WinchHydraulicsParams, _model: CompiledModel) -> dict[str, float | tuple[float, ...]]:
    """The constants of the C logic (csrc/winch_unit.c's P_*), from the parameters as the Python model reads them."""
    v = p.valve()
    return {"TANK": p.fluid.tank_pressure, "LS_MARGIN": p.pump.ls_margin, "PRESSURE_MAX": p.pump.pressure_max,
            "CAVITATION": p.cavitation_pressure, "LINE_P0": p.line_pressure0, "WIRE_LENGTH0": p.wire_length0,
            "WIRE_LENGTH_MIN": p.wire_length_min, "WIRE_LENGTH_MAX": p.wire_length_max,
            "SPEED_DEADBAND": p.speed_deadband, "SPEED_RATED": p.speed_rated, "DRUM_DIAMETER": p.drum_diameter,
            "DRUM_DISPLACEMENT": p.drum_displacement, "MOTOR_DISPLACEMENT": p.motor_displacement,
            "BRAKE_APPLY": p.brake_apply_time, "BRAKE_RELEASE": p.brake_release_time,
            "DRV": (v.spool_time_constant, v.rated_drop, v.overrun_margin, v.pressure_feedback,
                    v.pressure_filter_time)}


C_LAYOUT = UnitLayout("WinchHydraulics", "winch_unit.c", tuple(f.name for f in fields(WinchInputs)), OUTPUT_NAMES,
                      _c_constants, (("DRV", 6), ("BRAKE", 1), ("CHARGED", 1)))
"""The C logic's tables (units.hydraulics.native_unit): inputs in WinchInputs' order, outputs in WinchOutputs'."""


@dataclass
class WinchHydraulicsState:
    """What changes during a run; on the C kernel all of it lives in ``native``'s one array."""

    stepper: Stepper | NativeStepper
    driver: ValveDriver
    brake: BrakeState = field(default_factory=BrakeState)
    outputs: WinchOutputs = field(default_factory=WinchOutputs)
    charged: bool = False
    """Line A has been charged to hold the first step's tension (see WinchHydraulicsModel.step)."""
    native: NativeUnit | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.native is not None:
            return {"t": self.stepper.t, "block": self.native.block()}
        t, x, u = self.stepper.get_state()
        h = [self.stepper.h_next] if isinstance(self.stepper, NativeStepper) else []
        return {"t": t, "x": [float(v) for v in x], "u": [float(v) for v in u], "driver": self.driver.to_dict(),
                "brake": self.brake.engagement, "charged": self.charged,
                "outputs": {k: getattr(self.outputs, k) for k in OUTPUT_NAMES}, "h": [float(v) for v in h]}


class WinchHydraulicsModel(NativeCircuitModel):
    """Compiled winch circuit, valve driver and brake logic; :meth:`step` advances one step."""

    C_LAYOUT = C_LAYOUT

    def __init__(self, params: WinchHydraulicsParams | None = None, energy_states: bool = False,
                 logic: str = "c") -> None:
        self.params = params or WinchHydraulicsParams()
        self.compiled = compile_winch_hydraulics(self.params, energy_states)
        self.logic = logic
        """``"c"``: on the C kernel the whole step runs in C (csrc/winch_unit.c); ``"python"``: the
        Python logic around the C kernel, the reference the C logic is tested against."""
        self._native_failed = self.params.kernel != "c" or logic != "c"
        self.kernel_notes: list[str] = []
        """One line per fallback from the C kernel to Python (a unit logs them)."""
        m = self.compiled
        p = self.params
        self._u_index = {name: i for i, name in enumerate(m.input_names)}
        self._y_index = {name: i for i, name in enumerate(m.output_names)}
        self._line_a = m.state_names.index("motor.A.volume.e")
        self._line_b = m.state_names.index("motor.B.volume.e")
        # index tables for the step loop, which then builds no dict and looks up no name
        self._drum = (p.drum_diameter, p.drum_displacement)  # holding_pressure's factors
        self._set_point = (p.pump.ls_margin, p.pump.pressure_max)
        self._n_u = len(m.input_names)
        self._u_slots = tuple(self._u_index[n] for n in ("wire.tension", "winch.spool", "winch.spool_out", "brake"))
        self._pick_y = itemgetter(*(self._y_index[n] for n in (
            "wire.length", "wire.length_rate", "drum.speed", "motor.p_a", "motor.p_b", "pump.pressure", "pump.flow")))

    def _charge_line_a(self, st: WinchHydraulicsState, tension: float) -> None:
        """Start as a winch stopped on its valve and then braked: line A holds the load.

        The tension is known only from the first step (the multibody unit builds its model
        when initialisation ends, after the winch read its inputs). Without this, line A at
        its start pressure lets the load drop onto it when the brake first lets go (20 to
        60 bar for 10 t: a few mm), which rings the wire (measured: 1.4x the static tension).
        """
        t, x, u = st.stepper.get_state()
        need = x[self._line_b] + self.params.holding_pressure(max(tension, 0.0))
        if need > x[self._line_a]:
            x[self._line_a] = need
            st.stepper.set_state((t, x, u))
            st.driver.p_a = st.driver.now_a = need
        st.charged = True

    def _native_state(self, unit: NativeUnit) -> WinchHydraulicsState:
        p = self.params
        return WinchHydraulicsState(unit.stepper, ValveDriver(p.valve(), p.fluid.tank_pressure), native=unit)

    def make_state(self, inputs: WinchInputs | None = None) -> WinchHydraulicsState:
        p = self.params
        unit = self._native_unit()
        if unit is not None:
            if unit.start_state() != list(self.compiled.x0):
                raise RuntimeError(f"{self.compiled.name}: the C start state {unit.start_state()} differs from the "
                                   f"graph's {list(self.compiled.x0)} (csrc/winch_unit.c start_state)")
            st = self._native_state(unit)
            i = inputs or WinchInputs()
            self._publish_c(st.outputs, unit.start([getattr(i, n) for n in C_LAYOUT.inputs]))
            return st
        st = WinchHydraulicsState(self._stepper(), ValveDriver(p.valve(), p.fluid.tank_pressure))
        st.driver.p_a = st.driver.p_b = p.line_pressure0
        u = self._graph_inputs((inputs or WinchInputs()).wire_tension, (0.0, 0.0), 1.0)
        st.stepper.set_state((0.0, self.compiled.x0, u))
        self._update_outputs(st, st.stepper.outputs(u).tolist(), u, 0.0)
        return st

    def _stepper(self) -> Stepper | NativeStepper:
        return self.params.stepper(self.compiled, self.kernel_notes)  # type: ignore[return-value]

    def _graph_inputs(self, tension: float, spool: tuple[float, float], brake: float) -> list[float]:
        i_t, i_s, i_so, i_b = self._u_slots
        u = [0.0] * self._n_u
        u[i_t] = tension
        u[i_s], u[i_so] = spool
        u[i_b] = brake
        return u

    def step(self, st: WinchHydraulicsState, inp: WinchInputs, dt: float) -> WinchOutputs:
        """Advance by dt with the inputs held; returns the outputs at the end of the step."""
        return self.step_values(st, inp.wire_speed_ref, inp.wire_tension, dt)

    def step_values(self, st: WinchHydraulicsState, wire_speed_ref: float, wire_tension: float,
                    dt: float) -> WinchOutputs:
        """:meth:`step` with the inputs as arguments, for the FMU's step loop."""
        native = st.native
        if native is not None:  # the whole step in one C call
            o = st.outputs
            out = native.step((wire_speed_ref, wire_tension), dt)
            o.__dict__.update(zip(OUTPUT_NAMES, out, strict=True))
            o.cavitation = out[-1] != 0.0
            return o
        p = self.params
        if not st.charged:
            self._charge_line_a(st, wire_tension)
        ref = wire_speed_ref if math.isfinite(wire_speed_ref) else 0.0
        length = st.outputs.wire_length
        # limit switches: no paying in at the shortest length, no paying out at the longest
        if (ref < 0.0 and length <= p.wire_length_min) or (ref > 0.0 and length >= p.wire_length_max):
            ref = 0.0
        demand = abs(ref) > p.speed_deadband
        driver, brake_state = st.driver, st.brake
        if brake_state.engagement > 0.5:
            # held by the brake, line A need not carry the load: the driver's load
            # compensation takes the holding pressure from the tension (the winch's load cell)
            # so paying out starts at the demanded speed, not at the trapped pressure's
            diameter, displacement = self._drum
            driver.p_a = max(driver.p_a, driver.p_b + wire_tension * 0.5 * diameter / displacement)
        brake = brake_state.advance(0.0 if demand else 1.0, dt, p.brake_apply_time, p.brake_release_time)
        # the valve opens once the brake has let go (it would only pressurise a locked motor)
        opening = demand and brake_state.engagement < 0.1
        spool = driver.advance(spool_reference(-ref, p.speed_rated) if opening else 0.0, dt)
        u = self._graph_inputs(wire_tension, spool, brake)
        o = self._update_outputs(st, st.stepper.advance_list(dt, u), u, dt)
        driver.observe(o.motor_p_a, o.motor_p_b, dt)
        return o

    def _update_outputs(self, st: WinchHydraulicsState, y: list[float], u: list[float], dt: float) -> WinchOutputs:
        o, p = st.outputs, self.params
        o.wire_length, o.wire_length_rate, o.drum_speed, pa, pb, pp, q = self._pick_y(y)
        o.motor_p_a, o.motor_p_b = pa, pb
        o.motor_torque = p.motor_displacement * (pa - pb)
        o.pump_pressure = pp
        o.pump_flow = q
        power = pp * q
        o.pump_energy += 0.5 * (o.pump_power + power) * dt
        o.pump_power = power
        o.valve_spool = spool = u[self._u_slots[1]]
        o.brake_engaged = st.brake.engagement
        # pump_set_pressure(p.pump, load_sense_pressure(p_tank, [(spool, pa, pb)])) written out (tested)
        ls_margin, p_max = self._set_point
        o.pump_set_pressure = min(max(0.0, pa if spool > 0.0 else (pb if spool < 0.0 else 0.0)) + ls_margin, p_max)
        o.pressure_min = p_min = min(pp, pa, pb)
        o.pressure_max = max(pp, pa, pb)
        o.cavitation = p_min < p.cavitation_pressure
        return o

    # ------------------------------------------------------------------ FMU state
    def restore(self, data: dict[str, Any]) -> WinchHydraulicsState:
        p = self.params
        if "block" in data:
            return self._restore_native(data)
        st = WinchHydraulicsState(self._stepper(), ValveDriver(p.valve(), p.fluid.tank_pressure),
                                  BrakeState(float(data["brake"])), charged=bool(data["charged"]))
        st.driver.load(data["driver"])
        st.stepper.set_state((float(data["t"]), np.array(data["x"], dtype=float), list(data["u"]),
                              *data.get("h", ())))
        for k in OUTPUT_NAMES:
            setattr(st.outputs, k, data["outputs"][k])
        return st

