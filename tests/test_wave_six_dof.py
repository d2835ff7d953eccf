"""Six-degree-of-freedom ship motion and the wave elevation at a point (issue 25, items 1 and 2)."""

import math

import numpy as np
import pytest

from units.wave.model import (
    MOTION_ROWS,
    SEA_JONSWAP,
    SEA_REGULAR,
    SeaParameters,
    ShipMotionData,
    ShipMotionModel,
    ShipMotionParameters,
    SineMotion,
    point_horizontal_motion,
    point_vertical_motion,
)
from units.wave.rao import DOFS, ParametricRaos, wave_number

ROW = {name: i for i, name in enumerate(MOTION_ROWS)}


@pytest.mark.parametrize("heading", [0.75 * math.pi, math.radians(30.0)], ids=["135 deg", "30 deg"])
def test_each_degree_of_freedom_in_a_regular_wave_is_its_rao_times_the_wave_in_amplitude_and_phase(heading):
    hs, tp, eps = 2.0, 9.0, 0.4
    model = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_REGULAR, hs=hs, tp=tp, phase=eps,
                                                                   heading=heading), ramp_time=0.0))
    omega, a = 2.0 * math.pi / tp, 0.5 * hs
    rao = ParametricRaos().evaluate([omega], heading)[:, 0]
    for t in (3.1, 17.7):
        m = model.motion(t)
        for d, dof in enumerate(DOFS):
            x, rate, acc = m[ROW[dof]], m[ROW[f"{dof}_rate"]], m[ROW[f"{dof}_acc"]]
            # x = A cos(w t + phi) has the phasor (x - i x'/w) e^{-i w t} = A e^{i phi}: amplitude and
            # phase at once, exactly (no fit); expected a H e^{i eps}. 1e-12 of the wave: round-off.
            phasor = (x - 1j * rate / omega) * np.exp(-1j * omega * t)
            assert abs(phasor - a * rao[d] * np.exp(1j * eps)) < 1e-12 * a, dof
            assert acc == pytest.approx(-omega * omega * x, abs=1e-12)
    # every horizontal mode really moves at these headings (the test is not of zeros)
    assert np.all(np.abs(rao[3:5]) > 0.05) and abs(rao[5]) > 1e-4


def test_parametric_horizontal_modes_follow_the_water_particles_of_long_waves():
    raos = ParametricRaos()
    heading = 2.0
    w = np.array([1e-3])  # a 100 km wave: the hull's averaging differs from 1 by (k L)^2 / 24 = 4e-17
    k = float(wave_number(w)[0])
    _, _, _, surge, sway, yaw = raos.evaluate(w, heading)[:, 0]
    # the surface particles move a sin(...) along the travel: a quarter period behind the crest
    assert surge == pytest.approx(-1j * math.cos(heading), abs=1e-12)
    assert sway == pytest.approx(-1j * math.sin(heading), abs=1e-12)
    # yaw: the rotation of that motion along the hull, -k sin b cos b (zero as k -> 0), rel 1e-6
    assert yaw.real == pytest.approx(-k * math.sin(heading) * math.cos(heading), rel=1e-6)
    assert yaw.imag == 0.0


@pytest.mark.parametrize("period", [6.0, 9.0, 14.0])
def test_parametric_horizontal_modes_are_the_waterplane_average_of_the_water_motion(period):
    """Against an independent quadrature over the hull's waterplane (L 100 m, B 20 m)."""
    raos = ParametricRaos()
    heading = 2.2
    omega = 2.0 * math.pi / period
    k = float(wave_number([omega])[0])
    n = 2001
    xs = np.linspace(-raos.hull_length / 2, raos.hull_length / 2, n)
    ys = np.linspace(-raos.hull_beam / 2, raos.hull_beam / 2, 401)
    # the water's horizontal displacement per metre of wave at (x, y): -i (cos b, sin b) e^{-i k (x cos b + y sin b)}
    phase = np.exp(-1j * k * (xs[:, None] * math.cos(heading) + ys[None, :] * math.sin(heading)))
    section = np.trapezoid(phase, ys, axis=1) / raos.hull_beam  # per station along the hull
    mean = np.trapezoid(section, xs) / raos.hull_length
    sway_section = -1j * math.sin(heading) * section
    yaw_fit = np.trapezoid(xs * sway_section, xs) / np.trapezoid(xs * xs, xs)  # least-squares rotation
    _, _, _, surge, sway, yaw = raos.evaluate([omega], heading)[:, 0]
    # 1e-6 of the long-wave value: the trapezoid rule's error on 2001 x 401 points
    assert surge == pytest.approx(-1j * math.cos(heading) * mean, abs=1e-6)
    assert sway == pytest.approx(-1j * math.sin(heading) * mean, abs=1e-6)
    assert yaw == pytest.approx(yaw_fit, abs=1e-6 * k)


def test_prescribed_surge_sway_and_yaw_follow_their_own_sines():
    model = ShipMotionModel(ShipMotionParameters(surge=SineMotion(0.8, 11.0, 0.2), sway=SineMotion(0.5, 9.0),
                                                 yaw=SineMotion(0.01, 13.0, -0.5), ramp_time=0.0))
    t = 6.3
    m = model.motion(t)
    assert m[ROW["surge"]] == pytest.approx(0.8 * math.sin(2 * math.pi * t / 11.0 + 0.2), abs=1e-14)
    assert m[ROW["sway"]] == pytest.approx(0.5 * math.sin(2 * math.pi * t / 9.0), abs=1e-14)
    assert m[ROW["yaw"]] == pytest.approx(0.01 * math.sin(2 * math.pi * t / 13.0 - 0.5), abs=1e-14)
    assert m[ROW["yaw_rate"]] == pytest.approx(0.01 * 2 * math.pi / 13.0 * math.cos(2 * math.pi * t / 13.0 - 0.5),
                                               abs=1e-14)


def test_a_ship_point_moves_with_the_full_rotation_and_its_small_angle_limit():
    motion = np.zeros(len(MOTION_ROWS))
    motion[ROW["surge"]], motion[ROW["sway"]], motion[ROW["heave"]] = 0.3, -0.2, 0.1
    motion[ROW["roll"]], motion[ROW["pitch"]], motion[ROW["yaw"]] = 1e-6, -2e-6, 3e-6
    x, y, z = 10.0, -8.0, 4.0
    dx, dy, _, _ = point_horizontal_motion(motion, x, y, z)
    # small angles: surge + z pitch - y yaw, sway - z roll + x yaw, to the second-order term (1e-10)
    assert dx == pytest.approx(0.3 + z * -2e-6 - y * 3e-6, abs=1e-10)
    assert dy == pytest.approx(-0.2 - z * 1e-6 + x * 3e-6, abs=1e-10)
    # rates: the analytic velocity against central differences of the exact position under a rotation
    rng = np.random.default_rng(3)
    values = rng.normal(size=len(MOTION_ROWS)) * 0.2

    def at(tau):
        m = values.copy()
        for dof in DOFS:
            m[ROW[dof]] = values[ROW[dof]] + values[ROW[f"{dof}_rate"]] * tau
        return m

    h = 1e-6
    for i in (0, 1):
        fd = (point_horizontal_motion(at(h), x, y, z)[i] - point_horizontal_motion(at(-h), x, y, z)[i]) / (2 * h)
        assert point_horizontal_motion(at(0.0), x, y, z)[2 + i] == pytest.approx(fd, abs=1e-7)
    fd = (point_vertical_motion(at(h), x, y, z)[0] - point_vertical_motion(at(-h), x, y, z)[0]) / (2 * h)
    assert point_vertical_motion(at(0.0), x, y, z)[1] == pytest.approx(fd, abs=1e-7)


# ---------------------------------------------------------------------- wave elevation at a point
@pytest.mark.parametrize("heading", [0.75 * math.pi, 0.2])
def test_the_elevation_at_a_point_is_the_wave_there_shifted_by_k_times_the_distance_along_its_travel(heading):
    hs, tp, eps = 2.5, 8.0, 0.3
    model = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_REGULAR, hs=hs, tp=tp, phase=eps,
                                                                   heading=heading), ramp_time=0.0))
    omega, a = 2.0 * math.pi / tp, 0.5 * hs
    k = omega * omega / 9.80665
    x, y = 32.9, -8.0  # the payload over the deck at the default attitude, 33 m from the reference point
    along = x * math.cos(heading) + y * math.sin(heading)
    for t in np.linspace(0.0, 16.0, 9):
        # 1e-12 m: the same closed form, evaluated two ways
        expected = a * math.cos(omega * t + eps - k * along)
        assert model.elevation_at(float(t), x, y) == pytest.approx(expected, abs=1e-12)
        assert model.elevation_at(float(t), 0.0, 0.0) == pytest.approx(a * math.cos(omega * t + eps), abs=1e-12)
    # the phase against the reference point, from the two signals' phasors: k times the distance
    # along the travel (at 8 s and 33 m, 1.18 rad: what the reference point's elevation got wrong)
    times = np.linspace(0.0, tp, 65)[:-1]
    here = np.array([model.elevation_at(float(t), x, y) for t in times])
    there = np.array([model.elevation_at(float(t), 0.0, 0.0) for t in times])
    lag = np.angle(np.sum(there * np.exp(-1j * omega * times)) / np.sum(here * np.exp(-1j * omega * times)))
    assert lag == pytest.approx(math.remainder(k * along, 2 * math.pi), abs=1e-12)


def test_the_outputs_carry_the_elevation_at_the_probe_and_the_motion_stays_the_reference_points():
    params = ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, n_components=50))
    model = ShipMotionModel(params)
    data = model.reset(ShipMotionData(probe_x=30.0, probe_y=-8.0), 0.0)
    reference = model.make_data(0.0)
    for t in (6.0, 12.0):
        model.advance(data, t)
        model.advance(reference, t)
        assert data.output("wave_elevation") == pytest.approx(model.elevation_at(t, 30.0, -8.0), abs=1e-12)
        assert data.output("wave_elevation") != reference.output("wave_elevation")
        assert data.output("heave") == reference.output("heave")


def test_the_shipped_system_feeds_the_crane_the_elevation_at_the_payload(tmp_path):
    from conftest import REPO

    from orchestrator.scenario.simulation import Simulation

    ssd = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
    hs, tp, heading = 2.0, 8.0, 0.75 * math.pi
    params = {"ship.sea.kind": 2, "ship.sea.Hs": hs, "ship.sea.Tp": tp, "ship.sea.heading": heading,
              "ship.ramp_time": 0.0}
    result = Simulation.from_ssd(ssd, parameters=params).run(
        stop_time=0.5, outputs=["ship.wave_elevation", "ship.load.*", "crane.wave_elevation", "crane.load.x",
                                "crane.load.y"])
    a = result.arrays
    omega = 2.0 * math.pi / tp
    k = omega * omega / 9.80665
    x, y = a["ship.load.x"], a["ship.load.y"]
    # the payload, 33 m out, moving with the ship
    assert np.all(np.abs(x - 32.9) < 2.0) and np.all(np.abs(y + 8.0) < 2.0)
    # what the ship outputs the crane gets
    assert np.array_equal(a["crane.wave_elevation"], a["ship.wave_elevation"])
    # At each of the ship's 10 ms steps: a cos(w t - k (x cos b + y sin b)) at the position it held
    # over the step (the row before), 1e-12 m (the closed form). Against the reference point's
    # elevation that is k times the distance along the travel later in phase.
    t = a["time"]
    steps = np.flatnonzero(np.isclose(np.round(t / 0.01) * 0.01, t, atol=1e-12, rtol=0.0))
    along = x * math.cos(heading) + y * math.sin(heading)
    now, held = steps[1:], steps[:-1]
    expected = 0.5 * hs * np.cos(omega * t[now] - k * along[held])
    np.testing.assert_allclose(a["ship.wave_elevation"][now], expected, atol=1e-12, rtol=0.0)
    # not the reference point's elevation, which lags by k times the distance along the travel (1.8 rad)
    assert np.max(np.abs(a["ship.wave_elevation"][now] - 0.5 * hs * np.cos(omega * t[now]))) > 0.5
    assert float(np.mean(k * along)) == pytest.approx(-1.8, abs=0.1)


# ---------------------------------------------------------------------- the MRU's six channels
def test_the_mru_reports_all_six_at_its_monitoring_point_with_noise_on_every_channel():
    from units.wave.model import MRU_NAMES
    from units.wave.mru import MruParameters, NoiseSource

    sea = SeaParameters(kind=SEA_REGULAR, hs=2.0, tp=9.0, heading=2.0)
    point = (30.0, -8.0, 18.0)
    times = np.arange(0.0, 40.0, 0.01)
    clean = ShipMotionModel(ShipMotionParameters(sea=sea, mru=MruParameters(x=point[0], y=point[1], z=point[2])))
    s = clean.simulate(times)
    for i in (500, 2500):
        m = clean.motion(float(times[i]))
        sx, sy, vx, vy = point_horizontal_motion(m, *point)
        dz, vz, _ = point_vertical_motion(m, *point)
        # the channels are the exact motion of the point (1e-12: the same closed forms) and the angles
        got = [s[name][i] for name in MRU_NAMES]
        expected = [dz, vz, sx, vx, sy, vy, m[ROW["roll"]], m[ROW["roll_rate"]], m[ROW["pitch"]],
                    m[ROW["pitch_rate"]], m[ROW["yaw"]], m[ROW["yaw_rate"]]]
        np.testing.assert_allclose(got, expected, atol=1e-12, rtol=0.0)
    # the point is 30 m forward and 18 m up: its surge differs from the reference point's
    assert np.max(np.abs(s["mru.surge"] - s["surge"])) > 0.01

    stds = {"noise_std": 0.02, "rate_noise_std": 0.05, "angle_noise_std": 1e-3, "angle_rate_noise_std": 2e-3}
    noisy = ShipMotionModel(ShipMotionParameters(sea=sea, mru=MruParameters(x=point[0], y=point[1], z=point[2],
                                                                            **stds))).simulate(times)
    errors = {name: noisy[name] - s[name] for name in MRU_NAMES}
    expected_std = dict(zip(MRU_NAMES, (0.02, 0.05) * 3 + (1e-3, 2e-3) * 3, strict=True))
    # 5 %: the standard error of a sample std of 4000 values is 1.1 %
    for name in MRU_NAMES:
        assert np.std(errors[name]) == pytest.approx(expected_std[name], rel=0.05), name
    # every channel its own stream: no two correlate beyond sampling (|r| below 0.1, 6 standard errors)
    matrix = np.corrcoef(np.vstack([errors[n] for n in MRU_NAMES]))
    assert np.max(np.abs(matrix - np.eye(len(MRU_NAMES)))) < 0.1
    # the heave channels keep the noise a seed gave them before the other channels existed (streams 0, 1)
    k = np.floor(times / 0.01 + 1e-9).astype(int)
    source = NoiseSource(1, streams=3)
    np.testing.assert_allclose(errors["mru.heave"][:50], [0.02 * source.sample(0, int(j)) for j in k[:50]],
                               atol=1e-15)
