"""The project's own units: FMU name -> slave script."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

UNITS_ROOT = Path(__file__).resolve().parents[2] / "units"


@dataclass(frozen=True)
class Port:
    """A power-bond port of a unit: an effort and a flow variable (OSP-IS variable group)."""

    name: str
    kind: str  # "linear" (force, velocity) or "angular" (torque, angular velocity)
    effort: str
    flow: str


@dataclass(frozen=True)
class UnitSource:
    """Where a unit's FMU comes from. ``name`` is the FMU's model identifier."""

    name: str
    script: Path
    description: str
    ports: tuple[Port, ...] = ()


# Slave module names are unique across all FMUs: PythonFMU FMUs loaded in one process
# share sys.modules, and two slaves with one module name would run the same code.
_ACTUATOR_PORTS = (
    Port("slew", "angular", "slew.torque", "slew.rate"),
    Port("boom_cyl", "linear", "boom_cyl.force", "boom_cyl.velocity"),
    Port("jib_cyl", "linear", "jib_cyl.force", "jib_cyl.velocity"),
)
_WIRE_PORT = Port("wire", "linear", "wire.tension", "wire.length_rate")

_UNITS = (
    UnitSource("ShipMotion", UNITS_ROOT / "wave" / "cranesim_ship_motion.py",
               "Sea state and ship heave/roll/pitch at the crane, MRU sensor"),
    UnitSource("CraneMultibody", UNITS_ROOT / "mechanics" / "cranesim_crane_multibody.py",
               "Knuckle-boom crane, wire and payload on the moving deck (MuJoCo)",
               _ACTUATOR_PORTS + (_WIRE_PORT,)),
    UnitSource("CraneHydraulics", UNITS_ROOT / "hydraulics" / "cranesim_crane_hydraulics.py",
               "Load-sensing pump, proportional valves, slew motor and cylinders (bond graph)", _ACTUATOR_PORTS),
    UnitSource("WinchHydraulics", UNITS_ROOT / "hydraulics" / "cranesim_winch_hydraulics.py",
               "Winch pump, valve, motor, gear, drum and brake (bond graph)",
               # No drum port: the unit outputs the motor's torque and the drum's speed, which
               # are not a power pair (the gear ratio lies between them).
               (_WIRE_PORT,)),
    UnitSource("IdealActuators", UNITS_ROOT / "hydraulics" / "cranesim_ideal_actuators.py",
               "Effort sources in PID velocity loops, ideal winch", _ACTUATOR_PORTS + (_WIRE_PORT,)),
    UnitSource("CraneController", UNITS_ROOT / "control" / "cranesim_crane_controller.py",
               "Tip-velocity control, heave compensation, anti-sway"),
)


def project_units() -> dict[str, UnitSource]:
    """The project's units by FMU name."""
    return {u.name: u for u in _UNITS}
