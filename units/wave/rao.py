"""Response amplitude operators: wave elevation at the ship's reference point -> its six motions.

Conventions (ship frame: x forward, y port, z up; zero forward speed, deep water):

* ``heading`` is the direction the waves travel towards, from the ship's x axis towards
  port: 0 following seas, pi/2 waves from starboard (travelling to port), pi head seas.
* A wave ``eta(t) = a cos(omega t + eps)`` at the reference point gives a response
  ``Re(a H e^{i(omega t + eps)}) = a |H| cos(omega t + eps + arg H)``: the RAO ``H`` is
  complex, its phase a lead on the wave elevation. Heave, surge and sway RAOs are in m/m,
  roll, pitch and yaw RAOs in rad/m.
* Roll is positive port side up (about +x), pitch positive bow down (about +y), yaw
  positive bow to port (about +z), so a point ``(x, y)`` of the deck rises by
  ``heave + y roll - x pitch`` for small angles and moves sideways by ``sway + x yaw``.
  See docs/physics.md (ShipMotion) for the horizontal modes' model and its validity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

GRAVITY = 9.80665
DATA_DIR = Path(__file__).resolve().parent / "data"  # bundled into the FMU with the package
DOFS = ("heave", "roll", "pitch", "surge", "sway", "yaw")
CSV_COLUMNS = ("frequency", "heading", "heave_amp", "heave_phase", "roll_amp", "roll_phase",
               "pitch_amp", "pitch_phase", "surge_amp", "surge_phase", "sway_amp", "sway_phase",
               "yaw_amp", "yaw_phase")
# A table from before the horizontal modes (heave, roll and pitch only) is still read: its
# surge, sway and yaw are zero (the ship does not move horizontally).
_OPTIONAL_COLUMNS = CSV_COLUMNS[8:]
# Degrees of freedom whose sign flips for the mirror heading 2 pi - beta (port-starboard symmetry).
_ANTISYMMETRIC = (DOFS.index("roll"), DOFS.index("sway"), DOFS.index("yaw"))


def wave_number(omega: ArrayLike) -> NDArray[np.float64]:
    """Deep-water wave number ``omega^2 / g`` (rad/m)."""
    w = np.asarray(omega, dtype=float)
    return w * w / GRAVITY


@dataclass(frozen=True)
class SecondOrderRao:
    """``gain * wn^2 / (wn^2 - w^2 + 2 i zeta wn w)``: a mass-spring-damper driven by its excitation.

    At long periods the response is ``gain`` times the excitation, in phase; at the natural
    frequency it is ``gain / (2 zeta)`` times, lagging by 90 degrees.
    """

    natural_period: float
    damping_ratio: float
    gain: float = 1.0

    def __post_init__(self) -> None:
        if not self.natural_period > 0.0:
            raise ValueError(f"natural period must be positive, got {self.natural_period!r}")
        if not self.damping_ratio > 0.0:
            raise ValueError(f"damping ratio must be positive, got {self.damping_ratio!r}")

    @property
    def natural_frequency(self) -> float:
        return 2.0 * math.pi / self.natural_period

    def transfer(self, omega: ArrayLike) -> NDArray[np.complex128]:
        w = np.asarray(omega, dtype=float)
        wn = self.natural_frequency
        return self.gain * wn * wn / (wn * wn - w * w + 2j * self.damping_ratio * wn * w)


def _sinc(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sin z / z`` (1 at 0)."""
    return np.sinc(z / math.pi)


def _sinc_derivative(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """``d/dz (sin z / z) = (z cos z - sin z) / z^2``, by its series near 0 (where it is ``-z/3``)."""
    small = np.abs(z) < 1e-3
    zs = np.where(small, 1.0, z)
    exact = (zs * np.cos(zs) - np.sin(zs)) / (zs * zs)
    return np.where(small, -z / 3.0 + z**3 / 30.0, exact)


@dataclass(frozen=True)
class ParametricRaos:
    """Second-order RAOs: heave driven by the elevation, roll and pitch by the wave slope;
    surge, sway and yaw follow the water's horizontal motion averaged over the hull.

    With gain 1 the ship follows the surface of long waves: heave equals the elevation and
    the deck takes the slope of the surface (roll ``d eta / d y``, pitch ``-d eta / d x``).
    The defaults are representative of a 100 m offshore construction vessel, not a real one.
    The slope grows as ``omega^2``, so roll and pitch tend to ``gain wn^2 / g`` rad/m for
    short waves (no hull-length averaging); the spectrum's upper cut-off bounds that.

    Horizontal modes have no hydrostatic restoring force (mooring or DP act at periods far
    above the waves'), so a hull small against the wavelength moves with the water: the
    surface particles of ``a cos(omega t - k (x cos b + y sin b))`` move by ``a sin(...)``
    along the direction of travel, a quarter period behind the elevation. A hull of length
    ``hull_length`` and beam ``hull_beam`` takes their average over its waterplane (the
    Froude-Krylov force over the mass it displaces): surge ``-i cos b F``, sway
    ``-i sin b F`` with ``F = sinc(k L cos b / 2) sinc(k B sin b / 2)``; yaw is the
    least-squares rotation of the sway motion along the length,
    ``(6 / L) sin b sinc(k B sin b / 2) sinc'(k L cos b / 2)``, which tends to
    ``-k sin b cos b``: zero for long waves, as the slope does for roll and pitch.
    """

    heave: SecondOrderRao = SecondOrderRao(8.0, 0.35)
    roll: SecondOrderRao = SecondOrderRao(12.0, 0.10)
    pitch: SecondOrderRao = SecondOrderRao(7.0, 0.35)
    hull_length: float = 100.0
    hull_beam: float = 20.0

    def __post_init__(self) -> None:
        if not (self.hull_length > 0.0 and self.hull_beam > 0.0):
            raise ValueError(f"hull length and beam must be positive, got {self.hull_length!r}, {self.hull_beam!r}")

    def evaluate(self, omega: ArrayLike, heading: float) -> NDArray[np.complex128]:
        """Complex RAOs, shape ``(6, len(omega))``, rows :data:`DOFS`: m/m for heave, surge and
        sway, rad/m for roll, pitch and yaw."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        k = wave_number(w)
        cb, sb = math.cos(heading), math.sin(heading)
        # The slope of a cos(omega t - k(x cos b + y sin b)) at the origin is a k (cos b, sin b) sin(...):
        # a quarter period behind the elevation, hence the factors -i and +i.
        roll_excitation = -1j * k * sb
        pitch_excitation = 1j * k * cb
        along = 0.5 * k * self.hull_length * cb
        across = _sinc(0.5 * k * self.hull_beam * sb)
        average = _sinc(along) * across
        return np.vstack([self.heave.transfer(w),
                          roll_excitation * self.roll.transfer(w),
                          pitch_excitation * self.pitch.transfer(w),
                          -1j * cb * average,
                          -1j * sb * average,
                          (6.0 / self.hull_length) * sb * across * _sinc_derivative(along) + 0j])


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle in (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def _interp_polar(x: NDArray[np.float64], xp: NDArray[np.float64], amp: NDArray[np.float64],
                  phase: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Linear interpolation of amplitude and phase along the last axis, ``xp`` increasing.

    Phase goes the short way round between neighbours, so a table in (-pi, pi] that wraps
    between two rows does not sweep through the whole circle. ``x`` is clamped into range.
    """
    xc = np.clip(x, xp[0], xp[-1])
    hi = np.clip(np.searchsorted(xp, xc, side="right"), 1, xp.size - 1)
    lo = hi - 1
    span = xp[hi] - xp[lo]
    frac = np.where(span > 0.0, (xc - xp[lo]) / np.where(span > 0.0, span, 1.0), 0.0)
    a = amp[..., lo] + frac * (amp[..., hi] - amp[..., lo])
    p = phase[..., lo] + frac * _wrap(phase[..., hi] - phase[..., lo])
    return a, p


@dataclass(frozen=True)
class TabulatedRaos:
    """RAOs tabulated on a frequency x heading grid (amplitude and phase per DOF).

    ``amplitude`` and ``phase`` have shape ``(6, n_headings, n_frequencies)`` (rows :data:`DOFS`). Between grid
    points amplitude and phase are interpolated linearly (phase the short way round).
    Below the lowest frequency the lowest row is used (long waves: the ship follows them);
    above the highest the response is zero (waves shorter than the table describes do not
    move the ship). Headings: a table covering only ``[0, pi]`` is mirrored for the other
    side (port-starboard symmetry: roll, sway and yaw change sign); a table with headings all round is
    periodic; any other heading outside the table is an error.
    """

    frequency: NDArray[np.float64]
    heading: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    phase: NDArray[np.float64]

    def __post_init__(self) -> None:
        nf, nh = self.frequency.size, self.heading.size
        if nf < 2:
            raise ValueError("an RAO table needs at least two frequencies")
        nd = len(DOFS)
        if self.amplitude.shape != (nd, nh, nf) or self.phase.shape != (nd, nh, nf):
            raise ValueError(f"amplitude and phase must have shape ({nd}, {nh}, {nf})")
        if np.any(np.diff(self.frequency) <= 0.0) or np.any(np.diff(self.heading) <= 0.0):
            raise ValueError("RAO table frequencies and headings must be strictly increasing")
        if self.frequency[0] < 0.0:
            raise ValueError("RAO table frequencies must not be negative")
        if np.any(self.amplitude < 0.0):
            raise ValueError("RAO table amplitudes must not be negative")

    @classmethod
    def from_csv(cls, path: str | Path) -> TabulatedRaos:
        """Read a table with the columns of :data:`CSV_COLUMNS` (SI: rad/s, rad, m/m, rad/m, rad).

        One row per (frequency, heading) pair; every pair of the grid present exactly once.
        Lines starting with ``#`` are comments. The surge, sway and yaw columns may be left
        out together (a heave-roll-pitch table): those motions are then zero.
        """
        path = Path(path)
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise ValueError(f"{path}: cannot read RAO table: {exc}") from exc
        rows = [(n, line) for n, line in enumerate(lines, start=1)
                if line.strip() and not line.lstrip().startswith("#")]
        if not rows:
            raise ValueError(f"{path}: RAO table is empty; expected a header {','.join(CSV_COLUMNS)}")
        names = [c.strip() for c in rows[0][1].split(",")]
        columns = CSV_COLUMNS
        if not any(c in names for c in _OPTIONAL_COLUMNS):
            columns = CSV_COLUMNS[:len(CSV_COLUMNS) - len(_OPTIONAL_COLUMNS)]
        missing = [c for c in columns if c not in names]
        if missing:
            raise ValueError(f"{path}: RAO table lacks columns {missing}; expected {list(CSV_COLUMNS)} "
                             f"(the last {len(_OPTIONAL_COLUMNS)} may be left out together)")
        where = [names.index(c) for c in columns]
        values = np.empty((len(rows) - 1, len(columns)))
        for i, (n, line) in enumerate(rows[1:]):
            cells = [c.strip() for c in line.split(",")]
            try:
                if len(cells) != len(names):
                    raise ValueError(f"{len(cells)} cells, the header has {len(names)}")
                values[i] = [float(cells[j]) for j in where]
            except ValueError as exc:
                raise ValueError(f"{path}:{n}: non-numeric or missing cell ({exc})") from exc
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{path}: RAO table has non-finite cells")
        data = {c: values[:, j] for j, c in enumerate(columns)}
        if values.shape[0] == 0:
            raise ValueError(f"{path}: RAO table has a header but no rows")
        freqs = np.unique(data["frequency"])
        heads = np.unique(data["heading"])
        if values.shape[0] != freqs.size * heads.size:
            raise ValueError(f"{path}: {values.shape[0]} rows do not form a {freqs.size} x {heads.size} "
                             "frequency x heading grid")
        fi = np.searchsorted(freqs, data["frequency"])
        hi = np.searchsorted(heads, data["heading"])
        seen = np.zeros((heads.size, freqs.size), dtype=int)
        np.add.at(seen, (hi, fi), 1)
        if np.any(seen != 1):
            raise ValueError(f"{path}: every (frequency, heading) pair must appear exactly once")
        amp = np.zeros((len(DOFS), heads.size, freqs.size))
        phase = np.zeros_like(amp)
        for d, dof in enumerate(DOFS):
            if f"{dof}_amp" not in data:
                continue
            amp[d, hi, fi] = data[f"{dof}_amp"]
            phase[d, hi, fi] = data[f"{dof}_phase"]
        return cls(freqs, heads, amp, phase)

    def write_csv(self, path: str | Path, comment: str = "") -> None:
        """Write the table in the format :meth:`from_csv` reads."""
        lines = [f"# {line}" for line in comment.splitlines()]
        lines.append(",".join(CSV_COLUMNS))
        for h, beta in enumerate(self.heading):
            for f, w in enumerate(self.frequency):
                cells = [repr(float(w)), repr(float(beta))]
                for d in range(len(DOFS)):
                    cells += [repr(float(self.amplitude[d, h, f])), repr(float(self.phase[d, h, f]))]
                lines.append(",".join(cells))
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")

    def _at_heading(self, heading: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Amplitude and phase per DOF and frequency at one heading, shape ``(6, n_frequencies)``."""
        beta = float(np.mod(heading, 2.0 * math.pi))
        heads, amp, phase = self.heading, self.amplitude, self.phase
        tol = 1e-9
        lo, hi = heads[0], heads[-1]
        if lo - tol <= beta <= hi + tol or lo - tol <= beta - 2.0 * math.pi <= hi + tol:
            beta = beta if lo - tol <= beta <= hi + tol else beta - 2.0 * math.pi
        elif lo >= -tol and hi <= math.pi + tol and lo - tol <= 2.0 * math.pi - beta <= hi + tol:
            # Port-starboard symmetry: the mirror heading sees the same heave, pitch and surge
            # and the opposite roll, sway and yaw (a half-period phase shift).
            a, p = self._at_heading(2.0 * math.pi - beta)
            p = p.copy()
            for d in _ANTISYMMETRIC:
                p[d] = _wrap(p[d] + math.pi)
            return a, p
        elif heads.size > 1 and hi - lo + np.max(np.diff(heads)) >= 2.0 * math.pi - tol:
            heads = np.append(heads, lo + 2.0 * math.pi)
            amp = np.concatenate([amp, amp[:, :1]], axis=1)
            phase = np.concatenate([phase, phase[:, :1]], axis=1)
            beta = lo + float(np.mod(beta - lo, 2.0 * math.pi))
        else:
            raise ValueError(f"heading {heading!r} rad is outside the RAO table's headings "
                             f"[{lo!r}, {hi!r}] rad")
        if heads.size == 1:
            return amp[:, 0, :], phase[:, 0, :]
        a, p = _interp_polar(np.array([beta]), heads, np.moveaxis(amp, 1, 2), np.moveaxis(phase, 1, 2))
        return a[..., 0], p[..., 0]

    def evaluate(self, omega: ArrayLike, heading: float) -> NDArray[np.complex128]:
        """Complex RAOs, shape ``(6, len(omega))``, rows :data:`DOFS`."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        amp_h, phase_h = self._at_heading(heading)
        a, p = _interp_polar(w, self.frequency, amp_h, phase_h)
        a = np.where(w > self.frequency[-1], 0.0, a)
        return a * np.exp(1j * p)


def tabulate(raos: ParametricRaos, frequency: ArrayLike, heading: ArrayLike) -> TabulatedRaos:
    """A table sampled from parametric RAOs (for tests and as an example of the file format)."""
    w = np.asarray(frequency, dtype=float)
    b = np.asarray(heading, dtype=float)
    values = np.stack([raos.evaluate(w, float(beta)) for beta in b], axis=1)
    return TabulatedRaos(w, b, np.abs(values), np.angle(values))


def resolve_rao_file(name: str, resources: str | None = None) -> Path:
    """An RAO CSV by absolute path, or relative to: the working directory, the FMU's resources
    folder, the unit's ``data`` folder inside those resources, this module's ``data`` folder.

    The resources folder of the instance comes before this module's own folder: PythonFMU
    keeps the module of the first instance loaded in a process, whose extracted copy an
    importer such as fmpy may already have deleted.
    """
    path = Path(name).expanduser()
    if path.is_absolute():
        candidates = [path]
    else:
        candidates = [Path.cwd() / path]
        if resources:
            candidates += [Path(resources) / path, Path(resources) / "units" / "wave" / "data" / path]
        candidates.append(DATA_DIR / path)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    looked = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"RAO file {name!r} not found; looked in {looked}")


EXAMPLE_TABLE_COMMENT = """\
Synthetic example RAO table (not a real vessel): the default parametric RAOs of
units.wave.rao.ParametricRaos sampled on a grid, in the format TabulatedRaos.from_csv reads.
Regenerate with: python -m units.wave.rao units/wave/data/rao_example.csv
Units: frequency rad/s, heading rad (direction the waves travel towards, 0 following seas,
pi/2 from starboard, pi head seas), heave_amp, surge_amp and sway_amp m/m, roll_amp, pitch_amp
and yaw_amp rad/m, phases rad (lead on the wave elevation at the reference point).
Headings 0..pi: the other side mirrors (roll, sway and yaw reversed)."""


def example_table() -> TabulatedRaos:
    """The shipped ``data/rao_example.csv``: default parametric RAOs, 0.1..3 rad/s, 0..pi."""
    return tabulate(ParametricRaos(), np.round(np.arange(1, 31) * 0.1, 10), np.linspace(0.0, math.pi, 13))


if __name__ == "__main__":
    import sys

    example_table().write_csv(sys.argv[1], EXAMPLE_TABLE_COMMENT)
