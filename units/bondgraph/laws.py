"""Constitutive laws for C, I, R, modulated sources and modulated TF/GY.

A law is any Python callable. Wrapping it in :class:`Law` with a ``template`` lets the
code generator inline it as an expression instead of calling it: an inlined orifice
costs a few arithmetic operations, a call costs a Python frame, and the benchmark target
(generated code within 1.5x of hand-written) depends on that for hydraulic graphs.

Templates are Python expressions over positional placeholders ``{0}``, ``{1}``, ...
(first the element's own variable for C/I/R, then its signals). The generator passes
plain names or literals only, so a placeholder may appear several times without
evaluating anything twice. Templates may use ``sqrt``, ``exp``, ``log``, ``tanh``,
``sin``, ``cos``, ``fabs``, ``copysign``, ``pi`` (from :mod:`math`), ``abs``, ``min``, ``max``.

A template is also the law's C form and carries its derivative: the C kernel
(:mod:`units.bondgraph.ccode`) translates it and differentiates it symbolically
(:meth:`Law.derivative`), so the circuits' Jacobians are exact, not finite differences. A law
given only as a callable has neither, and building a C kernel for it is an error naming it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Law:
    """A constitutive relation ``y = fn(x, *signals)``.

    ``template``: optional inlinable expression equal to ``fn`` (see module docstring).
    ``energy``: optional stored energy ``E(x, *signals)`` for C and I elements, used for
    energy bookkeeping.
    """

    fn: Callable[..., float]
    template: str | None = None
    energy: Callable[..., float] | None = None
    description: str = ""

    def __call__(self, *args: float) -> float:
        return self.fn(*args)

    def derivative(self, index: int) -> str:
        """Template of the law's partial derivative by its argument ``index`` (``"0.0"`` where it
        does not depend on it), derived from :attr:`template` (docs/physics.md)."""
        if self.template is None:
            raise ValueError(f"law {self.description or self.fn!r} has no template, so no derivative or C form")
        import re

        from units.bondgraph.symbolic import derivative

        used = [int(k) for k in re.findall(r"\{(\d+)\}", self.template)]
        return derivative(self.template, index, max([index, *used]) + 1)


LawLike = float | Law | Callable[..., float]


def _r(value: float) -> str:
    """Literal for a template: repr round-trips a float exactly; negatives get parentheses."""
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


def as_law(value: LawLike) -> Law:
    """Normalise a number (a linear gain), a Law or a bare callable into a Law."""
    if isinstance(value, Law):
        return value
    if callable(value):
        return Law(value, description=getattr(value, "__name__", "callable"))
    return linear(float(value))


def linear(k: float) -> Law:
    """``y = k x``; energy ``k x^2 / 2`` (right for C as e = q/c with k = 1/c, and I as f = p/m)."""
    k = float(k)
    return Law(lambda x, *_: k * x, template=f"{{0}} * {_r(k)}",
               energy=lambda x, *_: 0.5 * k * x * x, description=f"linear {k:g}")


def tension_only_spring(k: float) -> Law:
    """Wire stiffness ``F = k max(q, 0)``: a slack wire carries no compression (docs/physics.md#bond-graph-kernel)."""
    k = float(k)
    return Law(lambda q, *_: k * q if q > 0.0 else 0.0,
               template=f"({_r(k)} * {{0}} if {{0}} > 0.0 else 0.0)",
               energy=lambda q, *_: 0.5 * k * q * q if q > 0.0 else 0.0,
               description=f"tension-only spring k={k:g}")


def wire_spring(ea: float) -> Law:
    """Wire of modulated length: ``F = EA / L * max(q, 0)``; signal 1 is the length L."""
    ea = float(ea)
    return Law(lambda q, length, *_: ea / length * q if q > 0.0 else 0.0,
               template=f"({_r(ea)} / {{1}} * {{0}} if {{0}} > 0.0 else 0.0)",
               energy=lambda q, length, *_: 0.5 * ea / length * q * q if q > 0.0 else 0.0,
               description=f"wire spring EA={ea:g}, k=EA/L")


def wire_damper(ea: float, damping_ratio: float, mass: float) -> Law:
    """Wire damping ``F = c v``, ``c = xi * 2 sqrt(k m)``, ``k = EA / L``; signal 1 is L.

    Written as ``2 xi sqrt(EA m) / sqrt(L)`` so only one square root is taken per call.
    """
    a = 2.0 * float(damping_ratio) * math.sqrt(float(ea) * float(mass))
    return Law(lambda v, length, *_: a / math.sqrt(length) * v,
               template=f"{_r(a)} / sqrt({{1}}) * {{0}}",
               description=f"wire damper xi={damping_ratio:g}, m={mass:g}")


def orifice(cd: float, area: float, rho: float, dp_laminar: float = 3.0e4) -> Law:
    """Turbulent orifice ``Q = Cd A sign(dp) sqrt(2 |dp| / rho)`` with a smooth laminar core.

    ``Q = K dp / (dp^2 + dp_l^2)^(1/4)``: equal to the turbulent law for |dp| >> dp_l and
    linear through zero, so the Jacobian stays finite at dp = 0 (docs/physics.md#hydraulics asks for it).
    """
    k = float(cd) * float(area) * math.sqrt(2.0 / float(rho))
    d2 = float(dp_laminar) ** 2
    return Law(lambda dp, *_: k * dp / math.sqrt(math.sqrt(dp * dp + d2)),
               template=f"{_r(k)} * {{0}} / sqrt(sqrt({{0}} * {{0}} + {_r(d2)}))",
               description=f"orifice Cd={cd:g} A={area:g}")


def spool_orifice(cd: float, area_max: float, rho: float, dp_laminar: float = 3.0e4,
                  sign: float = 1.0, leak: float = 0.0) -> Law:
    """Valve metering edge: area ``area_max * (max(sign * s, 0) + leak)``; signal 1 is s in [-1, 1].

    ``sign`` = -1 makes the edge open for negative spool positions (A->T, P->B of a
    4/3 valve). ``leak`` is the fraction of the area open at centre (underlap/leakage).
    """
    k = float(cd) * float(area_max) * math.sqrt(2.0 / float(rho))
    d2 = float(dp_laminar) ** 2
    sg = float(sign)
    lk = float(leak)

    def fn(dp: float, s: float, *_: float) -> float:
        opening = max(sg * s, 0.0) + lk
        return k * opening * dp / math.sqrt(math.sqrt(dp * dp + d2))

    if sg == 1.0:
        open_expr = "({1} if {1} > 0.0 else 0.0)"
    elif sg == -1.0:
        open_expr = "(-{1} if {1} < 0.0 else 0.0)"
    else:
        open_expr = f"({_r(sg)} * {{1}} if {_r(sg)} * {{1}} > 0.0 else 0.0)"
    if lk:
        open_expr = f"({open_expr} + {_r(lk)})"
    return Law(fn, template=f"{_r(k)} * {open_expr} * {{0}} / sqrt(sqrt({{0}} * {{0}} + {_r(d2)}))",
               description=f"spool orifice Cd={cd:g} Amax={area_max:g} sign={sg:g}")


def relief_valve(p_crack: float, gain: float) -> Law:
    """Relief valve flow ``Q = gain (p - p_crack)`` above the cracking pressure, else zero."""
    pc = float(p_crack)
    g = float(gain)
    return Law(lambda p, *_: g * (p - pc) if p > pc else 0.0,
               template=f"({_r(g)} * ({{0}} - {_r(pc)}) if {{0}} > {_r(pc)} else 0.0)",
               description=f"relief valve p_crack={pc:g}")


def hydraulic_stiffness(beta: float, v0: float, area: float = 0.0) -> Law:
    """Stiffness ``dp/dV = beta / (v0 + area * x)`` of a chamber; signal 1 is the piston position x.

    For an effort-state C (state = pressure) this is the chamber equation of docs/physics.md#hydraulics
    ``dp/dt = beta / (V0 + A x) * Q_net``. ``area`` may be negative (rod side: the
    volume shrinks as x grows). Energy ``V p^2 / (2 beta)``.
    """
    b = float(beta)
    v = float(v0)
    a = float(area)
    if a == 0.0:
        k = b / v
        return Law(lambda p, *_: k, template=_r(k), energy=lambda p, *_: 0.5 * p * p / k,
                   description=f"hydraulic volume V={v:g}")
    return Law(lambda p, x, *_: b / (v + a * x),
               template=f"{_r(b)} / ({_r(v)} + {_r(a)} * {{1}})",
               energy=lambda p, x, *_: 0.5 * (v + a * x) * p * p / b,
               description=f"hydraulic chamber V0={v:g} A={a:g}")


def coulomb_viscous_friction(c_viscous: float, f_coulomb: float, v_smooth: float = 1.0e-3) -> Law:
    """Friction ``F = c v + Fc tanh(v / v_s)``: Coulomb friction smoothed so the Jacobian stays finite."""
    c = float(c_viscous)
    fc = float(f_coulomb)
    vs = float(v_smooth)
    return Law(lambda v, *_: c * v + fc * math.tanh(v / vs),
               template=f"{_r(c)} * {{0}} + {_r(fc)} * tanh({{0}} * {_r(1.0 / vs)})",
               description=f"friction c={c:g} Fc={fc:g}")
