"""The actuators' start efforts on every route a run takes (docs/physics.md, "Start-up equilibrium").

Units with ``holding.from_crane`` take their start efforts from CraneMultibody's holding
outputs during initialization (see :mod:`units.hydraulics.start_efforts`), so nothing has to be
computed here for them; a start effort the user gives explicitly (``--set
actuators.boom_cyl.force0=...``, a scenario parameter) still wins: it turns ``holding.from_crane``
off for that unit unless the user set that too. Units built before the holding inputs existed
get the efforts computed here from the crane's start values, as scenarios always did.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

HOLDING_EFFORTS = ("slew.torque0", "boom_cyl.force0", "jib_cyl.force0")
START_ATTITUDE = ("slew.angle0", "boom.angle0", "jib.angle0")
# CraneMultibody's variables that the statics reads, with the MultibodyParams field each sets
_MASSES = (("load.mass", "load_mass"), ("boom.mass", "boom_mass"), ("jib.mass", "jib_mass"))


def holding_efforts(crane: Mapping[str, Any]) -> dict[str, float]:
    """Actuator start efforts that hold the crane and its hanging payload still (virtual work,
    :func:`units.mechanics.statics.static_cylinder_forces`; docs/physics.md, "Start-up
    equilibrium"). ``crane`` maps CraneMultibody's variable names to the system's values: the
    start attitude (:data:`START_ATTITUDE`, required) and the masses (``load.mass``,
    ``boom.mass``, ``jib.mass``; a missing one keeps MultibodyParams' default)."""
    from units.mechanics.params import MultibodyParams
    from units.mechanics.statics import static_cylinder_forces

    params = MultibodyParams()
    params = dataclasses.replace(params, **{field: float(crane[name]) for name, field in _MASSES if name in crane})
    angles = tuple(float(crane[name]) for name in START_ATTITUDE)
    torque, boom, jib = static_cylinder_forces(params, angles, params.load_mass * params.gravity)
    return dict(zip(HOLDING_EFFORTS, (torque, boom, jib), strict=True))


def apply_holding_efforts(system: Any, given: set[str]) -> None:
    """Settle where each actuator unit's start efforts come from; ``given`` holds the
    ``instance.variable`` names the user set (those are never overwritten)."""
    crane = next((u for u in system.units.values() if u.model_name == "CraneMultibody"), None)
    if crane is None:
        return
    legacy = []
    for unit in system.units.values():
        names = [n for n in HOLDING_EFFORTS if n in unit.variables]
        if not names:
            continue
        if "holding.from_crane" in unit.variables:
            if f"{unit.name}.holding.from_crane" not in given and any(f"{unit.name}.{n}" in given for n in names):
                unit.start_values["holding.from_crane"] = False
            continue
        legacy.append((unit, [n for n in names if f"{unit.name}.{n}" not in given]))
    if not any(names for _, names in legacy):
        return

    def value(name: str) -> float:
        return float(crane.start_values.get(name, crane.variables[name].start))

    locked = crane.variables.get("crane.locked")
    if locked is not None and crane.start_values.get("crane.locked", locked.start) in (True, 1, "true", "1"):
        return  # a locked crane carries the load in its structure, not in the actuators
    efforts = holding_efforts({name: value(name) for name in START_ATTITUDE + tuple(n for n, _ in _MASSES)
                               if name in crane.variables})
    for unit, names in legacy:
        for name in names:
            unit.start_values[name] = efforts[name]
