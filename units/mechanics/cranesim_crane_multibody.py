"""CraneMultibody FMU slave: the MuJoCo crane, wire and payload on the moving deck.

A thin FMI layer over :class:`units.mechanics.model.CraneMultibodyModel`: it declares the
variables of the wiring contract (docs/architecture.md#wiring), builds the MuJoCo model from the
parameters when initialisation ends (so outputs are right at t = 0), copies inputs in
and outputs out once per communication step, and saves the whole MuJoCo state for FMU
get/set state.
"""

from __future__ import annotations

import keyword
import math
import operator
import traceback
from typing import Any

from pythonfmu.enums import Fmi2Status

from units.common.crane_geometry import DEFAULT_ATTITUDE
from units.common.fmu_base import CranesimSlave
from units.mechanics.model import SLOT, CraneMultibodyModel, initial_values
from units.mechanics.params import INTEGRATORS, MultibodyParams
from units.mechanics.statics import static_cylinder_forces

_DEFAULTS = MultibodyParams()
_DEFAULT_ANGLES = DEFAULT_ATTITUDE

# (FMU output name, unit, what): the efforts that hold the crane and its hanging payload still at
# the start attitude. Actuator units take their start efforts from these during initialization,
# so a changed payload or attitude starts without a sag on every route (SSD, API, libcosim).
_HOLDS = (
    ("slew.torque_hold", "N.m", "Slew torque"),
    ("boom_cyl.force_hold", "N", "Boom cylinder force"),
    ("jib_cyl.force_hold", "N", "Jib cylinder force"),
)

# (FMU output name, unit, description); the attribute (dots as underscores) is the model's output name
_OUTPUTS = (
    ("slew.angle", "rad", "Slew angle theta1 (D-H), 0 with the boom pointing forward"),
    ("slew.rate", "rad/s", "Slew rate"),
    ("boom.angle", "rad", "Boom elevation above the deck theta2 (D-H)"),
    ("boom.rate", "rad/s", "Boom angular rate"),
    ("jib.angle", "rad", "Jib angle relative to the boom theta3 (D-H)"),
    ("jib.rate", "rad/s", "Jib relative angular rate"),
    ("boom_cyl.stroke", "m", "Boom cylinder stroke, 0 fully retracted"),
    ("boom_cyl.velocity", "m/s", "Boom cylinder velocity, positive extending"),
    ("jib_cyl.stroke", "m", "Jib cylinder stroke, 0 fully retracted"),
    ("jib_cyl.velocity", "m/s", "Jib cylinder velocity, positive extending"),
    ("tip.x", "m", "Jib tip position, world x"),
    ("tip.y", "m", "Jib tip position, world y"),
    ("tip.z", "m", "Jib tip position, world z"),
    ("tip.vx", "m/s", "Jib tip velocity, world x"),
    ("tip.vy", "m/s", "Jib tip velocity, world y"),
    ("tip.vz", "m/s", "Jib tip velocity, world z"),
    ("load.x", "m", "Payload centre of mass, world x"),
    ("load.y", "m", "Payload centre of mass, world y"),
    ("load.z", "m", "Payload centre of mass, world z"),
    ("load.vx", "m/s", "Payload velocity, world x"),
    ("load.vy", "m/s", "Payload velocity, world y"),
    ("load.vz", "m/s", "Payload velocity, world z"),
    ("load.qw", "1", "Payload orientation quaternion w (world), for drawing"),
    ("load.qx", "1", "Payload orientation quaternion x (world), for drawing"),
    ("load.qy", "1", "Payload orientation quaternion y (world), for drawing"),
    ("load.qz", "1", "Payload orientation quaternion z (world), for drawing"),
    ("base.z", "m", "Crane base (foot of the pedestal on the deck), world z"),
    ("sway.x", "rad", "Wire angle from the vertical in the ship's x-z plane (+ payload forward)"),
    ("sway.y", "rad", "Wire angle from the vertical in the ship's y-z plane (+ payload to port)"),
    ("wire.tension", "N", "Wire tension at the hook, 0 when slack"),
    ("wire.distance", "m", "Distance jib tip to hook (the stretched length when taut)"),
    ("load.submerged", "1", "Submerged fraction of the payload's height"),
    ("mechanical_energy", "J", "Kinetic and gravitational (zero at world z = 0) energy of the crane links and "
                               "the payload plus the wire's strain energy"),
)


def _output_property(slot: int) -> property:
    def get(self: CraneMultibody) -> Any:
        return self._values[slot]

    def put(self: CraneMultibody, value: Any) -> None:
        self._values[slot] = value

    return property(get, put)

_OUTPUT_ATTRS = frozenset(name.replace(".", "_") for name, _, _ in _OUTPUTS) | {"load_contact"}
for _attr in _OUTPUT_ATTRS:
    if _attr not in SLOT:
        raise RuntimeError(f"output {_attr} has no slot in the model's value list")


class CraneMultibody(CranesimSlave):
    """Knuckle-boom crane, wire and payload on the moving deck (MuJoCo).

    The outputs are views of the model's value list (``CraneMultibodyModel.values``, one
    ``tolist`` of MuJoCo's sensors plus what Python derives), not attributes the step writes:
    ``get_real`` picks a master's output list out of it with one ``itemgetter``.
    """

    def __init__(self, **kwargs: Any) -> None:
        self._values = initial_values()  # the outputs' values until the model's first reset
        self._slot_get: dict[tuple[int, ...], Any] = {}
        super().__init__(**kwargs)
        self.description = "Knuckle-boom crane, wire and payload on the moving deck (MuJoCo)"
        d = _DEFAULTS
        par = self.declare
        # parameters with names fixed by the architecture
        par("load.mass", "parameter", d.load_mass, unit="kg", description="Payload mass", minimum=1.0)
        par("wire.EA", "parameter", d.wire_EA, unit="N", description="Wire axial stiffness E*A", minimum=1.0)
        par("wire.damping_ratio", "parameter", d.wire_damping_ratio, unit="1",
            description="Wire damping as a fraction of critical: c = xi*2*sqrt(k*m)", minimum=0.0)
        par("slew.angle0", "parameter", _DEFAULT_ANGLES[0], unit="rad", description="Initial slew angle")
        par("boom.angle0", "parameter", _DEFAULT_ANGLES[1], unit="rad",
            description="Initial boom angle (end stops apply)")
        par("jib.angle0", "parameter", _DEFAULT_ANGLES[2], unit="rad",
            description="Initial jib angle relative to the boom (end stops apply)")
        par("sway.x0", "parameter", 0.0, unit="rad", description="Initial wire angle in the x-z plane")
        par("sway.y0", "parameter", 0.0, unit="rad", description="Initial wire angle in the y-z plane")
        # this unit's own parameters
        par("column.mass", "parameter", d.column_mass, unit="kg", description="Slewing column mass", minimum=1.0)
        par("boom.mass", "parameter", d.boom_mass, unit="kg", description="Boom mass", minimum=1.0)
        par("jib.mass", "parameter", d.jib_mass, unit="kg", description="Jib mass", minimum=1.0)
        par("slew.damping", "parameter", d.slew_damping, unit="N.m.s/rad",
            description="Viscous friction of the slewing ring", minimum=0.0)
        par("boom.damping", "parameter", d.boom_damping, unit="N.m.s/rad",
            description="Viscous friction of the boom hinge", minimum=0.0)
        par("jib.damping", "parameter", d.jib_damping, unit="N.m.s/rad",
            description="Viscous friction of the jib hinge", minimum=0.0)
        par("crane.locked", "parameter", d.locked,
            description="Hold the crane joints at their initial angles (rigid crane); effort inputs ignored")
        par("load.size_x", "parameter", d.load_size[0], unit="m", description="Payload box length", minimum=0.01)
        par("load.size_y", "parameter", d.load_size[1], unit="m", description="Payload box width", minimum=0.01)
        par("load.size_z", "parameter", d.load_size[2], unit="m", description="Payload box height", minimum=0.01)
        par("load.volume", "parameter", d.load_volume, unit="m3",
            description="Payload displaced volume when submerged", minimum=0.0)
        par("load.hook_height", "parameter", d.hook_height, unit="m",
            description="Hook (wire end) above the payload's centre of mass", minimum=0.0)
        par("load.drag_coefficient", "parameter", d.drag_coefficient, unit="1",
            description="Payload drag coefficient on the box's projected areas", minimum=0.0)
        par("load.added_mass_coefficient", "parameter", d.added_mass_coefficient, unit="1",
            description="Payload added mass / (water density * volume)", minimum=0.0)
        par("water.density", "parameter", d.water_density, unit="kg/m3", description="Sea water density",
            minimum=1.0)
        par("deck.friction", "parameter", d.deck_friction, unit="1",
            description="Friction coefficient payload on deck and crane", minimum=0.0)
        par("solver.max_step", "parameter", d.max_step, unit="s",
            description="Largest MuJoCo step; an FMU step is split into equal substeps", minimum=1e-6)
        par("solver.integrator", "parameter", INTEGRATORS.index(d.integrator),
            description="MuJoCo integrator: 0 semi-implicit Euler (default), 1 RK4")
        # inputs
        inp = self.declare
        inp("heave", "input", 0.0, unit="m", description="Ship heave at the reference point")
        inp("heave_rate", "input", 0.0, unit="m/s", description="Ship heave rate")
        inp("heave_acc", "input", 0.0, unit="m/s2", description="Ship heave acceleration")
        inp("roll", "input", 0.0, unit="rad", description="Ship roll about x (+ starboard down)")
        inp("roll_rate", "input", 0.0, unit="rad/s", description="Ship roll rate")
        inp("roll_acc", "input", 0.0, unit="rad/s2", description="Ship roll acceleration")
        inp("pitch", "input", 0.0, unit="rad", description="Ship pitch about y (+ bow down)")
        inp("pitch_rate", "input", 0.0, unit="rad/s", description="Ship pitch rate")
        inp("pitch_acc", "input", 0.0, unit="rad/s2", description="Ship pitch acceleration")
        inp("surge", "input", 0.0, unit="m", description="Ship surge at the reference point, world x")
        inp("surge_rate", "input", 0.0, unit="m/s", description="Ship surge rate")
        inp("surge_acc", "input", 0.0, unit="m/s2", description="Ship surge acceleration")
        inp("sway", "input", 0.0, unit="m", description="Ship sway at the reference point, world y")
        inp("sway_rate", "input", 0.0, unit="m/s", description="Ship sway rate")
        inp("sway_acc", "input", 0.0, unit="m/s2", description="Ship sway acceleration")
        inp("yaw", "input", 0.0, unit="rad", description="Ship yaw about z (+ bow to port)")
        inp("yaw_rate", "input", 0.0, unit="rad/s", description="Ship yaw rate")
        inp("yaw_acc", "input", 0.0, unit="rad/s2", description="Ship yaw acceleration")
        inp("slew.torque", "input", 0.0, unit="N.m", description="Slew drive torque")
        inp("boom_cyl.force", "input", 0.0, unit="N", description="Boom cylinder force, positive pushing")
        inp("jib_cyl.force", "input", 0.0, unit="N", description="Jib cylinder force, positive pushing")
        inp("wire.length", "input", 10.0, unit="m", description="Paid-out (unstretched) wire length tip to hook",
            minimum=d.wire_min_length)
        inp("wire.length_rate", "input", 0.0, unit="m/s", description="Pay-out rate, positive paying out")
        inp("wave_elevation", "input", 0.0, unit="m", description="Sea surface elevation at the payload")
        for name, unit, desc in _OUTPUTS:
            self.declare(name, "output", 1.0 if name == "load.qw" else 0.0, unit=unit, description=desc)
        self.declare("load.contact", "output", False, description="Payload touches the deck or the crane")
        defaults = static_cylinder_forces(_DEFAULTS, _DEFAULT_ANGLES, _DEFAULTS.load_mass * _DEFAULTS.gravity)
        for (name, unit, what), start in zip(_HOLDS, defaults, strict=True):
            self.declare(name, "output", start, unit=unit,
                         description=f"{what} that holds the crane and its hanging payload still at the start "
                                     "attitude (statics; valid from initialization on, for the actuators' start)")
        self._model: CraneMultibodyModel | None = None
        self._out_slot = {vr: SLOT[attr] for vr, attr in self._real_attr.items() if attr in _OUTPUT_ATTRS}
        self._finite_slots = operator.itemgetter(SLOT["load_z"], SLOT["tip_z"], SLOT["wire_tension"])

    # Real outputs go out on every step: a list of references is resolved once into one generated
    # list display, v[i] for an output in the value list, o.name for any other variable (the
    # holding efforts, inputs, parameters); slots are ints and names identifiers, so the code
    # names nothing else.
    def get_real(self, vrs: list[int]) -> list[float]:
        key = tuple(vrs)
        fetch = self._slot_get.get(key)
        if fetch is None:
            items = []
            for vr in vrs:
                slot = self._out_slot.get(vr)
                attr = self._real_attr[vr]  # an unknown reference raises here: an FMI error
                if slot is None and not (attr.isidentifier() and not keyword.iskeyword(attr)):
                    return super().get_real(vrs)
                items.append(f"v[{slot}]" if slot is not None else f"o.{attr}")
            namespace: dict[str, Any] = {}
            exec(f"def fetch(o, v):\n    return [{', '.join(items)}]\n", namespace)  # noqa: S102
            fetch = self._slot_get[key] = namespace["fetch"]
        return fetch(self, self._values)

    # ------------------------------------------------------------------ FMI
    def _params(self) -> MultibodyParams:
        return MultibodyParams(
            load_mass=float(self.load_mass), wire_EA=float(self.wire_EA),
            wire_damping_ratio=float(self.wire_damping_ratio),
            column_mass=float(self.column_mass), boom_mass=float(self.boom_mass), jib_mass=float(self.jib_mass),
            slew_damping=float(self.slew_damping), boom_damping=float(self.boom_damping),
            jib_damping=float(self.jib_damping), locked=bool(self.crane_locked),
            load_size=(float(self.load_size_x), float(self.load_size_y), float(self.load_size_z)),
            load_volume=float(self.load_volume), hook_height=float(self.load_hook_height),
            drag_coefficient=float(self.load_drag_coefficient),
            added_mass_coefficient=float(self.load_added_mass_coefficient),
            water_density=float(self.water_density), deck_friction=float(self.deck_friction),
            max_step=float(self.solver_max_step), integrator=INTEGRATORS[int(self.solver_integrator)],
        )

    def enter_initialization_mode(self) -> None:
        super().enter_initialization_mode()
        # From the values set before initialization (cranesim's master sets them all then; its
        # direct mode reads the attributes without a get call)
        self._update_holds(self._start_angles())
        # While initializing, every get refreshes the holding efforts from the parameters set so
        # far (libcosim sets them during initialization). An instance attribute, so the class's
        # fast get path stays as it is for stepping.
        self.get_real = self._get_real_initializing

    def _get_real_initializing(self, vrs: list[int]) -> list[float]:
        self._update_holds(self._start_angles())
        return CranesimSlave.get_real(self, vrs)

    def _start_angles(self) -> tuple[float, float, float]:
        angles = [float(self.slew_angle0), float(self.boom_angle0), float(self.jib_angle0)]
        g = _DEFAULTS.geometry
        for i, limits in enumerate((g.slew_range, g.boom_range, g.jib_range)):
            if limits is not None:  # the end stops clip the start angles, as the model's reset does
                angles[i] = min(max(angles[i], limits[0]), limits[1])
        return angles[0], angles[1], angles[2]

    def _update_holds(self, angles: tuple[float, float, float]) -> None:
        if bool(self.crane_locked):  # the structure carries the load; the effort inputs are ignored
            self.slew_torque_hold = self.boom_cyl_force_hold = self.jib_cyl_force_hold = 0.0
            return
        try:
            params = self._params()
            torque, boom, jib = static_cylinder_forces(params, angles, params.load_mass * params.gravity,
                                                       float(self.roll), float(self.pitch))
        except Exception:  # noqa: BLE001 - a bad parameter is reported when initialization ends
            return
        self.slew_torque_hold, self.boom_cyl_force_hold, self.jib_cyl_force_hold = torque, boom, jib

    def exit_initialization_mode(self) -> None:
        self.__dict__.pop("get_real", None)
        self._update_holds(self._start_angles())
        # an exception here would become fmi2Fatal: log it and let the first step fail
        try:
            if not 0 <= int(self.solver_integrator) < len(INTEGRATORS):
                raise ValueError(f"solver.integrator must be 0..{len(INTEGRATORS) - 1}")
            model = CraneMultibodyModel(self._params())
            model.bind(self)  # the model reads this slave's input variables directly
            for message in model.reset(float(self.slew_angle0), float(self.boom_angle0), float(self.jib_angle0),
                                       float(self.sway_x0), float(self.sway_y0)):
                self.log(message, Fmi2Status.warning)
            self._model = model
            self._values = model.values
        except Exception:  # noqa: BLE001 - see above
            self._model = None
            self.log(f"CraneMultibody initialisation failed:\n{traceback.format_exc()}", Fmi2Status.error)

    def step(self, current_time: float, step_size: float) -> bool:
        model = self._model
        if model is None:
            self.log("CraneMultibody was not initialised (see the initialisation error)", Fmi2Status.error)
            return False
        model.step(step_size)
        values = self._values = model.values
        if not math.isfinite(sum(self._finite_slots(values))):
            self.log(f"CraneMultibody state is no longer finite at t={current_time + step_size}",
                     Fmi2Status.error)
            return False
        return True

    def terminate(self) -> None:
        # the model refers back to this slave (bind): dropping it here frees both at
        # fmi2FreeInstance instead of at the garbage collector's next pass
        self._model = None

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        return {} if self._model is None else {"model": self._model.get_state()}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        if self._model is not None and "model" in state:
            self._model.set_state(state["model"])
            self._values = self._model.values


for _attr in _OUTPUT_ATTRS:
    setattr(CraneMultibody, _attr, _output_property(SLOT[_attr]))
