"""IdealActuators FMU slave: a thin FMI layer over :class:`units.hydraulics.ideal.IdealActuatorsModel`.

Same connectors as CraneHydraulics plus WinchHydraulics (docs/architecture.md#wiring), so a system
file swaps this one instance for that pair. Parameters are read once, when
initialisation ends; the outputs follow the parameters during initialisation too, so the
first exchange of values (``wire.length`` to CraneMultibody, which hangs the payload from
it) already sees ``wire.length0`` and the start efforts.
"""

from __future__ import annotations

import traceback
from typing import Any

from pythonfmu.enums import Fmi2Status

from units.common.fmu_base import CranesimSlave
from units.hydraulics.ideal import (
    ActuatorInputs,
    IdealActuatorsModel,
    IdealActuatorsParams,
    IdealActuatorsState,
    LoopGains,
)
from units.hydraulics.start_efforts import declare_holding_inputs, start_effort

_DEFAULTS = IdealActuatorsParams()

_INPUTS = (
    ("slew.rate_ref", "rad/s", "Demanded slew rate"),
    ("boom_cyl.velocity_ref", "m/s", "Demanded boom cylinder velocity, extending positive"),
    ("jib_cyl.velocity_ref", "m/s", "Demanded jib cylinder velocity, extending positive"),
    ("wire.speed_ref", "m/s", "Demanded wire speed, positive paying out"),
    ("slew.rate", "rad/s", "Measured slew rate"),
    ("boom_cyl.stroke", "m", "Boom cylinder stroke (end stops for the anti-windup)"),
    ("boom_cyl.velocity", "m/s", "Measured boom cylinder velocity"),
    ("jib_cyl.stroke", "m", "Jib cylinder stroke (end stops for the anti-windup)"),
    ("jib_cyl.velocity", "m/s", "Measured jib cylinder velocity"),
    ("wire.tension", "N", "Wire tension (accepted for symmetry with WinchHydraulics; an ideal winch ignores it)"),
)
assert tuple(name.replace(".", "_") for name, _, _ in _INPUTS) == tuple(ActuatorInputs.__dataclass_fields__)

_OUTPUTS = (
    ("slew.torque", "N.m", "Slew drive torque"),
    ("boom_cyl.force", "N", "Boom cylinder force, pushing positive"),
    ("jib_cyl.force", "N", "Jib cylinder force, pushing positive"),
    ("wire.length", "m", "Paid-out wire length"),
    ("wire.length_rate", "m/s", "Paid-out wire length rate, positive paying out"),
)
# (prefix, params field, effort name, effort unit, kp unit, ki unit, kd unit, what)
_LOOPS = (
    ("slew", "slew", "torque0", "N.m", "N.m.s/rad", "N.m/rad", "N.m.s2/rad", "slew drive"),
    ("boom_cyl", "boom", "force0", "N", "N.s/m", "N/m", "kg", "boom cylinder"),
    ("jib_cyl", "jib", "force0", "N", "N.s/m", "N/m", "kg", "jib cylinder"),
)


# (prefix, params field, what the lag acts on)
_LAGS = (
    ("slew", "slew_lag", "slew rate"),
    ("boom_cyl", "boom_lag", "boom cylinder velocity"),
    ("jib_cyl", "jib_lag", "jib cylinder velocity"),
    ("wire", "wire_lag", "wire speed"),
)


class IdealActuators(CranesimSlave):
    description = "Effort sources in PID velocity loops, ideal winch"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        d = self.declare
        for name, unit, description in _INPUTS:
            d(name, "input", 0.0, unit=unit, description=description)
        for name, unit, description in _OUTPUTS:
            start = _DEFAULTS.wire_length0 if name == "wire.length" else 0.0
            d(name, "output", start, unit=unit, description=description)
        d("wire.length0", "parameter", _DEFAULTS.wire_length0, unit="m", minimum=0.0,
          description="Paid-out wire length at the start")
        d("wire.length_min", "parameter", _DEFAULTS.wire_min_length, unit="m", minimum=0.0,
          description="Shortest wire length: the ideal winch stops paying in there")
        d("pid.derivative_filter", "parameter", _DEFAULTS.derivative_filter, unit="s", minimum=0.0,
          description="Time constant of the filter on the D terms' error rate")
        for prefix, field_name, what in _LAGS:
            d(f"{prefix}.lag", "parameter", getattr(_DEFAULTS, field_name), unit="s", minimum=0.0,
              description=f"Actuator bandwidth: time constant of a first-order lag on the demanded {what} "
                          "(0: none, the ideal actuator)")
        for prefix, field_name, effort, effort_unit, kp_unit, ki_unit, kd_unit, what in _LOOPS:
            gains: LoopGains = getattr(_DEFAULTS, field_name)
            d(f"{prefix}.kp", "parameter", gains.kp, unit=kp_unit, minimum=0.0,
              description=f"Proportional gain of the {what} velocity loop")
            d(f"{prefix}.ki", "parameter", gains.ki, unit=ki_unit, minimum=0.0,
              description=f"Integral gain of the {what} velocity loop (a stiffness on its position error)")
            d(f"{prefix}.kd", "parameter", gains.kd, unit=kd_unit, minimum=0.0,
              description=f"Derivative gain of the {what} velocity loop")
            d(f"{prefix}.{effort}", "parameter", gains.effort0, unit=effort_unit,
              description=f"Start {'torque' if prefix == 'slew' else 'force'} of the {what} "
                          "(the static load, so the crane does not sag at the start)")
            if gains.stroke_range is not None:
                d(f"{prefix}.stroke_max", "parameter", gains.stroke_range[1], unit="m", minimum=0.0,
                  description=f"Full stroke of the {what} (its end stops are 0 and this)")

        declare_holding_inputs(self, {prefix: getattr(_DEFAULTS, field_name).effort0
                                      for prefix, field_name, *_ in _LOOPS})

        self._model: IdealActuatorsModel | None = None
        self._state = IdealActuatorsState()
        self._error: str | None = None

    # ------------------------------------------------------------------ set-up
    def _parameters(self) -> IdealActuatorsParams:
        loops = {}
        for prefix, field_name, effort, *_ in _LOOPS:
            stroke_max = getattr(self, f"{prefix}_stroke_max", None)
            loops[field_name] = LoopGains(
                kp=float(getattr(self, f"{prefix}_kp")), ki=float(getattr(self, f"{prefix}_ki")),
                kd=float(getattr(self, f"{prefix}_kd")), effort0=start_effort(self, prefix, effort[:-1]),
                stroke_range=None if stroke_max is None else (0.0, float(stroke_max)))
        lags = {field_name: float(getattr(self, f"{prefix}_lag")) for prefix, field_name, _ in _LAGS}
        return IdealActuatorsParams(derivative_filter=float(self.pid_derivative_filter),
                                    wire_length0=float(self.wire_length0),
                                    wire_min_length=float(self.wire_length_min), **loops, **lags)

    def _start_outputs(self) -> None:
        self.slew_torque = start_effort(self, "slew", "torque")
        self.boom_cyl_force = start_effort(self, "boom_cyl", "force")
        self.jib_cyl_force = start_effort(self, "jib_cyl", "force")
        self.wire_length = float(self.wire_length0)
        self.wire_length_rate = 0.0

    def enter_initialization_mode(self) -> None:
        self._start_outputs()

    def exit_initialization_mode(self) -> None:
        # An exception here would become fmi2Fatal: report it and fail the first step instead.
        try:
            self._model = IdealActuatorsModel(self._parameters())
            self._state = self._model.make_state()
            self._error = None
        except Exception as exc:  # noqa: BLE001
            self._model = None
            self._error = f"IdealActuators set-up failed: {exc}"
            self.log(f"{self._error}\n{traceback.format_exc()}", Fmi2Status.error)
        self._start_outputs()

    # ------------------------------------------------------------------ stepping
    def step(self, current_time: float, step_size: float) -> bool:
        if self._model is None:
            self.log(self._error or "IdealActuators was not initialised", Fmi2Status.error)
            return False
        st = self._state
        # The input variables have ActuatorInputs' names: the slave is its own input set.
        self._model.step(st, self, step_size)
        self.slew_torque = st.slew.effort
        self.boom_cyl_force = st.boom.effort
        self.jib_cyl_force = st.jib.effort
        self.wire_length = st.wire_length
        self.wire_length_rate = st.wire_length_rate
        return True

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        return {"state": self._state.to_dict(), "error": self._error, "initialised": self._model is not None}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        self._state = IdealActuatorsState.from_dict(state["state"])
        self._error = state.get("error")
        self._model = IdealActuatorsModel(self._parameters()) if state.get("initialised") else None
