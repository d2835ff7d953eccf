"""The shipped systems in ``scenarios/systems/``, generated from the units' interfaces.

    python -m orchestrator.crane.shipped      # rewrite scenarios/systems/*/SystemStructure.ssd

The files are committed (users and libcosim read them); a test checks they still match
what this module generates, so a unit's changed interface cannot leave a stale system.
"""

from __future__ import annotations

from pathlib import Path

from orchestrator.crane.holding import START_ATTITUDE, holding_efforts
from orchestrator.crane.resolver import PROJECT_UNITS
from orchestrator.formats.ssp import PowerBond, SystemStructure
from orchestrator.model.wiring import InstanceSpec, compose, write_system
from units.common.crane_geometry import DEFAULT_ATTITUDE as CRANE_DEFAULT_ATTITUDE

SYSTEMS_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "systems"
BASE_STEP = 0.001
CONTROL_STEP = 0.01  # the controller is sampled at 10 ms (issue 7)
# The ship's motion is smooth at wave periods; the crane extrapolates the held deck motion
# from its rates and accelerations (2nd order): 1.1e-7 m deck error against a 1 ms ship.
SHIP_STEP = 0.01
# CraneMultibody's slew/boom/jib angle0 defaults, defined once with the crane's geometry
DEFAULT_ATTITUDE = CRANE_DEFAULT_ATTITUDE
OPERATOR_INPUTS = ("control.cmd.vx", "control.cmd.vy", "control.cmd.vz", "control.cmd.winch_speed",
                   "control.mode.ahc", "control.mode.antisway")


def _bonds(actuators: str, winch: str) -> list[PowerBond]:
    bonds = [PowerBond(name, (actuators, effort), ("crane", flow)) for name, effort, flow in (
        ("slew", "slew.torque", "slew.rate"), ("boom_cyl", "boom_cyl.force", "boom_cyl.velocity"),
        ("jib_cyl", "jib_cyl.force", "jib_cyl.velocity"))]
    bonds.append(PowerBond("wire", ("crane", "wire.tension"), (winch, "wire.length_rate")))
    return bonds


def ideal_system() -> SystemStructure:
    """Ship, crane, ideal actuators (the paper's Fig. 5 level) and the controller."""
    return compose("ideal", [
        InstanceSpec("ship", "ShipMotion", SHIP_STEP),
        InstanceSpec("crane", "CraneMultibody", BASE_STEP),
        InstanceSpec("actuators", "IdealActuators", BASE_STEP,
                     holding_efforts(dict(zip(START_ATTITUDE, DEFAULT_ATTITUDE, strict=True)))),
        InstanceSpec("control", "CraneController", CONTROL_STEP),
    ], BASE_STEP, 60.0, unconnected_ok=OPERATOR_INPUTS + ("crane.wave_elevation",),
        sources={"crane.wave_elevation": "ship"}, power_bonds=_bonds("actuators", "actuators"), resolver=PROJECT_UNITS)


def hydraulic_system() -> SystemStructure:
    """Ship, crane, crane and winch hydraulics (the paper's Fig. 6-8 level) and the controller."""
    return compose("hydraulic", [
        InstanceSpec("ship", "ShipMotion", SHIP_STEP),
        InstanceSpec("crane", "CraneMultibody", BASE_STEP),
        InstanceSpec("hydraulics", "CraneHydraulics", BASE_STEP),
        InstanceSpec("winch", "WinchHydraulics", BASE_STEP),
        InstanceSpec("control", "CraneController", CONTROL_STEP),
    ], BASE_STEP, 60.0, unconnected_ok=OPERATOR_INPUTS, sources={"crane.wave_elevation": "ship"},
        power_bonds=_bonds("hydraulics", "winch"), resolver=PROJECT_UNITS)


SHIPPED = {"ideal": ideal_system, "hydraulic": hydraulic_system}


def write_shipped(root: Path = SYSTEMS_DIR) -> list[Path]:
    return [write_system(make(), root / name) for name, make in SHIPPED.items()]


if __name__ == "__main__":
    for path in write_shipped():
        print(path)
