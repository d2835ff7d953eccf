"""JONSWAP spectrum (DNV-RP-C205) and its discretisation into random-phase components."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from units.wave.components import jonswap_components, regular_wave
from units.wave.model import SEA_JONSWAP, SeaParameters, ShipMotionModel, ShipMotionParameters
from units.wave.spectrum import dnv_default_gamma, jonswap, peak_frequency, pierson_moskowitz, resolve_gamma

HS, TP = 2.5, 7.0


def _m0(hs: float, tp: float, gamma: float = 0.0) -> float:
    """Zeroth moment by adaptive quadrature over (0, inf), split at the peak where sigma jumps."""
    wp = peak_frequency(tp)

    def density(w: float) -> float:
        return float(jonswap(np.array([w]), hs, tp, gamma)[0])

    below = quad(density, 1e-6, wp, limit=200)[0]
    above = quad(density, wp, np.inf, limit=200)[0]
    return below + above


def test_dnv_default_gamma_of_the_check_case_is_1_932():
    assert dnv_default_gamma(HS, TP) == pytest.approx(1.932, abs=5e-4)


def test_dnv_gamma_rule_is_5_for_steep_and_1_for_developed_seas_and_nearly_continuous():
    hs = 4.0  # sqrt(Hs) = 2, so Tp / sqrt(Hs) = Tp / 2
    assert dnv_default_gamma(hs, 6.0) == 5.0  # ratio 3.0
    assert dnv_default_gamma(hs, 12.0) == 1.0  # ratio 6.0
    # DNV's exp(5.75 - 1.15 * 3.6) is 5.0028: the rule itself steps by 0.06 % at ratio 3.6.
    assert dnv_default_gamma(hs, 7.2 + 1e-9) == pytest.approx(5.0, rel=1e-3)
    assert dnv_default_gamma(hs, 10.0 - 1e-9) == pytest.approx(1.0, abs=1e-6)  # exactly continuous at ratio 5


def test_gamma_zero_or_negative_selects_the_dnv_rule_and_positive_is_kept():
    assert resolve_gamma(HS, TP, 0.0) == dnv_default_gamma(HS, TP)
    assert resolve_gamma(HS, TP, -1.0) == dnv_default_gamma(HS, TP)
    assert resolve_gamma(HS, TP, 3.3) == 3.3


def test_jonswap_m0_of_the_check_case_is_0_3895_m2():
    m0 = _m0(HS, TP)
    # docs/physics.md#shipmotion gives 0.3895; quadrature gives 0.38968. DNV's normalising factor
    # 1 - 0.287 ln(gamma) is an approximation, so m0 is not exactly Hs^2 / 16 = 0.3906.
    assert m0 == pytest.approx(0.3895, rel=1e-3)
    assert 4.0 * math.sqrt(m0) == pytest.approx(HS, rel=2e-3)


def test_gamma_one_is_pierson_moskowitz_whose_m0_is_exactly_hs2_over_16():
    w = np.linspace(0.1, 5.0, 50)
    np.testing.assert_allclose(jonswap(w, HS, TP, 1.0), pierson_moskowitz(w, HS, TP), rtol=1e-14)
    assert _m0(HS, TP, 1.0) == pytest.approx(HS**2 / 16.0, rel=1e-8)


def test_spectrum_peaks_at_the_peak_frequency():
    wp = peak_frequency(TP)
    w = np.linspace(0.5 * wp, 2.0 * wp, 30001)
    assert w[np.argmax(jonswap(w, HS, TP))] == pytest.approx(wp, rel=1e-3)


def test_component_variance_is_the_spectrum_energy_between_the_cut_offs():
    comps = jonswap_components(HS, TP, 0.0, 200, seed=3, cutoff_low=0.5, cutoff_high=4.0)
    wp = peak_frequency(TP)
    density = lambda w: float(jonswap(np.array([w]), HS, TP)[0])  # noqa: E731
    band = quad(density, 0.5 * wp, wp, limit=200)[0] + quad(density, wp, 4.0 * wp, limit=200)[0]
    # Bin energies use 32 trapezoids per bin: relative error well below 1e-4 at 200 bins.
    assert comps.variance() == pytest.approx(band, rel=1e-4)
    assert np.all((comps.omega >= 0.5 * wp) & (comps.omega <= 4.0 * wp))


@pytest.mark.slow
def test_four_std_of_a_three_hour_realisation_is_within_2_percent_of_hs():
    params = ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, hs=HS, tp=TP, seed=11))
    model = ShipMotionModel(params)
    times = np.arange(0.0, 3 * 3600.0, 0.25)
    eta = model.motion_series(times)[0]
    ratio = 4.0 * float(np.std(eta)) / HS
    assert ratio == pytest.approx(1.0, abs=0.02), ratio


def test_regular_wave_component_has_half_the_height_as_amplitude():
    comps = regular_wave(3.0, 9.0, 0.4)
    assert comps.amplitude[0] == 1.5
    assert comps.omega[0] == pytest.approx(2.0 * math.pi / 9.0, rel=1e-15)
    assert comps.phase[0] == 0.4


@pytest.mark.parametrize("bad", [dict(n_components=0), dict(cutoff_low=0.0),
                                 dict(cutoff_low=2.0, cutoff_high=1.0), dict(jitter=1.5)])
def test_invalid_discretisation_is_rejected(bad):
    args = dict(hs=HS, tp=TP, gamma=0.0, n_components=10, seed=1) | bad
    with pytest.raises(ValueError):
        jonswap_components(**args)
