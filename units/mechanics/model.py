"""Crane multibody model on MuJoCo: plain Python, testable without FMI.

:class:`CraneMultibodyModel` owns one ``MjModel`` (built from :class:`MultibodyParams`, the
static side) and one ``MjData`` (the state). Its caller fills :attr:`inputs`, calls
:meth:`step` and reads :attr:`outputs`, as the FMU slave does once per communication step.

Prescribed ship motion. The ship is a body on three joints (heave slide, pitch and roll
hinges) with a huge armature A (1e12, against the crane's ~1e8 kg m2 about them). The
joints' positions and velocities are overwritten with the values the inputs prescribe (a
Taylor extrapolation from the sample's time) at every substep's start, or, on the lean path
of one Euler step per communication step, at the step's end, where the next step starts
(see :meth:`CraneMultibodyModel.step`), and the generalised force
``A * a - R`` is applied, with ``a`` the prescribed acceleration and ``R`` the force the rest
of the system took from those joints in the previous substep; the joints then accelerate
by ``a`` to within ``|dR| / A``, so the crane feels exactly the base acceleration (measured
|qacc - a| below 1e-9 rad/s2 under heave, roll and pitch; 5e-6 without R). Compared on a
10 t payload under a 1 m / 10 s heave (``benchmarks/mechanics_deck.py``): the deck is within
2e-7 m of the prescribed heave before each overwrite and the tension within 0.08 % of
m (g + a) (the bounce the heave's start-up jerk excites), where a mocap body with a stiff
weld (solref 0.005) lags by 6 mm and its weld spring puts 68 % of mg of ripple into the
tension. A locked crane (``params.locked``) holds its three joints the same way.

Wire. A spatial tendon from the jib tip to the hook carries an actuator whose force is
the affine ``-(k (d - L) + c (d' - L'))`` clamped to pulling only (``forcerange [-inf, 0]``)
while the wire is taut (``d > L`` where the substep starts, the state MuJoCo's Euler step
takes its forces from), and no force at all while it is slack: the damper does not pull a
slack wire that is closing (tested by letting a payload drop into its wire, energy
included); ``k = EA/L`` and ``c = xi 2 sqrt(k m)`` are rewritten when the paid-out length
input changes, which is extrapolated linearly over the step with its rate. The damping acts
on the stretch rate ``d' - L'``, not on ``d'``, so paying out at constant speed does not
brake the payload. The reported tension is the same law at the step's end. See
docs/physics.md.

Water. Below the surface (world z = wave elevation input) the payload gets, in proportion
to its submerged fraction s (from its centre height and box height; its tilt is ignored):
buoyancy ``rho g V s``; quadratic drag ``0.5 rho Cd A_i |v_i| v_i`` per world axis with the
box's projected areas; added mass ``Ca rho V s`` as extra body mass (its weight cancelled by
an equal upward force), and on entry the momentum term ``-dm_a/dt v`` (water slamming).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from units.common.crane_geometry import DEFAULT_ATTITUDE, ship_rotation
from units.mechanics.mjcf import build_mjcf
from units.mechanics.params import MultibodyParams

INPUT_NAMES = (
    "heave", "heave_rate", "heave_acc", "roll", "roll_rate", "roll_acc", "pitch", "pitch_rate", "pitch_acc",
    "surge", "surge_rate", "surge_acc", "sway", "sway_rate", "sway_acc", "yaw", "yaw_rate", "yaw_acc",
    "slew_torque", "boom_cyl_force", "jib_cyl_force", "wire_length", "wire_length_rate", "wave_elevation",
)
OUTPUT_NAMES = (
    "slew_angle", "slew_rate", "boom_angle", "boom_rate", "jib_angle", "jib_rate",
    "boom_cyl_stroke", "boom_cyl_velocity", "jib_cyl_stroke", "jib_cyl_velocity",
    "tip_x", "tip_y", "tip_z", "tip_vx", "tip_vy", "tip_vz",
    "load_x", "load_y", "load_z", "load_vx", "load_vy", "load_vz",
    "load_qw", "load_qx", "load_qy", "load_qz",
    "base_z", "sway_x", "sway_y", "wire_tension", "wire_distance", "load_submerged", "load_contact",
)


# The ship's prescribed joints in the MJCF's order, each as value, rate, acceleration (the deck inputs).
SHIP_JOINTS = ("surge", "sway", "heave", "yaw", "pitch", "roll")
DECK_INPUTS = tuple(f"{dof}{suffix}" for dof in SHIP_JOINTS for suffix in ("", "_rate", "_acc"))
_deck_of = operator.attrgetter(*DECK_INPUTS)


class MultibodyInputs:
    """Inputs of one step (SI units); the FMU slave binds its own variables instead."""

    __slots__ = INPUT_NAMES

    def __init__(self) -> None:
        for name in INPUT_NAMES:
            setattr(self, name, 0.0)
        self.wire_length = 10.0

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in INPUT_NAMES}


# One step's values, in the order MuJoCo's sensordata holds them (the MJCF's sensors), then what
# Python derives; the outputs are views of this list (names with "_" are not outputs). The strokes'
# slots hold the cylinders' lengths until the step's end takes the minimum lengths off.
VALUE_LAYOUT = (
    "slew_angle", "boom_angle", "jib_angle", "slew_rate", "boom_rate", "jib_rate",
    "boom_cyl_stroke", "boom_cyl_velocity", "jib_cyl_stroke", "jib_cyl_velocity", "wire_distance", "_wire_rate",
    "tip_x", "tip_y", "tip_z", "tip_vx", "tip_vy", "tip_vz", "_hook_x", "_hook_y", "_hook_z",
    "_base_x", "_base_y", "base_z",
    "load_x", "load_y", "load_z", "load_qw", "load_qx", "load_qy", "load_qz", "load_vx", "load_vy", "load_vz",
    "sway_x", "sway_y", "wire_tension", "load_submerged", "load_contact", "mechanical_energy",
)
SLOT = {name: i for i, name in enumerate(VALUE_LAYOUT)}
N_SENSOR_VALUES = SLOT["sway_x"]  # what sensordata fills; the rest is derived
assert set(OUTPUT_NAMES) <= set(SLOT)


def initial_values() -> list:
    """The value list before a first step: zeros, an upright payload, no contact."""
    values: list = [0.0] * len(VALUE_LAYOUT)
    values[SLOT["load_qw"]] = 1.0
    values[SLOT["load_contact"]] = False
    return values


def _value_property(slot: int) -> property:
    def get(self: Any) -> Any:
        return self._owner.values[slot]

    def put(self: Any, value: Any) -> None:
        self._owner.values[slot] = value

    return property(get, put)


class MultibodyOutputs:
    """Outputs at the end of the last step (world frame positions and velocities): attribute
    views of the model's value list (:data:`VALUE_LAYOUT`), which each step replaces whole."""

    __slots__ = ("_owner",)

    def __init__(self, owner: Any) -> None:
        self._owner = owner  # anything with a ``values`` list

    def as_dict(self) -> dict[str, float | bool]:
        return {name: getattr(self, name) for name in OUTPUT_NAMES}


for _name in OUTPUT_NAMES:
    setattr(MultibodyOutputs, _name, _value_property(SLOT[_name]))


@dataclass(frozen=True)
class GeomShape:
    """A drawable geom: MuJoCo type name, size (MuJoCo's half-sizes), colour, and its body."""

    name: str
    body: str
    kind: str
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]


_GEOM_KIND = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
              int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere", int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule"}


_CLOCK_START = 1.0
_WIRE_DIST = 10  # index of the wire's tendon length (the tip-hook distance) in sensordata
_SLACK = (math.nan, math.nan)  # _bias_key of a slack wire (the MJCF's bias): equal to no length

_mj_step, _mj_step1, _mj_step2 = mujoco.mj_step, mujoco.mj_step1, mujoco.mj_step2
_sqrt, _atan2 = math.sqrt, math.atan2


def _quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the smallest rotation taking unit vector a to b."""
    w = 1.0 + float(np.dot(a, b))
    if w < 1e-12:  # opposite: any perpendicular axis
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([0.0, *axis])
    q = np.array([w, *np.cross(a, b)])
    return q / np.linalg.norm(q)


class CraneMultibodyModel:
    """Knuckle-boom crane on a prescribed ship, wire and payload, integrated by MuJoCo."""

    def __init__(self, params: MultibodyParams | None = None) -> None:
        self.params = params or MultibodyParams()
        self.xml = build_mjcf(self.params)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.inputs = MultibodyInputs()
        self.values = initial_values()
        self.outputs = MultibodyOutputs(self)
        m = self.model
        p = self.params

        def jid(name: str) -> int:
            return int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)])

        self._ship_dofs = tuple(jid(f"ship_{dof}") for dof in SHIP_JOINTS)
        self._crane_dofs = (jid("slew"), jid("boom"), jid("jib"))
        if self._ship_dofs != (0, 1, 2, 3, 4, 5) or self._crane_dofs != (6, 7, 8):
            raise RuntimeError("unexpected joint layout in the generated MJCF")
        self._load_qpos = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "load")])
        self._load_dof = jid("load")
        self._load_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "load")
        self._wire_act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "wire")
        self._act_ids = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
                              for name in ("slew", "boom_cyl", "jib_cyl"))
        if m.nsensordata != N_SENSOR_VALUES:
            raise RuntimeError("unexpected sensor layout in the generated MJCF")
        self._n_prescribed = 9 if p.locked else 6
        # cached views into MuJoCo's buffers: each attribute access would build a new array
        d = self.data
        self._qpos, self._qvel, self._qacc = d.qpos, d.qvel, d.qacc
        self._qfrc_applied, self._sensordata = d.qfrc_applied, d.sensordata
        self._body_mass, self._dof_m0 = m.body_mass, m.dof_M0
        # The per-step scalar traffic goes through memoryviews of the same buffers: they take and
        # give Python floats at half numpy's cost per element, and no float64 arithmetic follows.
        self._qpos_mv, self._qvel_mv, self._qacc_mv = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.qacc)
        self._qfrc_mv, self._ctrl_mv = memoryview(d.qfrc_applied), memoryview(d.ctrl)
        self._xfrc_mv = memoryview(d.xfrc_applied[self._load_body])
        self._wire_bias_mv = memoryview(m.actuator_biasprm[self._wire_act])
        self._opt = m.opt
        self._euler = int(m.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_EULER)
        self._locked = p.locked
        self._lean = self._euler and not p.locked  # step()'s lean path: see there
        self._mj_h = float(m.opt.timestep)  # the timestep MuJoCo holds (read in mj_step1 too)
        self._sens_mv = memoryview(d.sensordata)
        self._energy_mv = memoryview(d.energy)
        ship_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ship")
        self._ship_weight = float(m.body_mass[ship_body]) * p.gravity
        self._views = (self._qpos_mv, self._qvel_mv, self._qfrc_mv, self._qacc_mv, self._ctrl_mv, self._sens_mv)
        self._bias_key = _SLACK  # what the wire actuator's bias holds: see _write_bias
        self._law_length, self._law_kc = math.nan, (0.0, 0.0)
        self._arm = p.prescribed_armature
        self._lz = p.load_size[2]
        self._half_lz = 0.5 * p.load_size[2]
        # c = (xi 2) sqrt(k m): the product in the order the formula reads, so (xi 2) can be kept
        self._wire = (p.wire_EA, p.wire_min_length, p.load_mass, p.wire_damping_ratio * 2.0)
        self._residual = [0.0] * self._n_prescribed
        self._angles0 = (0.0, 0.0, 0.0)
        self._added_mass = 0.0
        lx, ly, lz = p.load_size
        self._drag = (0.5 * p.water_density * p.drag_coefficient * ly * lz,
                      0.5 * p.water_density * p.drag_coefficient * lx * lz,
                      0.5 * p.water_density * p.drag_coefficient * lx * ly)
        self._full_added_mass = p.added_mass_coefficient * p.water_density * p.load_volume
        self._full_buoyancy = p.water_density * p.gravity * p.load_volume
        self._min_cyl = (p.geometry.boom_cylinder.min_length, p.geometry.jib_cylinder.min_length)
        self.steps = 0
        self._clock = _CLOCK_START
        self._deck_sample: tuple[float, ...] = ()
        self._deck_age = 0.0
        self._water_eta = math.nan  # wave elevation _set_water last used
        self._plan_dt = math.nan  # step size the substep plan (_plan_n, _plan_h) is for
        self._plan_n, self._plan_h = 1, math.nan
        self._lean_dt = math.nan  # see _update_lean
        # True while MjData holds mj_step1's results for the current state, taken by _finish (or
        # set_state) with the deck joints already where the next step starts: see step().
        self._primed = False

    def bind(self, inputs: Any) -> None:
        """Read inputs from another object with the same attribute names.

        The FMU slave binds itself: its input variables' attributes carry exactly these names,
        so no value is copied between the FMI layer and the model (24 of them a step). Its
        outputs read :attr:`values`, the list each step leaves (no copy either).
        """
        self.inputs = inputs

    # ------------------------------------------------------------------ set-up
    def reset(self, slew: float = DEFAULT_ATTITUDE[0], boom: float = DEFAULT_ATTITUDE[1],
              jib: float = DEFAULT_ATTITUDE[2], sway_x: float = 0.0, sway_y: float = 0.0) -> list[str]:
        """Initial state from the current inputs (ship pose, wire length) and initial angles.

        The payload hangs still at its static stretch below the tip, or at the sway angles
        given (released from rest, stretched by the tension at that instant, m g cos phi);
        if that would put it inside the hull it rests on the deck instead. Angles outside
        the end stops are clipped; the messages returned say so.
        """
        m, d, p, g = self.model, self.data, self.params, self.params.geometry
        warnings: list[str] = []
        mujoco.mj_resetData(m, d)
        self._primed = False
        # MuJoCo answers a bad state (NaN, huge accelerations) by silently resetting the data,
        # clock included; starting the clock at 1 s lets step() tell a reset from progress.
        d.time = self._clock = _CLOCK_START
        self._deck_sample, self._deck_age = (), 0.0
        self._residual = [0.0] * self._n_prescribed
        angles = [slew, boom, jib]
        limits = [g.slew_range, g.boom_range, g.jib_range]
        for i, name in enumerate(("slew", "boom", "jib")):
            if limits[i] is not None and not limits[i][0] <= angles[i] <= limits[i][1]:
                clipped = min(max(angles[i], limits[i][0]), limits[i][1])
                warnings.append(f"{name} angle {angles[i]:.6g} rad is outside its end stops "
                                f"[{limits[i][0]:.6g}, {limits[i][1]:.6g}]: using {clipped:.6g}")
                angles[i] = clipped
        self._angles0 = tuple(angles)
        self._set_prescribed(0.0)
        self._qpos[6:9] = angles
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        tip_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
        tip = d.site_xpos[tip_id].copy()
        vel6 = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, tip_id, vel6, 0)
        tip_vel, ship_omega = vel6[3:].copy(), vel6[:3].copy()  # the crane does not move on the deck

        direction = np.array([math.tan(sway_x), math.tan(sway_y), -1.0])
        direction /= np.linalg.norm(direction)
        cos_phi = -direction[2]
        length = max(self.inputs.wire_length, p.wire_min_length)
        k = p.wire_stiffness(length)
        up = np.array([0.0, 0.0, 1.0])
        quat = _quat_between(up, -direction)
        axis_z = -direction  # the payload hangs in line with the wire
        com = tip
        for _ in range(50):  # buoyancy depends on depth, depth on the stretch: fixed point
            s = self._submerged_fraction(float(com[2]), self.inputs.wave_elevation)
            tension = max(p.load_mass * p.gravity - self._full_buoyancy * s, 0.0) * cos_phi
            hook = tip + (length + tension / k) * direction
            new_com = hook - p.hook_height * axis_z
            if np.max(np.abs(new_com - com)) < 1e-12:
                break
            com = new_com
        com, quat = self._out_of_hull(com, quat, warnings)
        self._qpos[self._load_qpos:self._load_qpos + 3] = com
        self._qpos[self._load_qpos + 3:self._load_qpos + 7] = quat
        # the payload starts moving with the ship (rigidly with the tip), so no jerk at t = 0
        self._qvel[self._load_dof:self._load_dof + 3] = tip_vel + np.cross(ship_omega, com - tip)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        self._qvel[self._load_dof + 3:self._load_dof + 6] = rot.reshape(3, 3).T @ ship_omega  # body frame
        self._prime_residual()
        self._finish(0.0)
        # The first step goes the general way, from the deck its own inputs prescribe: between
        # here and there a master may still change them (libcosim and cranesim's master hand
        # over the t = 0 values at different points), and the lean path would start from these.
        self._primed = False
        self.steps = 0
        return warnings

    def _out_of_hull(self, com: np.ndarray, quat: np.ndarray,
                     warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Lift a payload that would start inside the hull onto the deck, level with it."""
        p, inp = self.params, self.inputs
        rot = ship_rotation(inp.roll, inp.pitch, inp.yaw)
        origin = np.array([inp.surge, inp.sway, inp.heave])
        local = rot.T @ (com - origin)
        lx, ly, lz = p.load_size
        half_diag = 0.5 * math.sqrt(lx * lx + ly * ly)
        inside = (abs(local[0]) < p.hull_length / 2 + half_diag and abs(local[1]) < p.hull_beam / 2 + half_diag
                  and local[2] - 0.5 * lz < p.deck_height and local[2] + 0.5 * lz > p.deck_height - p.hull_depth)
        if not inside:
            return com, quat
        local[2] = p.deck_height + 0.5 * lz
        warnings.append("the hanging payload would start inside the hull: it starts resting on the deck")
        world = rot @ local + origin
        ship_quat = np.zeros(4)
        mujoco.mju_mat2Quat(ship_quat, rot.flatten())
        return world, ship_quat

    # ------------------------------------------------------------------ stepping
    def _submerged_fraction(self, z: float, eta: float) -> float:
        lz = self.params.load_size[2]
        s = (eta - (z - 0.5 * lz)) / lz
        return 0.0 if s <= 0.0 else (1.0 if s >= 1.0 else s)

    def _deck_inputs(self) -> tuple[float, ...]:
        """The deck inputs in joint order (:data:`SHIP_JOINTS`), each as value, rate, acceleration."""
        return _deck_of(self.inputs)

    def _set_prescribed(self, tau: float, deck: tuple[float, ...] | None = None) -> None:
        """Overwrite the prescribed joints with the deck inputs' Taylor extrapolation at tau."""
        deck = self._deck_inputs() if deck is None else deck
        qpos, qvel, qfrc = self._qpos_mv, self._qvel_mv, self._qfrc_mv
        arm = self._arm
        half = 0.5 * tau * tau
        res = self._residual
        for i in range(6):
            x, xd, xdd = deck[3 * i], deck[3 * i + 1], deck[3 * i + 2]
            qpos[i] = x + xd * tau + xdd * half
            qvel[i] = xd + xdd * tau
            qfrc[i] = arm * xdd - res[i]
        if self._n_prescribed == 9:
            qpos[6], qpos[7], qpos[8] = self._angles0
            qvel[6] = qvel[7] = qvel[8] = 0.0
            qfrc[6], qfrc[7], qfrc[8] = -res[6], -res[7], -res[8]

    def _prime_residual(self) -> None:
        """The force the prescribed joints give the rest at the current state (first step's R)."""
        m, d = self.model, self.data
        self._residual = [0.0] * self._n_prescribed
        self._set_prescribed(0.0)
        self._set_water()
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_sensorPos(m, d)  # the tip-hook distance, for the wire law
        self._set_wire(0.0, self._sens_mv[_WIRE_DIST])
        mujoco.mj_forward(m, d)
        arm = self.params.prescribed_armature
        self._residual = [arm * float(self._qacc[i]) - float(self._qfrc_applied[i])
                          for i in range(self._n_prescribed)]
        d.qacc_warmstart[:] = 0.0  # keep the first step's solver start as it was before priming

    def _set_wire(self, tau: float, dist: float) -> None:
        """The wire actuator for the substep starting tau into the step, at tip-hook distance dist.

        The paid-out length is the input extrapolated to tau with its rate (never below the
        shortest wire). Taut (dist above that length), the affine law of :meth:`_write_bias`,
        which the actuator's force range clamps to pulling; slack, no force at all, the damper's
        included: a slack wire snapping taut must not pull before it is taut. MuJoCo's Euler step
        evaluates the force once, at the substep's start, which is where this decides; the
        reported tension (:meth:`_finish`) is the same law at the step's end."""
        rate = self.inputs.wire_length_rate
        length = self.inputs.wire_length + rate * tau
        if length < self._wire[1]:
            length = self._wire[1]
        if dist > length:
            if length != self._bias_key[0] or rate != self._bias_key[1]:
                self._write_bias(length, rate)
        elif self._bias_key is not _SLACK:
            self._write_bias(None, 0.0)

    def _write_bias(self, length: float | None, rate: float) -> None:
        """The actuator's bias for a taut wire of this paid-out length and rate (None: slack):
        force ``-(k (d - L) + c (d' - L'))`` with ``k = EA / L``, ``c = xi 2 sqrt(k m)``.

        ``_bias_key`` says what the model holds, so an unchanged law is not written again."""
        bias = self._wire_bias_mv
        if length is None:
            bias[0] = bias[1] = bias[2] = 0.0
            self._bias_key = _SLACK
            return
        ea, _, mass, c2 = self._wire
        k = ea / length
        c = c2 * _sqrt(k * mass)
        bias[0] = k * length + c * rate
        bias[1] = -k
        bias[2] = -c
        self._bias_key = (length, rate)

    def _set_water(self) -> None:
        """Buoyancy, drag, added mass and slamming on the payload from its current state."""
        eta = self._water_eta = self.inputs.wave_elevation
        lz = self._lz
        s = (eta - (self._qpos_mv[self._load_qpos + 2] - 0.5 * lz)) / lz
        if s <= 0.0:
            if self._added_mass != 0.0:
                self._set_added_mass(0.0)
                xfrc = self._xfrc_mv
                xfrc[0] = xfrc[1] = xfrc[2] = 0.0
            return
        if s > 1.0:
            s = 1.0
        qvel, j = self._qvel_mv, self._load_dof
        vx, vy, vz = qvel[j], qvel[j + 1], qvel[j + 2]
        cx, cy, cz = self._drag
        added = self._full_added_mass * s
        fx = -cx * s * abs(vx) * vx
        fy = -cy * s * abs(vy) * vy
        fz = -cz * s * abs(vz) * vz + self._full_buoyancy * s + added * self.params.gravity
        if s < 1.0 and vz < 0.0:  # entering: the water taken along needs momentum
            mdot = self._full_added_mass * (-vz) / lz
            fx -= mdot * vx
            fy -= mdot * vy
            fz -= mdot * vz
        xfrc = self._xfrc_mv
        xfrc[0] = fx
        xfrc[1] = fy
        xfrc[2] = fz
        if added != self._added_mass:
            self._set_added_mass(added)

    def _set_added_mass(self, added: float) -> None:
        # Gravity reads body_mass, but MuJoCo takes the mass matrix of a "simple" body (a free
        # body whose frame is its inertial frame) from dof_M0, fixed at compile time: set both.
        self._added_mass = added
        mass = self.params.load_mass + added
        self._body_mass[self._load_body] = mass
        j = self._load_dof
        self._dof_m0[j] = self._dof_m0[j + 1] = self._dof_m0[j + 2] = mass

    def _plan(self, dt: float) -> None:
        if not 0.0 < dt < math.inf:  # NaN fails this too
            raise ValueError(f"step size must be positive and finite, got {dt!r}")
        n = max(1, math.ceil(dt / self.params.max_step - 1e-9))
        self._plan_dt, self._plan_n, self._plan_h = dt, n, dt / n
        self._update_lean()

    def step(self, dt: float) -> None:
        """Advance by dt (s) in equal substeps no longer than ``params.max_step``.

        The lean path (one Euler substep, free crane, MjData primed by the last step): MuJoCo's
        step is split at the point where the state's kinematics are done. The previous step ended
        with the deck joints at their prescribed values and ``mj_step1`` (kinematics, sensors,
        constraints, velocity forces) on that state, which gave its outputs; this step only sets
        what ``mj_step2`` reads (efforts, wire bias, the deck's prescribed force) and runs it, then
        writes the deck joints for the step's end and runs ``mj_step1`` for the outputs, which is
        the next step's first half. So a step costs one ``mj_step`` of MuJoCo work. A new deck
        sample takes effect through the prescribed force at once and through the joints' values
        at the step's end (the joints start the step where the previous sample's extrapolation
        put them, within the samples' jerk times h^3 / 6 of the new one: 4e-11 m in a 1 m / 10 s
        heave sampled every 1 ms); see docs/physics.md.
        """
        # A step size off the last one by rounding is the same step: libcosim derives it from its
        # nanosecond clock (0.0009999999999999992, then 0.0010000000000000009 for 1 ms), and
        # MuJoCo keeps its timestep, so that every master takes the same path with the same h.
        if dt != self._plan_dt and not abs(dt - self._plan_dt) <= 1e-12 * dt:
            self._plan(dt)
        # The deck inputs may come from a slower unit (ShipMotion at 10 ms): while they are held,
        # extrapolate from the time they were sampled, not from this step's start.
        deck = _deck_of(self.inputs)
        if deck == self._deck_sample:
            age = self._deck_age
        else:
            self._deck_sample = deck
            age = 0.0
        if self._primed and self._lean_dt == self._plan_dt:
            self._lean_step(dt, deck, age)
        else:
            self._general_step(dt, deck, age)
        self.steps += 1

    def _lean_step(self, dt: float, deck: tuple[float, ...], age: float) -> None:
        """step() on the lean path, written out in one function (see step())."""
        self._primed = False
        inp, m, d = self.inputs, self.model, self.data
        qpos, qvel, qfrc, qacc, ctrl, sens = self._views
        i0, i1, i2 = self._act_ids
        ctrl[i0] = inp.slew_torque
        ctrl[i1] = inp.boom_cyl_force
        ctrl[i2] = inp.jib_cyl_force
        arm = self._arm
        (x0, x0d, x0dd, x1, x1d, x1dd, x2, x2d, x2dd, x3, x3d, x3dd, x4, x4d, x4dd, x5, x5d, x5dd) = deck
        r0, r1, r2, r3, r4, r5 = self._residual
        qfrc[0] = arm * x0dd - r0
        qfrc[1] = arm * x1dd - r1
        qfrc[2] = arm * x2dd - r2
        qfrc[3] = arm * x3dd - r3
        qfrc[4] = arm * x4dd - r4
        qfrc[5] = arm * x5dd - r5
        ea, min_length, mass, c2 = self._wire
        rate = inp.wire_length_rate  # _set_wire at tau = 0, written out
        length = inp.wire_length
        if length < min_length:
            length = min_length
        if sens[_WIRE_DIST] > length:
            key = self._bias_key
            if length != key[0] or rate != key[1]:
                self._write_bias(length, rate)
        elif self._bias_key is not _SLACK:
            self._write_bias(None, 0.0)
        eta = inp.wave_elevation
        if eta != self._water_eta:
            # a new wave elevation can change the added mass, which mj_step1 read (mass matrix,
            # gravity): then the first half again
            mass = self._added_mass
            self._set_water()
            if self._added_mass != mass:
                _mj_step1(m, d)
        _mj_step2(m, d)
        self._residual = (arm * qacc[0] - qfrc[0], arm * qacc[1] - qfrc[1], arm * qacc[2] - qfrc[2],
                          arm * qacc[3] - qfrc[3], arm * qacc[4] - qfrc[4], arm * qacc[5] - qfrc[5])
        self._clock += dt
        if d.time < self._clock - 0.5 * dt:
            self._diverged()
        # _finish, written out: the deck joints at the step's end, kinematics, outputs
        self._deck_age = t = age + dt
        half = 0.5 * t * t
        qpos[0] = x0 + x0d * t + x0dd * half
        qpos[1] = x1 + x1d * t + x1dd * half
        qpos[2] = z = x2 + x2d * t + x2dd * half
        qpos[3] = yaw = x3 + x3d * t + x3dd * half
        qpos[4] = pitch = x4 + x4d * t + x4dd * half
        qpos[5] = x5 + x5d * t + x5dd * half
        qvel[0] = v0 = x0d + x0dd * t
        qvel[1] = v1 = x1d + x1dd * t
        qvel[2] = v2 = x2d + x2dd * t
        qvel[3] = v3 = x3d + x3dd * t
        qvel[4] = v4 = x4d + x4dd * t
        qvel[5] = v5 = x5d + x5dd * t
        if self._added_mass != 0.0 or eta != self._water_eta or qpos[self._load_qpos + 2] < eta + self._half_lz:
            self._set_water()
        _mj_step1(m, d)
        # _crane_energy, written out: MuJoCo's energy less the deck joints' armature and the ship
        # body (mass 1, unit inertia), less the added mass's weight, plus the wire strain below
        en = self._energy_mv
        squares = v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3 + v4 * v4 + v5 * v5
        energy = (en[0] + en[1] - 0.5 * arm * squares
                  - (0.5 * (squares - 2.0 * math.sin(pitch) * v3 * v5) + self._ship_weight * z))
        v = self._sensordata.tolist()
        min_boom, min_jib = self._min_cyl
        v[6] -= min_boom
        v[8] -= min_jib
        tx, ty, tz, hx, hy, hz = v[12], v[13], v[14], v[18], v[19], v[20]
        wz = hz - tz
        length = inp.wire_length + rate * dt
        if length < min_length:
            length = min_length
        dist = v[10]
        if dist > length:
            if length != self._law_length:
                k = ea / length
                self._law_length, self._law_kc = length, (k, c2 * _sqrt(k * mass))
            k, c = self._law_kc
            stretch = dist - length
            tension = k * stretch + c * (v[11] - rate)
            if tension < 0.0:
                tension = 0.0
            energy += 0.5 * k * stretch * stretch
        else:
            tension = 0.0
        if self._added_mass != 0.0:
            energy -= self._added_mass * self.params.gravity * v[26]
        s = (eta - v[26] + self._half_lz) / self._lz
        ex, ey = hx - tx, hy - ty
        if yaw != 0.0:  # the wire's angles in the ship's vertical planes
            cy, sy = math.cos(yaw), math.sin(yaw)
            ex, ey = cy * ex + sy * ey, cy * ey - sy * ex
        v += (_atan2(ex, -wz), _atan2(ey, -wz), tension, 0.0 if s <= 0.0 else (1.0 if s >= 1.0 else s),
              d.ncon > 0, energy)
        self.values = v
        self._primed = True

    def _general_step(self, dt: float, deck: tuple[float, ...], age: float) -> None:
        """step() in substeps (or RK4, or a locked crane): each from freshly prescribed deck joints."""
        n, h = self._plan_n, self._plan_h
        m, d, inp = self.model, self.data, self.inputs
        self._primed = False
        if not self._locked:  # a locked crane ignores its efforts (ctrl stays 0)
            ctrl, (i0, i1, i2) = self._ctrl_mv, self._act_ids
            ctrl[i0] = inp.slew_torque
            ctrl[i1] = inp.boom_cyl_force
            ctrl[i2] = inp.jib_cyl_force
        if self._mj_h != h:
            self._opt.timestep = self._mj_h = h
            self._update_lean()
        for k in range(n):
            tau = k * h
            self._set_prescribed(age + tau, deck)
            self._set_water()
            if self._euler:
                # the wire law decides on the substep's own start: its kinematics first
                _mj_step1(m, d)
                self._set_wire(tau, self._sens_mv[_WIRE_DIST])
                _mj_step2(m, d)
            else:  # RK4 has no split step: the distance of the last evaluation decides
                self._set_wire(tau, self._sens_mv[_WIRE_DIST])
                _mj_step(m, d)
            self._take_residual()
        self._clock += dt
        if d.time < self._clock - 0.5 * h:
            self._diverged()
        self._deck_age = age = age + dt
        self._finish(dt, age, deck)

    def _diverged(self) -> None:
        # MuJoCo reset the data to t=0: see reset()
        d = self.data
        self._clock = d.time
        raise RuntimeError(f"MuJoCo diverged (bad qacc/qpos/qvel) within the step ending at t={d.time:.6g} s: "
                           "the state was reset; reduce solver.max_step or check the efforts")

    def _update_lean(self) -> None:
        """The step size the lean path takes (NaN: none): one Euler substep of the timestep
        MuJoCo holds, on a free crane."""
        lean = self._lean and self._plan_n == 1 and self._mj_h == self._plan_h
        self._lean_dt = self._plan_dt if lean else math.nan

    def _take_residual(self) -> None:
        """R of the substep just taken: the force the prescribed joints gave the rest."""
        arm, qacc, qfrc = self._arm, self._qacc_mv, self._qfrc_mv
        self._residual = [arm * qacc[i] - qfrc[i] for i in range(self._n_prescribed)]

    def _finish(self, tau: float, deck_tau: float | None = None, deck: tuple[float, ...] | None = None) -> None:
        """Prescribed joints to their values at deck_tau (default tau), kinematics, outputs.

        Only the joints' values: their force is written where the next step starts."""
        deck = self._deck_inputs() if deck is None else deck
        t = tau if deck_tau is None else deck_tau
        half = 0.5 * t * t
        qpos, qvel = self._qpos_mv, self._qvel_mv
        for i in range(6):
            x, xd, xdd = deck[3 * i], deck[3 * i + 1], deck[3 * i + 2]
            qpos[i] = x + xd * t + xdd * half
            qvel[i] = xd + xdd * t
        if self._locked:
            qpos[6], qpos[7], qpos[8] = self._angles0
            qvel[6] = qvel[7] = qvel[8] = 0.0
        # dry and staying dry (no added mass to take off): the water forces stay zero
        eta = self.inputs.wave_elevation
        if self._added_mass != 0.0 or eta != self._water_eta or qpos[self._load_qpos + 2] < eta + self._half_lz:
            self._set_water()
        _mj_step1(self.model, self.data)
        v = self._sensordata.tolist()
        min_boom, min_jib = self._min_cyl
        v[6] -= min_boom
        v[8] -= min_jib
        tx, ty, tz, hx, hy, hz = v[12], v[13], v[14], v[18], v[19], v[20]
        wz = hz - tz
        # the law _set_wire applies, at the step's end: nothing while slack, pulling only while taut
        ea, min_length, mass, c2 = self._wire
        rate = self.inputs.wire_length_rate
        length = self.inputs.wire_length + rate * tau
        if length < min_length:
            length = min_length
        dist = v[10]
        if dist > length:
            if length != self._law_length:  # k and c of the last length: a steady wire reuses them
                k = ea / length
                self._law_length, self._law_kc = length, (k, c2 * _sqrt(k * mass))
            k, c = self._law_kc
            tension = k * (dist - length) + c * (v[11] - rate)
            if tension < 0.0:
                tension = 0.0
        else:
            tension = 0.0
        s = (self._water_eta - v[26] + self._half_lz) / self._lz
        ex, ey = hx - tx, hy - ty
        yaw = qpos[3]
        if yaw != 0.0:  # the wire's angles in the ship's vertical planes
            cy, sy = math.cos(yaw), math.sin(yaw)
            ex, ey = cy * ex + sy * ey, cy * ey - sy * ex
        v += (_atan2(ex, -wz), _atan2(ey, -wz), tension, 0.0 if s <= 0.0 else (1.0 if s >= 1.0 else s),
              self.data.ncon > 0, self._crane_energy(dist, length, v[26]))
        self.values = v
        self._primed = True

    def _crane_energy(self, dist: float, length: float, load_z: float) -> float:
        """Kinetic and gravitational energy of the crane links and the payload plus the wire's
        strain (J), at the state mj_step1 has just taken (``mechanical_energy``; docs/physics.md).

        MuJoCo computes the kinetic ``qvel' M qvel / 2`` and gravitational energy of every body
        (the MJCF enables its energy flag); what belongs to no crane body comes off: the armature
        of the prescribed joints (1e12 against the ship's motion), the ship body's own unit mass
        and inertia at its origin, and the weight of the payload's added mass, which an equal
        buoyancy cancels (the water's kinetic energy, moving with the payload, stays). MuJoCo
        does not know the wire, an actuator: its strain ``k (d - L)^2 / 2`` is added."""
        qvel, arm = self._qvel_mv, self._arm
        prescribed = 0.0
        for i in range(self._n_prescribed):
            prescribed += qvel[i] * qvel[i]
        xd, yd, zd, wd, pd, rd = qvel[0], qvel[1], qvel[2], qvel[3], qvel[4], qvel[5]
        # the ship body: mass 1 at the slides' origin, unit inertia (so |omega|^2 is frame-free); its
        # angular velocity yaw' e_z + pitch' Rz e_y + roll' Rz Ry e_x has |w|^2 = sum of squares -
        # 2 sin(pitch) yaw' roll'
        omega2 = wd * wd + pd * pd + rd * rd - 2.0 * math.sin(self._qpos_mv[4]) * wd * rd
        ship = 0.5 * (xd * xd + yd * yd + zd * zd + omega2) + self._ship_weight * self._qpos_mv[2]
        energy = self._energy_mv[0] + self._energy_mv[1] - 0.5 * arm * prescribed - ship
        if self._added_mass != 0.0:
            energy -= self._added_mass * self.params.gravity * load_z
        if dist > length:
            stretch = dist - length
            energy += 0.5 * self._wire[0] / length * stretch * stretch
        return energy

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, Any]:
        """JSON-serialisable state: restoring it reproduces the continued trajectory exactly."""
        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return {"mj": state.tolist(), "residual": list(self._residual), "angles0": list(self._angles0),
                "steps": self.steps, "clock": self._clock, "timestep": float(m.opt.timestep),
                "deck_sample": list(self._deck_sample), "deck_age": self._deck_age,
                "inputs": {n: getattr(self.inputs, n) for n in INPUT_NAMES},
                "outputs": {n: getattr(self.outputs, n) for n in OUTPUT_NAMES}}

    def set_state(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`get_state`."""
        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(m, d, np.asarray(state["mj"], dtype=float), spec)
        self._residual = [float(x) for x in state["residual"]]
        self._angles0 = tuple(float(x) for x in state["angles0"])
        self.steps = int(state["steps"])
        self._clock = float(state["clock"])
        self._deck_sample = tuple(float(x) for x in state["deck_sample"])
        self._deck_age = float(state["deck_age"])
        m.opt.timestep = self._mj_h = float(state["timestep"])
        self._update_lean()
        for name, value in state["inputs"].items():
            setattr(self.inputs, name, float(value))
        for name, value in state["outputs"].items():
            setattr(self.outputs, name, value)
        self._added_mass = -1.0  # force _set_water to rewrite the body mass
        self._set_water()
        mujoco.mj_step1(m, d)
        self._primed = True  # the deck joints are as _finish left them (they are in the state)

    # ------------------------------------------------------------------ diagnostics
    def wire_energy(self) -> float:
        """Elastic energy in the wire at the current state (J)."""
        p = self.params
        length = max(self.inputs.wire_length, p.wire_min_length)
        stretch = self.outputs.wire_distance - length
        return 0.5 * p.wire_EA / length * stretch * stretch if stretch > 0.0 else 0.0

    def mechanical_energy(self) -> dict[str, float]:
        """Kinetic, gravitational (zero at world z = 0) and wire energy (J), ship DOFs included."""
        m, d = self.model, self.data
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return {"kinetic": float(d.energy[1]), "gravity": float(d.energy[0]), "wire": self.wire_energy()}

    # ------------------------------------------------------------------ drawing
    def shapes(self) -> list[GeomShape]:
        """Every geom to draw, in its body's frame (static: fixed by the parameters)."""
        m = self.model
        out = []
        for gid in range(m.ngeom):
            kind = _GEOM_KIND.get(int(m.geom_type[gid]))
            if kind is None:
                continue
            body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[gid]))
            out.append(GeomShape(
                name=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid), body=body, kind=kind,
                size=tuple(float(x) for x in m.geom_size[gid]), rgba=tuple(float(x) for x in m.geom_rgba[gid]),
                pos=tuple(float(x) for x in m.geom_pos[gid]), quat=tuple(float(x) for x in m.geom_quat[gid])))
        return out

    def body_poses(self) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
        """World pose (position, quaternion w x y z) of every drawn body, at the current state."""
        m, d = self.model, self.data
        return {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): (tuple(d.xpos[b].tolist()),
                                                                   tuple(d.xquat[b].tolist()))
                for b in range(1, m.nbody)}

    def wire_segment(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """World positions of the wire's two ends (jib tip, hook)."""
        d = self.data
        tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        hook = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "hook")
        return tuple(d.site_xpos[tip].tolist()), tuple(d.site_xpos[hook].tolist())
