"""Discretising a sea into harmonic components ``a_i cos(omega_i t + phase_i)``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from units.wave.spectrum import jonswap, peak_frequency

# Sub-intervals per frequency bin for the bin's energy. The bin energy, not the density
# at one frequency, sets the amplitude, so the variance of the series is the spectrum's
# m0 between the cut-offs whatever the jitter and the number of components.
_SUBDIVISIONS = 32
# A fixed extra word in the seed sequence keeps the phase stream apart from any other
# stream a future model might draw from the same user seed.
_PHASE_STREAM = 0x5EA


@dataclass(frozen=True)
class WaveComponents:
    """Long-crested harmonic components of the wave elevation at the ship's reference point.

    ``eta(t) = sum_i amplitude_i cos(omega_i t + phase_i)``.
    """

    omega: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    phase: NDArray[np.float64]

    def __post_init__(self) -> None:
        if not (self.omega.shape == self.amplitude.shape == self.phase.shape) or self.omega.ndim != 1:
            raise ValueError("omega, amplitude and phase must be 1-D arrays of one length")

    @property
    def size(self) -> int:
        return int(self.omega.size)

    def variance(self) -> float:
        """Variance of the elevation over a long time (``sum a_i^2 / 2``)."""
        return float(0.5 * np.sum(self.amplitude**2))


def seed_word(seed: int) -> int:
    """A distinct non-negative integer for ``numpy.random.SeedSequence`` from any integer seed.

    Zig-zag mapping (0, -1, 1, -2, ... -> 0, 1, 2, 3, ...): every seed, negative ones
    included (an FMI Integer is signed), gets its own sequence.
    """
    seed = int(seed)
    return 2 * seed if seed >= 0 else -2 * seed - 1


def regular_wave(height: float, period: float, phase: float = 0.0) -> WaveComponents:
    """One regular wave of height ``height`` (crest to trough, m) and period ``period`` (s)."""
    if not (height >= 0.0 and period > 0.0):
        raise ValueError(f"regular wave needs height >= 0 and period > 0, got {height!r}, {period!r}")
    return WaveComponents(np.array([2.0 * math.pi / period]), np.array([0.5 * height]),
                          np.array([float(phase)]))


def jonswap_components(
    hs: float,
    tp: float,
    gamma: float,
    n_components: int,
    seed: int,
    cutoff_low: float = 0.5,
    cutoff_high: float = 4.0,
    jitter: float = 1.0,
) -> WaveComponents:
    """Random-phase components of a JONSWAP sea.

    The band ``[cutoff_low, cutoff_high] * omega_p`` is cut into ``n_components`` equal bins.
    Each component sits at a seeded random place within ``jitter`` (a fraction of the bin
    width, centred) of its bin's centre: equally spaced frequencies would make the series
    repeat every ``2 pi / d omega`` (about 400 s for 200 components), jittered ones do not.
    Its amplitude is ``sqrt(2 * energy of the bin)``.
    """
    if n_components < 1:
        raise ValueError(f"need at least one wave component, got {n_components!r}")
    if not 0.0 < cutoff_low < cutoff_high:
        raise ValueError(f"need 0 < cutoff_low < cutoff_high, got {cutoff_low!r}, {cutoff_high!r}")
    if not 0.0 <= jitter <= 1.0:
        raise ValueError(f"jitter is a fraction of the bin width in [0, 1], got {jitter!r}")
    wp = peak_frequency(tp)
    edges = np.linspace(cutoff_low * wp, cutoff_high * wp, n_components + 1)
    fine = np.linspace(edges[0], edges[-1], n_components * _SUBDIVISIONS + 1)
    density = jonswap(fine, hs, tp, gamma)
    slices = 0.5 * (density[1:] + density[:-1]) * np.diff(fine)
    bin_energy = slices.reshape(n_components, _SUBDIVISIONS).sum(axis=1)

    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed_word(seed), _PHASE_STREAM])))
    # Draw order is part of the reproducibility contract: first the places, then the phases.
    place = rng.random(n_components)
    phase = rng.uniform(0.0, 2.0 * math.pi, n_components)
    width = np.diff(edges)
    omega = edges[:-1] + width * (0.5 + jitter * (place - 0.5))
    return WaveComponents(omega, np.sqrt(2.0 * bin_energy), phase)
