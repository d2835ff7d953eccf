"""Wave spectra in the form of DNV-RP-C205 (section 3.5.5), angular frequency in rad/s.

``S(omega)`` is the one-sided spectral density of the surface elevation in m2.s/rad, so
``m0 = integral S d omega`` and ``Hs = 4 sqrt(m0)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

# DNV-RP-C205 keeps these two widths fixed; they are not tuning knobs.
SIGMA_BELOW_PEAK = 0.07
SIGMA_ABOVE_PEAK = 0.09


def peak_frequency(tp: float) -> float:
    """Angular peak frequency (rad/s) of a spectral peak period ``tp`` (s)."""
    if not tp > 0.0:
        raise ValueError(f"peak period must be positive, got {tp!r}")
    return 2.0 * math.pi / tp


def dnv_default_gamma(hs: float, tp: float) -> float:
    """Peak enhancement factor from DNV-RP-C205's rule on ``Tp / sqrt(Hs)`` (s/m^0.5).

    5 for steep young seas (ratio <= 3.6), 1 (Pierson-Moskowitz) for fully developed seas
    (ratio >= 5), ``exp(5.75 - 1.15 ratio)`` between: continuous at both ends.
    """
    if not (hs > 0.0 and tp > 0.0):
        raise ValueError(f"Hs and Tp must be positive, got Hs={hs!r}, Tp={tp!r}")
    ratio = tp / math.sqrt(hs)
    if ratio <= 3.6:
        return 5.0
    if ratio >= 5.0:
        return 1.0
    return math.exp(5.75 - 1.15 * ratio)


def resolve_gamma(hs: float, tp: float, gamma: float) -> float:
    """The gamma to use: ``gamma`` itself when positive, DNV's default rule when 0 or negative."""
    if gamma > 0.0:
        return float(gamma)
    return dnv_default_gamma(hs, tp)


def pierson_moskowitz(omega: ArrayLike, hs: float, tp: float) -> NDArray[np.float64]:
    """Pierson-Moskowitz spectrum ``5/16 Hs^2 wp^4 w^-5 exp(-5/4 (w/wp)^-4)``; zero at w <= 0."""
    w = np.asarray(omega, dtype=float)
    wp = peak_frequency(tp)
    out = np.zeros_like(w)
    pos = w > 0.0
    wpos = w[pos]
    out[pos] = 5.0 / 16.0 * hs**2 * wp**4 * wpos**-5 * np.exp(-1.25 * (wpos / wp) ** -4)
    return out


def jonswap(omega: ArrayLike, hs: float, tp: float, gamma: float = 0.0) -> NDArray[np.float64]:
    """JONSWAP spectrum of DNV-RP-C205, eq. 3.5.5.4; ``gamma`` <= 0 selects the DNV default.

    The normalising factor ``1 - 0.287 ln(gamma)`` is DNV's approximation, so ``4 sqrt(m0)``
    is Hs only to within a fraction of a percent (the check case gives 0.05 % low).
    """
    g = resolve_gamma(hs, tp, gamma)
    w = np.asarray(omega, dtype=float)
    wp = peak_frequency(tp)
    sigma = np.where(w <= wp, SIGMA_BELOW_PEAK, SIGMA_ABOVE_PEAK)
    peak_shape = np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return (1.0 - 0.287 * math.log(g)) * pierson_moskowitz(w, hs, tp) * g**peak_shape


def spectral_moment(omega: ArrayLike, density: ArrayLike, order: int = 0) -> float:
    """``integral omega^order S(omega) d omega`` by the trapezoidal rule on the given grid."""
    w = np.asarray(omega, dtype=float)
    s = np.asarray(density, dtype=float)
    return float(np.trapezoid(w**order * s, w))
