"""Motion of sea kinds 0-3: amplitudes, periods, ramp, and analytically consistent derivatives."""

import math

import numpy as np
import pytest

from units.wave.model import (
    MOTION_ROWS,
    SEA_CALM,
    SEA_JONSWAP,
    SEA_REGULAR,
    SeaParameters,
    ShipMotionModel,
    ShipMotionParameters,
    SineMotion,
    smooth_ramp,
)
from units.wave.rao import ParametricRaos

ROW = {name: i for i, name in enumerate(MOTION_ROWS)}


def _model(**kwargs) -> ShipMotionModel:
    return ShipMotionModel(ShipMotionParameters(**kwargs))


def _amplitude(value: float, rate: float, omega: float) -> float:
    """Amplitude of a pure sinusoid from its value and rate at one instant: exact, no sampling."""
    return math.hypot(value, rate / omega)


def test_calm_sea_is_still():
    model = _model(sea=SeaParameters(kind=SEA_CALM))
    for t in (0.0, 3.0, 100.0):
        assert np.all(model.motion(t) == 0.0)


def test_prescribed_heave_has_the_papers_amplitude_and_period_after_the_ramp():
    model = _model()  # defaults: the paper's 1 m, 10 s heave, 5 s ramp
    omega = 2.0 * math.pi / 10.0
    for t in np.linspace(5.0, 60.0, 23):
        m = model.motion(float(t))
        assert _amplitude(m[ROW["heave"]], m[ROW["heave_rate"]], omega) == pytest.approx(1.0, abs=1e-12)
        assert m[ROW["heave"]] == pytest.approx(model.motion(float(t) + 10.0)[ROW["heave"]], abs=1e-12)
        assert m[ROW["heave"]] == pytest.approx(math.sin(omega * t), abs=1e-12)
    assert model.motion(7.5)[ROW["heave"]] == pytest.approx(-1.0, abs=1e-12)  # trough at 3/4 period


def test_prescribed_roll_and_pitch_follow_their_own_sines_with_phase():
    model = _model(heave=SineMotion(0.5, 8.0), roll=SineMotion(0.05, 12.0, 0.3),
                   pitch=SineMotion(0.02, 6.0, -1.0), ramp_time=0.0)
    t = 17.3
    m = model.motion(t)
    assert m[ROW["roll"]] == pytest.approx(0.05 * math.sin(2 * math.pi * t / 12.0 + 0.3), abs=1e-14)
    assert m[ROW["pitch"]] == pytest.approx(0.02 * math.sin(2 * math.pi * t / 6.0 - 1.0), abs=1e-14)
    assert m[ROW["heave"]] == pytest.approx(0.5 * math.sin(2 * math.pi * t / 8.0), abs=1e-14)
    assert m[ROW["wave_elevation"]] == m[ROW["heave"]]


def test_ramp_starts_from_rest_and_is_c2():
    r0 = smooth_ramp(0.0, 5.0)
    r1 = smooth_ramp(5.0, 5.0)
    assert r0 == (0.0, 0.0, 0.0) and r1 == (1.0, 0.0, 0.0)
    # Just inside the ends the ramp, its rate and its second derivative all tend to the outside values.
    eps = 1e-6
    for inside, outside in ((smooth_ramp(eps, 5.0), r0), (smooth_ramp(5.0 - eps, 5.0), r1)):
        assert inside == pytest.approx(outside, abs=1e-5)
    model = _model()
    assert np.all(model.motion(0.0) == 0.0)
    assert np.all(model.motion(-1.0) == 0.0)
    assert abs(model.motion(2.5)[ROW["heave"]]) < 1.0


def test_regular_wave_amplitude_and_period_are_exact():
    height, period, phase = 3.0, 9.0, 0.7
    model = _model(sea=SeaParameters(kind=SEA_REGULAR, hs=height, tp=period, phase=phase), ramp_time=0.0)
    omega = 2.0 * math.pi / period
    rao = ParametricRaos().evaluate([omega], 0.75 * math.pi)[:, 0]
    for n in range(1, 6):
        crest = (2.0 * math.pi * n - phase) / omega
        eta = ROW["wave_elevation"]
        assert model.motion(crest)[eta] == pytest.approx(height / 2, abs=1e-12)
        assert model.motion(crest + period / 2)[eta] == pytest.approx(-height / 2, abs=1e-12)
        assert model.motion(crest + period / 4)[eta] == pytest.approx(0.0, abs=1e-12)
    for t in np.linspace(0.0, 100.0, 37):
        m = model.motion(float(t))
        later = model.motion(float(t) + period)
        np.testing.assert_allclose(later, m, rtol=0, atol=1e-11)  # period exact for every output
        for dof, k in (("heave", 0), ("roll", 1), ("pitch", 2)):
            amp = _amplitude(m[ROW[dof]], m[ROW[f"{dof}_rate"]], omega)
            assert amp == pytest.approx(height / 2 * abs(rao[k]), rel=1e-12)
            assert abs(rao[k]) > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("params", [
    ShipMotionParameters(),  # kind 1 with the ramp running
    ShipMotionParameters(heave=SineMotion(1.0, 10.0), roll=SineMotion(0.05, 12.0, 0.2),
                         pitch=SineMotion(0.03, 7.0)),
    ShipMotionParameters(sea=SeaParameters(kind=SEA_REGULAR, hs=2.0, tp=8.0)),
    ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, seed=5)),
], ids=["prescribed", "prescribed-3dof", "regular", "jonswap"])
@pytest.mark.parametrize("t", [1.3, 2.5, 4.9, 37.2, 611.0])
def test_rates_and_accelerations_match_central_differences(params, t):
    model = ShipMotionModel(params)
    # Scale of each signal: its largest value over a stretch after the ramp. A sum of many
    # components can be nearly zero at one instant, so the instant's own value is no scale.
    scale = np.max(np.abs(model.motion_series(np.linspace(20.0, 120.0, 2001))), axis=1)
    h = 1e-4
    before, now, after = model.motion(t - h), model.motion(t), model.motion(t + h)
    # Central differences: truncation (omega h)^2 / 6 relative, below 2.2e-9 for the highest
    # wave component (4 omega_p = 3.6 rad/s) at h = 1e-4 s, and smaller for the ramp's
    # polynomial; rounding eps * |x| / h is about 1e-12 of the scale. A tolerance of 1e-7 of
    # each signal's scale passes both and fails any wrong factor or missing product-rule term.
    for dof in ("heave", "roll", "pitch"):
        x, v, a = (ROW[dof], ROW[f"{dof}_rate"], ROW[f"{dof}_acc"])
        if scale[x] == 0.0:
            assert now[v] == now[a] == 0.0
            continue
        rate_fd = (after[x] - before[x]) / (2 * h)
        acc_fd = (after[v] - before[v]) / (2 * h)
        assert now[v] == pytest.approx(rate_fd, rel=0, abs=1e-7 * scale[v]), dof
        assert now[a] == pytest.approx(acc_fd, rel=0, abs=1e-7 * scale[a]), dof


def test_jonswap_ship_motion_is_not_trivially_zero():
    model = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP)))
    series = model.motion_series(np.arange(0.0, 600.0, 0.5))
    for dof in ("heave", "roll", "pitch"):
        assert np.std(series[ROW[dof]]) > 0.0


def test_motion_series_equals_motion_to_rounding():
    model = ShipMotionModel(ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP)))
    times = np.array([0.0, 1.0, 4.5, 33.3, 1000.0])
    series = model.motion_series(times)
    for j, t in enumerate(times):
        np.testing.assert_allclose(series[:, j], model.motion(float(t)), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("bad", [dict(sea=SeaParameters(kind=4)), dict(ramp_time=-1.0),
                                 dict(sea=SeaParameters(kind=SEA_JONSWAP, hs=0.0)),
                                 dict(heave=SineMotion(1.0, 0.0)),
                                 dict(sea=SeaParameters(kind=SEA_JONSWAP, n_components=0)),
                                 dict(sea=SeaParameters(kind=SEA_JONSWAP, cutoff_low=3.0, cutoff_high=2.0)),
                                 dict(sea=SeaParameters(kind=SEA_JONSWAP, jitter=-0.1))])
def test_invalid_parameters_are_rejected(bad):
    with pytest.raises(ValueError):
        ShipMotionParameters(**bad)


@pytest.mark.parametrize("params", [
    ShipMotionParameters(),  # the paper's heave sine
    ShipMotionParameters(sea=SeaParameters(kind=SEA_CALM)),
    ShipMotionParameters(roll=SineMotion(0.05, 8.0, 0.3), pitch=SineMotion(0.02, 12.0, -1.0)),
    ShipMotionParameters(heave=SineMotion(0.0), pitch=SineMotion(0.02, 6.0), ramp_time=0.0),
])
def test_sine_seas_on_floats_are_the_matrix_product_bit_for_bit(params):
    # A prescribed sea is evaluated on floats (one product per row) instead of cos/sin arrays
    # and a matrix product; every row has one term, so the two must agree to the last bit,
    # during the ramp and after it, for the motion and for the stepped outputs.
    fast = ShipMotionModel(params)
    assert fast._sparse is not None
    matrix = ShipMotionModel(params)
    matrix._sparse = None
    data_fast, data_matrix = fast.make_data(0.0), matrix.make_data(0.0)
    assert np.array_equal(data_fast.outputs, data_matrix.outputs)
    for t in np.arange(-1.0, 12.0, 0.0137):
        assert np.array_equal(fast.motion(float(t)), matrix.motion(float(t))), t
        if t > 0.0:
            values = fast.advance_outputs(data_fast, float(t))
            matrix.advance(data_matrix, float(t))
            assert values == tuple(data_fast.outputs.tolist())
            assert np.array_equal(data_fast.outputs, data_matrix.outputs), t


def test_irregular_seas_keep_the_matrix_product():
    assert _model(sea=SeaParameters(kind=SEA_JONSWAP, n_components=50))._sparse is None
