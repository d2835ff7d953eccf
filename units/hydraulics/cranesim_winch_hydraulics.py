"""WinchHydraulics FMU slave: a thin FMI layer over :class:`units.hydraulics.winch_circuit.WinchHydraulicsModel`.

The wire tension comes in from CraneMultibody (effort), the paid-out length and its rate
go back (flow, positive paying out); the demanded wire speed comes from CraneController.
Pressures are absolute (Pa). Parameters are read once, when initialisation ends; the
outputs follow ``wire.length0`` during initialisation, so the first exchange of values
already hangs the payload on the right length.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from units.hydraulics.circuit_slave import CircuitSlave
from units.hydraulics.components import Fluid
from units.hydraulics.winch_circuit import (
    OUTPUT_NAMES,
    WinchHydraulicsModel,
    WinchHydraulicsParams,
    WinchInputs,
    WinchOutputs,
)

_D = WinchHydraulicsParams()

_INPUTS = (
    ("wire.speed_ref", "m/s", "Demanded wire speed, positive paying out"),
    ("wire.tension", "N", "Wire tension at the drum"),
)
_OUTPUTS = (
    ("wire.length", "m", "Paid-out wire length"),
    ("wire.length_rate", "m/s", "Paid-out length rate, positive paying out"),
    ("drum.speed", "rad/s", "Drum speed, positive paying out"),
    ("motor.torque", "N.m", "Hydraulic motor shaft torque, positive hoisting (holding a load is positive)"),
    ("motor.p_a", "Pa", "Motor line A pressure (the hoisting, load-holding side), absolute"),
    ("motor.p_b", "Pa", "Motor line B pressure (the paying-out side), absolute"),
    ("pump.pressure", "Pa", "Winch pump line pressure, absolute"),
    ("pump.flow", "m3/s", "Winch pump flow"),
    ("pump.power", "W", "Hydraulic power the winch pump delivers"),
    ("pump.set_pressure", "Pa", "Load-sensing set point of the winch pump, absolute"),
    ("valve.spool", "1", "Winch valve meter-in command (mean over the last step), positive paying in"),
    ("brake.engaged", "1", "Drum brake engagement, 0 released .. 1 holding"),
    ("pressure.min", "Pa", "Lowest pressure in the circuit at the end of the step, absolute"),
    ("pressure.max", "Pa", "Highest pressure in the circuit at the end of the step, absolute"),
    ("pump.energy", "J", "Hydraulic energy the winch pump has delivered since t = 0"),
)
_PARAMETERS = (
    ("wire.length0", "m", "Paid-out wire length at the start", 0.0, _D.wire_length0),
    ("wire.length_min", "m", "Shortest wire length: the winch stops paying in there", 0.0, _D.wire_length_min),
    ("wire.length_max", "m", "Longest wire length: the winch stops paying out there", 0.0, _D.wire_length_max),
    ("winch.speed_rated", "m/s", "Line speed at full spool (valve sizing)", 0.0, _D.speed_rated),
    ("drum.diameter", "m", "Drum diameter on the working layer", 0.0, _D.drum_diameter),
    ("drum.inertia", "kg.m2", "Drum, gear and motor inertia at the drum shaft", 0.0, _D.drum_inertia),
    ("gear.ratio", "1", "Motor turns per drum turn", 0.0, _D.gear_ratio),
    ("motor.displacement", "m3/rad", "Motor displacement per radian of the motor shaft", 0.0,
     _D.motor_displacement),
    ("brake.torque", "N.m", "Brake holding torque at the drum", 0.0, _D.brake_torque),
    ("pump.flow_max", "m3/s", "Largest winch pump flow", 0.0, _D.pump.flow_max),
    ("pump.power_max", "W", "Winch pump power limit", 0.0, _D.pump.power_max),
    ("pump.pressure_max", "Pa", "Winch pump pressure compensator setting, absolute", 0.0, _D.pump.pressure_max),
    ("pump.ls_margin", "Pa", "Load-sensing margin above the load pressure", 0.0, _D.pump.ls_margin),
    ("relief.pressure", "Pa", "Motor port relief valves' cracking pressure, absolute", 0.0, _D.relief_pressure),
    ("valve.spool_time_constant", "s", "Spool first-order lag", 0.0, _D.spool_time_constant),
    ("fluid.bulk_modulus", "Pa", "Effective bulk modulus of the oil, hoses included", 1.0, _D.fluid.bulk_modulus),
    ("tank.pressure", "Pa", "Tank pressure, absolute", 0.0, _D.fluid.tank_pressure),
    ("cavitation.pressure", "Pa", "Absolute pressure below which the cavitation warning is raised", None,
     _D.cavitation_pressure),
    ("solver.rtol", "1", "Integrator relative tolerance", 0.0, _D.rtol),
)

# _step_model passes the inputs in WinchInputs' order; _publish sets the outputs object's fields
assert tuple(name.replace(".", "_") for name, _, _ in _INPUTS) == tuple(f.name for f in dataclasses.fields(WinchInputs))
assert OUTPUT_NAMES == tuple(name.replace(".", "_") for name, _, _ in _OUTPUTS) + ("cavitation",)


class WinchHydraulics(CircuitSlave):
    model_class = WinchHydraulicsModel
    unit_label = "WinchHydraulics"
    description = "Winch pump, valve, motor, gear, drum and brake (bond graph)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._declare_tables(_INPUTS, _OUTPUTS, _PARAMETERS,
                             output_starts={"wire.length": _D.wire_length0, "brake.engaged": 1.0})

    # ------------------------------------------------------------------ set-up
    def _parameters(self) -> WinchHydraulicsParams:
        fluid = Fluid(bulk_modulus=float(self.fluid_bulk_modulus), tank_pressure=float(self.tank_pressure))
        pump = dataclasses.replace(_D.pump, flow_max=float(self.pump_flow_max), power_max=float(self.pump_power_max),
                                   pressure_max=float(self.pump_pressure_max), ls_margin=float(self.pump_ls_margin),
                                   relief_pressure=float(self.relief_pressure))
        return WinchHydraulicsParams(
            fluid=fluid, pump=pump, drum_diameter=float(self.drum_diameter), gear_ratio=float(self.gear_ratio),
            motor_displacement=float(self.motor_displacement), drum_inertia=float(self.drum_inertia),
            brake_torque=float(self.brake_torque), speed_rated=float(self.winch_speed_rated),
            spool_time_constant=float(self.valve_spool_time_constant), relief_pressure=float(self.relief_pressure),
            wire_length0=float(self.wire_length0), wire_length_min=float(self.wire_length_min),
            wire_length_max=float(self.wire_length_max), cavitation_pressure=float(self.cavitation_pressure),
            rtol=float(self.solver_rtol), kernel=str(self.solver_kernel),
            restart=bool(self.solver_restart),
            atol_scale=float(self.solver_atol_scale))

    def _inputs(self) -> WinchInputs:
        return WinchInputs(float(self.wire_speed_ref), float(self.wire_tension))

    def _step_model(self, step_size: float) -> WinchOutputs:
        return self._model.step_values(  # type: ignore[union-attr]
            self._state, float(self.wire_speed_ref), float(self.wire_tension), step_size)

    def enter_initialization_mode(self) -> None:
        super().enter_initialization_mode()
        self.wire_length = float(self.wire_length0)


    def _on_setup_failure(self) -> None:
        self.wire_length = float(self.wire_length0)
