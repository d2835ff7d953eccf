"""CraneHydraulics FMU slave: a thin FMI layer over :class:`units.hydraulics.crane_circuit.CraneHydraulicsModel`.

Efforts out, flows in (docs/architecture.md#power-bonds): velocities, strokes and the slew rate come from
CraneMultibody, the demanded velocities from CraneController; forces, torque and every
pressure go out. Pressures are absolute (Pa). Parameters are read once, when
initialisation ends; the outputs are valid from then on (t = 0). A pressure below
``cavitation.pressure`` sets the ``cavitation`` output and logs a warning (once per episode).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from units.hydraulics.circuit_slave import CircuitSlave
from units.hydraulics.components import CylinderParams, Fluid, PumpParams
from units.hydraulics.crane_circuit import (
    OUTPUT_NAMES,
    CraneHydraulicsModel,
    CraneHydraulicsParams,
    CraneInputs,
    CraneOutputs,
    SlewDriveParams,
)
from units.hydraulics.start_efforts import declare_holding_inputs, start_effort

_D = CraneHydraulicsParams()

_INPUTS = (
    ("slew.rate_ref", "rad/s", "Demanded slew rate"),
    ("boom_cyl.velocity_ref", "m/s", "Demanded boom cylinder velocity, extending positive"),
    ("jib_cyl.velocity_ref", "m/s", "Demanded jib cylinder velocity, extending positive"),
    ("slew.rate", "rad/s", "Measured slew rate"),
    ("boom_cyl.stroke", "m", "Boom cylinder stroke, 0 fully retracted (sets the chamber volumes)"),
    ("boom_cyl.velocity", "m/s", "Boom cylinder velocity, extending positive"),
    ("jib_cyl.stroke", "m", "Jib cylinder stroke, 0 fully retracted (sets the chamber volumes)"),
    ("jib_cyl.velocity", "m/s", "Jib cylinder velocity, extending positive"),
)
_OUTPUTS = (
    ("slew.torque", "N.m", "Slew drive torque on the slewing ring"),
    ("boom_cyl.force", "N", "Boom cylinder force, pushing positive"),
    ("jib_cyl.force", "N", "Jib cylinder force, pushing positive"),
    ("pump.pressure", "Pa", "Pump line pressure, absolute"),
    ("pump.flow", "m3/s", "Pump flow"),
    ("pump.power", "W", "Hydraulic power the pump delivers (pressure x flow)"),
    ("boom_cyl.p_a", "Pa", "Boom cylinder piston-side pressure, absolute"),
    ("boom_cyl.p_b", "Pa", "Boom cylinder rod-side pressure, absolute"),
    ("jib_cyl.p_a", "Pa", "Jib cylinder piston-side pressure, absolute"),
    ("jib_cyl.p_b", "Pa", "Jib cylinder rod-side pressure, absolute"),
    ("slew.p_a", "Pa", "Slew motor line A pressure (drives positive slewing), absolute"),
    ("slew.p_b", "Pa", "Slew motor line B pressure, absolute"),
    ("pump.set_pressure", "Pa", "Load-sensing set point: highest load pressure + margin, at most the maximum"),
    ("boom_cyl.spool", "1", "Boom valve meter-in command (mean over the last step), -1..1"),
    ("jib_cyl.spool", "1", "Jib valve meter-in command (mean over the last step), -1..1"),
    ("slew.spool", "1", "Slew valve meter-in command (mean over the last step), -1..1"),
    ("pressure.min", "Pa", "Lowest pressure in the circuit at the end of the step, absolute"),
    ("pressure.max", "Pa", "Highest pressure in the circuit at the end of the step, absolute"),
    ("pump.energy", "J", "Hydraulic energy the pump has delivered since t = 0"),
)
# (FMU name, unit, description, minimum, getter from the defaults)
_PARAMETERS = (
    ("fluid.bulk_modulus", "Pa", "Effective bulk modulus of the oil, hoses included", 1.0, _D.fluid.bulk_modulus),
    ("fluid.density", "kg/m3", "Oil density", 1.0, _D.fluid.density),
    ("tank.pressure", "Pa", "Tank pressure, absolute", 0.0, _D.fluid.tank_pressure),
    ("pump.flow_max", "m3/s", "Largest pump flow", 0.0, _D.pump.flow_max),
    ("pump.pressure_max", "Pa", "Pump pressure compensator setting, absolute", 0.0, _D.pump.pressure_max),
    ("pump.ls_margin", "Pa", "Load-sensing margin above the highest load pressure", 0.0, _D.pump.ls_margin),
    ("relief.pressure", "Pa", "Port relief valves' cracking pressure, absolute", 0.0, _D.relief_pressure),
    ("valve.spool_time_constant", "s", "Spool first-order lag", 0.0, _D.spool_time_constant),
    ("valve.damping_gain", "1", "Valve drivers' dynamic pressure feedback (command change per 100 bar); 0 off", 0.0,
     _D.damping_gain),
    ("boom_cyl.velocity_rated", "m/s", "Boom cylinder speed at full spool (valve sizing)", 0.0,
     _D.boom_velocity_rated),
    ("jib_cyl.velocity_rated", "m/s", "Jib cylinder speed at full spool (valve sizing)", 0.0, _D.jib_velocity_rated),
    ("slew.rate_rated", "rad/s", "Slew rate at full spool (valve sizing)", 0.0, _D.slew_rate_rated),
    ("boom_cyl.force0", "N", "Boom cylinder force at t = 0 (sets the start pressures)", None, _D.boom_force0),
    ("jib_cyl.force0", "N", "Jib cylinder force at t = 0 (sets the start pressures)", None, _D.jib_force0),
    ("slew.torque0", "N.m", "Slew torque at t = 0 (sets the start pressures)", None, _D.slew_torque0),
    ("cylinder.dead_volume", "m3", "Oil volume of each cylinder side at its end of stroke, hoses included", 0.0,
     _D.boom.dead_volume),
    ("slew.displacement", "m3/rad", "Slew motor displacement per radian of the motor shaft", 0.0,
     _D.slew.displacement),
    ("slew.gear_ratio", "1", "Slew motor turns per slewing ring turn", 0.0, _D.slew.gear_ratio),
    ("cavitation.pressure", "Pa", "Absolute pressure below which the cavitation warning is raised", None,
     _D.cavitation_pressure),
    ("solver.rtol", "1", "Integrator relative tolerance", 0.0, _D.rtol),
)

# _step_model passes the inputs in CraneInputs' order; _publish sets the outputs object's fields
assert tuple(name.replace(".", "_") for name, _, _ in _INPUTS) == tuple(f.name for f in dataclasses.fields(CraneInputs))
assert OUTPUT_NAMES == tuple(name.replace(".", "_") for name, _, _ in _OUTPUTS) + ("cavitation",)


class CraneHydraulics(CircuitSlave):
    model_class = CraneHydraulicsModel
    unit_label = "CraneHydraulics"
    description = "Load-sensing pump, proportional valves, slew motor and cylinders (bond graph)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._declare_tables(_INPUTS, _OUTPUTS, _PARAMETERS)
        declare_holding_inputs(self, {"slew": _D.slew_torque0, "boom_cyl": _D.boom_force0, "jib_cyl": _D.jib_force0})
        self._input_attrs = tuple(name.replace(".", "_") for name, _, _ in _INPUTS)

    # ------------------------------------------------------------------ set-up
    def _parameters(self) -> CraneHydraulicsParams:
        fluid = Fluid(bulk_modulus=float(self.fluid_bulk_modulus), density=float(self.fluid_density),
                      tank_pressure=float(self.tank_pressure))
        pump = PumpParams(flow_max=float(self.pump_flow_max), pressure_max=float(self.pump_pressure_max),
                          ls_margin=float(self.pump_ls_margin), relief_pressure=float(self.relief_pressure))

        def cylinder(c: CylinderParams) -> CylinderParams:
            return dataclasses.replace(c, dead_volume=float(self.cylinder_dead_volume))

        slew = SlewDriveParams(displacement=float(self.slew_displacement), gear_ratio=float(self.slew_gear_ratio))
        return CraneHydraulicsParams(
            fluid=fluid, pump=pump, boom=cylinder(_D.boom), jib=cylinder(_D.jib), slew=slew,
            boom_velocity_rated=float(self.boom_cyl_velocity_rated),
            jib_velocity_rated=float(self.jib_cyl_velocity_rated),
            slew_rate_rated=float(self.slew_rate_rated), spool_time_constant=float(self.valve_spool_time_constant),
            relief_pressure=float(self.relief_pressure), boom_force0=start_effort(self, "boom_cyl", "force"),
            jib_force0=start_effort(self, "jib_cyl", "force"), slew_torque0=start_effort(self, "slew", "torque"),
            cavitation_pressure=float(self.cavitation_pressure), damping_gain=float(self.valve_damping_gain),
            rtol=float(self.solver_rtol), kernel=str(self.solver_kernel),
            restart=bool(self.solver_restart),
            atol_scale=float(self.solver_atol_scale))

    def _inputs(self) -> CraneInputs:
        return CraneInputs(*(float(getattr(self, a)) for a in self._input_attrs))

    def _step_model(self, step_size: float) -> CraneOutputs:
        return self._model.step_values(  # type: ignore[union-attr]
            self._state, float(self.slew_rate_ref), float(self.boom_cyl_velocity_ref),
            float(self.jib_cyl_velocity_ref), float(self.slew_rate), float(self.boom_cyl_stroke),
            float(self.boom_cyl_velocity), float(self.jib_cyl_stroke), float(self.jib_cyl_velocity), step_size)

