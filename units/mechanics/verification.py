"""Scenario runners that measure the multibody model against textbook physics.

Each function runs the plain-Python model through one experiment and returns raw
measurements; the analytic values they are compared with live in the tests
(``tests/test_mechanics_*.py``) and in ``benchmarks/mechanics_physics.py``, which prints every
figure. Kept here, not in the tests, so the benchmark reports exactly what the tests check.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from units.common.crane_geometry import DEFAULT_ATTITUDE
from units.mechanics.holding import HoldingActuators
from units.mechanics.model import CraneMultibodyModel, MultibodyInputs
from units.mechanics.params import MultibodyParams
from units.mechanics.statics import static_cylinder_forces

OVER_SIDE = (-math.pi / 2, math.pi / 3, -math.pi / 6)
"""Slew, boom, jib: boom to starboard, tip 18.4 m outboard of the crane and 29.9 m above the sea."""
OVER_DECK = DEFAULT_ATTITUDE
"""Slew, boom, jib: boom forward along the deck, tip 14.2 m above the deck at x = 32.9 m."""

Drive = Callable[[float, MultibodyInputs], None]


def hold_at(model: CraneMultibodyModel, stiffness: float = 1.0e10, damping: float = 1.0e8,
            preload: bool = True, slew_free: bool = False) -> HoldingActuators:
    """Closed-valve actuators holding the model's current attitude (stiff by default)."""
    out, p = model.outputs, model.params
    theta = (out.slew_angle, out.boom_angle, out.jib_angle)
    forces = static_cylinder_forces(p, theta, out.wire_tension) if preload else (0.0, 0.0, 0.0)
    hold = HoldingActuators(out.slew_angle, out.boom_cyl_stroke, out.jib_cyl_stroke, forces[1], forces[2],
                            cylinder_stiffness=stiffness, cylinder_damping=damping)
    if slew_free:
        hold.slew_stiffness = hold.slew_damping = 0.0
    return hold


def simulate(model: CraneMultibodyModel, duration: float, dt: float = 0.001, hold: HoldingActuators | None = None,
             drive: Drive | None = None, record: tuple[str, ...] = (), every: int = 1,
             extra: Callable[[CraneMultibodyModel], float] | None = None) -> dict[str, np.ndarray]:
    """Step the model; record output attributes (and ``extra(model)``) every ``every`` steps.

    ``drive(t, inputs)`` sets the inputs for the step that starts at t (ship motion, winch);
    ``hold`` sets the efforts from the outputs before each step.
    """
    steps = int(round(duration / dt))
    rows: dict[str, list[float]] = {name: [] for name in ("time", *record)}
    if extra is not None:
        rows["extra"] = []
    out = model.outputs
    for i in range(steps):
        t = i * dt
        if drive is not None:
            drive(t, model.inputs)
        if hold is not None:
            hold.apply(model)
        model.step(dt)
        if drive is not None:  # inputs at the step's end: what the outputs are consistent with
            drive(t + dt, model.inputs)
        if (i + 1) % every == 0:
            rows["time"].append(t + dt)
            for name in record:
                rows[name].append(getattr(out, name))
            if extra is not None:
                rows["extra"].append(extra(model))
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}


def upward_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times where x crosses zero upwards, linearly interpolated."""
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


def sine_fit(t: np.ndarray, x: np.ndarray, omega: float) -> tuple[float, float]:
    """Amplitude and mean of the least-squares fit a sin(wt) + b cos(wt) + c."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    (a, b, c), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(a, b), float(c)


# ---------------------------------------------------------------------- experiments
def pendulum(params: MultibodyParams, wire_length: float = 20.0, sway: tuple[float, float] = (0.02, 0.0),
             duration: float = 46.0) -> dict[str, float]:
    """Small swing of a payload hooked at its centre of mass from a rigid (locked) crane."""
    p = replace(params, locked=True, hook_height=0.0, wire_damping_ratio=0.0)
    model = CraneMultibodyModel(p)
    model.inputs.wire_length = wire_length
    model.reset(*OVER_SIDE, *sway)
    length = model.outputs.wire_distance  # tip to centre of mass, static stretch included
    rec = simulate(model, duration, record=("sway_x", "sway_y"))
    angle = rec["sway_x"] if abs(sway[0]) >= abs(sway[1]) else rec["sway_y"]
    crossings = upward_crossings(rec["time"], angle)
    return {"period": float(np.mean(np.diff(crossings))), "length": length, "cycles": len(crossings) - 1,
            "gravity": p.gravity}


def bounce(params: MultibodyParams, wire_length: float = 20.0, step: float = 0.01, duration: float = 3.0,
           over: tuple[float, float, float] = OVER_SIDE) -> dict[str, float]:
    """Vertical bounce after the paid-out length steps by ``step``: frequency and decay per cycle."""
    p = replace(params, locked=True)
    model = CraneMultibodyModel(p)
    model.inputs.wire_length = wire_length
    model.reset(*over)
    model.inputs.wire_length = wire_length + step
    rec = simulate(model, duration, record=("wire_tension",))
    # the static tension is the exact centre of the oscillation (a record's mean is biased by the decay)
    static = p.load_mass * p.gravity - p.water_density * p.gravity * p.load_volume * model.outputs.load_submerged
    crossings = upward_crossings(rec["time"], rec["wire_tension"] - static)
    swing = rec["wire_tension"] - static
    per_cycle = []
    for a, b in zip(crossings[:-1], crossings[1:], strict=True):
        sel = (rec["time"] >= a) & (rec["time"] < b)
        per_cycle.append(np.max(swing[sel]))
    decay = float(np.mean(np.array(per_cycle[1:]) / np.array(per_cycle[:-1]))) if len(per_cycle) > 2 else 1.0
    return {"frequency": 1.0 / float(np.mean(np.diff(crossings))), "decay_per_cycle": decay,
            "length": wire_length + step, "mean_tension": float(np.mean(rec["wire_tension"])),
            "submerged": model.outputs.load_submerged}


def energy(params: MultibodyParams, duration: float = 60.0, wire_length: float = 20.0,
           sway: tuple[float, float] = (0.1, 0.1)) -> dict[str, float]:
    """Fixed base, no damping: free slew, oil-spring cylinders, 3-D swing and bounce.

    Total energy = kinetic + gravity (zero at the waterline) + wire strain + the holding
    springs' potential; returns its largest deviation from the start.
    """
    p = replace(params, wire_damping_ratio=0.0, slew_damping=0.0, boom_damping=0.0, jib_damping=0.0)
    model = CraneMultibodyModel(p)
    model.inputs.wire_length = wire_length
    model.reset(*OVER_SIDE, *sway)
    hold = hold_at(model, stiffness=1.0e8, damping=0.0, slew_free=True)

    def total(m: CraneMultibodyModel) -> float:
        e = m.mechanical_energy()
        return e["kinetic"] + e["gravity"] + e["wire"] + hold.energy(m.outputs)

    e0 = total(model)
    kinetic: list[float] = []

    def total_and_kinetic(m: CraneMultibodyModel) -> float:
        kinetic.append(m.mechanical_energy()["kinetic"])
        return total(m)

    rec = simulate(model, duration, hold=hold, record=("slew_angle",), every=10, extra=total_and_kinetic)
    drift = rec["extra"] - e0
    return {"initial": e0, "max_drift": float(np.max(np.abs(drift))), "final_drift": float(drift[-1]),
            "max_kinetic": float(np.max(kinetic)), "slew_travel": float(np.ptp(rec["slew_angle"]))}


def heave_transfer(params: MultibodyParams, amplitude: float = 1.0, period: float = 10.0,
                   duration: float = 30.0, wire_length: float = 20.0, locked: bool = True) -> dict[str, float]:
    """Uncompensated payload under a sinusoidal ship heave; amplitudes fitted after 10 s."""
    omega = 2.0 * math.pi / period

    def drive(t: float, inp: MultibodyInputs) -> None:
        inp.heave = amplitude * math.sin(omega * t)
        inp.heave_rate = amplitude * omega * math.cos(omega * t)
        inp.heave_acc = -amplitude * omega * omega * math.sin(omega * t)

    p = replace(params, locked=locked)
    model = CraneMultibodyModel(p)
    model.inputs.wire_length = wire_length
    drive(0.0, model.inputs)
    model.reset(*OVER_SIDE)
    hold = None if locked else hold_at(model, stiffness=1.0e8, damping=1.0e7)
    rec = simulate(model, duration, hold=hold, drive=drive, record=("load_z", "base_z", "tip_z", "wire_tension"))
    sel = rec["time"] > 10.0
    load_amp, _ = sine_fit(rec["time"][sel], rec["load_z"][sel], omega)
    base_amp, _ = sine_fit(rec["time"][sel], rec["base_z"][sel], omega)
    tip_amp, _ = sine_fit(rec["time"][sel], rec["tip_z"][sel], omega)
    k = p.wire_stiffness(wire_length)
    return {"load_amplitude": load_amp, "base_amplitude": base_amp, "tip_amplitude": tip_amp,
            "omega": omega, "bounce_omega": math.sqrt(k / p.load_mass),
            "tension_min": float(np.min(rec["wire_tension"])), "tension_max": float(np.max(rec["wire_tension"]))}


def landing(params: MultibodyParams, lower_speed: float = 0.5, extra_payout: float = 1.0,
            settle: float = 5.0) -> dict[str, float]:
    """Lower the payload onto the deck at constant winch speed, pay out more, let it settle."""
    model = CraneMultibodyModel(params)
    model.inputs.wire_length = 10.0
    model.reset(*OVER_DECK)
    hold = hold_at(model, stiffness=1.0e8, damping=1.0e7)
    lz = params.load_size[2]
    gap = model.outputs.load_z - 0.5 * lz - params.deck_height
    payout_time = (gap + extra_payout) / lower_speed
    steps = int(round((payout_time + settle) / 0.001))
    first_contact = math.nan
    inp = model.inputs
    for i in range(steps):
        t = i * 0.001
        inp.wire_length_rate = lower_speed if t < payout_time else 0.0
        hold.apply(model)
        model.step(0.001)
        inp.wire_length += inp.wire_length_rate * 0.001  # the winch's integral of its rate
        if model.outputs.load_contact and math.isnan(first_contact):
            first_contact = t + 0.001
    out, d = model.outputs, model.data
    penetration = max((-float(d.contact.dist[i]) for i in range(d.ncon)), default=0.0)
    return {"contact": bool(out.load_contact), "tension": out.wire_tension,
            "speed": math.sqrt(out.load_vx ** 2 + out.load_vy ** 2 + out.load_vz ** 2),
            "penetration": penetration, "bottom_above_deck": out.load_z - 0.5 * lz - params.deck_height,
            "slack": inp.wire_length - out.wire_distance, "first_contact": first_contact, "contacts": d.ncon}


def slack_snap(params: MultibodyParams, drop: float = 0.5, duration: float = 6.0, wire_length: float = 20.0,
               locked: bool = False) -> dict[str, np.ndarray]:
    """A hanging payload let drop by ``drop`` metres of slack: it falls, the wire snaps taut,
    it bounces back up, the wire goes slack again, and so on (no water: the tip is 29.9 m up).

    Fixed base, no joint friction; a free crane (``locked`` False) is held by oil-spring
    cylinders without damping and slews freely. Per step: the paid-out length, the tip-hook
    distance, the reported tension, the wire force MuJoCo applied in the step (its actuator's,
    turned into a tension) and the total energy (kinetic + gravity + wire strain + the holding
    springs'). Row 0 is the state the drop starts from.
    """
    p = replace(params, slew_damping=0.0, boom_damping=0.0, jib_damping=0.0, locked=locked)
    model = CraneMultibodyModel(p)
    model.inputs.wire_length = wire_length
    model.reset(*OVER_SIDE)
    hold = None if locked else hold_at(model, stiffness=1.0e8, damping=0.0, slew_free=True)
    wire = model._wire_act  # the applied force is the check's point

    def total(m: CraneMultibodyModel) -> float:
        e = m.mechanical_energy()
        return e["kinetic"] + e["gravity"] + e["wire"] + (0.0 if hold is None else hold.energy(m.outputs))

    rows: dict[str, list[float]] = {k: [] for k in ("time", "length", "distance", "tension", "applied", "energy")}

    def record(t: float) -> None:
        out = model.outputs
        rows["time"].append(t)
        rows["length"].append(model.inputs.wire_length)
        rows["distance"].append(out.wire_distance)
        rows["tension"].append(out.wire_tension)
        rows["applied"].append(-float(model.data.actuator_force[wire]))
        rows["energy"].append(total(model))

    model.inputs.wire_length = wire_length + drop
    record(0.0)
    dt = 0.001
    for i in range(int(round(duration / dt))):
        if hold is not None:
            hold.apply(model)
        model.step(dt)
        record((i + 1) * dt)
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}
