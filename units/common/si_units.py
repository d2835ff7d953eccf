"""SI units the units may declare, as exponents of the FMI 2.0 base units."""

from __future__ import annotations

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _u(kg: int = 0, m: int = 0, s: int = 0, rad: int = 0) -> dict[str, int]:
    return {"kg": kg, "m": m, "s": s, "rad": rad}


UNIT_EXPONENTS: dict[str, dict[str, int]] = {
    "1": _u(),
    "s": _u(s=1),
    "Hz": _u(s=-1),
    "m": _u(m=1),
    "m/s": _u(m=1, s=-1),
    "m/s2": _u(m=1, s=-2),
    "m2": _u(m=2),
    "m3": _u(m=3),
    "m3/s": _u(m=3, s=-1),
    "m3/rad": _u(m=3, rad=-1),
    "rad": _u(rad=1),
    "rad/s": _u(rad=1, s=-1),
    "rad/s2": _u(rad=1, s=-2),
    "kg": _u(kg=1),
    "kg.m2": _u(kg=1, m=2),
    "kg/m3": _u(kg=1, m=-3),
    "N": _u(kg=1, m=1, s=-2),
    "N.m": _u(kg=1, m=2, s=-2),
    "N/m": _u(kg=1, s=-2),
    "N.s/m": _u(kg=1, s=-1),
    "N.m.s/rad": _u(kg=1, m=2, s=-1, rad=-1),
    "Pa": _u(kg=1, m=-1, s=-2),
    "m3/(s.Pa)": _u(kg=-1, m=4, s=1),
    "W": _u(kg=1, m=2, s=-3),
    "J": _u(kg=1, m=2, s=-2),
    "1/s": _u(s=-1),
    "m/rad": _u(m=1, rad=-1),
    "N.m/rad": _u(kg=1, m=2, s=-2, rad=-1),
    "N.m.s2/rad": _u(kg=1, m=2, rad=-1),
}


def same_dimension(a: str, b: str) -> bool:
    """True when two declared units measure the same quantity."""
    return UNIT_EXPONENTS.get(a) == UNIT_EXPONENTS.get(b)
