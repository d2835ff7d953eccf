"""IdealActuators model: the paper's Fig. 5 level, plain Python.

The paper validated its controller with the hydraulics replaced by modulated effort
sources (MSe) in PID loops, assuming "the capacity and performance was always
sufficient". Here each crane actuator is one such loop on the velocity the multibody
unit measures (``effort = effort0 + kp e + ki integral(e) + kd de/dt``, ``e = ref - v``),
without any force or speed limit, and the winch is an ideal velocity source: the paid-out
length is the integral of the demanded wire speed, whatever the tension.

The integral of a velocity error is a position error, so ``ki`` is a position stiffness
(N/m) and ``kp`` a damping (N.s/m). Default gains for the default 50 t crane (equivalent
masses below) put the loops' natural frequencies at
10 to 45 rad/s, well above the payload pendulum (about 1 rad/s) and below what a 1 ms
co-simulation step with one step of coupling delay tolerates (``kp h / m`` stays below
0.2, the explicit coupling's stability margin with room to spare). Equivalent masses
measured on CraneMultibody's mass matrix at boom 45 deg, jib -60 deg: boom cylinder
1.5e6 kg, jib cylinder 1.6e5 kg, slew 2.4e6 kg.m2; they vary with the attitude as
``1 / (dl/dtheta)^2``. At those gains the static load sags the cylinders by
``F / ki`` (under 6 mm for a 10 t payload) unless ``effort0`` carries it from the start.

The end stops feed an anti-windup: at a stop the integral does not grow further into it.

Actuator bandwidth, optionally: each demanded velocity (slew rate, cylinder velocities,
wire speed) may pass a first-order lag ``tau x' = ref - x`` before its loop, integrated
exactly over the step for the held demand (``x += (1 - exp(-h / tau)) (ref - x)``);
``tau = 0`` (the default) is no lag. A perfect compensator behind such a lag leaves the
residual ``w tau / sqrt(1 + w^2 tau^2)`` of a sinusoid of frequency ``w``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from units.common.crane_geometry import DEFAULT_GEOMETRY

if TYPE_CHECKING:
    from units.bondgraph.graph import BondGraph


@dataclass(frozen=True)
class LoopGains:
    """One PID velocity loop driving an effort source."""

    kp: float
    """Proportional gain on the velocity error (N.s/m or N.m.s/rad)."""
    ki: float
    """Integral gain: a stiffness on the position error (N/m or N.m/rad)."""
    kd: float = 0.0
    """Derivative gain on the (filtered) velocity error rate (kg or kg.m2)."""
    effort0: float = 0.0
    """Effort at the start (N or N.m): the static load, so the crane does not sag at t=0."""
    stroke_range: tuple[float, float] | None = None
    """End stops (m) of the position input for the anti-windup; None: no stops."""

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if not math.isfinite(self.effort0):
            raise ValueError(f"effort0 must be finite, got {self.effort0!r}")


def _default_boom() -> LoopGains:
    return LoopGains(kp=1.0e8, ki=1.0e9, stroke_range=(0.0, DEFAULT_GEOMETRY.boom_cylinder.stroke))


def _default_jib() -> LoopGains:
    return LoopGains(kp=2.0e7, ki=2.0e8, stroke_range=(0.0, DEFAULT_GEOMETRY.jib_cylinder.stroke))


def _default_slew() -> LoopGains:
    return LoopGains(kp=1.0e8, ki=2.0e9)


@dataclass(frozen=True)
class IdealActuatorsParams:
    slew: LoopGains = field(default_factory=_default_slew)
    boom: LoopGains = field(default_factory=_default_boom)
    jib: LoopGains = field(default_factory=_default_jib)
    derivative_filter: float = 0.005
    """Time constant of the first-order filter on the error rate of the D terms (s)."""
    wire_length0: float = 10.0
    """Paid-out wire length at the start (m)."""
    wire_min_length: float = 0.5
    """The winch stops paying in at this length (m)."""
    slew_lag: float = 0.0
    """Time constant of the first-order lag on the demanded slew rate (s); 0: none."""
    boom_lag: float = 0.0
    """Time constant of the lag on the demanded boom cylinder velocity (s); 0: none."""
    jib_lag: float = 0.0
    """Time constant of the lag on the demanded jib cylinder velocity (s); 0: none."""
    wire_lag: float = 0.0
    """Time constant of the lag on the demanded wire speed (s); 0: none."""

    def __post_init__(self) -> None:
        for name in ("slew_lag", "boom_lag", "jib_lag", "wire_lag"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite (s), got {value!r}")
        if not (math.isfinite(self.derivative_filter) and self.derivative_filter > 0.0):
            raise ValueError(f"derivative_filter must be positive, got {self.derivative_filter!r}")
        if not (math.isfinite(self.wire_min_length) and self.wire_min_length > 0.0):
            raise ValueError(f"wire_min_length must be positive, got {self.wire_min_length!r}")
        if not (math.isfinite(self.wire_length0) and self.wire_length0 >= self.wire_min_length):
            raise ValueError(f"wire_length0 must be at least wire_min_length ({self.wire_min_length} m), "
                             f"got {self.wire_length0!r}")


@dataclass
class LoopState:
    integral: float = 0.0
    """Integral of the velocity error (m or rad)."""
    error: float = 0.0
    rate: float = 0.0
    """Filtered rate of the velocity error (m/s2 or rad/s2)."""
    effort: float = 0.0


def loop_step(g: LoopGains, st: LoopState, ref: float, measured: float, dt: float, tau_d: float,
              position: float | None = None) -> float:
    """Advance one loop by dt with its inputs held; returns the effort for the next interval."""
    e = ref - measured
    de = e * dt
    if g.stroke_range is not None and position is not None:
        lo, hi = g.stroke_range
        # anti-windup: at a stop, an error that pushes further into it is not integrated
        if (position <= lo and de < 0.0) or (position >= hi and de > 0.0):
            de = 0.0
    st.integral += de
    if g.kd:
        raw = (e - st.error) / dt
        a = dt / (tau_d + dt)
        st.rate += a * (raw - st.rate)
    st.error = e
    st.effort = g.effort0 + g.kp * e + g.ki * st.integral + g.kd * st.rate
    return st.effort


@dataclass
class IdealActuatorsState:
    slew: LoopState = field(default_factory=LoopState)
    boom: LoopState = field(default_factory=LoopState)
    jib: LoopState = field(default_factory=LoopState)
    wire_length: float = 10.0
    wire_length_rate: float = 0.0
    lagged: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    """The demands after their lags: slew rate, boom and jib cylinder velocities, wire speed."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> IdealActuatorsState:
        return cls(slew=LoopState(**data["slew"]), boom=LoopState(**data["boom"]), jib=LoopState(**data["jib"]),
                   wire_length=float(data["wire_length"]), wire_length_rate=float(data["wire_length_rate"]),
                   lagged=[float(x) for x in data.get("lagged", (0.0, 0.0, 0.0, 0.0))])


def lag_step(state: float, demand: float, dt: float, tau: float) -> float:
    """A first-order lag advanced exactly over dt with the demand held (tau 0: the demand)."""
    if tau <= 0.0:
        return demand
    return state + (1.0 - math.exp(-dt / tau)) * (demand - state)


@dataclass
class ActuatorInputs:
    slew_rate_ref: float = 0.0
    boom_cyl_velocity_ref: float = 0.0
    jib_cyl_velocity_ref: float = 0.0
    wire_speed_ref: float = 0.0
    slew_rate: float = 0.0
    boom_cyl_stroke: float = 0.0
    boom_cyl_velocity: float = 0.0
    jib_cyl_stroke: float = 0.0
    jib_cyl_velocity: float = 0.0
    wire_tension: float = 0.0


class IdealActuatorsModel:
    """Three PID-driven effort sources and an ideal winch."""

    def __init__(self, params: IdealActuatorsParams | None = None) -> None:
        self.params = params or IdealActuatorsParams()

    def make_state(self) -> IdealActuatorsState:
        p = self.params
        st = IdealActuatorsState(wire_length=p.wire_length0)
        st.slew.effort, st.boom.effort, st.jib.effort = p.slew.effort0, p.boom.effort0, p.jib.effort0
        return st

    def step(self, st: IdealActuatorsState, inp: ActuatorInputs, dt: float) -> None:
        """Advance by dt with the inputs held over the step."""
        p = self.params
        tau = p.derivative_filter
        lagged = st.lagged
        # The lag's state is the demand at the end of the step: the loops follow it from there.
        slew_ref = lagged[0] = lag_step(lagged[0], inp.slew_rate_ref, dt, p.slew_lag)
        boom_ref = lagged[1] = lag_step(lagged[1], inp.boom_cyl_velocity_ref, dt, p.boom_lag)
        jib_ref = lagged[2] = lag_step(lagged[2], inp.jib_cyl_velocity_ref, dt, p.jib_lag)
        loop_step(p.slew, st.slew, slew_ref, inp.slew_rate, dt, tau)
        loop_step(p.boom, st.boom, boom_ref, inp.boom_cyl_velocity, dt, tau, inp.boom_cyl_stroke)
        loop_step(p.jib, st.jib, jib_ref, inp.jib_cyl_velocity, dt, tau, inp.jib_cyl_stroke)
        # The ideal winch pays out exactly the (lagged) demanded speed; it stops at its shortest length.
        if p.wire_lag > 0.0:
            # the paid-out length integrates the lag's output exactly over the step
            x0, a = lagged[3], math.exp(-dt / p.wire_lag)
            lagged[3] = inp.wire_speed_ref + (x0 - inp.wire_speed_ref) * a
            speed = inp.wire_speed_ref + (x0 - inp.wire_speed_ref) * p.wire_lag * (1.0 - a) / dt
        else:
            lagged[3] = speed = inp.wire_speed_ref
        length = st.wire_length + speed * dt
        if length <= p.wire_min_length:
            length, speed = p.wire_min_length, 0.0
        st.wire_length, st.wire_length_rate = length, speed


def bond_graph() -> BondGraph:
    """The unit as the paper's Fig. 5 draws it: an MSe in a PID loop on each crane port, the
    winch an MSf (ideal velocity source) on the wire port. For drawing (``to_dot``); the
    loops' laws are :func:`loop_step`, not bond graph code."""
    from units.bondgraph.elements import EffortPort, FlowPort, MSe, MSf
    from units.bondgraph.graph import BondGraph

    g = BondGraph("IdealActuators", "effort sources in PID velocity loops, ideal winch (paper Fig. 5)")
    for port, ref, flow, effort in (("slew", "slew.rate_ref", "slew.rate", "slew.torque"),
                                    ("boom_cyl", "boom_cyl.velocity_ref", "boom_cyl.velocity", "boom_cyl.force"),
                                    ("jib_cyl", "jib_cyl.velocity_ref", "jib_cyl.velocity", "jib_cyl.force")):
        g.add(MSe(f"{port}.pid", signals=(ref, flow)), FlowPort(port, input=flow, output=effort))
        g.connect(f"{port}.pid", port, f"{port}_power")
    g.add(MSf("winch", signals="wire.speed_ref"), EffortPort("wire", input="wire.tension", output="wire.length_rate"))
    g.connect("winch", "wire", "wire_power")
    return g
