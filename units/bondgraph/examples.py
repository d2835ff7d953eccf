"""Reference graphs: textbook checks, the paper's winch chain (Fig. 8(b)), a hydraulic benchmark.

Parameter defaults follow ``docs/physics.md#reference-crane``; values it does not fix
(drum inertia, gear ratio, motor displacement, the benchmark's loads) are stated where
they are chosen, with the reason.
"""

from __future__ import annotations

import math

from units.bondgraph.elements import (
    GY,
    TF,
    C,
    EffortPort,
    EffortSensor,
    FlowPort,
    FlowSensor,
    I,
    Junction0,
    Junction1,
    MSe,
    MSf,
    R,
    Se,
)
from units.bondgraph.graph import BondGraph
from units.bondgraph.laws import (
    hydraulic_stiffness,
    linear,
    relief_valve,
    spool_orifice,
    tension_only_spring,
    wire_damper,
    wire_spring,
)

G = 9.81
# Absolute integration tolerances of states, in their own units. The Stepper's generic
# 1e-9 would ask for milli-pascal accuracy of a pressure near tank pressure and make the
# integrator crawl (measured: 3x more steps on the hydraulic benchmark).
P_ATOL = 10.0  # Pa (1e-4 bar)
V_ATOL = 1e-6  # m/s or rad/s: a momentum's atol is mass * V_ATOL
X_ATOL = 1e-7  # m or rad


def mass_spring_damper(m: float = 2.0, k: float = 200.0, c: float = 2.0, x0: float = 0.1,
                       v0: float = 0.0) -> BondGraph:
    """Mass on a spring and damper, forced by the input ``force``; outputs ``position`` and ``velocity``."""
    g = BondGraph("MassSpringDamper", "m x'' + c x' + k x = force")
    g.add(MSe("force", "force"), Junction1("v"), I("mass", m=m, x0=m * v0), C("spring", c=1.0 / k, x0=x0),
          R("damper", r=c), FlowSensor("velocity"), FlowSensor("position", integrate=True, x0=x0))
    g.connect("force", "v")
    for name in ("mass", "spring", "damper", "velocity", "position"):
        g.connect("v", name)
    return g


def series_rlc(resistance: float = 10.0, inductance: float = 0.5, capacitance: float = 1e-3) -> BondGraph:
    """Voltage source ``voltage`` driving R, L and C in series; outputs ``current`` and ``v_c``."""
    g = BondGraph("SeriesRLC", "L q'' + R q' + q / C = voltage")
    g.add(MSe("source", "voltage"), Junction1("loop"), R("R", r=resistance), I("L", m=inductance),
          Junction0("node_c"), C("C", c=capacitance), EffortSensor("v_c"), FlowSensor("current"))
    g.connect("source", "loop")
    g.connect("loop", "R")
    g.connect("loop", "L")
    g.connect("loop", "current")
    g.connect("loop", "node_c")
    g.connect("node_c", "C")
    g.connect("node_c", "v_c")
    return g


def tf_gy_chain(r_tf: float = 2.5, r_gy: float = 0.4, drive: str = "effort") -> BondGraph:
    """Port A -> TF -> GY -> port B, both ends ports of the same kind (``effort`` or ``flow``).

    Inputs ``a.in``, ``b.in``; outputs ``a.out``, ``b.out``. With effort ports the TF gets
    its effort from port A (it computes e2), with flow ports it gets its flow (computes
    e1): between them both causalities of TF and GY are exercised.
    """
    port = EffortPort if drive == "effort" else FlowPort
    g = BondGraph(f"TFGYChain_{drive}")
    g.add(port("A", input="a.in", output="a.out"), TF("tf", r=r_tf), GY("gy", r=r_gy),
          port("B", input="b.in", output="b.out"))
    g.chain("A", "tf", "gy", "B", names=["bond_a", "bond_mid", "bond_b"])
    return g


# ----------------------------------------------------------------------------- winch (Fig. 8(b))
WINCH_DEFAULTS = dict(
    drum_diameter=1.2,  # m, docs/physics.md#reference-crane
    ea=1.1e8,  # N, docs/physics.md#reference-crane (E 100 GPa, 60 % metallic area of a 48 mm wire)
    damping_ratio=0.05,  # docs/physics.md#reference-crane
    load_mass=10_000.0,  # kg, docs/physics.md#reference-crane default payload
    wire_length=50.0,  # m paid out
    # Gear and motor "sized for 2 m/s line speed" (docs/physics.md#reference-crane): drum 3.33 rad/s at 2 m/s;
    # a motor rated ~1600 rpm gives n = 50. Displacement for the 50 t SWL at 300 bar on
    # the first layer: T_motor = 50e3 * 9.81 * 0.6 / 50 = 5.9 kNm -> D = 1.23 L/rev.
    gear_ratio=50.0,
    motor_displacement=1.23e-3,  # m^3/rev
    # Drum shell (2 t at r 0.6 m, ~360 kg m^2) plus motor and gear reflected (0.05 kg m^2 * n^2).
    drum_inertia=500.0,  # kg m^2 at the drum shaft
    line_volume=10e-3,  # m^3, oil between valve and motor (flow drive only)
    bulk_modulus=1.0e9,  # Pa, docs/physics.md#reference-crane (hoses included)
)


def winch_chain(drive: str = "pressure", variable_length: bool = True, **params: float) -> BondGraph:
    """The paper's Fig. 8(b): motor TF, gear TF, drum I, drum TF, wire C and R, load I, gravity Se.

    Positive velocities hoist (the line end and the load move up); the wire stretch is
    ``q = x_line - x_load`` and tension only. ``drive``:

    * ``"pressure"``: MSe on the motor with input ``motor.dp`` (Pa), as the paper's motor
      port; output ``motor.flow``;
    * ``"flow"``: MSf with input ``motor.flow`` (m^3/s) into a compressible line volume
      (the paper's "ControlVolume": without it a flow source would put the drum
      inertia in derivative causality); output ``motor.dp``. Flow 0 = valve closed, drum held.

    ``variable_length``: wire stiffness ``EA/L`` and damping follow the paid-out length
    ``L = L0 - integral(v_line)`` (output ``wire.length``); otherwise fixed at ``L0``
    (then the C is not modulated and energy is conserved exactly, for bookkeeping tests).
    Other outputs: ``drum.speed``, ``wire.tension``, ``load.velocity``.
    """
    p = dict(WINCH_DEFAULTS)
    unknown = set(params) - set(p)
    if unknown:
        raise TypeError(f"winch_chain: unknown parameters {sorted(unknown)}; known: {sorted(p)}")
    p.update(params)
    d, n, D = p["drum_diameter"], p["gear_ratio"], p["motor_displacement"]
    m, L0 = p["load_mass"], p["wire_length"]
    k0 = p["ea"] / L0
    g = BondGraph("WinchChain", f"winch motor, gear, drum, wire and {m / 1000:g} t load (paper Fig. 8(b)), "
                                f"{drive} driven")
    if drive == "pressure":
        g.add(MSe("hydraulics", "motor.dp"), Junction1("motor_port"), FlowSensor("motor.flow"))
        g.connect("hydraulics", "motor_port", "hydraulic_power")
        g.connect("motor_port", "motor.flow")
    elif drive == "flow":
        g.add(MSf("valve", "motor.flow"), Junction0("motor_port"),
              C("line_volume", c=p["line_volume"] / p["bulk_modulus"], state="e", atol=P_ATOL),
              EffortSensor("motor.dp"))
        g.connect("valve", "motor_port", "hydraulic_power")
        g.connect("motor_port", "line_volume")
        g.connect("motor_port", "motor.dp")
    else:
        raise ValueError(f"drive must be 'pressure' or 'flow', not {drive!r}")
    g.add(TF("motor", r=2.0 * math.pi / D),  # e1 = (2 pi / D) e2: T = D/(2 pi) p, Q = D/(2 pi) omega
          TF("gear", r=1.0 / n),  # T_motor = T_drum / n, omega_drum = omega_motor / n (eq. 11)
          Junction1("drum_shaft"), I("drum", m=p["drum_inertia"], atol=p["drum_inertia"] * V_ATOL),
          FlowSensor("drum.speed"),
          TF("drum_tf", r=d / 2.0),  # T = d/2 F, v = d/2 omega (eq. 14/15)
          Junction1("line_end"), Junction0("wire_force"), Junction1("wire_stretch"), EffortSensor("wire.tension"),
          Junction1("load_speed"), I("load", m=m, atol=m * V_ATOL), Se("gravity", m * G),
          FlowSensor("load.velocity"))
    if variable_length:
        g.add(C("wire", law=wire_spring(p["ea"]), signals="wire.length"),
              R("wire_damping", effort_law=wire_damper(p["ea"], p["damping_ratio"], m), signals="wire.length"),
              FlowSensor("wire.length", integrate=True, gain=-1.0, x0=L0, atol=X_ATOL))
        g.connect("line_end", "wire.length")
    else:
        c0 = p["damping_ratio"] * 2.0 * math.sqrt(k0 * m)
        g.add(C("wire", law=tension_only_spring(k0)), R("wire_damping", effort_law=linear(c0)))
    g.connect("motor_port", "motor", "motor_in")
    g.connect("motor", "gear", "motor_shaft")
    g.connect("gear", "drum_shaft", "gear_out")
    g.connect("drum_shaft", "drum", "drum_inertia")
    g.connect("drum_shaft", "drum.speed")
    g.connect("drum_shaft", "drum_tf", "drum_torque")
    g.connect("drum_tf", "line_end", "line_pull")
    g.connect("line_end", "wire_force", "wire_top")
    g.connect("wire_force", "wire_stretch", "wire_relative")
    g.connect("wire_stretch", "wire", "wire_elastic")
    g.connect("wire_stretch", "wire_damping", "wire_viscous")
    g.connect("wire_force", "wire.tension")
    g.connect("wire_force", "load_speed", "wire_bottom")
    g.connect("load_speed", "load", "load_inertia")
    g.connect("load_speed", "gravity", "weight")  # bond into gravity: it takes power as the load rises
    g.connect("load_speed", "load.velocity")
    return g


def winch_static(**params: float) -> dict[str, float]:
    """Static values of :func:`winch_chain`: stiffness k, stretch m g / k, holding pressure."""
    p = dict(WINCH_DEFAULTS, **params)
    k = p["ea"] / p["wire_length"]
    weight = p["load_mass"] * G
    torque_motor = weight * p["drum_diameter"] / 2.0 / p["gear_ratio"]
    return {"k": k, "stretch": weight / k, "holding_pressure": torque_motor / (p["motor_displacement"] / (2 * math.pi)),
            "damping": p["damping_ratio"] * 2.0 * math.sqrt(k * p["load_mass"])}


# ----------------------------------------------------------------------------- hydraulic benchmark
HYDRAULIC_DEFAULTS = dict(
    beta=1.0e9, rho=870.0, cd=0.61,  # docs/physics.md#reference-crane fluid
    supply_volume=5e-3,  # m^3 pump line "ControlVolume"
    p_relief=350e5, relief_gain=2e-9,  # relief 350 bar, full pump flow at ~+75 bar over cracking
    dead_volume=5e-3,  # m^3 per cylinder side (hoses)
)


def _valve(g: BondGraph, name: str, supply: str, tank: str, a: str, b: str, area: float, rho: float,
           cd: float) -> None:
    """4/3 proportional valve: P->A and B->T open for spool > 0, P->B and A->T for spool < 0."""
    spool = f"{name}.spool"
    for edge, src, dst, sign in (("PA", supply, a, 1.0), ("BT", b, tank, 1.0),
                                 ("PB", supply, b, -1.0), ("AT", a, tank, -1.0)):
        j = f"{name}.{edge}"
        g.add(Junction1(j), R(f"{name}.orifice_{edge}", flow_law=spool_orifice(cd, area, rho, sign=sign,
                                                                                  leak=1e-3), signals=spool))
        g.connect(src, j)
        g.connect(j, f"{name}.orifice_{edge}")
        g.connect(j, dst)


def _cylinder(g: BondGraph, name: str, bore: float, rod: float, stroke: float, mass: float, force: float,
              beta: float, v_dead: float, friction: float) -> None:
    a_a = math.pi * bore ** 2 / 4.0
    a_b = a_a - math.pi * rod ** 2 / 4.0
    x0 = stroke / 2.0
    p_b0 = 20e5
    p_a0 = (force + p_b0 * a_b) / a_a  # force balance at rest
    pos = f"{name}.x"
    g.add(Junction0(f"{name}.A"), Junction0(f"{name}.B"),
          C(f"{name}.chamber_A", law=hydraulic_stiffness(beta, v_dead, a_a), signals=pos, state="e", x0=p_a0,
            atol=P_ATOL),
          C(f"{name}.chamber_B", law=hydraulic_stiffness(beta, v_dead + a_b * stroke, -a_b), signals=pos,
            state="e", x0=p_b0, atol=P_ATOL),
          TF(f"{name}.area_A", r=1.0 / a_a), TF(f"{name}.area_B", r=a_b), Junction1(f"{name}.piston"),
          I(f"{name}.mass", m=mass, atol=mass * V_ATOL), R(f"{name}.friction", r=friction),
          Se(f"{name}.load", force), FlowSensor(pos, integrate=True, x0=x0, atol=X_ATOL))
    g.connect(f"{name}.A", f"{name}.chamber_A")
    g.connect(f"{name}.B", f"{name}.chamber_B")
    g.connect(f"{name}.A", f"{name}.area_A")
    g.connect(f"{name}.area_A", f"{name}.piston")
    g.connect(f"{name}.piston", f"{name}.area_B")
    g.connect(f"{name}.area_B", f"{name}.B")
    for el in ("mass", "friction", "load"):
        g.connect(f"{name}.piston", f"{name}.{el}")
    g.connect(f"{name}.piston", pos)


def hydraulic_bench(**params: float) -> BondGraph:
    """A 12-state crane-like hydraulic circuit for the benchmark and the stiff-integrator tests.

    Pump flow source (input ``pump.flow``) into a supply volume with a relief valve; three
    4/3 proportional valves (inputs ``boom.spool``, ``jib.spool``, ``slew.spool`` in [-1, 1])
    feeding the boom and jib cylinders (docs/physics.md#reference-crane bores/rods/strokes, chambers with
    position-dependent volume) and a slew motor. Loads are illustrative: equivalent masses
    and constant forces at the rods, chosen to give loaded pressures of 100-200 bar.
    States: supply pressure; per cylinder p_A, p_B, momentum, position; slew p_A, p_B, momentum.
    """
    p = dict(HYDRAULIC_DEFAULTS)
    p.update(params)
    beta, rho, cd = p["beta"], p["rho"], p["cd"]
    g = BondGraph("HydraulicBench", "pump, supply volume, relief, 3 valves, 2 cylinders, slew motor")
    g.add(MSf("pump", "pump.flow"), Junction0("supply"),
          C("supply_volume", law=hydraulic_stiffness(beta, p["supply_volume"]), state="e", x0=150e5, atol=P_ATOL),
          R("relief", flow_law=relief_valve(p["p_relief"], p["relief_gain"])), EffortSensor("pump.pressure"),
          Se("tank_pressure", 0.0), Junction0("tank"))
    g.connect("pump", "supply")
    g.connect("supply", "supply_volume")
    g.connect("supply", "relief")
    g.connect("supply", "pump.pressure")
    g.connect("tank", "tank_pressure")
    # Valve areas: rated flow at 10 bar drop sized to ~0.1 m/s (cylinders) / 1 rad/s (slew):
    # A = Q / (Cd sqrt(2 dp / rho)).
    k10 = cd * math.sqrt(2 * 10e5 / rho)
    _cylinder(g, "boom", 0.36, 0.25, 3.0, 20_000.0, 1.2e6, beta, p["dead_volume"], 5e4)
    _valve(g, "boom", "supply", "tank", "boom.A", "boom.B", 0.1 * math.pi * 0.36 ** 2 / 4 / k10, rho, cd)
    _cylinder(g, "jib", 0.32, 0.22, 2.5, 10_000.0, 0.8e6, beta, p["dead_volume"], 3e4)
    _valve(g, "jib", "supply", "tank", "jib.A", "jib.B", 0.1 * math.pi * 0.32 ** 2 / 4 / k10, rho, cd)
    # Slew: motor 0.5 L/rev through a 100:1 ring gear folded into one TF, slew inertia 2e6 kg m^2.
    d_slew = 0.5e-3 / (2 * math.pi) * 100.0  # m^3/rad at the slew axis
    g.add(Junction0("slew.A"), Junction0("slew.B"),
          C("slew.line_A", law=hydraulic_stiffness(beta, 2e-3), state="e", x0=20e5, atol=P_ATOL),
          C("slew.line_B", law=hydraulic_stiffness(beta, 2e-3), state="e", x0=20e5, atol=P_ATOL),
          Junction1("slew.dp"), TF("slew.motor", r=1.0 / d_slew), Junction1("slew.rate"),
          I("slew.inertia", m=2.0e6, atol=2.0e6 * V_ATOL), R("slew.friction", r=2.0e5))
    g.connect("slew.A", "slew.line_A")
    g.connect("slew.B", "slew.line_B")
    g.connect("slew.A", "slew.dp")
    g.connect("slew.dp", "slew.B")
    g.connect("slew.dp", "slew.motor")
    g.connect("slew.motor", "slew.rate")
    g.connect("slew.rate", "slew.inertia")
    g.connect("slew.rate", "slew.friction")
    _valve(g, "slew", "supply", "tank", "slew.A", "slew.B", d_slew * 1.0 / k10, rho, cd)
    return g
