"""ShipMotion model: sea state -> ship heave, roll, pitch, surge, sway, yaw (with rates and
accelerations), the wave elevation at a point, MRU output.

Split like MuJoCo's ``MjModel`` / ``MjData``: :class:`ShipMotionParameters` (frozen) and
the :class:`ShipMotionModel` built from them hold everything fixed for a run, including
the wave components and the matrix that maps them to the outputs; :class:`ShipMotionData`
holds what changes (time, the MRU filter states, the outputs).

Every motion output is a sum of harmonics evaluated at t, and its rate and acceleration
are the analytic derivatives of the same sum, multiplied by a C2 start-up ramp with the
product rule. Motion therefore depends on t only: not on the step size, bit for bit. The
wave elevation is evaluated at a world point (the payload's, in the shipped systems), so it
depends on t and that point.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from units.wave.components import WaveComponents, jonswap_components, regular_wave
from units.wave.mru import (
    NOISE_ACC,
    NOISE_HEAVE,
    NOISE_RATE,
    HeaveFilter,
    MruParameters,
    NoiseSource,
    sample_index,
)
from units.wave.rao import ParametricRaos, TabulatedRaos, wave_number

SEA_CALM, SEA_PRESCRIBED, SEA_REGULAR, SEA_JONSWAP = 0, 1, 2, 3

# The six degrees of freedom, in the order of the RAOs' rows (units.wave.rao.DOFS).
DOFS = ("heave", "roll", "pitch", "surge", "sway", "yaw")
# Rows of the motion vector returned by ShipMotionModel.motion(): the elevation at the reference
# point, then value, rate and acceleration of each degree of freedom.
MOTION_ROWS = ("wave_elevation", *(f"{dof}{suffix}" for dof in DOFS for suffix in ("", "_rate", "_acc")))
_DOF_ROWS = tuple(range(1, len(MOTION_ROWS), 3))
# What the MRU reports: each degree of freedom and its rate (heave, surge, sway at its monitoring point).
MRU_DOFS = ("heave", "surge", "sway", "roll", "pitch", "yaw")
MRU_NAMES = tuple(f"mru.{dof}{suffix}" for dof in MRU_DOFS for suffix in ("", "_rate"))
# Outputs in the order ShipMotionData.outputs holds them (the FMU's output names).
OUTPUT_NAMES = (*MOTION_ROWS[1:], "wave_elevation", *MRU_NAMES)
_N_MOTION_OUT = len(MOTION_ROWS)  # the motion outputs, the elevation last among them
# Noise streams of the MRU's channels in MRU_NAMES order: heave's two are the streams they always
# were; the others follow the accelerometer's (NoiseSource rows are drawn in order, so adding rows
# left the first three of a seed as they were).
_CHANNEL_STREAMS = (NOISE_HEAVE, NOISE_RATE, *range(NOISE_ACC + 1, NOISE_ACC + len(MRU_NAMES) - 1))
_N_NOISE_STREAMS = NOISE_ACC + len(MRU_NAMES) - 1
_motion_to_output = operator.itemgetter(*(MOTION_ROWS.index(n) for n in OUTPUT_NAMES[:_N_MOTION_OUT]))
# An ideal MRU at the reference point without delay or noise reports the motion as it is.
_motion_to_output_ideal_mru = operator.itemgetter(
    *(MOTION_ROWS.index(n) for n in OUTPUT_NAMES[:_N_MOTION_OUT]),
    *(MOTION_ROWS.index(n[len("mru."):]) for n in MRU_NAMES))


@dataclass(frozen=True)
class SeaParameters:
    """The sea. ``kind``: 0 calm, 1 prescribed sine motion, 2 regular wave, 3 JONSWAP sea.

    For kind 2 ``hs`` is the regular wave's height and ``tp`` its period; ``gamma`` <= 0
    selects DNV's default rule; ``heading`` in rad (see :mod:`units.wave.rao`); cut-offs
    are multiples of the peak frequency; ``jitter`` is a fraction of a frequency bin.
    """

    kind: int = SEA_PRESCRIBED
    hs: float = 2.5
    tp: float = 7.0
    gamma: float = 0.0
    seed: int = 1
    heading: float = 0.75 * math.pi
    phase: float = 0.0
    n_components: int = 200
    cutoff_low: float = 0.5
    cutoff_high: float = 4.0
    jitter: float = 1.0


@dataclass(frozen=True)
class SineMotion:
    """``amplitude * sin(2 pi t / period + phase)`` (amplitude in m or rad)."""

    amplitude: float = 0.0
    period: float = 10.0
    phase: float = 0.0


@dataclass(frozen=True)
class ShipMotionParameters:
    """Everything fixed for a run. Defaults: the paper's test (1 m, 10 s heave, 5 s ramp)."""

    sea: SeaParameters = field(default_factory=SeaParameters)
    heave: SineMotion = SineMotion(1.0, 10.0)
    roll: SineMotion = SineMotion()
    pitch: SineMotion = SineMotion()
    surge: SineMotion = SineMotion()
    sway: SineMotion = SineMotion()
    yaw: SineMotion = SineMotion()
    ramp_time: float = 5.0
    raos: ParametricRaos | TabulatedRaos = field(default_factory=ParametricRaos)
    mru: MruParameters = field(default_factory=MruParameters)

    def __post_init__(self) -> None:
        sea = self.sea
        if sea.kind not in (SEA_CALM, SEA_PRESCRIBED, SEA_REGULAR, SEA_JONSWAP):
            raise ValueError(f"sea.kind must be 0, 1, 2 or 3, got {sea.kind!r}")
        if not (self.ramp_time >= 0.0 and math.isfinite(self.ramp_time)):
            raise ValueError(f"ramp_time must be finite and not negative, got {self.ramp_time!r}")
        if not math.isfinite(sea.heading):
            raise ValueError(f"sea.heading must be finite, got {sea.heading!r}")
        if sea.kind == SEA_PRESCRIBED:
            for name in DOFS:
                motion = getattr(self, name)
                if motion.amplitude != 0.0 and not motion.period > 0.0:
                    raise ValueError(f"{name}.period must be positive, got {motion.period!r}")
        if sea.kind == SEA_REGULAR and not (sea.hs >= 0.0 and sea.tp > 0.0):
            raise ValueError(f"a regular wave needs sea.Hs >= 0 and sea.Tp > 0, got {sea.hs!r}, {sea.tp!r}")
        if sea.kind == SEA_JONSWAP:
            # Checked here as well as in the discretisation, to name the FMU parameters.
            if not (sea.hs > 0.0 and sea.tp > 0.0):
                raise ValueError(f"a JONSWAP sea needs sea.Hs > 0 and sea.Tp > 0, got {sea.hs!r}, {sea.tp!r}")
            if sea.n_components < 1:
                raise ValueError(f"sea.n_components must be at least 1, got {sea.n_components!r}")
            if not 0.0 < sea.cutoff_low < sea.cutoff_high:
                raise ValueError(f"need 0 < sea.cutoff_low < sea.cutoff_high, got {sea.cutoff_low!r}, "
                                 f"{sea.cutoff_high!r}")
            if not 0.0 <= sea.jitter <= 1.0:
                raise ValueError(f"sea.jitter must be in [0, 1], got {sea.jitter!r}")


def smooth_ramp(t: float, ramp_time: float) -> tuple[float, float, float]:
    """Quintic smoothstep 0 -> 1 over [0, ramp_time] and its first two time derivatives.

    C2 (unlike a half-cosine ramp), so accelerations have no jump at either end of the ramp.
    A zero ramp time means no ramp at all, also before t = 0.
    """
    if ramp_time <= 0.0 or t >= ramp_time:
        return 1.0, 0.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    s = t / ramp_time
    r = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    dr = 30.0 * s * s * (1.0 - s) ** 2 / ramp_time
    ddr = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / ramp_time**2
    return r, dr, ddr


def _ramped(raw: list[float], r: float, dr: float, ddr: float) -> list[float]:
    """Motion rows (MOTION_ROWS) of the un-ramped sums ``raw`` times the ramp r(t)."""
    out = [x * r for x in raw]
    for row in _DOF_ROWS:
        # Product rule: (r y)' = r' y + r y', (r y)'' = r'' y + 2 r' y' + r y''.
        out[row + 1] += dr * raw[row]
        out[row + 2] += ddr * raw[row] + 2.0 * dr * raw[row + 1]
    return out


def point_vertical_motion(motion: NDArray[np.float64] | list[float], x: float, y: float,
                          z: float) -> tuple[float, float, float]:
    """Vertical displacement, velocity and acceleration of a ship-fixed point (x, y, z).

    Full rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (z-y-x Euler angles), whose bottom row
    does not depend on yaw: the point is at ``heave - sin(p) x + cos(p) sin(r) y + cos(p) cos(r) z``;
    small angles give ``heave + y roll - x pitch``. Rates and accelerations by the chain rule.
    """
    h, dh, ddh = motion[1], motion[2], motion[3]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return float(h), float(dh), float(ddh)
    r, dr, ddr = motion[4], motion[5], motion[6]
    p, dp, ddp = motion[7], motion[8], motion[9]
    sr, cr, sp, cp = math.sin(r), math.cos(r), math.sin(p), math.cos(p)
    f = -sp * x + cp * sr * y + cp * cr * z
    f_r = cp * cr * y - cp * sr * z
    f_p = -cp * x - sp * sr * y - sp * cr * z
    f_rr = -cp * sr * y - cp * cr * z
    f_pp = sp * x - cp * sr * y - cp * cr * z
    f_rp = -sp * cr * y + sp * sr * z
    dz = h + f - z
    vz = dh + f_r * dr + f_p * dp
    az = ddh + f_r * ddr + f_p * ddp + f_rr * dr * dr + 2.0 * f_rp * dr * dp + f_pp * dp * dp
    return float(dz), float(vz), float(az)


def point_horizontal_motion(motion: NDArray[np.float64] | list[float], x: float, y: float,
                            z: float) -> tuple[float, float, float, float]:
    """Horizontal displacement (x, y) and velocity (x, y) of a ship-fixed point (x, y, z).

    Exact: the point is at ``(surge, sway, heave) + R r`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``,
    its velocity ``(surge', sway', heave') + w x (R r)`` with the angular velocity
    ``w = yaw' e_z + pitch' Rz e_y + roll' Rz Ry e_x``; small angles give ``surge + z pitch - y yaw``
    and ``sway - z roll + x yaw``.
    """
    r, dr = motion[4], motion[5]
    p, dp = motion[7], motion[8]
    su, dsu = motion[10], motion[11]
    sw, dsw = motion[13], motion[14]
    ya, dya = motion[16], motion[17]
    sr, cr, sp, cp, sy, cy = math.sin(r), math.cos(r), math.sin(p), math.cos(p), math.sin(ya), math.cos(ya)
    # R r, row by row (R = Rz Ry Rx)
    rx = cy * cp * x + (cy * sp * sr - sy * cr) * y + (cy * sp * cr + sy * sr) * z
    ry = sy * cp * x + (sy * sp * sr + cy * cr) * y + (sy * sp * cr - cy * sr) * z
    rz = -sp * x + cp * sr * y + cp * cr * z
    wx = -sy * dp + cy * cp * dr
    wy = cy * dp + sy * cp * dr
    wz = dya - sp * dr
    return (float(su + rx - x), float(sw + ry - y),
            float(dsu + wy * rz - wz * ry), float(dsw + wz * rx - wx * rz))


@dataclass
class ShipMotionData:
    """What changes during a run: time, MRU filter states and the outputs (OUTPUT_NAMES order)."""

    time: float = 0.0
    outputs: NDArray[np.float64] = field(default_factory=lambda: np.zeros(len(OUTPUT_NAMES)))
    filter_state: NDArray[np.float64] = field(default_factory=lambda: np.zeros(HeaveFilter.order))
    noise_state: NDArray[np.float64] = field(default_factory=lambda: np.zeros(HeaveFilter.order))
    noise_index: int = 0
    last_acc: float = 0.0
    # The world point (x, y) the wave elevation is evaluated at (the payload's, as an input)
    probe_x: float = 0.0
    probe_y: float = 0.0

    def output(self, name: str) -> float:
        return float(self.outputs[OUTPUT_NAMES.index(name)])

    def to_dict(self) -> dict:
        """JSON-serialisable copy (for FMU get/set state)."""
        return {"time": self.time, "outputs": self.outputs.tolist(),
                "filter_state": self.filter_state.tolist(), "noise_state": self.noise_state.tolist(),
                "noise_index": self.noise_index, "last_acc": self.last_acc,
                "probe_x": self.probe_x, "probe_y": self.probe_y}

    @classmethod
    def from_dict(cls, state: dict) -> ShipMotionData:
        return cls(float(state["time"]), np.array(state["outputs"], dtype=float),
                   np.array(state["filter_state"], dtype=float), np.array(state["noise_state"], dtype=float),
                   int(state["noise_index"]), float(state["last_acc"]),
                   float(state.get("probe_x", 0.0)), float(state.get("probe_y", 0.0)))


class ShipMotionModel:
    """Built once from :class:`ShipMotionParameters`; evaluates motion at any t."""

    def __init__(self, params: ShipMotionParameters) -> None:
        self.params = params
        omega, phase, matrix = self._build(params)
        self.omega = omega
        self.phase = phase
        # Rows MOTION_ROWS; columns [cos(theta_i) ..., sin(theta_i) ...], theta_i = omega_i t + phase_i.
        self.matrix = np.ascontiguousarray(matrix)
        n = omega.size
        self._theta = np.empty(n)
        self._cs = np.empty(2 * n)
        self._cos, self._sin = self._cs[:n], self._cs[n:]
        self._raw = np.empty(len(MOTION_ROWS))
        # A prescribed sine sea has a few components and every row of the matrix at most one
        # non-zero entry: each sum is then a single product, the same double whatever order
        # or fused multiply-add BLAS would use, and plain floats skip five numpy calls.
        self._sparse: tuple[list[float], list[float], list[float], operator.itemgetter] | None = None
        nonzero = [np.flatnonzero(row).tolist() for row in self.matrix]
        if n <= 3 and all(len(cols) <= 1 for cols in nonzero):
            # row i is coefs[i] * [cos..., sin..., 0.0][columns[i]]; -1 picks the 0.0 of an all-zero row
            columns = [cols[0] if cols else -1 for cols in nonzero]
            coefs = [float(self.matrix[i, j]) if j >= 0 else 0.0 for i, j in enumerate(columns)]
            self._sparse = (omega.tolist(), phase.tolist(), coefs, operator.itemgetter(*columns))
        # The sea's components travel towards the heading: a world point (x, y) sees component i
        # k_i (x cos b + y sin b) later in phase than the reference point (deep water, k = w^2 / g).
        comps = self.wave_components(params)
        if comps is None:
            self._wave: tuple[NDArray, NDArray, NDArray, float, float] | None = None
        else:
            self._wave = (comps.omega.astype(float), comps.phase.astype(float), comps.amplitude.astype(float),
                          math.cos(params.sea.heading), math.sin(params.sea.heading))
            self._wave_k = wave_number(comps.omega)
        self._noise = NoiseSource(params.mru.seed, streams=_N_NOISE_STREAMS)
        mru = params.mru
        self._plain_mru = (mru.kind == 0 and mru.delay == 0.0 and not mru.has_output_noise
                           and mru.x == 0.0 and mru.y == 0.0 and mru.z == 0.0)
        self._filter = HeaveFilter(params.mru.filter_period) if params.mru.kind == 1 else None

    # ------------------------------------------------------------------ construction
    @staticmethod
    def wave_components(params: ShipMotionParameters) -> WaveComponents | None:
        """The wave components of a kind 2 or 3 sea (None for the others)."""
        sea = params.sea
        if sea.kind == SEA_REGULAR:
            return regular_wave(sea.hs, sea.tp, sea.phase)
        if sea.kind == SEA_JONSWAP:
            return jonswap_components(sea.hs, sea.tp, sea.gamma, sea.n_components, sea.seed,
                                      sea.cutoff_low, sea.cutoff_high, sea.jitter)
        return None

    @classmethod
    def _build(cls, params: ShipMotionParameters) -> tuple[NDArray, NDArray, NDArray]:
        sea = params.sea
        if sea.kind == SEA_CALM:
            return np.zeros(0), np.zeros(0), np.zeros((len(MOTION_ROWS), 0))
        if sea.kind == SEA_PRESCRIBED:
            omegas, phases, rows = [], [], []
            for dof in DOFS:
                motion = getattr(params, dof)
                if motion.amplitude == 0.0:
                    continue
                omegas.append(2.0 * math.pi / motion.period)
                phases.append(motion.phase - 0.5 * math.pi)  # sin(x) = cos(x - pi/2)
                coeff = np.zeros(1 + len(DOFS), dtype=complex)  # elevation, then DOFS
                coeff[1 + DOFS.index(dof)] = motion.amplitude
                if dof == "heave":
                    # No wave is modelled: the ship is taken to ride a long wave, as the paper's
                    # wave block does, so the elevation at the ship is the prescribed heave.
                    coeff[0] = motion.amplitude
                rows.append(coeff)
            coeffs = np.array(rows, dtype=complex).T.reshape(1 + len(DOFS), len(rows))
            return cls._matrix(np.array(omegas), np.array(phases), coeffs)
        comps = cls.wave_components(params)
        assert comps is not None
        rao = params.raos.evaluate(comps.omega, sea.heading)
        coeffs = np.vstack([comps.amplitude.astype(complex), comps.amplitude * rao])
        return cls._matrix(comps.omega, comps.phase, coeffs)

    @staticmethod
    def _matrix(omega: NDArray, phase: NDArray, coeffs: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Output matrix from complex amplitudes ``coeffs`` (rows elevation, then :data:`DOFS`).

        ``Re(C e^{i theta}) = P cos(theta) - Q sin(theta)``; its derivatives follow from
        ``d theta / dt = omega``.
        """
        n = omega.size
        m = np.zeros((len(MOTION_ROWS), 2 * n))
        p, q = coeffs.real, coeffs.imag
        m[0, :n], m[0, n:] = p[0], -q[0]
        for d in range(len(DOFS)):
            row = 1 + 3 * d
            pd, qd = p[1 + d], q[1 + d]
            m[row, :n], m[row, n:] = pd, -qd
            m[row + 1, :n], m[row + 1, n:] = -omega * qd, -omega * pd
            m[row + 2, :n], m[row + 2, n:] = -omega**2 * pd, omega**2 * qd
        return omega.astype(float), phase.astype(float), m

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, t: float) -> tuple[NDArray[np.float64], float, float, float]:
        """The harmonic sums at t without the ramp (a shared buffer) and the ramp at t."""
        theta, raw = self._theta, self._raw
        np.multiply(self.omega, t, out=theta)
        theta += self.phase
        np.cos(theta, out=self._cos)
        np.sin(theta, out=self._sin)
        np.dot(self.matrix, self._cs, out=raw)
        r, dr, ddr = smooth_ramp(t, self.params.ramp_time)
        return raw, r, dr, ddr

    def motion(self, t: float, out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Motion vector at t, rows :data:`MOTION_ROWS` (written into ``out`` when given)."""
        if out is None:
            out = np.empty(len(MOTION_ROWS))
        if self._sparse is None:
            raw, r, dr, ddr = self._evaluate(t)
            if r == 1.0 and dr == 0.0:
                out[:] = raw
                return out
            out[:] = _ramped(raw.tolist(), r, dr, ddr)
            return out
        out[:] = self._motion_list(t)
        return out

    def _motion_list(self, t: float) -> list[float]:
        """:meth:`motion` as a list: the stepping path works on floats, which is cheaper than
        indexing numpy arrays element by element."""
        sparse = self._sparse
        if sparse is None:
            raw_array, r, dr, ddr = self._evaluate(t)
            raw = raw_array.tolist()
        else:
            omega, phase, coefs, columns = sparse
            if len(omega) == 1:  # the usual case (a heave sine), without the lists
                x = omega[0] * t + phase[0]
                cs: tuple[float, ...] | list[float] = (math.cos(x), math.sin(x), 0.0)
            else:
                theta = [w * t + p for w, p in zip(omega, phase, strict=True)]
                cs = [*map(math.cos, theta), *map(math.sin, theta), 0.0]
            raw = list(map(operator.mul, coefs, columns(cs)))
            r, dr, ddr = smooth_ramp(t, self.params.ramp_time)
        if r == 1.0 and dr == 0.0:
            return raw
        return _ramped(raw, r, dr, ddr)

    def motion_series(self, times: ArrayLike, chunk: int = 4096) -> NDArray[np.float64]:
        """Motion at many times, shape ``(len(MOTION_ROWS), len(times))``: fast, for statistics.

        Equal to :meth:`motion` to rounding (a matrix product may sum in another order);
        :meth:`motion` is the reference.
        """
        t_all = np.asarray(times, dtype=float)
        result = np.empty((len(MOTION_ROWS), t_all.size))
        for start in range(0, t_all.size, chunk):
            t = t_all[start:start + chunk]
            theta = np.outer(self.omega, t) + self.phase[:, None]
            raw = self.matrix @ np.vstack([np.cos(theta), np.sin(theta)])
            ramps = np.array([smooth_ramp(float(ti), self.params.ramp_time) for ti in t]).T
            r, dr, ddr = ramps if ramps.size else np.zeros((3, 0))
            block = raw * r
            for row in _DOF_ROWS:
                block[row + 1] += dr * raw[row]
                block[row + 2] += ddr * raw[row] + 2.0 * dr * raw[row + 1]
            result[:, start:start + chunk] = block
        return result

    # ------------------------------------------------------------------ MRU and stepping
    def _measured_acc(self, motion_at_sensor_time: list[float]) -> float:
        """Accelerometer reading without its noise: true vertical acceleration plus bias."""
        mru = self.params.mru
        return point_vertical_motion(motion_at_sensor_time, mru.x, mru.y, mru.z)[2] + mru.acc_bias

    def elevation_at(self, t: float, x: float, y: float) -> float:
        """Wave elevation at the world point (x, y) at t, ramped like the motion.

        A regular or JONSWAP sea: ``sum a_i cos(w_i t + e_i - k_i (x cos b + y sin b))``; a
        prescribed sea (kind 1) is taken as a long wave, the prescribed heave everywhere; calm: 0.
        """
        wave = self._wave
        if wave is None or (x == 0.0 and y == 0.0):
            return float(self._motion_list(t)[0])
        omega, phase, amp, cb, sb = wave
        theta = omega * t + phase - self._wave_k * (x * cb + y * sb)
        return float(amp @ np.cos(theta)) * smooth_ramp(t, self.params.ramp_time)[0]

    def _mru_outputs(self, data: ShipMotionData, t: float, motion_now: list[float]) -> list[float]:
        """The MRU's channels (MRU_NAMES): heave, surge, sway of its monitoring point, the angles, rates."""
        mru = self.params.mru
        t_s = t - mru.delay
        sensed = motion_now if mru.delay == 0.0 else self._motion_list(t_s)
        if mru.kind == 0:
            heave, rate, _ = point_vertical_motion(sensed, mru.x, mru.y, mru.z)
        else:
            assert self._filter is not None
            heave, rate = self._filter.outputs(data.filter_state + data.noise_state).tolist()
        sx, sy, vx, vy = point_horizontal_motion(sensed, mru.x, mru.y, mru.z)
        out = [heave, rate, sx, vx, sy, vy, sensed[4], sensed[5], sensed[7], sensed[8], sensed[16], sensed[17]]
        if mru.has_output_noise:
            k = sample_index(t_s, mru.noise_period)
            stds = (mru.noise_std, mru.rate_noise_std) * 3 + (mru.angle_noise_std, mru.angle_rate_noise_std) * 3
            for i, (std, stream) in enumerate(zip(stds, _CHANNEL_STREAMS, strict=True)):
                if std > 0.0:
                    out[i] += std * self._noise.sample(stream, k)
        return out

    def _fill(self, data: ShipMotionData, t: float, motion_now: list[float]) -> tuple[float, ...] | list[float]:
        if self._plain_mru:
            values: tuple[float, ...] | list[float] = _motion_to_output_ideal_mru(motion_now)
        else:
            values = [*_motion_to_output(motion_now), *self._mru_outputs(data, t, motion_now)]
        if self._wave is not None and (data.probe_x != 0.0 or data.probe_y != 0.0):
            values = list(values)
            values[_N_MOTION_OUT - 1] = self.elevation_at(t, data.probe_x, data.probe_y)
        data.outputs[:] = values
        return values

    def reset(self, data: ShipMotionData, t0: float = 0.0) -> ShipMotionData:
        """Start a run at ``t0``: MRU filter at rest (a sensor just switched on), outputs at ``t0``."""
        mru = self.params.mru
        data.time = float(t0)
        data.filter_state[:] = 0.0
        data.noise_state[:] = 0.0
        t_s = data.time - mru.delay
        data.noise_index = max(sample_index(t_s, mru.noise_period), 0)  # no noise before sensor time 0
        data.last_acc = self._measured_acc(self._motion_list(t_s)) if mru.kind == 1 else 0.0
        self._fill(data, data.time, self._motion_list(data.time))
        return data

    def make_data(self, t0: float = 0.0) -> ShipMotionData:
        return self.reset(ShipMotionData(), t0)

    def advance(self, data: ShipMotionData, t: float) -> ShipMotionData:
        """Move ``data`` from ``data.time`` to ``t`` and fill the outputs at ``t``."""
        self.advance_outputs(data, t)
        return data

    def advance_outputs(self, data: ShipMotionData, t: float) -> tuple[float, ...]:
        """:meth:`advance`, returning the new outputs as floats (``OUTPUT_NAMES`` order)."""
        h = t - data.time
        if h < 0.0:
            raise ValueError(f"cannot step back from t={data.time!r} to t={t!r} (restore a saved state)")
        mru = self.params.mru
        motion_now = self._motion_list(t)
        if mru.kind == 1 and h > 0.0:
            assert self._filter is not None
            t_s = t - mru.delay
            acc = self._measured_acc(motion_now if mru.delay == 0.0 else self._motion_list(t_s))
            # The accelerometer signal is smooth, so a first-order hold over the step is
            # accurate for any step the master uses.
            phi, g0, g1 = self._filter.foh(h)
            data.filter_state = phi @ data.filter_state + g0 * data.last_acc + g1 * acc
            data.last_acc = acc
            if mru.acc_noise_std > 0.0:
                # Noise is piecewise constant on the sensor's own sample grid; it is filtered
                # on that grid (exactly, zero-order hold), whatever the master's step.
                k_end = sample_index(t_s, mru.noise_period)
                if k_end > data.noise_index:
                    phi_z, g_z = self._filter.zoh(mru.noise_period)
                    x = data.noise_state
                    for k in range(data.noise_index, k_end):
                        x = phi_z @ x + g_z * (mru.acc_noise_std * self._noise.sample(NOISE_ACC, k))
                    data.noise_state = x
                    data.noise_index = k_end
        data.time = float(t)
        return self._fill(data, data.time, motion_now)

    def simulate(self, times: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Outputs at ``times`` (increasing, the first is the start), stepping like a master."""
        t = np.asarray(times, dtype=float)
        out = np.empty((len(OUTPUT_NAMES), t.size))
        data = self.make_data(float(t[0]))
        out[:, 0] = data.outputs
        for i in range(1, t.size):
            self.advance(data, float(t[i]))
            out[:, i] = data.outputs
        series = {name: out[j] for j, name in enumerate(OUTPUT_NAMES)}
        series["time"] = t
        return series
