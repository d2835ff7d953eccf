"""CraneController model: the paper's section 3.1 as a sampled controller, plain Python.

Split like MuJoCo's ``MjModel`` / ``MjData``: :class:`ControllerParams` (frozen) and the
:class:`CraneControllerModel` built from them are fixed for a run; :class:`ControllerState`
holds what changes. The FMU slave (``cranesim_crane_controller.py``) has input variables
named like :class:`ControllerInputs`' attributes and passes itself as the inputs, calls
:meth:`CraneControllerModel.sample` once per sample period and copies
:class:`ControllerOutputs` to its output variables (held between samples).

One sample builds a tip velocity in the ship frame and turns it into actuator demands:

``v_tip = v_operator + w_crane * v_ahc_crane * e_z + w_antisway * v_antisway``

* ``v_operator``: the joystick (``cmd.vx, cmd.vy, cmd.vz``), its changes limited to
  ``cmd_max_acc`` so a joystick step does not hit the crane (and the payload) as a jerk.
* Heave compensation by crane (eq. 5): ``v_ahc_crane = -v_heave + k (z_ref - z_tip)``.
  ``v_heave`` is the tip's heave rate and ``z_tip`` its height, estimated from the MRU: its
  heave, plus the tip height the joint angles give, plus (``ahc_lever_arm``) the lever-arm
  term, what the MRU's roll and pitch raise the tip by against the MRU's own point,
  ``rise(r_tip) - rise(r_mru)`` (:func:`units.common.crane_geometry.point_rise`, exact in the
  angles; yaw does not move a point vertically) and its rate. So the controller sees the
  motion as the MRU reports it, not the true one. The position term stops the drift an
  integrated velocity error would leave; ``z_ref`` follows the operator's ``cmd.vz``.
* Heave compensation by winch: the winch pays out the heave speed (the crane tip rises
  with the ship, the wire pays out), ``v_wire = v_heave + k (z_load - z_ref)``, with the
  payload height estimated as tip height minus paid-out wire. The drum speed that does it
  is ``omega = 2 v / d`` (the paper's eq. 14; its eq. 6 drops the 2, see docs/physics.md#paper-deviations):
  :func:`drum_speed_for_wire_speed`. ``z_ref`` follows ``cmd.winch_speed`` and ``cmd.vz``.
* Anti-sway (eq. 7, energy dissipation): the tip moves toward the payload in both
  horizontal directions. Eq. (7)'s ``v_max sign(x_load - x_tip)`` chatters where the two
  meet, so this uses the smooth saturation ``v = v_max tanh(k |e| / v_max) e / |e|``:
  the same sign and limit, and for small offsets ``v = k e``, which turns a simple
  pendulum into the damped oscillator ``e'' + k e' + w^2 e = 0``; ``k = 2 zeta w`` with
  ``w = sqrt(g / L)`` of the current wire length. Saturating the vector's magnitude, not
  each axis, keeps the tip heading for the payload. The offset ``e`` is by default the
  hook's, ``L sin(sway)`` from the wire angles, rather than the payload centre's
  (``antisway_measure``): the wire pulls the tip with ``T`` along the wire, so a tip
  velocity along the wire's horizontal direction takes power ``T k L sin^2(sway)`` out of
  *every* swing mode. A box on a hook is a double pendulum, and its rocking mode (about
  1.5 s for the default 10 t box) barely moves its centre: acting on the centre's offset
  leaves that mode undamped, and on a 5 m wire the swing from 45 deg is still above 1 deg
  after 2.5 periods, where the wire angle gets it there in 1.65 periods (on a 10 m wire
  both take 1.25; ``benchmarks/control_closed_loop.py``).
  Wire-length modulation on top (the paper's second part). The paper's rule, shorten
  while the payload swings out and lengthen while it swings in (``v_wire = -k_w e.e' / L``),
  is odd in the velocity, so a pendulum under it stays time-reversible: it makes the
  length a function of the swing's position, which does no net work over a cycle
  (``test_control_model`` shows the amplitude unchanged to 1e-8 after 60 s). What takes
  energy out is the phase the winch work ``-T dL`` needs: pay out while the tension is
  above its mean (near the bottom of the swing, where ``m v^2 / L`` adds to it) and pay
  in while it is below (near the ends), the reverse of pumping a playground swing. The
  default law is that one, ``v_wire = k_w w (|e'|^2 / w^2 - |e|^2) / L`` (zero on average
  over a cycle, smoothly saturated); ``antisway_wire_law = 0`` selects the paper's rule.
  A slow return term brings the wire back to the length the operator set.

Modes switch without a jump in the commands: each of the three functions (crane AHC,
winch AHC, anti-sway) has a weight that moves between 0 and 1 along a smoothstep over
its transition time, and the position references of the AHC feedback integrate the
motion the *blended* command intends, so the feedback corrects only real errors. A mode
that is on at the first sample blends in the same way: the crane starts still.

Signs: ``wire.speed_ref`` and ``cmd.winch_speed`` are positive when paying out (lowering
the payload). Positions are world frame (as CraneMultibody gives them), velocities and
commands ship frame; their horizontal axes differ by the ship's yaw, which this takes as
zero (an error of the order of the yaw angle, a few hundredths of a radian at sea).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from units.common.crane_geometry import DEFAULT_GEOMETRY, CraneGeometry, point_rise
from units.control.kinematics import KinematicLimits, TipKinematics

AHC_OFF, AHC_CRANE, AHC_WINCH = 0, 1, 2
SWAY_BY_WIRE_ANGLE, SWAY_BY_PAYLOAD_POSITION = 0, 1
WIRE_LAW_PAPER, WIRE_LAW_TENSION_PHASED = 0, 1

INPUT_NAMES = (
    "cmd_vx", "cmd_vy", "cmd_vz", "cmd_winch_speed", "mode_ahc", "mode_antisway",
    "slew_angle", "boom_angle", "jib_angle", "boom_cyl_stroke", "jib_cyl_stroke",
    "tip_x", "tip_y", "tip_vx", "tip_vy", "load_x", "load_y", "load_vx", "load_vy", "sway_x", "sway_y",
    "wire_length", "mru_heave", "mru_heave_rate", "mru_roll", "mru_roll_rate", "mru_pitch", "mru_pitch_rate",
)
OUTPUT_NAMES = ("slew_rate_ref", "boom_cyl_velocity_ref", "jib_cyl_velocity_ref", "wire_speed_ref")


def drum_speed_for_wire_speed(wire_speed: float, drum_diameter: float) -> float:
    """Drum speed (rad/s) that pays out ``wire_speed`` (m/s): eq. (14), ``omega = 2 v / d``."""
    return 2.0 * wire_speed / drum_diameter


def smoothstep(r: float) -> float:
    """C1 ramp from 0 to 1 over r in [0, 1]: zero slope at both ends, so no kink either."""
    if r <= 0.0:
        return 0.0
    if r >= 1.0:
        return 1.0
    return r * r * (3.0 - 2.0 * r)


@dataclass(frozen=True)
class ControllerParams:
    """Everything fixed for a run (SI units)."""

    geometry: CraneGeometry = field(default_factory=lambda: DEFAULT_GEOMETRY)
    limits: KinematicLimits = field(default_factory=KinematicLimits)
    sample_time: float = 0.01
    """Controller sample period (s)."""
    cmd_max_acc: float = 1.0
    """Largest change rate of the joystick tip velocity and winch speed (m/s2); 0: none."""
    winch_max_speed: float = 2.0
    """Largest wire speed demanded (m/s): the winch's rated line speed."""
    drum_diameter: float = 1.2
    """Winch drum diameter (m), for the drum speed of eq. (14)."""
    ahc_crane_gain: float = 0.5
    """Tip-height feedback of heave compensation by crane (1/s)."""
    ahc_winch_gain: float = 0.5
    """Payload-height feedback of heave compensation by winch (1/s)."""
    ahc_transition_time: float = 2.0
    """Time a heave compensation mode takes to blend in or out (s); 0: at once."""
    ahc_lever_arm: bool = True
    """Add the tip's rise through the MRU's roll and pitch to the MRU's heave (the lever arm)."""
    mru_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Ship-frame point whose heave the MRU reports (the ship's ``mru.x``, ``mru.y``, ``mru.z``), m."""
    antisway_vmax: float = 1.5
    """Largest tip speed anti-sway demands (m/s): eq. (7)'s v_max."""
    antisway_damping_ratio: float = 1.5
    """Damping ratio the small-swing anti-sway law gives the pendulum."""
    antisway_measure: int = SWAY_BY_WIRE_ANGLE
    """What the offset ``e`` is: 0 the hook's offset from the tip by the wire angles
    (``L sin(sway)``), 1 the payload centre's horizontal offset from the tip (eq. 7 literally)."""
    antisway_length_offset: float = 0.75
    """Added to the wire length for the pendulum's length: tip sheave to payload centre (m)."""
    antisway_wire_law: int = WIRE_LAW_TENSION_PHASED
    """Wire-length modulation: 0 the paper's rule (shorten swinging out, lengthen swinging in),
    1 tension-phased (lengthen around the bottom of the swing, shorten around its ends)."""
    antisway_wire_gain: float = 0.5
    """Wire-length modulation gain k_w (1); 0 switches the modulation off."""
    antisway_wire_vmax: float = 0.5
    """Largest wire speed of the modulation (m/s)."""
    antisway_wire_return_time: float = 10.0
    """Time constant that returns the modulation's net pay-out to zero (s)."""
    antisway_transition_time: float = 0.5
    """Time anti-sway takes to blend in or out (s); 0: at once."""
    gravity: float = 9.81
    min_wire_length: float = 0.5
    """Shortest wire length assumed for the pendulum frequency (m)."""

    def __post_init__(self) -> None:
        positive = ("sample_time", "winch_max_speed", "drum_diameter", "antisway_vmax", "antisway_wire_vmax",
                    "antisway_wire_return_time", "gravity", "min_wire_length")
        nonnegative = ("cmd_max_acc", "ahc_crane_gain", "ahc_winch_gain", "ahc_transition_time",
                       "antisway_damping_ratio", "antisway_length_offset", "antisway_wire_gain",
                       "antisway_transition_time")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in nonnegative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if self.antisway_measure not in (SWAY_BY_WIRE_ANGLE, SWAY_BY_PAYLOAD_POSITION):
            raise ValueError(f"antisway_measure must be 0 or 1, got {self.antisway_measure!r}")
        if self.antisway_wire_law not in (WIRE_LAW_PAPER, WIRE_LAW_TENSION_PHASED):
            raise ValueError(f"antisway_wire_law must be 0 or 1, got {self.antisway_wire_law!r}")


class ControllerInputs:
    """One sample's inputs (the FMU slave copies its input variables here)."""

    __slots__ = INPUT_NAMES

    def __init__(self, **values: float) -> None:
        for name in INPUT_NAMES:
            setattr(self, name, 0.0)
        self.mode_ahc = AHC_OFF
        self.mode_antisway = False
        self.wire_length = 10.0
        for name, value in values.items():
            setattr(self, name, value)


@dataclass
class ControllerOutputs:
    slew_rate_ref: float = 0.0
    boom_cyl_velocity_ref: float = 0.0
    jib_cyl_velocity_ref: float = 0.0
    wire_speed_ref: float = 0.0


@dataclass
class ControllerState:
    """Everything that changes; JSON-serialisable through :meth:`to_dict`."""

    samples: int = 0
    v_operator: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    winch_operator: float = 0.0
    ramp_crane: float = 0.0
    ramp_winch: float = 0.0
    ramp_antisway: float = 0.0
    z_ref_crane: float = 0.0
    """Tip heave reference of crane AHC (m, MRU heave + tip height in the ship frame)."""
    z_ref_winch: float = 0.0
    """Payload heave reference of winch AHC (m, the same estimate minus the wire length)."""
    rate_ref_crane: float = 0.0
    """Rate the crane reference moves at during the coming sample period (m/s)."""
    rate_ref_winch: float = 0.0
    wire_offset: float = 0.0
    """Net wire paid out by the anti-sway modulation (m)."""
    wire_modulation: float = 0.0
    """Wire speed of the modulation during the coming sample period (m/s)."""
    outputs: ControllerOutputs = field(default_factory=ControllerOutputs)
    v_tip: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Tip velocity demanded at the last sample (ship frame, m/s)."""
    drum_speed_ref: float = 0.0
    """Drum speed of the demanded wire speed, eq. (14) (rad/s)."""
    sigma_min: float = 0.0
    damping: float = 0.0
    rate_scale: float = 1.0
    clamped: list[bool] = field(default_factory=lambda: [False, False, False])

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ControllerState:
        values = dict(data)
        values["outputs"] = ControllerOutputs(**values.get("outputs", {}))
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in known})


def _ramp(r: float, on: bool, dt: float, duration: float) -> float:
    if duration <= 0.0:
        return 1.0 if on else 0.0
    r = r + dt / duration if on else r - dt / duration
    return 0.0 if r < 0.0 else (1.0 if r > 1.0 else r)


class CraneControllerModel:
    """Tip-velocity control, heave compensation by crane or winch, anti-sway."""

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params or ControllerParams()
        self.kinematics = TipKinematics(self.params.geometry, self.params.limits)
        g = self.params.geometry
        self._base = tuple(float(c) for c in g.base_position)
        self._base_z = float(g.base_position[2])
        self._pedestal, self._l2, self._l3 = g.pedestal_height, g.boom_length, g.jib_length

    def make_state(self) -> ControllerState:
        return ControllerState()

    # ------------------------------------------------------------------ pieces
    def _tip_height(self, t2: float, t3: float) -> float:
        # CraneGeometry.tip_position()[2], term for term (same rounding), without its array
        return self._pedestal + self._l2 * math.sin(t2) + self._l3 * math.sin(t2 + t3)

    def tip_heave(self, inp: ControllerInputs) -> float:
        """Tip height estimate: MRU heave plus the tip's height in the ship frame, plus the lever
        arm with ``ahc_lever_arm`` (m)."""
        t1, t2, t3 = float(inp.slew_angle), float(inp.boom_angle), float(inp.jib_angle)
        return self._tip_motion(inp, t1, t2, t3)[0] + self._base_z + self._tip_height(t2, t3)

    def lever_arm(self, inp: ControllerInputs, t1: float, t2: float, t3: float) -> tuple[float, float]:
        """What the MRU's roll and pitch raise the tip by against the MRU's point, and its rate (m, m/s)."""
        roll, roll_rate = float(inp.mru_roll), float(inp.mru_roll_rate)
        pitch, pitch_rate = float(inp.mru_pitch), float(inp.mru_pitch_rate)
        reach = self._l2 * math.cos(t2) + self._l3 * math.cos(t2 + t3)
        bx, by, bz = self._base
        tip = (bx + math.cos(t1) * reach, by + math.sin(t1) * reach, bz + self._tip_height(t2, t3))
        rise, rate = point_rise(tip, roll, pitch, roll_rate, pitch_rate)
        mru = self.params.mru_position
        if mru != (0.0, 0.0, 0.0):
            rise0, rate0 = point_rise(mru, roll, pitch, roll_rate, pitch_rate)
            rise, rate = rise - rise0, rate - rate0
        return rise, rate

    def _tip_motion(self, inp: ControllerInputs, t1: float, t2: float, t3: float) -> tuple[float, float]:
        """The tip's heave and heave rate from the MRU (m, m/s; its height in the ship frame apart)."""
        heave, rate = float(inp.mru_heave), float(inp.mru_heave_rate)
        if self.params.ahc_lever_arm:
            rise, rise_rate = self.lever_arm(inp, t1, t2, t3)
            heave, rate = heave + rise, rate + rise_rate
        return heave, rate

    def sway_offset(self, inp: ControllerInputs) -> tuple[float, float]:
        """Horizontal offset of the swinging payload from the tip, ``e`` (m)."""
        if self.params.antisway_measure == SWAY_BY_PAYLOAD_POSITION:
            return inp.load_x - inp.tip_x, inp.load_y - inp.tip_y
        length = max(float(inp.wire_length), self.params.min_wire_length)
        return length * math.sin(inp.sway_x), length * math.sin(inp.sway_y)

    def antisway_tip_velocity(self, inp: ControllerInputs) -> tuple[float, float]:
        """Horizontal tip velocity toward the payload (m/s): eq. (7), smoothly saturated."""
        return self._antisway_tip_velocity(inp, *self.sway_offset(inp))

    def _antisway_tip_velocity(self, inp: ControllerInputs, ex: float, ey: float) -> tuple[float, float]:
        p = self.params
        dist = math.hypot(ex, ey)
        if dist < 1e-12:
            return 0.0, 0.0
        omega = math.sqrt(p.gravity / (max(inp.wire_length, p.min_wire_length) + p.antisway_length_offset))
        k = 2.0 * p.antisway_damping_ratio * omega
        speed = p.antisway_vmax * math.tanh(k * dist / p.antisway_vmax)
        return speed * ex / dist, speed * ey / dist

    def antisway_wire_speed(self, inp: ControllerInputs) -> float:
        """Wire-length modulation (m/s, paying out positive), smoothly saturated.

        ``e'`` is the payload's horizontal velocity relative to the tip, which moves in phase
        with the hook in the pendulum mode. Paper's rule: ``-k_w (e . e') / L``. Tension-phased:
        ``k_w w (|e'|^2 / w^2 - |e|^2) / L``, positive near the bottom of the swing, where the
        tension is highest, negative near its ends.
        """
        return self._antisway_wire_speed(inp, *self.sway_offset(inp))

    def _antisway_wire_speed(self, inp: ControllerInputs, ex: float, ey: float) -> float:
        p = self.params
        if p.antisway_wire_gain == 0.0:
            return 0.0
        dex, dey = inp.load_vx - inp.tip_vx, inp.load_vy - inp.tip_vy
        length = max(inp.wire_length, p.min_wire_length) + p.antisway_length_offset
        if p.antisway_wire_law == WIRE_LAW_PAPER:
            u = -p.antisway_wire_gain * (ex * dex + ey * dey) / length
        else:
            w2 = p.gravity / length
            u = p.antisway_wire_gain * math.sqrt(w2) * ((dex * dex + dey * dey) / w2 - ex * ex - ey * ey) / length
        return p.antisway_wire_vmax * math.tanh(u / p.antisway_wire_vmax)

    # ------------------------------------------------------------------ sample
    def sample(self, state: ControllerState, inp: ControllerInputs, dt: float) -> ControllerOutputs:
        """One controller sample; ``dt`` is the time since the previous sample (s).

        ``inp``: a :class:`ControllerInputs` or any object with its attributes (the FMU slave
        passes itself, which saves copying 24 values per sample).
        """
        p = self.params
        first = state.samples == 0
        mode = int(inp.mode_ahc)
        crane_on, winch_on, antisway_on = mode == AHC_CRANE, mode == AHC_WINCH, bool(inp.mode_antisway)

        # References move with what the previous sample intended over the elapsed interval.
        if not first:
            state.z_ref_crane += dt * state.rate_ref_crane
            state.z_ref_winch += dt * state.rate_ref_winch
            state.wire_offset += dt * state.wire_modulation

        # A mode on from the start blends in too: the crane starts still, as from a switch.
        ramp_crane = state.ramp_crane = _ramp(state.ramp_crane, crane_on, dt, p.ahc_transition_time)
        ramp_winch = state.ramp_winch = _ramp(state.ramp_winch, winch_on, dt, p.ahc_transition_time)
        state.ramp_antisway = _ramp(state.ramp_antisway, antisway_on, dt, p.antisway_transition_time)
        w_crane, w_winch = smoothstep(ramp_crane), smoothstep(ramp_winch)
        w_antisway = smoothstep(state.ramp_antisway)

        # A joystick step would jerk the crane and set the payload swinging: limit its rate.
        tx, ty, tz = float(inp.cmd_vx), float(inp.cmd_vy), float(inp.cmd_vz)
        if p.cmd_max_acc > 0.0:
            # from rest at the first sample too: the crane starts still
            step = p.cmd_max_acc * dt
            v0, v1, v2 = state.v_operator
            d0, d1, d2 = tx - v0, ty - v1, tz - v2
            norm = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
            factor = 1.0 if norm <= step else step / norm
            v0, v1, v2 = v0 + factor * d0, v1 + factor * d1, v2 + factor * d2
            dw = float(inp.cmd_winch_speed) - state.winch_operator
            winch_op = state.winch_operator + max(-step, min(step, dw))
        else:
            v0, v1, v2 = tx, ty, tz
            winch_op = float(inp.cmd_winch_speed)
        state.v_operator = [v0, v1, v2]
        state.winch_operator = winch_op

        # Heave as the controller can know it: the MRU plus the crane's own joint angles.
        t1, t2, t3 = float(inp.slew_angle), float(inp.boom_angle), float(inp.jib_angle)
        heave, v_heave = self._tip_motion(inp, t1, t2, t3)
        z_tip = heave + self._base_z + self._tip_height(t2, t3)
        z_load = z_tip - float(inp.wire_length)
        if first or ramp_crane == 0.0:
            state.z_ref_crane = z_tip
        if first or ramp_winch == 0.0:
            state.z_ref_winch = z_load

        v_ahc_crane = w_crane * (-v_heave + p.ahc_crane_gain * (state.z_ref_crane - z_tip))
        v_ahc_winch = w_winch * (v_heave + p.ahc_winch_gain * (z_load - state.z_ref_winch))

        # The return term acts whether anti-sway is on or not, so switching it off mid-swing
        # does not leave the operator's wire length changed.
        if w_antisway > 0.0:
            ex, ey = self.sway_offset(inp)
            vx_as, vy_as = self._antisway_tip_velocity(inp, ex, ey)
            wire_as = w_antisway * self._antisway_wire_speed(inp, ex, ey)
        else:
            vx_as = vy_as = wire_as = 0.0
        wire_as -= state.wire_offset / p.antisway_wire_return_time

        vt0, vt1, vt2 = v0 + w_antisway * vx_as, v1 + w_antisway * vy_as, v2 + v_ahc_crane
        r0, r1, r2, s_min, lam, clamped, scale, arm_b, arm_j = self.kinematics.solve(
            t1, t2, t3, vt0, vt1, vt2, (float(inp.boom_cyl_stroke), float(inp.jib_cyl_stroke)))

        wire_speed = winch_op + v_ahc_winch + wire_as
        wire_speed = max(-p.winch_max_speed, min(p.winch_max_speed, wire_speed))

        # What the blended commands intend the tip and payload heave to do next period.
        state.rate_ref_crane = v2 + (1.0 - w_crane) * v_heave
        state.rate_ref_winch = v2 + (1.0 - w_crane - w_winch) * v_heave - winch_op - wire_as
        state.wire_modulation = wire_as

        out = state.outputs
        out.slew_rate_ref = r0
        out.boom_cyl_velocity_ref = arm_b * r1
        out.jib_cyl_velocity_ref = arm_j * r2
        out.wire_speed_ref = wire_speed
        state.v_tip = [vt0, vt1, vt2]
        state.drum_speed_ref = drum_speed_for_wire_speed(wire_speed, p.drum_diameter)
        state.sigma_min = s_min
        state.damping = lam
        state.rate_scale = scale
        state.clamped = list(clamped)
        state.samples += 1
        return out
