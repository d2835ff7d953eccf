"""Where the actuator units' start efforts come from (docs/physics.md, "Start-up equilibrium").

An actuator unit starts its efforts at the static load, so the crane neither sags nor rings
when a run starts. The load depends on the payload and the attitude, which are CraneMultibody's
parameters; CraneMultibody computes the holding efforts during initialization and gives them as
``slew.torque_hold``, ``boom_cyl.force_hold`` and ``jib_cyl.force_hold``. An actuator unit with
``holding.from_crane`` (the default) takes its start efforts from those inputs when its
initialization ends: the equilibrium is the same whichever route set the payload (a scenario, an
SSD or ``.ssv`` value, ``--set``, the Python API, libcosim on an exported ``.ssp``). With
``holding.from_crane = false`` the ``*0`` parameters give them, as they did before.

An unconnected ``*_hold`` input keeps its start value, the ``*0`` parameter's default (the
default crane with its 10 t payload), so a unit used on its own starts as it always has.
"""

from __future__ import annotations

from typing import Any

# (prefix, effort): parameter ``{prefix}.{effort}0``, input ``{prefix}.{effort}_hold``
EFFORTS = (("slew", "torque"), ("boom_cyl", "force"), ("jib_cyl", "force"))
_UNITS = {"torque": "N.m", "force": "N"}


def declare_holding_inputs(slave: Any, defaults: dict[str, float]) -> None:
    """Declare the ``*_hold`` inputs (start values from ``defaults`` by prefix) and ``holding.from_crane``."""
    for prefix, effort in EFFORTS:
        what = "Slew torque" if prefix == "slew" else f"{prefix.split('_')[0].capitalize()} cylinder force"
        slave.declare(f"{prefix}.{effort}_hold", "input", defaults[prefix], unit=_UNITS[effort],
                      description=f"{what} that holds the crane still at the start (CraneMultibody's "
                                  f"{prefix}.{effort}_hold); the start effort when holding.from_crane")
    slave.declare("holding.from_crane", "parameter", True,
                  description="Start efforts from the *_hold inputs at the end of initialization (the crane's "
                              "static load); false: from the *0 parameters")


def start_effort(slave: Any, prefix: str, effort: str) -> float:
    """The effort ``prefix`` starts with: the crane's holding effort, or the ``*0`` parameter."""
    if bool(slave.holding_from_crane):
        return float(getattr(slave, f"{prefix}_{effort}_hold"))
    return float(getattr(slave, f"{prefix}_{effort}0"))
