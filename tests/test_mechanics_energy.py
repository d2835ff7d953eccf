"""CraneMultibody's ``mechanical_energy`` output: what it counts and how it drifts (issue 25, item 10)."""

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from units.mechanics import verification as v
from units.mechanics.model import SLOT, CraneMultibodyModel
from units.mechanics.params import MultibodyParams

P = MultibodyParams()
H = 0.001  # the crane's step in the shipped systems


def _bodies_energy(model: CraneMultibodyModel) -> float:
    """Kinetic + gravitational energy of the crane links and the payload, body by body from
    MuJoCo's poses and velocities, plus the wire strain: an independent sum of the output's terms."""
    m, d = model.model, model.data
    total = 0.0
    vel = np.zeros(6)
    for name in ("column", "boom", "jib", "load"):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 1)  # at the centre of mass, body axes
        mass = float(m.body_mass[b])
        total += 0.5 * mass * float(vel[3:] @ vel[3:]) + 0.5 * float(m.body_inertia[b] @ (vel[:3] ** 2))
        total += mass * model.params.gravity * float(d.xipos[b][2])
    return total + model.wire_energy()


def _run(model: CraneMultibodyModel, seconds: float, drive=None) -> np.ndarray:
    energy = [model.values[SLOT["mechanical_energy"]]]
    for i in range(int(round(seconds / H))):
        if drive is not None:
            drive((i + 1) * H, model.inputs)
        model.step(H)
        energy.append(model.values[SLOT["mechanical_energy"]])
    return np.asarray(energy)


@pytest.mark.parametrize("locked", [True, False], ids=["locked crane", "free crane (the lean step)"])
def test_the_energy_output_counts_the_crane_and_payload_bodies_and_the_wire_not_the_moving_ship(locked):
    omega = 2.0 * math.pi / 8.0

    def drive(t, inp):
        inp.heave, inp.heave_rate, inp.heave_acc = (math.sin(omega * t), omega * math.cos(omega * t),
                                                    -omega * omega * math.sin(omega * t))
        a = 0.05
        inp.roll, inp.roll_rate, inp.roll_acc = (a * math.sin(omega * t), a * omega * math.cos(omega * t),
                                                 -a * omega * omega * math.sin(omega * t))
        inp.pitch, inp.pitch_rate, inp.pitch_acc = 0.4 * inp.roll, 0.4 * inp.roll_rate, 0.4 * inp.roll_acc
        a = 0.3  # and the horizontal motions, yaw included
        inp.surge, inp.surge_rate, inp.surge_acc = a * inp.heave, a * inp.heave_rate, a * inp.heave_acc
        inp.sway, inp.sway_rate, inp.sway_acc = -a * inp.heave, -a * inp.heave_rate, -a * inp.heave_acc
        inp.yaw, inp.yaw_rate, inp.yaw_acc = 0.02 * inp.heave, 0.02 * inp.heave_rate, 0.02 * inp.heave_acc

    model = CraneMultibodyModel(replace(P, locked=locked))
    model.inputs.wire_length = 20.0
    model.reset(*v.OVER_SIDE, 0.1, 0.05)
    hold = None if locked else v.hold_at(model, stiffness=1e8, damping=1e7)
    for i in range(3000):
        drive((i + 1) * H, model.inputs)
        if hold is not None:
            hold.apply(model)
        model.step(H)
        if i % 500 == 499:
            # the ship's armature (1e12 kg m2 against its 1 m/s) would be 5e11 J: it is not in the output;
            # what is, agrees with the body-by-body sum to round-off of the 6.5e6 J total (1e-9 relative)
            assert model.values[SLOT["mechanical_energy"]] == pytest.approx(_bodies_energy(model), rel=1e-9)


def test_without_damping_or_input_the_energy_stays_within_symplectic_euler_s_bound_and_an_injection_breaks_it():
    params = replace(P, wire_damping_ratio=0.0, locked=True)  # a locked crane: no joint moves, no effort works

    def start() -> CraneMultibodyModel:
        model = CraneMultibodyModel(params)
        model.inputs.wire_length = 10.0
        model.reset(*v.OVER_SIDE, 0.1, 0.1)  # a 3-D swing of 8 degrees and the bounce its release excites
        return model

    seconds = 20.0
    clean = start()
    e = _run(clean, seconds)
    kinetic_max = (0.5 * P.load_mass * (2.0 * P.gravity * 10.75 * (1.0 - math.cos(math.hypot(0.1, 0.1)))))
    # Semi-implicit Euler is symplectic: it keeps a shadow energy exactly, and the true energy
    # oscillates about it by (h / 2) w E for a mode of frequency w holding E, without a trend.
    # Bounded by the fastest mode, the wire's bounce (w = sqrt(EA / (L m)) = 33 rad/s), times all
    # the energy that moves (the swing's kinetic peak, 10.5 kJ): 174 J. Measured: 10 J peak to
    # peak, 1.7 J end to start (the swing's own (h / 2) w E is 5 J).
    omega_max = math.sqrt(P.wire_EA / (10.0 * P.load_mass))
    bound = 0.5 * H * omega_max * kinetic_max
    assert np.max(np.abs(e - e[0])) < bound
    assert abs(e[-1] - e[0]) < bound

    # A planted negative damping on the payload's translations (-100 N s/m) feeds c v^2 in:
    # about 100 W over the swing, well beyond the bound within the same run.
    pumped = start()
    j = pumped._load_dof
    pumped.model.dof_damping[j:j + 3] = -100.0
    e_pumped = _run(pumped, seconds)
    assert e_pumped[-1] - e_pumped[0] > 5.0 * bound


def test_summary_reports_the_crane_energy_at_the_start_and_end_and_its_drift(tmp_path):
    from conftest import REPO

    from orchestrator.observers.recording import read_csv
    from orchestrator.scenario.simulation import Simulation

    ssd = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
    # calm sea, a locked crane and an undamped wire: the only motion is the release's bounce
    params = {"ship.sea.kind": 0, "crane.crane.locked": True, "crane.wire.damping_ratio": 0.0,
              "crane.sway.x0": 0.05}
    result = Simulation.from_ssd(ssd, parameters=params).run(stop_time=1.0, out_dir=tmp_path)
    report = result.summary["mechanical_energy"]["crane"]
    rows = read_csv(tmp_path / "results.csv")["crane.mechanical_energy"]
    assert report["start_J"] == rows[0] and report["end_J"] == rows[-1] and report["end_time"] == 1.0
    assert report["drift_J"] == report["end_J"] - report["start_J"]
    # the bound of the test above for this swing (4 degrees, 2.6 kJ of kinetic peak): 43 J
    kinetic_max = P.load_mass * P.gravity * 10.75 * (1.0 - math.cos(0.05))
    assert abs(report["drift_J"]) < 0.5 * H * math.sqrt(P.wire_EA / (10.0 * P.load_mass)) * kinetic_max
