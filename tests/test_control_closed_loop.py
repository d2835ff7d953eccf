"""CraneController in closed loop: SSD systems of ShipMotion, CraneMultibody, IdealActuators and
CraneController run by the project's master (issue 7's acceptance tests).

Simulated times are as short as the physics allows: the heave runs start the 1 m / 10 s
heave with its 5 s ramp and measure over the one full period from 10 s to 20 s (the AHC
modes have blended in by 2 s); anti-sway runs last 2.5 pendulum periods of a 10 m wire.
The hydraulic comparison of issue 7 (winch mode beats crane mode with hydraulic
actuators) waits for CraneHydraulics and WinchHydraulics, which do not exist yet.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import j1

from orchestrator.crane.build import ensure_fmu
from orchestrator.crane.resolver import PROJECT_UNITS
from orchestrator.model.wiring import InstanceSpec, compose, write_system
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.compliance import check_fmu
from units.mechanics.params import MultibodyParams
from units.mechanics.statics import static_cylinder_forces

ANGLES = (0.0, math.pi / 4, -math.pi / 3)  # boom 45 deg, jib -60 deg: tip 22.9 m out, 14.2 m up
OPERATOR = {"cmd.vx": 0.0, "cmd.vy": 0.0, "cmd.vz": 0.0, "cmd.winch_speed": 0.0, "mode.ahc": 0,
            "mode.antisway": False}
SWAY_WIRE = 10.0


@pytest.fixture(scope="module")
def system(tmp_path_factory) -> Path:
    """The closed loop with IdealActuators, started sag-free: the actuators' start efforts are
    the static efforts of the crane and its hanging 10 t payload at the start attitude."""
    params = MultibodyParams()
    torque0, boom0, jib0 = static_cylinder_forces(params, ANGLES, params.load_mass * params.gravity)
    instances = [
        InstanceSpec("ship", "ShipMotion", 0.001, {"sea.kind": 1, "heave.amplitude": 0.0, "heave.period": 10.0,
                                                    "ramp_time": 5.0}),
        InstanceSpec("crane", "CraneMultibody", 0.001, {"slew.angle0": ANGLES[0], "boom.angle0": ANGLES[1],
                                                         "jib.angle0": ANGLES[2]}),
        InstanceSpec("actuators", "IdealActuators", 0.001, {"wire.length0": 10.0, "slew.torque0": torque0,
                                                             "boom_cyl.force0": boom0, "jib_cyl.force0": jib0}),
        InstanceSpec("control", "CraneController", 0.01, dict(OPERATOR)),
    ]
    structure = compose("control_closed_loop", instances, base_step=0.001, stop_time=20.0,
                        unconnected_ok=tuple(f"control.{name}" for name in OPERATOR), resolver=PROJECT_UNITS)
    return write_system(structure, tmp_path_factory.mktemp("control_closed_loop"))


def _run(system: Path, stop: float, parameters: dict, outputs: list[str]) -> dict[str, np.ndarray]:
    result = Simulation.from_ssd(system, parameters=parameters).run(stop_time=stop, outputs=outputs)
    assert result.ok, result.summary.get("error")
    return result.arrays


def efficiency(load_z: np.ndarray, base_z: np.ndarray) -> float:
    """The heave compensation efficiency of docs/physics.md#kpis, 1 - std(z_payload) / std(z_crane_base)."""
    return 1.0 - float(np.std(load_z)) / float(np.std(base_z))


# ---------------------------------------------------------------------- tip velocity
def test_commanded_tip_velocity_is_tracked_within_2_percent(system):
    # A 3-D command moves all three joints. The joystick ramps in at 1 m/s2 (0.3 s) and the
    # swing it starts (a few cm) pulls on the crane at the pendulum period (6.6 s): the
    # mean over 3..6 s covers half a period, so the swing's share of the tip speed averages
    # down to well below the 2 % asked; ideal actuators leave the rest (they track the
    # slowly changing cylinder demands with their integral action).
    command = np.array([0.2, 0.15, 0.1])
    a = _run(system, 6.0, {"control.cmd.vx": command[0], "control.cmd.vy": command[1],
                           "control.cmd.vz": command[2]}, ["crane.tip.v*"])
    window = a["time"] > 3.0
    measured = np.array([a[f"crane.tip.v{c}"][window].mean() for c in "xyz"])
    error = np.linalg.norm(measured - command) / np.linalg.norm(command)
    assert error < 0.02, (measured, error)


# ---------------------------------------------------------------------- heave compensation
@pytest.mark.parametrize(("mode", "lowest", "highest"), [
    (1, 0.80, 1.0),  # by crane (eq. 5): issue 7 asks >= 80 % with ideal actuators
    (2, 0.95, 1.0),  # by winch (eq. 14): >= 95 %
    (0, -0.05, 0.05),  # off: the payload rides the heave, which shows the KPI measures something
])
def test_heave_compensation_efficiency_with_ideal_actuators(system, mode, lowest, highest):
    a = _run(system, 20.0, {"ship.heave.amplitude": 1.0, "control.mode.ahc": mode},
             ["crane.load.z", "crane.base.z"])
    window = a["time"] >= 10.0
    eff = efficiency(a["crane.load.z"][window], a["crane.base.z"][window])
    assert lowest <= eff <= highest, eff


def test_heave_compensation_acts_on_the_mru_signal(system):
    # The controller reads ShipMotion's MRU, not the true motion: a 0.5 s MRU delay costs
    # winch compensation what a 0.5 s lag costs a 10 s sine, 1 - 2 sin(pi * 0.5 / 10) = 69 %
    # efficiency instead of 99 %.
    a = _run(system, 20.0, {"ship.heave.amplitude": 1.0, "control.mode.ahc": 2, "ship.mru.delay": 0.5},
             ["crane.load.z", "crane.base.z"])
    window = a["time"] >= 10.0
    eff = efficiency(a["crane.load.z"][window], a["crane.base.z"][window])
    assert 0.6 < eff < 0.8, eff


# ---------------------------------------------------------------------- anti-sway
def pendulum_period(params: MultibodyParams, wire: float, axis: int) -> float:
    """Small-swing fundamental period (s) of the payload: a box on its hook is a double
    pendulum (wire angle and box angle), whose lower mode is the swing.

    Linearised: M = [[m L^2, m L r], [m L r, m r^2 + I]], K = diag(m g L, m g r) with r the
    hook height above the centre of mass and I the box's inertia about the swing axis.
    """
    m, g, r = params.load_mass, params.gravity, params.hook_height
    sx, sy, sz = params.load_size
    inertia = m * ((sx if axis == 0 else sy) ** 2 + sz**2) / 12.0
    mass = np.array([[m * wire**2, m * wire * r], [m * wire * r, m * r * r + inertia]])
    stiffness = np.diag([m * g * wire, m * g * r])
    w2 = np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real
    return 2.0 * math.pi / math.sqrt(float(np.min(w2)))


def settle_time(t: np.ndarray, sway: np.ndarray, threshold: float) -> float:
    """Time after which the swing stays below threshold (the end of the run if it never does)."""
    above = np.nonzero(np.abs(sway) > threshold)[0]
    if len(above) == 0:
        return float(t[0])
    return float(t[min(above[-1] + 1, len(t) - 1)])


@pytest.mark.parametrize("axis", [0, 1], ids=["sway_in_x", "sway_in_y"])
def test_antisway_from_45_degrees_settles_within_two_pendulum_periods(system, axis):
    period = pendulum_period(MultibodyParams(), SWAY_WIRE, axis)  # 6.62 s for a 10 m wire
    a = _run(system, 2.5 * period, {f"crane.sway.{'xy'[axis]}0": math.radians(45.0), "control.mode.antisway": True,
                                    "actuators.wire.length0": SWAY_WIRE}, ["crane.sway.*", "crane.wire.distance"])
    # the crane hung the payload from the actuators' start length (plus a few mm of stretch)
    assert a["crane.wire.distance"][0] == pytest.approx(SWAY_WIRE, abs=0.01)
    sway = np.hypot(a["crane.sway.x"], a["crane.sway.y"])
    settled = settle_time(a["time"], sway, math.radians(1.0))
    assert settled < 2.0 * period, (settled, period)


def _swing_peaks(t: np.ndarray, sway: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and sizes of the swing's extremes (one per half period)."""
    crossings = np.nonzero(np.diff(np.sign(sway)) != 0)[0]
    times, peaks = [], []
    for a, b in zip(crossings[:-1], crossings[1:], strict=True):
        k = a + int(np.argmax(np.abs(sway[a:b + 1])))
        times.append(t[k])
        peaks.append(abs(sway[k]))
    return np.array(times), np.array(peaks)


def test_antisway_is_an_order_of_magnitude_faster_than_a_free_swing(system):
    # The free swing is run for the same 2.5 periods; its decay rate (a log-linear fit of its
    # half-period peaks) extrapolates the time it would take to fall from 45 to 1 deg. Exponential
    # extrapolation is the optimistic case for the free swing (what little damping there is,
    # wire damping and the actuators' loops, is viscous; quadratic drag would decay slower at
    # small angles), so "at least 10x" is a safe reading.
    params = MultibodyParams()
    period = pendulum_period(params, SWAY_WIRE, 0)
    base = {"crane.sway.x0": math.radians(45.0), "actuators.wire.length0": SWAY_WIRE}
    free = _run(system, 2.5 * period, base, ["crane.sway.x"])
    controlled = _run(system, 2.5 * period, {**base, "control.mode.antisway": True}, ["crane.sway.x"])
    times, peaks = _swing_peaks(free["time"], free["crane.sway.x"])
    assert len(peaks) >= 4
    # the free swing's period agrees with the double-pendulum model (45 deg lengthens it by ~4 %)
    assert np.mean(np.diff(times)) * 2 == pytest.approx(period, rel=0.06)
    rate = -np.polyfit(times, np.log(peaks), 1)[0]  # 1/s
    free_settle = math.log(math.radians(45.0) / math.radians(1.0)) / rate if rate > 0 else math.inf
    controlled_settle = settle_time(controlled["time"], controlled["crane.sway.x"], math.radians(1.0))
    assert free_settle > 10.0 * controlled_settle, (free_settle, controlled_settle)


def velocity_limited_settle_periods(swing: float, threshold: float, speed: float, wire: float,
                                    omega: float) -> float:
    """The fastest a pivot limited to ``speed`` can take a pendulum from ``swing`` to ``threshold``
    (in periods): each velocity jump takes at most jump / (L w) off the swing's amplitude, best
    at the bottom of the swing; from rest the first jump is ``speed``, every later one (one per
    half period, reversing) ``2 speed``. The swing ends at the bottom where the sum suffices."""
    step = speed / (wire * omega)
    need, removed, t = swing - threshold, step, 0.25
    while removed < need:
        removed += 2.0 * step
        t += 0.5
    return t


def test_antisway_settles_at_the_bound_the_crane_s_tip_speed_sets(system):
    """Issue 25's targets, measured against what the kinematics allow at the start attitude.

    A swing across the boom (y at slew 0) is the slew's: 0.2 rad/s at 23 m gives 4.6 m/s, and
    with anti-sway allowed 3 m/s the swing is below 1 degree within one period. A swing along
    the boom (x) needs the luffing cylinders, which cap the radial tip speed at 1.60 m/s: no
    law settles it faster than the velocity-limited bound, 1.25 periods, and this one gets
    there within 5 % of the period.
    """
    from units.control.kinematics import TipKinematics

    params = MultibodyParams()
    radial, tangential = TipKinematics().horizontal_speed_limits(ANGLES)
    settled = {}
    for axis in (0, 1):
        period = pendulum_period(params, SWAY_WIRE, axis)
        a = _run(system, 2.0 * period, {f"crane.sway.{'xy'[axis]}0": math.radians(45.0),
                                         "control.mode.antisway": True, "control.antisway.vmax": 3.0,
                                         "actuators.wire.length0": SWAY_WIRE}, ["crane.sway.*"])
        sway = np.hypot(a["crane.sway.x"], a["crane.sway.y"])
        settled[axis] = settle_time(a["time"], sway, math.radians(1.0)) / period
    assert settled[1] < 1.0, settled
    length = SWAY_WIRE + 0.75  # tip sheave to the payload's centre
    bound = velocity_limited_settle_periods(math.radians(45.0), math.radians(1.0), radial, length,
                                            math.sqrt(params.gravity / length))
    assert bound == 1.25 and tangential > 3.0
    assert bound - 0.1 < settled[0] < bound + 0.05, (settled, bound)


# ---------------------------------------------------------------------- FMU compliance
def test_crane_controller_fmu_is_compliant():
    assert check_fmu(ensure_fmu("CraneController"), stop_time=1.0, step_size=0.01) == []


# ---------------------------------------------------------------------- the lever arm
def _first_harmonic(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the omega component of x over whole periods (least squares with a constant)."""
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(math.hypot(c[0], c[1]))


@pytest.mark.parametrize("lever_arm", [False, True], ids=["MRU heave as the tip's", "lever-arm corrected"])
def test_heave_compensation_by_crane_under_roll_leaves_the_lever_arm_term_unless_corrected(system, lever_arm):
    # A 0.05 rad / 10 s roll and no heave: the tip, 8 m to starboard of the MRU's point (the
    # reference point), rises and falls by y sin(roll), first harmonic 2 J1(A) |y| = 0.39996 m
    # (r w = 0.25 m/s of it as velocity). Taking the MRU's heave (0) for the tip's holds the
    # tip still on the deck, so the whole term stays; the correction compensates it.
    roll, period = 0.05, 10.0
    omega = 2.0 * math.pi / period
    a = _run(system, 20.0, {"ship.heave.amplitude": 0.0, "ship.roll.amplitude": roll, "ship.roll.period": period,
                            "control.mode.ahc": 1, "control.ahc.lever_arm": lever_arm},
             ["crane.tip.z", "crane.tip.y"])
    window = a["time"] >= 10.0
    amplitude = _first_harmonic(a["time"][window], a["crane.tip.z"][window], omega)
    lever = abs(float(np.mean(a["crane.tip.y"][window])))  # 8.0 m: the tip over the crane's base, slew 0
    analytic = 2.0 * j1(roll) * lever  # the first harmonic of lever * sin(roll sin(w t))
    if not lever_arm:
        # 1 %: measured 0.40064 m against 0.39965 m (0.25 %: the ideal actuators' tracking)
        assert amplitude == pytest.approx(analytic, rel=0.01)
    else:
        # What heave compensation by crane leaves of a heave with ideal actuators, 0.7 % (its
        # efficiency 0.993, docs/physics.md#kpis): measured 3.0 mm, 0.74 % of the term; bound 2 %.
        assert amplitude < 0.02 * analytic
