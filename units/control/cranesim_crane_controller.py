"""CraneController FMU slave: a thin FMI layer over :class:`units.control.model.CraneControllerModel`.

The controller is sampled: it computes new demands at multiples of ``sample_time`` (its
FMU step may be that period or a fraction of it) from the inputs at that instant and
holds them until the next sample (zero-order hold). Parameters are read once, in
exit_initialization_mode, into a frozen parameter set.
"""

from __future__ import annotations

import math
import traceback
from typing import Any

from pythonfmu.enums import Fmi2Status

from units.common.fmu_base import CranesimSlave
from units.control.kinematics import KinematicLimits
from units.control.model import (
    INPUT_NAMES,
    OUTPUT_NAMES,
    ControllerParams,
    ControllerState,
    CraneControllerModel,
    smoothstep,
)

_DEFAULTS = ControllerParams()
_LIMITS = KinematicLimits()

# (variable, unit, description); operator inputs first, then crane, winch and MRU signals.
_INPUTS = (
    ("cmd.vx", "m/s", "Joystick tip velocity along ship x (forward)"),
    ("cmd.vy", "m/s", "Joystick tip velocity along ship y (port)"),
    ("cmd.vz", "m/s", "Joystick tip velocity along ship z (up)"),
    ("cmd.winch_speed", "m/s", "Joystick winch speed, positive paying out (lowering)"),
    ("mode.ahc", None, "Heave compensation: 0 off, 1 by crane (eq. 5), 2 by winch (eq. 14)"),
    ("mode.antisway", None, "Anti-sway on (eq. 7, smoothly saturated, plus wire-length modulation)"),
    ("slew.angle", "rad", "Slew angle (joint 1)"),
    ("boom.angle", "rad", "Boom angle above the deck plane (joint 2)"),
    ("jib.angle", "rad", "Jib angle relative to the boom (joint 3)"),
    ("boom_cyl.stroke", "m", "Boom cylinder stroke, 0 fully retracted"),
    ("jib_cyl.stroke", "m", "Jib cylinder stroke, 0 fully retracted"),
    ("tip.x", "m", "Jib tip x (world)"),
    ("tip.y", "m", "Jib tip y (world)"),
    ("tip.vx", "m/s", "Jib tip velocity x (world)"),
    ("tip.vy", "m/s", "Jib tip velocity y (world)"),
    ("load.x", "m", "Payload x (world)"),
    ("load.y", "m", "Payload y (world)"),
    ("load.vx", "m/s", "Payload velocity x (world)"),
    ("load.vy", "m/s", "Payload velocity y (world)"),
    ("sway.x", "rad", "Wire angle from the vertical in the ship's x-z plane"),
    ("sway.y", "rad", "Wire angle from the vertical in the ship's y-z plane"),
    ("wire.length", "m", "Paid-out wire length"),
    ("mru.heave", "m", "Heave as the MRU reports it"),
    ("mru.heave_rate", "m/s", "Heave rate as the MRU reports it"),
    ("mru.roll", "rad", "Roll as the MRU reports it (for the lever arm of heave compensation)"),
    ("mru.roll_rate", "rad/s", "Roll rate as the MRU reports it"),
    ("mru.pitch", "rad", "Pitch as the MRU reports it (for the lever arm of heave compensation)"),
    ("mru.pitch_rate", "rad/s", "Pitch rate as the MRU reports it"),
)
assert tuple(name.replace(".", "_") for name, _, _ in _INPUTS) == INPUT_NAMES

_OUTPUTS = (
    ("slew.rate_ref", "rad/s", "Demanded slew rate"),
    ("boom_cyl.velocity_ref", "m/s", "Demanded boom cylinder velocity, extending positive"),
    ("jib_cyl.velocity_ref", "m/s", "Demanded jib cylinder velocity, extending positive"),
    ("wire.speed_ref", "m/s", "Demanded wire speed, positive paying out"),
)
assert tuple(name.replace(".", "_") for name, _, _ in _OUTPUTS) == OUTPUT_NAMES

# Diagnostics (outputs nothing is wired to, so they can be recorded).
_DIAGNOSTICS = (
    ("tip.vx_ref", "m/s", "Tip velocity demanded at the last sample, ship x"),
    ("tip.vy_ref", "m/s", "Tip velocity demanded at the last sample, ship y"),
    ("tip.vz_ref", "m/s", "Tip velocity demanded at the last sample, ship z"),
    ("winch.drum_speed_ref", "rad/s", "Drum speed of the demanded wire speed, 2 v / d (eq. 14)"),
    ("ahc.weight_crane", "1", "Blend weight of heave compensation by crane (0..1)"),
    ("ahc.weight_winch", "1", "Blend weight of heave compensation by winch (0..1)"),
    ("antisway.weight", "1", "Blend weight of anti-sway (0..1)"),
    ("kinematics.sigma_min", "m/rad", "Smallest singular value of the Jacobian at the last sample"),
    ("kinematics.damping", "m/rad", "Damped least squares damping used at the last sample (0: exact inverse)"),
)

# (variable, params field or (limits field,), unit, description)
_PARAMETERS = (
    ("sample_time", "sample_time", "s", "Controller sample period"),
    ("cmd.max_acc", "cmd_max_acc", "m/s2", "Largest change rate of the joystick tip velocity and winch speed; 0: none"),
    ("winch.max_speed", "winch_max_speed", "m/s", "Largest wire speed demanded (rated line speed)"),
    ("winch.drum_diameter", "drum_diameter", "m", "Winch drum diameter, for the drum speed 2 v / d"),
    ("ahc.crane_gain", "ahc_crane_gain", "1/s", "Tip-height feedback gain of heave compensation by crane"),
    ("ahc.winch_gain", "ahc_winch_gain", "1/s", "Payload-height feedback gain of heave compensation by winch"),
    ("ahc.transition_time", "ahc_transition_time", "s", "Blend time of a heave compensation mode switch; 0: at once"),
    ("antisway.vmax", "antisway_vmax", "m/s", "Largest tip speed of anti-sway (eq. 7's v_max)"),
    ("antisway.damping_ratio", "antisway_damping_ratio", "1",
     "Damping ratio anti-sway gives a small swing (gain 2 zeta sqrt(g / L))"),
    ("antisway.length_offset", "antisway_length_offset", "m",
     "Tip sheave to payload centre beyond the wire length, for the pendulum frequency"),
    ("antisway.wire_gain", "antisway_wire_gain", "1", "Wire-length modulation gain; 0: tip motion only"),
    ("antisway.wire_vmax", "antisway_wire_vmax", "m/s", "Largest wire speed of the modulation"),
    ("antisway.wire_return_time", "antisway_wire_return_time", "s",
     "Time constant returning the modulation's net pay-out to zero"),
    ("antisway.transition_time", "antisway_transition_time", "s", "Blend time of switching anti-sway; 0: at once"),
    ("dls.sigma_threshold", ("sigma_threshold",), "m/rad",
     "Smallest Jacobian singular value below which damped least squares starts"),
    ("dls.damping_max", ("damping_max",), "m/rad", "Damped least squares damping at an exact singularity"),
    ("slew.max_rate", ("slew_max_rate",), "rad/s", "Largest slew rate demanded"),
    ("boom_cyl.max_velocity", ("boom_max_velocity",), "m/s", "Largest boom cylinder velocity demanded"),
    ("jib_cyl.max_velocity", ("jib_max_velocity",), "m/s", "Largest jib cylinder velocity demanded"),
    ("limits.stroke_margin", ("stroke_margin",), "m", "Soft stop inside each cylinder end stop"),
    ("limits.stop_time_constant", ("stop_time_constant",), "s",
     "A cylinder approaches its soft stop no faster than distance / this"),
    ("limits.vertical_weight", ("vertical_weight",), "1",
     "With a joint at a stop: weight of the tip's vertical velocity against each horizontal one"),
)


class CraneController(CranesimSlave):
    description = "Tip-velocity control, heave compensation by crane or winch, anti-sway"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        d = self.declare
        for name, unit, description in _INPUTS:
            if name == "mode.ahc":
                d(name, "input", 0, description=description)
            elif name == "mode.antisway":
                d(name, "input", False, description=description)
            elif name == "wire.length":
                d(name, "input", 10.0, unit=unit, description=description)
            else:
                d(name, "input", 0.0, unit=unit, description=description)
        for name, unit, description in _OUTPUTS + _DIAGNOSTICS:
            d(name, "output", 0.0, unit=unit, description=description)
        for name, source, unit, description in _PARAMETERS:
            default = getattr(_LIMITS, source[0]) if isinstance(source, tuple) else getattr(_DEFAULTS, source)
            d(name, "parameter", default, unit=unit, description=description, minimum=0.0)
        d("antisway.measure", "parameter", _DEFAULTS.antisway_measure, minimum=0, maximum=1,
          description="Swing offset anti-sway acts on: 0 the hook's, from the wire angles sway.x/y "
                      "(collocated with the wire force on the tip: every swing mode loses energy); "
                      "1 the payload centre's, from load.x/y (the paper's eq. 7 literally)")
        d("antisway.wire_law", "parameter", _DEFAULTS.antisway_wire_law, minimum=0, maximum=1,
          description="Wire-length modulation: 1 tension-phased (pay out near the bottom of the swing, pay in "
                      "near its ends: takes energy out); 0 the paper's rule (shorten swinging out, lengthen "
                      "swinging in), which on its own does no net work on a pendulum")
        d("ahc.lever_arm", "parameter", _DEFAULTS.ahc_lever_arm,
          description="Heave compensation takes the tip's rise through the MRU's roll and pitch (the lever arm "
                      "from the MRU's point to the tip) into account; false: the MRU's heave is taken as the tip's")
        for axis, value in zip("xyz", _DEFAULTS.mru_position, strict=True):
            d(f"ahc.mru_{axis}", "parameter", value, unit="m",
              description=f"Ship-frame {axis} of the point whose heave the MRU reports (the ship's mru.{axis})")

        self._model: CraneControllerModel | None = None
        self._state = ControllerState()
        self._next_sample = 0.0
        self._last_sample: float | None = None
        self._start_time = 0.0
        self._error: str | None = None
        self._warned_mode = False

    # ------------------------------------------------------------------ set-up
    def _parameters(self) -> ControllerParams:
        values: dict[str, Any] = {}
        limits: dict[str, Any] = {}
        for name, source, _, _ in _PARAMETERS:
            value = float(getattr(self, name.replace(".", "_")))
            if isinstance(source, tuple):
                limits[source[0]] = value
            else:
                values[source] = value
        return ControllerParams(limits=KinematicLimits(**limits), antisway_measure=int(self.antisway_measure),
                                antisway_wire_law=int(self.antisway_wire_law), ahc_lever_arm=bool(self.ahc_lever_arm),
                                mru_position=(float(self.ahc_mru_x), float(self.ahc_mru_y), float(self.ahc_mru_z)),
                                **values)

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._start_time = float(start_time or 0.0)

    def exit_initialization_mode(self) -> None:
        # An exception here would become fmi2Fatal: report it and fail the first step instead.
        try:
            self._model = CraneControllerModel(self._parameters())
            self._state = self._model.make_state()
            self._next_sample = self._start_time
            self._last_sample = None
            self._error = None
            self._warn_unreachable_antisway_speed()
        except Exception as exc:  # noqa: BLE001
            self._model = None
            self._error = f"CraneController set-up failed: {exc}"
            self.log(f"{self._error}\n{traceback.format_exc()}", Fmi2Status.error)
        self._publish()

    def _warn_unreachable_antisway_speed(self) -> None:
        theta = (float(self.slew_angle), float(self.boom_angle), float(self.jib_angle))
        radial, tangential = self._model.kinematics.horizontal_speed_limits(theta)
        vmax = self._model.params.antisway_vmax
        if vmax > min(radial, tangential):
            self.log(f"antisway.vmax = {vmax:g} m/s is above what the rate limits allow the tip at the start "
                     f"attitude ({radial:.2f} m/s radially, {tangential:.2f} m/s tangentially): anti-sway "
                     f"saturates at those speeds instead", Fmi2Status.warning)

    # ------------------------------------------------------------------ stepping
    def _publish(self) -> None:
        st = self._state
        out = st.outputs
        self.slew_rate_ref = out.slew_rate_ref
        self.boom_cyl_velocity_ref = out.boom_cyl_velocity_ref
        self.jib_cyl_velocity_ref = out.jib_cyl_velocity_ref
        self.wire_speed_ref = out.wire_speed_ref
        self.tip_vx_ref, self.tip_vy_ref, self.tip_vz_ref = st.v_tip
        self.winch_drum_speed_ref = st.drum_speed_ref
        self.ahc_weight_crane = smoothstep(st.ramp_crane)
        self.ahc_weight_winch = smoothstep(st.ramp_winch)
        self.antisway_weight = smoothstep(st.ramp_antisway)
        self.kinematics_sigma_min = st.sigma_min
        self.kinematics_damping = st.damping

    def step(self, current_time: float, step_size: float) -> bool:
        if self._model is None:
            self.log(self._error or "CraneController was not initialised", Fmi2Status.error)
            return False
        ts = self._model.params.sample_time
        # Sample when this step starts at (or, rounding aside, just before) a sample instant.
        if current_time >= self._next_sample - 1e-9 * max(ts, abs(current_time)):
            if int(self.mode_ahc) not in (0, 1, 2) and not self._warned_mode:
                self.log(f"mode.ahc = {self.mode_ahc} is not 0, 1 or 2: heave compensation stays off",
                         Fmi2Status.warning)
                self._warned_mode = True
            dt = ts if self._last_sample is None else current_time - self._last_sample
            # The input variables have the model's input names: the slave is its own input set.
            self._model.sample(self._state, self, dt)
            self._last_sample = current_time
            n = math.floor((current_time - self._start_time) / ts + 1e-6) + 1
            self._next_sample = self._start_time + n * ts
            self._publish()
        return True

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        return {"state": self._state.to_dict(), "next_sample": self._next_sample,
                "last_sample": self._last_sample, "start_time": self._start_time, "error": self._error,
                "initialised": self._model is not None}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        self._state = ControllerState.from_dict(state["state"])
        self._next_sample = float(state["next_sample"])
        self._last_sample = state["last_sample"]
        self._start_time = float(state["start_time"])
        self._error = state.get("error")
        # Parameters came back with the variables, so the (fixed) model can be rebuilt from them.
        self._model = CraneControllerModel(self._parameters()) if state.get("initialised") else None
