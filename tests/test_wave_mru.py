"""MRU sensor model: ideal, delay, seeded noise, heave by band-limited double integration."""

import json
import math

import numpy as np
import pytest

from units.wave.model import (
    MOTION_ROWS,
    SEA_JONSWAP,
    SeaParameters,
    ShipMotionData,
    ShipMotionModel,
    ShipMotionParameters,
    SineMotion,
    point_vertical_motion,
)
from units.wave.mru import MruParameters, NoiseSource, sample_index

HEAVE = MOTION_ROWS.index("heave")
HEAVE_RATE = MOTION_ROWS.index("heave_rate")


def _model(mru: MruParameters, **kwargs) -> ShipMotionModel:
    return ShipMotionModel(ShipMotionParameters(mru=mru, **kwargs))


def test_ideal_mru_reports_the_true_heave_by_default():
    series = ShipMotionModel(ShipMotionParameters()).simulate(np.arange(0.0, 30.0, 0.01))
    assert np.array_equal(series["mru.heave"], series["heave"])
    assert np.array_equal(series["mru.heave_rate"], series["heave_rate"])


def test_delay_shifts_the_signal_by_the_delay():
    delay = 0.25
    model = _model(MruParameters(delay=delay))
    times = np.arange(0.0, 30.0, 0.01)
    series = model.simulate(times)
    for i in range(0, times.size, 97):
        past = model.motion(float(times[i]) - delay)
        assert series["mru.heave"][i] == past[HEAVE]
        assert series["mru.heave_rate"][i] == past[HEAVE_RATE]
    # The delayed signal lags: 25 samples of 0.01 s back it matches the undelayed heave.
    np.testing.assert_allclose(series["mru.heave"][25:], series["heave"][:-25], atol=1e-12)
    assert np.max(np.abs(series["mru.heave"] - series["heave"])) > 0.1


def test_noise_is_seeded_white_and_of_the_requested_size():
    times = np.arange(0.0, 40.0, 0.01)  # 4000 samples of the 0.01 s noise grid

    def noise(seed: int) -> tuple[np.ndarray, np.ndarray]:
        s = _model(MruParameters(noise_std=0.02, rate_noise_std=0.05, seed=seed)).simulate(times)
        return s["mru.heave"] - s["heave"], s["mru.heave_rate"] - s["heave_rate"]

    a, a_rate = noise(1)
    b, _ = noise(1)
    c, _ = noise(2)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # Standard error of a sample std from 4000 values is 1.1 %: 5 % bounds fail only on a wrong scale.
    assert np.std(a) == pytest.approx(0.02, rel=0.05)
    assert np.std(a_rate) == pytest.approx(0.05, rel=0.05)
    assert abs(np.corrcoef(a[1:], a[:-1])[0, 1]) < 0.1  # white on its sample grid
    assert abs(np.corrcoef(a, a_rate)[0, 1]) < 0.1  # the two channels are independent


def test_noise_sample_is_held_over_its_period_and_depends_only_on_the_index():
    source = NoiseSource(5)
    assert sample_index(0.3, 0.1) == 3  # 0.3 / 0.1 = 2.9999999999999996 in binary
    assert sample_index(0.29, 0.1) == 2
    later = NoiseSource(5)
    later.sample(0, 5000)  # a different query history
    for k in (0, 1, 1023, 1024, 99999):
        assert source.sample(0, k) == later.sample(0, k)
    assert source.sample(0, 7) != source.sample(1, 7)


def _paper_heave_with(mru: MruParameters, stop: float = 900.0, dt: float = 0.05) -> dict:
    times = np.arange(0, round(stop / dt) + 1) * dt
    return _model(mru).simulate(times)


def _window(series: dict, name: str, start: float, stop: float) -> np.ndarray:
    t = series["time"]
    sel = (t >= start) & (t < stop)
    return series[name][sel] - series[name.removeprefix("mru.")][sel]


def test_double_integration_tracks_a_10_s_heave_within_a_few_percent_after_settling():
    series = _paper_heave_with(MruParameters(kind=1, filter_period=100.0))
    error = _window(series, "mru.heave", 400.0, 900.0)
    # Steady state: the error is the sine through 1 - s^2 H(s), |.| = 0.98 % at 10 s / 100 s.
    wc, s = 2 * math.pi / 100.0, 1j * 2 * math.pi / 10.0
    theory = abs(s**3 * (s**2 + 5 * wc * s + 10 * wc**2) / (s + wc) ** 5 - 1.0)
    assert np.max(np.abs(error)) == pytest.approx(theory, rel=0.02)
    assert np.max(np.abs(error)) < 0.02  # of the 1 m amplitude
    rate_error = _window(series, "mru.heave_rate", 400.0, 900.0)
    assert np.max(np.abs(rate_error)) == pytest.approx(theory * 2 * math.pi / 10.0, rel=0.02)
    # It is a real sensor: right after the start it has not settled yet.
    assert np.max(np.abs(_window(series, "mru.heave", 0.0, 100.0))) > np.max(np.abs(error))


@pytest.mark.slow
def test_double_integration_rejects_accelerometer_bias_drift():
    bias = 0.01  # m/s2, about 1 mg
    clean = _paper_heave_with(MruParameters(kind=1))
    biased = _paper_heave_with(MruParameters(kind=1, acc_bias=bias))
    # Integrated twice without the filter the bias alone would be b t^2 / 2 = 1800 m by 600 s.
    early = np.max(np.abs(_window(biased, "mru.heave", 300.0, 400.0)))
    late = np.max(np.abs(_window(biased, "mru.heave", 800.0, 900.0)))
    assert late < 0.02 and early < 0.02
    assert late <= early + 1e-6  # no growth
    np.testing.assert_allclose(_window(biased, "mru.heave", 600.0, 900.0),
                               _window(clean, "mru.heave", 600.0, 900.0), atol=1e-6)


@pytest.mark.slow
def test_double_integration_barely_depends_on_the_step_size():
    fine = _paper_heave_with(MruParameters(kind=1), stop=400.0, dt=0.01)
    coarse = _paper_heave_with(MruParameters(kind=1), stop=400.0, dt=0.1)
    difference = np.abs(fine["mru.heave"][::10] - coarse["mru.heave"])
    # The estimate is the acceleration integrated twice, and a first-order hold scales a sine
    # of frequency w by sinc^2(w h / 2) ~ 1 - (w h)^2 / 12: 3.3e-4 of the 1 m amplitude at
    # h = 0.1 s (3.3e-6 at 0.01 s). Twice that bound fails a wrong hold (zero-order: (w h) / 2).
    omega, h = 2 * math.pi / 10.0, 0.1
    assert np.max(difference) < 2 * (omega * h) ** 2 / 12
    assert np.max(difference) > 0.0  # the filter is the one part that does depend on the step


@pytest.mark.slow
def test_accelerometer_noise_is_filtered_on_the_sensor_grid_whatever_the_step():
    noisy_mru = MruParameters(kind=1, acc_noise_std=0.01, noise_period=0.01)
    noise = {}
    for dt in (0.01, 0.05):
        noisy = _paper_heave_with(noisy_mru, stop=300.0, dt=dt)
        clean = _paper_heave_with(MruParameters(kind=1), stop=300.0, dt=dt)
        noise[dt] = (noisy["time"], noisy["mru.heave"] - clean["mru.heave"])
    t_fine, fine = noise[0.01]
    _, coarse = noise[0.05]
    assert np.std(fine[t_fine > 100.0]) > 1e-3  # the noise reaches the estimate...
    np.testing.assert_allclose(fine[::5], coarse, rtol=0, atol=1e-12)  # ...the same at both steps


def test_monitoring_point_small_angle_limit_is_heave_plus_y_roll_minus_x_pitch():
    motion = np.zeros(len(MOTION_ROWS))
    motion[HEAVE], motion[MOTION_ROWS.index("roll")], motion[MOTION_ROWS.index("pitch")] = 0.3, 1e-6, -2e-6
    z, _, _ = point_vertical_motion(motion, 10.0, -8.0, 4.0)
    assert z == pytest.approx(0.3 + (-8.0) * 1e-6 - 10.0 * (-2e-6), abs=1e-10)


def test_monitoring_point_rate_and_acceleration_are_consistent_for_large_angles():
    params = ShipMotionParameters(heave=SineMotion(1.0, 10.0), roll=SineMotion(0.3, 12.0, 0.4),
                                  pitch=SineMotion(0.2, 7.0, 1.1))
    model = ShipMotionModel(params)
    point = (10.0, -8.0, 4.0)

    def z_of(t: float) -> tuple[float, float, float]:
        return point_vertical_motion(model.motion(t), *point)

    h = 1e-4
    for t in (2.0, 13.7, 40.1):
        z, v, a = z_of(t)
        # Central differences: relative truncation (omega h)^2 / 6 < 1e-8 here; rounding 1e-11.
        assert v == pytest.approx((z_of(t + h)[0] - z_of(t - h)[0]) / (2 * h), abs=1e-6)
        assert a == pytest.approx((z_of(t + h)[1] - z_of(t - h)[1]) / (2 * h), abs=1e-6)
    # An MRU at that point reports its motion, not the reference point's.
    series = _model(MruParameters(x=10.0, y=-8.0, z=4.0), heave=params.heave, roll=params.roll,
                    pitch=params.pitch).simulate(np.array([0.0, 13.7]))
    assert series["mru.heave"][1] == z_of(13.7)[0]


def test_state_round_trips_through_json_mid_run():
    mru = MruParameters(kind=1, acc_noise_std=0.01, acc_bias=0.001, noise_std=0.001)
    params = ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP), mru=mru)
    model = ShipMotionModel(params)
    data = model.make_data(0.0)
    for k in range(1, 501):
        model.advance(data, k * 0.05)
    saved = json.dumps(data.to_dict())
    reference = [model.advance(data, k * 0.05).outputs.copy() for k in range(501, 601)]
    restored = ShipMotionData.from_dict(json.loads(saved))
    fresh_model = ShipMotionModel(params)  # a new instance: only data carries state
    replay = [fresh_model.advance(restored, k * 0.05).outputs.copy() for k in range(501, 601)]
    assert all(np.array_equal(a, b) for a, b in zip(reference, replay, strict=True))


def test_stepping_back_without_restoring_is_refused():
    model = ShipMotionModel(ShipMotionParameters())
    data = model.make_data(0.0)
    model.advance(data, 1.0)
    with pytest.raises(ValueError, match="restore"):
        model.advance(data, 0.5)


@pytest.mark.parametrize("bad", [dict(kind=2), dict(delay=-0.1), dict(noise_std=-1.0), dict(noise_period=0.0),
                                 dict(filter_period=0.0)])
def test_invalid_mru_parameters_are_rejected(bad):
    with pytest.raises(ValueError):
        MruParameters(**bad)
