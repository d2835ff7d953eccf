"""Key performance indicators offshore engineers use (docs/physics.md#kpis), from a run's signals.

Signals are found by their variable names (``*.load.z``, ``*.wire.tension``, ...), so the
KPIs work for any system following the naming contract. A KPI whose signals a system does
not have (no hydraulics, no pump) is absent from the result, never zero.
"""

from __future__ import annotations

import math

import numpy as np

G = 9.81
KPI_NAMES = (
    "heave_compensation_efficiency", "residual_heave_m", "sway_settle_time_s", "peak_sway_deg", "rms_sway_deg",
    "dynamic_amplification_factor", "min_tension_ratio", "peak_pressure_bar", "peak_boom_cyl_force_t",
    "peak_jib_cyl_force_t", "pump_energy_kJ", "worst_bond_energy_residual_J",
)
SWAY_SETTLED_DEG = 1.0
PRESSURE_SUFFIXES = (".p_a", ".p_b", ".pump.pressure")


def _find(arrays: dict[str, np.ndarray], suffix: str) -> str | None:
    hits = sorted(k for k in arrays if k.endswith("." + suffix.lstrip(".")) or k == suffix)
    return hits[0] if hits else None


def signals_needed() -> list[str]:
    """Glob patterns a recorder must keep for every KPI to be computable."""
    return ["*.load.z", "*.base.z", "*.sway.x", "*.sway.y", "*.wire.tension", "*.p_a", "*.p_b", "*.pump.pressure",
            "*.pump.power", "*.boom_cyl.force", "*.jib_cyl.force"]


def compute_kpis(arrays: dict[str, np.ndarray], window: tuple[float, float | None] = (0.0, None),
                 load_mass: float | None = None) -> dict[str, float]:
    """Every computable KPI over ``window`` (start, end) of the recorded time."""
    t = arrays.get("time")
    if t is None or len(t) < 2:
        return {}
    start, end = window
    mask = (t >= start - 1e-12) & (t <= (end if end is not None else math.inf) + 1e-12)
    if mask.sum() < 2:
        return {}
    tw = t[mask]
    out: dict[str, float] = {}

    def w(name: str) -> np.ndarray:
        return arrays[name][mask]

    load_z, base_z = _find(arrays, "load.z"), _find(arrays, "base.z")
    if load_z and base_z:
        std_base = float(np.std(w(base_z)))
        if std_base > 0:
            out["heave_compensation_efficiency"] = 1.0 - float(np.std(w(load_z))) / std_base
    if load_z:
        z = w(load_z)
        out["residual_heave_m"] = 0.5 * float(np.max(z) - np.min(z))
    sx, sy = _find(arrays, "sway.x"), _find(arrays, "sway.y")
    if sx and sy:
        sway = np.degrees(np.hypot(w(sx), w(sy)))
        out["peak_sway_deg"] = float(np.max(sway))
        out["rms_sway_deg"] = float(np.sqrt(np.mean(sway ** 2)))
        above = np.nonzero(sway >= SWAY_SETTLED_DEG)[0]
        if len(above) == 0:
            out["sway_settle_time_s"] = 0.0
        elif above[-1] < len(sway) - 1:
            out["sway_settle_time_s"] = float(tw[above[-1] + 1] - tw[0])
    tension = _find(arrays, "wire.tension")
    if tension and load_mass:
        static = load_mass * G
        out["dynamic_amplification_factor"] = float(np.max(w(tension))) / static
        out["min_tension_ratio"] = float(np.min(w(tension))) / static
    pressures = [k for k in arrays if k.endswith(PRESSURE_SUFFIXES)]
    if pressures:
        out["peak_pressure_bar"] = max(float(np.max(w(k))) for k in pressures) / 1e5
    for cyl in ("boom_cyl", "jib_cyl"):
        force = _find(arrays, f"{cyl}.force")
        if force:
            out[f"peak_{cyl}_force_t"] = float(np.max(np.abs(w(force)))) / (1000.0 * G)
    powers = [k for k in arrays if k.endswith(".pump.power")]
    if powers:
        out["pump_energy_kJ"] = sum(float(np.trapezoid(w(k), tw)) for k in powers) / 1000.0
    return out

