"""Same seed, same series bit for bit, whatever the step size; another seed, another sea."""

import math

import numpy as np

from units.wave.components import jonswap_components
from units.wave.model import MOTION_ROWS, SEA_JONSWAP, SeaParameters, ShipMotionModel, ShipMotionParameters
from units.wave.mru import MruParameters

MOTION_OUTPUTS = ("heave", "heave_rate", "heave_acc", "roll", "roll_rate", "roll_acc", "pitch", "pitch_rate",
                  "pitch_acc", "wave_elevation", "mru.heave", "mru.heave_rate")


def _jonswap(seed: int = 7, **sea) -> ShipMotionParameters:
    return ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, seed=seed, **sea),
                                mru=MruParameters(delay=0.05, noise_std=0.01, rate_noise_std=0.01))


def test_same_seed_gives_bit_identical_series_from_two_models():
    times = np.arange(0.0, 60.0, 0.05)
    a = ShipMotionModel(_jonswap()).simulate(times)
    b = ShipMotionModel(_jonswap()).simulate(times)
    for name in MOTION_OUTPUTS:
        assert np.array_equal(a[name], b[name]), name


def test_series_does_not_depend_on_the_step_size():
    # k * 0.01 and (k / 2) * 0.02 are the same double (0.02 is exactly 2 * 0.01 in binary),
    # so both runs visit bit-identical times at every other sample of the fine run.
    fine_times = np.arange(0, 4001) * 0.01
    coarse_times = np.arange(0, 2001) * 0.02
    assert np.array_equal(fine_times[::2], coarse_times)
    fine = ShipMotionModel(_jonswap()).simulate(fine_times)
    coarse = ShipMotionModel(_jonswap()).simulate(coarse_times)
    for name in MOTION_OUTPUTS:  # ideal MRU with delay and noise included: both are functions of t
        assert np.array_equal(fine[name][::2], coarse[name]), name


def test_outputs_are_a_function_of_time_only_even_after_irregular_steps():
    model = ShipMotionModel(_jonswap())
    data = model.make_data(0.0)
    rng = np.random.default_rng(0)
    t = 0.0
    for _ in range(200):
        t += float(rng.uniform(0.001, 0.3))
        model.advance(data, t)
        fresh = ShipMotionModel(_jonswap()).make_data(t)  # a unit that started right there
        assert np.array_equal(data.outputs[:10], fresh.outputs[:10])
        assert np.array_equal(data.outputs, ShipMotionModel(_jonswap()).advance(
            ShipMotionModel(_jonswap()).make_data(0.0), t).outputs)


def test_different_seed_gives_a_different_sea():
    times = np.arange(0.0, 120.0, 0.5)
    a = ShipMotionModel(_jonswap(seed=1)).motion_series(times)
    b = ShipMotionModel(_jonswap(seed=2)).motion_series(times)
    eta = MOTION_ROWS.index("wave_elevation")
    assert np.max(np.abs(a[eta] - b[eta])) > 0.5
    # ... with the same statistics: variance is set by the spectrum, not by the phases.
    ca = jonswap_components(2.5, 7.0, 0.0, 200, 1)
    cb = jonswap_components(2.5, 7.0, 0.0, 200, 2)
    assert math.isclose(ca.variance(), cb.variance(), rel_tol=1e-3)


def test_negative_and_large_seeds_are_accepted_and_distinct():
    seeds = (-1, 0, 1, 2**40)
    phases = [jonswap_components(2.5, 7.0, 0.0, 50, s).phase for s in seeds]
    for i in range(len(seeds)):
        for j in range(i + 1, len(seeds)):
            assert not np.array_equal(phases[i], phases[j])


def test_jittered_frequencies_do_not_repeat_where_equal_spacing_does():
    n, cut_low, cut_high = 200, 0.5, 4.0
    wp = 2 * math.pi / 7.0
    d_omega = (cut_high - cut_low) * wp / n
    repeat = 2 * math.pi / d_omega  # about 390 s
    times = np.linspace(100.0, 160.0, 601)
    for jitter, repeats in ((0.0, True), (1.0, False)):
        comps = jonswap_components(2.5, 7.0, 0.0, n, 3, cut_low, cut_high, jitter)

        def envelope(t, comps=comps):
            # |sum a e^{i(w t + phase)}|: the wave groups. Equally spaced frequencies bring
            # every component back to the same relative phase after 2 pi / d omega.
            return np.abs(np.exp(1j * (np.outer(t, comps.omega) + comps.phase)) @ comps.amplitude)

        now, later = envelope(times), envelope(times + repeat)
        difference = np.std(later - now) / np.std(now)
        assert (difference < 1e-6) == repeats, (jitter, difference)
        if not repeats:
            assert difference > 0.5
