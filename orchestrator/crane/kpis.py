"""Key performance indicators offshore engineers use (docs/physics.md#kpis), from a run's signals.

Signals are found by their variable names (``*.load.z``, ``*.wire.tension``, ...), so the
KPIs work for any system following the naming contract. A KPI whose signals a system does
not have (no hydraulics, no pump) is absent from the result, never zero; one whose window the
run does not reach is "not evaluated" (:func:`evaluate_kpis`), never a failure.

Definitions over the KPI window (docs/physics.md):

* ``heave_compensation_efficiency = 1 - std(payload z) / std(crane base z)``: 1 for a payload
  that stays still, 0 for one that heaves as much as the deck, negative for one that moves
  more than the deck (a compensation fighting an irregular sea it is not tuned for, e.g. -1.1:
  the payload's heave has 2.1 times the deck's standard deviation);
* ``residual_heave_m``: half the payload's peak-to-peak height;
* ``peak_sway_deg``, ``rms_sway_deg``: the wire's angle from the vertical;
  ``sway_settle_time_s``: from the window's start until the sway stays below 1 deg;
* ``dynamic_amplification_factor``, ``min_tension_ratio``: the largest and smallest wire
  tension over the static load m g;
* ``peak_pressure_bar``, ``peak_boom_cyl_force_t``, ``peak_jib_cyl_force_t`` (tonnes-force),
  ``pump_energy_kJ``; ``worst_bond_energy_residual_J`` over the whole run.
"""

from __future__ import annotations

import math
from typing import Any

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



def window_text(window: tuple[float, float | None]) -> str:
    start, end = window
    return f"{start:g}-{end:g} s" if end is not None else f"from {start:g} s"


def unreached_reason(window: tuple[float, float | None], start_time: float, end_time: float,
                     stop_time: float | None = None) -> str | None:
    """Why a KPI window gets no evaluation in a run that covered [start_time, end_time], or None.

    A window is unreached when fewer than two recorded samples can fall in it: it starts at or
    after the end of the run, or ends before its start. ``stop_time`` names the limit the user
    set (the run may have ended earlier, e.g. by a fault)."""
    start, end = window
    if stop_time is not None and abs(stop_time - end_time) <= 1e-9 * max(1.0, abs(stop_time)):
        what, limit = "the stop time", stop_time
    else:  # the run ended before its stop time (a fault, an interrupt)
        what, limit = "the end of the run", end_time
    if start >= end_time - 1e-12:
        return f"window {window_text(window)} lies beyond {what} {limit:g} s"
    if end is not None and end <= start_time + 1e-12:
        return f"window {window_text(window)} lies before the start time {start_time:g} s"
    return None


def evaluate_kpis(arrays: dict[str, np.ndarray], window: tuple[float, float | None],
                  windows: dict[str, tuple[float, float | None]], load_mass: float | None,
                  start_time: float, end_time: float, stop_time: float | None = None,
                  names: list[str] | None = None) -> tuple[dict[str, float], dict[str, str]]:
    """The KPIs of a run and, for those whose window the run did not reach, why they were not
    evaluated (``{name: "window 26-36 s lies beyond the stop time 5 s"}``).

    ``windows`` gives KPIs their own window; every other KPI is measured over ``window``. A KPI
    the system has no signal for is in neither result (see :func:`compute_kpis`)."""
    wanted = [n for n in KPI_NAMES if n != "worst_bond_energy_residual_J" and (names is None or n in names)]
    kpis: dict[str, float] = {}
    not_evaluated: dict[str, str] = {}
    main_reason = unreached_reason(window, start_time, end_time, stop_time)
    main = compute_kpis(arrays, window, load_mass) if main_reason is None else {}
    # What the system has signals for, from the whole run: a KPI it cannot have is absent, not
    # "not evaluated" (with fewer than two samples in the run, nothing can be told apart).
    available = compute_kpis(arrays, (start_time, None), load_mass) if main_reason is not None or windows else None
    for name in wanted:
        if available and name not in available:
            continue
        own = windows.get(name)
        reason = main_reason if own is None else unreached_reason(own, start_time, end_time, stop_time)
        if reason is not None:
            not_evaluated[name] = reason
            continue
        values = main if own is None else compute_kpis(arrays, own, load_mass)
        if name in values:
            kpis[name] = values[name]
    return kpis, not_evaluated


def judge_assertions(assertions: list[tuple[str, Any]], kpis: dict[str, float],
                     not_evaluated: dict[str, str]) -> list[dict[str, Any]]:
    """Each assertion (source text, compiled expression) judged on ``kpis``.

    ``passed`` is True or False when every KPI it names was evaluated; None (with ``skipped``
    and the reason) when one of them was not evaluated because the run did not reach its
    window; False with a reason when the system has no signal for one of them."""
    out: list[dict[str, Any]] = []
    for source, expr in assertions:
        skipped = [n for n in expr.names if n in not_evaluated]
        if skipped:
            out.append({"assert": source, "passed": None, "skipped": True,
                        "reason": "; ".join(f"{n} not evaluated ({not_evaluated[n]})" for n in skipped)})
            continue
        missing = [n for n in expr.names if n not in kpis]
        if missing:
            out.append({"assert": source, "passed": False,
                        "reason": f"KPI {', '.join(missing)} not available for this system (no signal for it)"})
            continue
        out.append({"assert": source, "passed": bool(expr(kpis)), "values": {n: kpis[n] for n in expr.names}})
    return out


def load_mass_of(system: Any) -> float | None:
    """The payload mass a loaded system starts with (the dynamic amplification's static load), or None."""
    for unit in system.units.values():
        if "load.mass" in unit.variables:
            value = unit.start_values.get("load.mass", unit.variables["load.mass"].start)
            return float(value) if value is not None else None
    return None
