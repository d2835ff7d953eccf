"""Crane, wire and payload dynamics against analytic values (issue 5's physics checks)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from units.mechanics import verification as v
from units.mechanics.model import CraneMultibodyModel
from units.mechanics.params import MultibodyParams
from units.mechanics.statics import static_cylinder_forces

P = MultibodyParams()


# ---------------------------------------------------------------------- wire and payload
@pytest.mark.parametrize("sway", [(0.02, 0.0), (0.0, 0.02)], ids=["x-z plane", "y-z plane"])
def test_small_swing_pendulum_period(sway):
    r = v.pendulum(P, wire_length=20.0, sway=sway)
    expected = 2.0 * math.pi * math.sqrt(r["length"] / r["gravity"])
    assert r["cycles"] >= 4
    # 0.5 % (the bound). Measured 0.0025 %: the finite-amplitude term theta0^2/16 of
    # 0.02 rad; Euler's phase error at 1 ms is 1e-7. The length is tip to centre of mass,
    # static stretch included (0.09 % of 20 m, so the bound also holds on the unstretched L).
    assert r["period"] == pytest.approx(expected, rel=0.005)


def test_vertical_bounce_frequency_is_sqrt_k_over_m():
    r = v.bounce(replace(P, wire_damping_ratio=0.0), wire_length=20.0)
    expected = math.sqrt(P.wire_stiffness(r["length"]) / P.load_mass) / (2.0 * math.pi)
    # 1 % (the bound); measured 0.002 %, Euler's frequency error (w h)^2 / 24 at 3.7 Hz
    assert r["frequency"] == pytest.approx(expected, rel=0.01)


def test_wire_damping_is_the_given_fraction_of_critical():
    xi = P.wire_damping_ratio
    r = v.bounce(P, wire_length=20.0)
    # tension peaks shrink by exp(-2 pi xi / sqrt(1 - xi^2)) a cycle (0.730 at xi = 0.05);
    # 1 %: measured 0.01 %, the explicit damping's O(xi w h) error
    assert r["decay_per_cycle"] == pytest.approx(math.exp(-2 * math.pi * xi / math.sqrt(1 - xi * xi)), rel=0.01)


def test_submerged_payload_feels_buoyancy_and_added_mass():
    # 35 m of wire from the tip 29.9 m above the sea: the payload's top is 5 m under water
    r = v.bounce(P, wire_length=35.0, duration=12.0)
    assert r["submerged"] == 1.0
    added = P.added_mass_coefficient * P.water_density * P.load_volume
    k = P.wire_stiffness(r["length"])
    xi = P.wire_damping_ratio * math.sqrt(P.load_mass / (P.load_mass + added))  # c is set with m alone
    expected = math.sqrt(k / (P.load_mass + added) * (1 - xi * xi)) / (2 * math.pi)
    # 1 %: without added mass the frequency would be 6 % higher (sqrt(11332 / 10000))
    assert r["frequency"] == pytest.approx(expected, rel=0.01)
    # mean over 12 s of a decaying oscillation around the static tension (m - rho V) g:
    # 0.1 % bounds the decay's bias (measured 0.02 %); the buoyancy is 13 % of the weight
    assert r["mean_tension"] == pytest.approx((P.load_mass - P.water_density * P.load_volume) * P.gravity,
                                              rel=0.001)


def test_paying_out_at_constant_speed_does_not_brake_the_payload():
    model = CraneMultibodyModel(replace(P, locked=True))
    model.inputs.wire_length = 5.0
    model.reset(*v.OVER_SIDE)

    def drive(t, inp):
        inp.wire_length_rate = 1.0
        inp.wire_length = 5.0 + t

    rec = v.simulate(model, 8.0, drive=drive, record=("wire_tension", "load_vz"))
    late = rec["time"] > 4.0
    # the damper acts on the stretch rate d' - L': at a steady 1 m/s the tension is the weight
    # (a damper on d' alone would take c * 1 m/s, about 30 kN, a third of it, off); 0.5 % bounds
    # the bounce the start of the pay-out leaves (decaying by 0.73 a cycle)
    assert np.mean(rec["wire_tension"][late]) == pytest.approx(P.load_mass * P.gravity, rel=0.005)
    assert np.mean(rec["load_vz"][late]) == pytest.approx(-1.0, rel=0.005)


def test_slack_wire_carries_nothing_and_the_payload_falls_freely():
    model = CraneMultibodyModel(replace(P, locked=True))
    model.inputs.wire_length = 10.0
    model.reset(*v.OVER_SIDE)
    z0 = model.outputs.load_z
    model.inputs.wire_length = 12.0  # 2 m of slack: 0.64 s of free fall before it bites
    rec = v.simulate(model, 0.5, record=("wire_tension", "load_z", "load_vz"))
    assert np.all(rec["wire_tension"] == 0.0)
    # free fall from rest: z0 - g t^2 / 2 (semi-implicit Euler is off by g h t / 2 = 2.5 mm at 0.5 s)
    assert rec["load_z"][-1] == pytest.approx(z0 - 0.5 * P.gravity * 0.5**2, abs=0.003)
    assert rec["load_vz"][-1] == pytest.approx(-P.gravity * 0.5, rel=1e-9)


def test_sinking_payload_reaches_its_terminal_speed():
    model = CraneMultibodyModel(replace(P, locked=True))
    model.inputs.wire_length = 35.0
    model.reset(*v.OVER_SIDE)
    model.inputs.wire_length = 200.0  # let go: it sinks on a slack wire
    rec = v.simulate(model, 12.0, record=("load_vz", "wire_tension"))
    assert np.all(rec["wire_tension"][10:] == 0.0)
    lx, ly, _ = P.load_size
    net = (P.load_mass - P.water_density * P.load_volume) * P.gravity
    terminal = math.sqrt(2 * net / (P.water_density * P.drag_coefficient * lx * ly))  # 6.44 m/s
    # 1 %: after 12 s (5 time constants m_total / (rho Cd A v_t)) the approach is within 0.02 %
    assert -rec["load_vz"][-1] == pytest.approx(terminal, rel=0.01)


# ---------------------------------------------------------------------- the crane
def test_static_cylinder_forces_equal_virtual_work():
    model = CraneMultibodyModel(P)
    model.inputs.wire_length = 20.0
    model.reset(*v.OVER_SIDE)
    # stiff closed valves and no preload: the cylinders settle at whatever force holds the load
    hold = v.hold_at(model, stiffness=1.0e10, damping=1.0e8, preload=False)
    forces = []

    def record(m: CraneMultibodyModel) -> float:
        forces.append(hold.efforts(m.outputs)[1:])
        return 0.0

    rec = v.simulate(model, 20.0, hold=hold, record=("boom_angle", "jib_angle"), extra=record)
    last = rec["time"] > 19.0
    boom_force, jib_force = np.mean(np.array(forces)[last], axis=0)
    t2, t3 = float(np.mean(rec["boom_angle"][last])), float(np.mean(rec["jib_angle"][last]))
    g, L2, L3 = P.gravity, P.geometry.boom_length, P.geometry.jib_length
    c2, c23 = math.cos(t2), math.cos(t2 + t3)
    # virtual work: F dl/dtheta balances the gravity moments of boom, jib and the hanging load
    tau2 = g * (P.boom_mass * L2 / 2 * c2 + P.jib_mass * (L2 * c2 + L3 / 2 * c23)
                + P.load_mass * (L2 * c2 + L3 * c23))
    tau3 = g * (P.jib_mass * L3 / 2 * c23 + P.load_mass * L3 * c23)
    # 1 % (the bound); measured 0.011 %: the residual swing (3e-4 rad) tilts the wire
    assert boom_force == pytest.approx(tau2 / P.geometry.boom_cylinder_dl_dtheta(t2), rel=0.01)
    assert jib_force == pytest.approx(tau3 / P.geometry.jib_cylinder_dl_dtheta(t3), rel=0.01)
    # the statics helper (preloads, controller feed-forward) agrees with the hand formula
    _, fb, fj = static_cylinder_forces(P, (-math.pi / 2, t2, t3), P.load_mass * g)
    assert (fb, fj) == pytest.approx((tau2 / P.geometry.boom_cylinder_dl_dtheta(t2),
                                      tau3 / P.geometry.jib_cylinder_dl_dtheta(t3)), rel=1e-12)


def test_fixed_base_without_damping_conserves_energy():
    r = v.energy(P, duration=60.0)
    assert r["slew_travel"] > 0.05  # the free slew really takes part (it swings with the payload)
    # 0.1 % of the total (the bound; gravity's zero is the waterline): measured 2e-6.
    assert r["max_drift"] < 1e-3 * abs(r["initial"])
    # Stricter, independent of where gravity's zero is: measured 6e-4 of the largest kinetic
    # energy of the swing; 1 % still fails for a 1 % per-minute leak or gain.
    assert r["max_drift"] < 0.01 * r["max_kinetic"]


def test_ship_heave_moves_an_uncompensated_payload_by_the_heave():
    r = v.heave_transfer(P, amplitude=1.0, period=10.0, locked=True)
    assert r["base_amplitude"] == pytest.approx(1.0, abs=1e-9)  # the deck moves exactly as prescribed
    # 2 % (the bound) around 1 m; measured 1.00072 m, which is the spring-mass
    # transmissibility 1 / (1 - (w / w_bounce)^2) of the wire to 1e-6
    assert r["load_amplitude"] == pytest.approx(1.0, rel=0.02)
    assert r["load_amplitude"] == pytest.approx(1.0 / (1.0 - (r["omega"] / r["bounce_omega"]) ** 2), rel=1e-4)
    # tension follows m (g + a): 0.05 % of the weight bounds the small bounce the start leaves
    amp = P.load_mass * r["omega"] ** 2
    assert r["tension_max"] == pytest.approx(P.load_mass * P.gravity + amp, rel=5e-4)
    assert r["tension_min"] == pytest.approx(P.load_mass * P.gravity - amp, rel=5e-4)


def test_the_deck_accelerates_exactly_as_prescribed():
    w = 2 * math.pi / 9.0

    def drive(t, inp):
        inp.heave, inp.heave_rate, inp.heave_acc = math.sin(w * t), w * math.cos(w * t), -w * w * math.sin(w * t)
        inp.roll, inp.roll_rate, inp.roll_acc = 0.05 * inp.heave, 0.05 * inp.heave_rate, 0.05 * inp.heave_acc
        inp.pitch, inp.pitch_rate, inp.pitch_acc = -0.02 * inp.heave, -0.02 * inp.heave_rate, -0.02 * inp.heave_acc
        inp.surge, inp.surge_rate, inp.surge_acc = 0.4 * inp.heave, 0.4 * inp.heave_rate, 0.4 * inp.heave_acc
        inp.sway, inp.sway_rate, inp.sway_acc = -0.6 * inp.heave, -0.6 * inp.heave_rate, -0.6 * inp.heave_acc
        inp.yaw, inp.yaw_rate, inp.yaw_acc = 0.01 * inp.heave, 0.01 * inp.heave_rate, 0.01 * inp.heave_acc

    model = CraneMultibodyModel(P)
    model.inputs.wire_length = 20.0
    drive(0.0, model.inputs)
    model.reset(*v.OVER_SIDE, 0.05, 0.05)
    hold = v.hold_at(model, stiffness=1e8, damping=1e7)
    errors = []
    for i in range(3000):
        drive(i * 0.001, model.inputs)
        inp = model.inputs
        prescribed = [inp.surge_acc, inp.sway_acc, inp.heave_acc, inp.yaw_acc, inp.pitch_acc, inp.roll_acc]
        hold.apply(model)
        model.step(0.001)
        errors.append(float(np.max(np.abs(model.data.qacc[:6] - prescribed))))  # the step just taken (joint order)
    # without the reaction feed-forward the error is the crane's pull on the ship over the
    # armature, 5e-6 rad/s2; with it 1e-9 (the reaction's change over a step); 1e-7 between
    assert max(errors[1:]) < 1e-7
    assert errors[0] < 1e-5  # the first step has no previous reaction (the efforts changed)
    drive(3.0, model.inputs)
    assert model.outputs.base_z == pytest.approx(P.geometry.base_position_world(
        model.inputs.heave, model.inputs.roll, model.inputs.pitch)[2], abs=1e-9)


@pytest.mark.parametrize("every", [1, 10], ids=["deck sampled every 1 ms", "every 10 ms"])
def test_the_lean_step_follows_the_substep_path_to_the_deck_extrapolation_error(every):
    w = 2 * math.pi / 10.0

    def drive(t, inp):  # the deck as a slower ship unit samples it, held in between
        ts = math.floor(round(t / 0.001) / every) * every * 0.001
        inp.heave, inp.heave_rate, inp.heave_acc = math.sin(w * ts), w * math.cos(w * ts), -w * w * math.sin(w * ts)
        inp.roll, inp.roll_rate, inp.roll_acc = 0.05 * inp.heave, 0.05 * inp.heave_rate, 0.05 * inp.heave_acc

    def run(lean):
        model = CraneMultibodyModel(P)
        model.inputs.wire_length = 20.0
        drive(0.0, model.inputs)
        model.reset(*v.OVER_SIDE, 0.03, 0.0)
        if not lean:  # every step through the general path: the deck joints written at its start
            model._lean = False
            model._update_lean()
        hold = v.hold_at(model, stiffness=1e8, damping=1e7)
        return v.simulate(model, 8.0, hold=hold, drive=drive, record=("load_z", "load_x", "wire_tension", "base_z"))

    lean, general = run(True), run(False)
    # The two differ only in where a new deck sample's extrapolation error (jerk T^2 / 2 in
    # velocity: 1.2e-5 m/s for a 1 m / 10 s heave sampled every 10 ms) meets the joints: at the
    # step's start or at the previous one's end. 1e-7 m and 1 N (1e-5 of the weight) bound that
    # one-step shift; measured 3e-10 m and 0.002 N (1 ms), 5e-9 m and 0.03 N (10 ms).
    assert np.max(np.abs(lean["load_z"] - general["load_z"])) < 1e-7
    assert np.max(np.abs(lean["load_x"] - general["load_x"])) < 1e-7
    assert np.max(np.abs(lean["wire_tension"] - general["wire_tension"])) < 1.0
    assert np.array_equal(lean["base_z"], general["base_z"])  # the deck itself as prescribed, exactly


def test_roll_and_pitch_move_the_crane_base_as_the_rotation_prescribes():
    omega = 2 * math.pi / 12.0

    def drive(t, inp):
        inp.roll = 0.05 * math.sin(omega * t)
        inp.roll_rate = 0.05 * omega * math.cos(omega * t)
        inp.roll_acc = -0.05 * omega**2 * math.sin(omega * t)
        inp.pitch, inp.pitch_rate, inp.pitch_acc = -0.5 * inp.roll, -0.5 * inp.roll_rate, -0.5 * inp.roll_acc

    model = CraneMultibodyModel(replace(P, locked=True))
    model.inputs.wire_length = 20.0
    drive(0.0, model.inputs)
    model.reset(*v.OVER_SIDE)
    rec = v.simulate(model, 6.0, drive=drive, record=("base_z", "tip_x", "tip_y", "tip_z"), every=100)
    for t, z, tx, ty, tz in zip(rec["time"], rec["base_z"], rec["tip_x"], rec["tip_y"], rec["tip_z"], strict=True):
        roll = 0.05 * math.sin(omega * t)
        assert z == pytest.approx(P.geometry.base_position_world(0.0, roll, -0.5 * roll)[2], abs=1e-9)
        tip = P.geometry.tip_position_world(v.OVER_SIDE, 0.0, roll, -0.5 * roll)
        assert np.allclose([tx, ty, tz], tip, atol=1e-6)  # the locked crane follows the deck rigidly


def test_payload_lowered_onto_the_deck_comes_to_rest_and_the_wire_goes_slack():
    r = v.landing(P, lower_speed=0.5, extra_payout=1.0, settle=5.0)
    assert r["contact"] and r["contacts"] >= 3  # flat on the deck, not on an edge
    assert r["tension"] == 0.0
    assert r["slack"] > 0.5  # the paid-out length exceeds the tip-hook distance: the wire hangs loose
    assert r["speed"] < 1e-3  # at rest: 1 mm/s (measured 3e-10 m/s)
    assert r["penetration"] < 0.01  # the 1 cm; measured 0.017 mm
    assert abs(r["bottom_above_deck"]) < 0.01


def test_model_state_round_trip_reproduces_the_trajectory_exactly():
    def drive(t, inp):
        inp.heave = 0.5 * math.sin(0.7 * t)
        inp.heave_rate = 0.35 * math.cos(0.7 * t)
        inp.heave_acc = -0.245 * math.sin(0.7 * t)
        inp.wire_length_rate = 0.3 * math.sin(2 * t)
        inp.wire_length = 12.0 + 0.15 * (1 - math.cos(2 * t))

    model = CraneMultibodyModel(P)
    drive(0.0, model.inputs)
    model.reset(*v.OVER_SIDE, 0.05, -0.03)
    hold = v.hold_at(model)
    v.simulate(model, 0.3, hold=hold, drive=drive)
    state = model.get_state()
    names = ("load_x", "load_y", "load_z", "wire_tension", "boom_angle", "tip_vz")
    first = v.simulate(model, 0.4, hold=hold, drive=drive, record=names)
    model.set_state(state)
    second = v.simulate(model, 0.4, hold=hold, drive=drive, record=names)
    for name in names:
        assert np.array_equal(first[name], second[name]), name


def test_divergence_is_reported_not_hidden():
    # a 1e15 N/m wire on 1 ms steps is far past explicit stability (w h = 300)
    model = CraneMultibodyModel(replace(P, locked=True, wire_EA=1e15))
    model.inputs.wire_length = 1.0
    model.reset(*v.OVER_SIDE)
    model.inputs.wire_length = 0.99
    with pytest.raises(RuntimeError, match="diverged"):
        for _ in range(1000):
            model.step(0.001)


def test_a_step_size_off_by_rounding_is_the_same_step():
    # libcosim's 1 ms steps from its nanosecond clock, as doubles: 0.001 give or take an ulp
    jittered = (0.001, 0.0009999999999999992, 0.0010000000000000009)

    def run(sizes):
        model = CraneMultibodyModel(P)
        model.inputs.wire_length = 20.0
        model.inputs.heave_acc = 0.3
        model.reset(*v.OVER_SIDE, 0.03, 0.0)
        hold = v.hold_at(model, stiffness=1e8, damping=1e7)
        zs = []
        for i in range(500):
            hold.apply(model)
            model.step(sizes[i % len(sizes)])
            zs.append(model.outputs.load_z)
        return model, np.array(zs)

    exact, z_exact = run((0.001,))
    model, z = run(jittered)
    assert model.model.opt.timestep == 0.001  # MuJoCo kept the first step's h: the path of 1 ms exactly
    # only the deck's age moves by the ulps (the heave's extrapolation): 1e-12 m after 0.5 s
    assert np.max(np.abs(z - z_exact)) < 1e-12


def test_substeps_split_a_long_communication_step():
    model = CraneMultibodyModel(replace(P, locked=True))
    model.inputs.wire_length = 20.0
    model.reset(*v.OVER_SIDE, 0.02, 0.0)
    model.step(0.01)
    assert model.model.opt.timestep == pytest.approx(0.001)
    model.step(0.0025)
    assert model.model.opt.timestep == pytest.approx(0.0025 / 3)  # 3 equal substeps, none longer than 1 ms
    model.step(0.0005)
    assert model.model.opt.timestep == pytest.approx(0.0005)


# ---------------------------------------------------------------------- slack and snap
@pytest.mark.parametrize("locked", [False, True], ids=["free crane", "locked crane"])
def test_a_wire_going_slack_and_snapping_taut_without_damping_conserves_energy(locked):
    r = v.slack_snap(replace(P, wire_damping_ratio=0.0), locked=locked)
    slack = r["distance"] < r["length"]
    # it really goes slack and taut again, several times (each bounce returns to the slack length)
    assert np.count_nonzero(np.diff(slack.astype(int)) == 1) >= 3
    # The energy the snaps exchange: the fall through the slack and the peak stretch, as strain.
    exchanged = P.load_mass * P.gravity * (0.5 + np.max(r["distance"] - r["length"]))
    e, t = r["energy"], r["time"]
    # No drift: the mean over the last second against the first, 0.2 % of the exchange
    # (measured 0.008 % free, 0.02 % locked). A wire that pulled while slack, pushed, or took
    # its law from another step than MuJoCo's force would gain or lose its work every snap.
    assert abs(e[t > 5.0].mean() - e[(t > 0.0) & (t <= 1.0)].mean()) < 0.002 * exchanged
    # Bounded on the way: semi-implicit Euler's energy error oscillates with each vibration,
    # (w h) / 2 of its energy (the bounce: w = 23.5 rad/s, 1.2 % at h = 1 ms; the free crane's
    # stiff holding cylinders ring faster) plus, at each switch inside a step, a step's work of
    # the jump in force: 3 % (measured 2.0 % free, 0.9 % locked).
    assert np.max(np.abs(e - e[0])) < 0.03 * exchanged


@pytest.mark.parametrize("locked", [False, True], ids=["free crane", "locked crane"])
def test_a_snapping_damped_wire_never_pulls_while_slack_and_only_takes_energy_out(locked):
    r = v.slack_snap(P, locked=locked)
    slack = r["distance"] <= r["length"]
    assert np.count_nonzero(slack) > 100 and np.count_nonzero(~slack) > 100
    # MuJoCo applies the force of a step's start state: a step that began slack applied none,
    # damper included (an undamped spring-only clamp would pull while the slack wire closes)
    assert np.all(r["applied"][1:][slack[:-1]] == 0.0)
    assert np.all(r["tension"][1:][slack[1:]] == 0.0)  # row 0: the outputs from before the drop
    assert np.all(r["applied"] >= 0.0) and np.all(r["tension"] >= 0.0)  # a wire never pushes
    # The damper can only take energy out: above the start, the energy may rise by no more than
    # the undamped run's integration error (3 % of the exchange, as above; measured: it never
    # rises), and the bounces die down (the damper works on every snap: 71-77 % of the
    # exchange gone after six seconds).
    exchanged = P.load_mass * P.gravity * (0.5 + np.max(r["distance"] - r["length"]))
    assert np.max(r["energy"] - r["energy"][0]) < 0.03 * exchanged
    assert r["energy"][-1] < r["energy"][0] - 0.2 * exchanged
