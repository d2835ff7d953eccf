"""Motion reference unit (MRU) sensor model: what a heave compensator actually receives.

Two kinds (``MruParameters.kind``):

* 0, ideal: the true motion of the monitoring point (heave, surge, sway) and the ship's
  angles, each with its rate, optionally delayed and with seeded white noise added (a stream
  per channel). Delay and noise are functions of time, so the output does not depend on
  the step size.
* 1, double integration: like a real MRU, heave is estimated by integrating the measured
  vertical acceleration (true value + bias + seeded noise) twice through a band-limited
  filter. A plain double integrator turns any accelerometer bias into a quadratic drift;
  the filter's high-pass part rejects it, and its zeros are placed so that the phase and
  gain errors in the wave band are of third order in ``T_wave / T_filter`` (a
  "phase-compensated" heave filter; real MRUs additionally adapt ``T_filter`` to the sea).
  It starts from rest at the start time and has to settle, as a real one does. The other
  five channels are as in kind 0.

Heave filter (``wc = 2 pi / filter_period``), from acceleration to heave estimate:
``H(s) = s (s^2 + 5 wc s + 10 wc^2) / (s + wc)^5``, so the estimate relates to the true
heave by ``s^2 H(s) = 1 - (10 wc^3 s^2 + 5 wc^4 s + wc^5) / (s + wc)^5``.
At ``omega = 10 wc`` the error is about 1 % (phase) and 0.5 % (gain).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from units.wave.components import seed_word

_NOISE_BLOCK = 1024  # noise samples generated at once; a block costs about as much as one sample
_NOISE_STREAM = 0x3A0  # keeps the MRU's noise apart from the wave phases drawn from the same seed
NOISE_HEAVE, NOISE_RATE, NOISE_ACC = 0, 1, 2
# Times within this fraction of a sample period below a sample instant count as that
# instant, so t = k * T computed with rounding error still selects sample k.
_SAMPLE_EPS = 1e-9


@dataclass(frozen=True)
class MruParameters:
    """MRU options. Lengths in m in the ship frame, times in s."""

    kind: int = 0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    delay: float = 0.0
    noise_std: float = 0.0
    rate_noise_std: float = 0.0
    angle_noise_std: float = 0.0
    angle_rate_noise_std: float = 0.0
    acc_noise_std: float = 0.0
    acc_bias: float = 0.0
    noise_period: float = 0.01
    filter_period: float = 100.0
    seed: int = 1

    def __post_init__(self) -> None:
        if self.kind not in (0, 1):
            raise ValueError(f"mru.kind must be 0 (ideal) or 1 (double integration), got {self.kind!r}")
        if not self.delay >= 0.0:
            raise ValueError(f"mru.delay must not be negative, got {self.delay!r}")
        for name in ("noise_std", "rate_noise_std", "angle_noise_std", "angle_rate_noise_std", "acc_noise_std"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"mru.{name} must not be negative, got {getattr(self, name)!r}")
        if not self.noise_period > 0.0:
            raise ValueError(f"mru.noise_period must be positive, got {self.noise_period!r}")
        if not self.filter_period > 0.0:
            raise ValueError(f"mru.filter_period must be positive, got {self.filter_period!r}")

    @property
    def has_output_noise(self) -> bool:
        return (self.noise_std > 0.0 or self.rate_noise_std > 0.0 or self.angle_noise_std > 0.0
                or self.angle_rate_noise_std > 0.0)


class NoiseSource:
    """Seeded standard-normal samples ``n[stream, k]`` as a function of the sample index k.

    Samples are generated in blocks, each from its own seed sequence ``(seed, stream
    tag, block)``, so a value depends only on (seed, k): not on the step size, the order of
    queries or on rollbacks. Only a cache is kept, never state.
    """

    def __init__(self, seed: int, streams: int = 3) -> None:
        self._seed = seed_word(seed)
        self._streams = streams
        self._cache: OrderedDict[int, NDArray[np.float64]] = OrderedDict()

    def _block(self, block: int) -> NDArray[np.float64]:
        cached = self._cache.get(block)
        if cached is not None:
            return cached
        ss = np.random.SeedSequence([self._seed, _NOISE_STREAM, block])
        values = np.random.Generator(np.random.PCG64(ss)).standard_normal((self._streams, _NOISE_BLOCK))
        self._cache[block] = values
        if len(self._cache) > 4:  # a delay or a long step may look a block or two back
            self._cache.popitem(last=False)
        return values

    def sample(self, stream: int, k: int) -> float:
        """Sample k (k < 0 is clamped to 0: the sensor did not exist before the start)."""
        k = max(int(k), 0)
        return float(self._block(k // _NOISE_BLOCK)[stream, k % _NOISE_BLOCK])


def sample_index(t: float, period: float) -> int:
    """Index of the sample held at time t (samples at k * period, held until the next one)."""
    return math.floor(t / period + _SAMPLE_EPS)


class HeaveFilter:
    """State-space form of the heave filter with exact discretisations, cached per step.

    States are in the time scale ``tau = wc t`` (controllable canonical form of
    ``(p + 1)^5``), which keeps the matrices well conditioned for long filter periods.
    """

    order = 5

    def __init__(self, filter_period: float) -> None:
        wc = 2.0 * math.pi / filter_period
        # (p + 1)^5 = p^5 + 5 p^4 + 10 p^3 + 10 p^2 + 5 p + 1
        den = np.array([1.0, 5.0, 10.0, 10.0, 5.0])  # constant term first, leading 1 implied
        a_n = np.zeros((5, 5))
        a_n[:-1, 1:] = np.eye(4)
        a_n[-1, :] = -den
        b_n = np.zeros(5)
        b_n[-1] = 1.0
        self.a = wc * a_n
        self.b = wc * b_n
        # Numerators in p: heave p (p^2 + 5 p + 10), heave rate p^2 (p^2 + 5 p + 10); the
        # powers of wc carry the units back from tau to t.
        self.c = np.vstack([np.array([0.0, 10.0, 5.0, 1.0, 0.0]) / wc**2,
                            np.array([0.0, 0.0, 10.0, 5.0, 1.0]) / wc])
        self._foh: OrderedDict[float, tuple[NDArray, NDArray, NDArray]] = OrderedDict()
        self._zoh: dict[float, tuple[NDArray, NDArray]] = {}

    @staticmethod
    def _key(h: float) -> float:
        # Steps computed as time differences jitter in the last bits; they share one matrix.
        return float(f"{h:.12g}")

    def foh(self, h: float) -> tuple[NDArray, NDArray, NDArray]:
        """``x(h) = phi x(0) + g0 u(0) + g1 u(h)`` for an input linear over the step."""
        key = self._key(h)
        mats = self._foh.get(key)
        if mats is None:
            n = self.order
            aug = np.zeros((n + 2, n + 2))
            aug[:n, :n] = self.a * key
            aug[:n, n] = self.b * key
            aug[n, n + 1] = 1.0
            e = expm(aug)
            phi, gu, gdu = e[:n, :n], e[:n, n], e[:n, n + 1]
            # u(tau) = u0 + (u1 - u0) tau / h  =>  x(h) = phi x0 + gu u0 + gdu (u1 - u0)
            mats = (phi, gu - gdu, gdu.copy())
            self._foh[key] = mats
            if len(self._foh) > 8:
                self._foh.popitem(last=False)
        return mats

    def zoh(self, h: float) -> tuple[NDArray, NDArray]:
        """``x(h) = phi x(0) + g u`` for an input held constant over the step."""
        key = self._key(h)
        mats = self._zoh.get(key)
        if mats is None:
            n = self.order
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = self.a * key
            aug[:n, n] = self.b * key
            e = expm(aug)
            mats = (e[:n, :n], e[:n, n].copy())
            self._zoh[key] = mats
        return mats

    def outputs(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """(heave estimate, heave rate estimate) of a state."""
        return self.c @ x
