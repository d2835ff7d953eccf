"""Bond graph elements as plain data (dataclasses).

Sign conventions (one rule for every one-port, so orientation is the user's free choice):

* A bond carries power ``e * f`` from its tail to its head (the half-arrow).
* A one-port element sees the bond's effort ``e`` and the flow *into* itself: ``f`` when
  the bond points at it, ``-f`` when the bond leaves it. C, I, R laws are written in that
  view (``e = law(q)``, ``f = law(p)``, ``e = law(f)``), so stored and dissipated power are
  positive in the usual orientation (bond into the storage or resistor).
* Sources give the flow *out of* themselves into the graph: an MSf with input ``u`` on a
  bond leaving it has ``f = u``.
* Two-ports (TF, MTF, GY, MGY) follow 20-sim: port 1 is the bond pointing into the
  element, port 2 the bond leaving it, and

  - TF:  ``e1 = r e2``, ``f2 = r f1``
  - GY:  ``e1 = r f2``, ``e2 = r f1``

  e.g. the paper's drum (eq. 15, ``e1 = d/2 e2``, ``f2 = d/2 f1``) is ``TF(r=d/2)`` with the
  shaft on port 1, and its hydraulic motor (eq. 9, ``e2 = D/(2 pi) e1``) is
  ``TF(r=2 pi / D)`` with the hydraulic side on port 1.

Signals (modulation inputs of MSe, MSf, MTF, MGY and of modulated C, I, R laws) are named.
A signal name is either the output of a sensor in the same graph or else an input of the
graph (an FMU input when the graph is wrapped in a unit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Literal

from units.bondgraph.laws import Law, LawLike, as_law, linear


def _signals(value: str | tuple[str, ...] | list[str]) -> tuple[str, ...]:
    if isinstance(value, str):
        return (value,)
    return tuple(value)


@dataclass(frozen=True)
class Element:
    """Common base: a named node of the graph."""

    name: str

    kind: ClassVar[str] = "?"  # the label engineers know (Se, C, TF, ...)
    ports: ClassVar[int | None] = 1  # number of bonds; None for junctions (any number >= 2)
    # Causality class used by the assignment procedure: "effort" (always computes the
    # effort on its bond), "flow" (always computes the flow), "C"/"I" (storage, integral
    # preferred), "R" (free or fixed by its laws), "TF", "GY", "0", "1".
    causal_role: ClassVar[str] = "?"

    def input_signals(self) -> tuple[str, ...]:
        """Names of the signals this element reads (modulation inputs)."""
        return tuple(getattr(self, "signals", ()))

    def outputs(self) -> tuple[str, ...]:
        """Names of the graph outputs this element defines."""
        return ()


# ----------------------------------------------------------------------------- sources
@dataclass(frozen=True)
class Se(Element):
    """Constant effort source (e.g. gravity ``m g``, tank pressure)."""

    effort: float = 0.0
    kind: ClassVar[str] = "Se"
    causal_role: ClassVar[str] = "effort"


@dataclass(frozen=True)
class Sf(Element):
    """Constant flow source; positive flow leaves the source."""

    flow: float = 0.0
    kind: ClassVar[str] = "Sf"
    causal_role: ClassVar[str] = "flow"


@dataclass(frozen=True)
class MSe(Element):
    """Modulated effort source: ``e = law(*signals)``, or the single signal itself."""

    signals: str | tuple[str, ...] = ()
    law: LawLike | None = None
    kind: ClassVar[str] = "MSe"
    causal_role: ClassVar[str] = "effort"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))


@dataclass(frozen=True)
class MSf(Element):
    """Modulated flow source: ``f = law(*signals)`` (flow out of the source)."""

    signals: str | tuple[str, ...] = ()
    law: LawLike | None = None
    kind: ClassVar[str] = "MSf"
    causal_role: ClassVar[str] = "flow"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))


@dataclass(frozen=True)
class EffortPort(Element):
    """A power bond across the FMU boundary, effort coming in.

    The effort is the graph input ``input``; the flow the graph returns (out of the port
    into the graph, see the module's sign rules) is the graph output ``output``. E.g. the
    winch takes ``wire.tension`` and gives back ``wire.length_rate``.
    """

    input: str = ""
    output: str = ""
    kind: ClassVar[str] = "EffortPort"
    causal_role: ClassVar[str] = "effort"

    def input_signals(self) -> tuple[str, ...]:
        return (self.input,)

    def outputs(self) -> tuple[str, ...]:
        return (self.output,)


@dataclass(frozen=True)
class FlowPort(Element):
    """A power bond across the FMU boundary, flow coming in (e.g. a cylinder velocity from
    the multibody unit); the effort on the bond (the cylinder force) is the output."""

    input: str = ""
    output: str = ""
    kind: ClassVar[str] = "FlowPort"
    causal_role: ClassVar[str] = "flow"

    def input_signals(self) -> tuple[str, ...]:
        return (self.input,)

    def outputs(self) -> tuple[str, ...]:
        return (self.output,)


# ----------------------------------------------------------------------------- storage
@dataclass(frozen=True)
class C(Element):
    """Capacitive storage (spring, hydraulic volume, capacitor).

    ``state="q"`` (default, textbook): the state is the displacement q, ``dq/dt = f`` and
    ``e = law(q, *signals)``; give ``c`` (capacitance, ``e = q / c``) or ``law``.

    ``state="e"``: the state is the effort itself and ``de/dt = law(e, *signals) * f``, the
    law being the stiffness de/dq; give ``c`` (constant, ``de/dt = f / c``) or ``law``. This
    is the hydraulic chamber of docs/physics.md#hydraulics, ``dp/dt = beta / V(x) * Q``, exactly: with a
    q-state and a modulated volume the pressure would carry an extra ``-p A dx / V`` term.

    ``x0`` is the initial state (q or e). ``energy(state, *signals)`` overrides the law's.
    ``atol``: absolute integration tolerance of the state in its own unit (e.g. 10 Pa for a
    pressure), used by :class:`~units.bondgraph.integrate.Stepper` unless overridden.
    """

    c: float | None = None
    law: LawLike | None = None
    x0: float = 0.0
    signals: tuple[str, ...] | str = ()
    energy: Callable[..., float] | None = None
    state: Literal["q", "e"] = "q"
    atol: float | None = None
    kind: ClassVar[str] = "C"
    causal_role: ClassVar[str] = "C"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))
        if (self.c is None) == (self.law is None):
            raise ValueError(f"C {self.name!r}: give exactly one of c= and law=")
        if self.state not in ("q", "e"):
            raise ValueError(f"C {self.name!r}: state must be 'q' or 'e', not {self.state!r}")

    def constitutive(self) -> Law:
        """``e(q)`` for a q-state, ``de/dq(e)`` for an e-state."""
        if self.law is not None:
            return as_law(self.law)
        return linear(1.0 / float(self.c))  # type: ignore[arg-type]

    def energy_law(self) -> Callable[..., float] | None:
        if self.energy is not None:
            return self.energy
        if self.state == "e":
            if self.c is not None:
                cap = float(self.c)
                return lambda e, *_: 0.5 * cap * e * e
            return as_law(self.law).energy  # type: ignore[arg-type]
        return self.constitutive().energy


@dataclass(frozen=True)
class I(Element):  # noqa: E742 - the bond graph name of the inertia element
    """Inertial storage (mass, rotational inertia, inductance, fluid inertance).

    State: the momentum p, ``dp/dt = e``; ``f = law(p, *signals)`` or ``f = p / m``.
    ``atol``: absolute tolerance of p (e.g. ``m * 1e-6`` for 1 um/s).
    """

    m: float | None = None
    law: LawLike | None = None
    x0: float = 0.0
    signals: tuple[str, ...] | str = ()
    energy: Callable[..., float] | None = None
    atol: float | None = None
    kind: ClassVar[str] = "I"
    causal_role: ClassVar[str] = "I"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))
        if (self.m is None) == (self.law is None):
            raise ValueError(f"I {self.name!r}: give exactly one of m= and law=")

    def constitutive(self) -> Law:
        if self.law is not None:
            return as_law(self.law)
        return linear(1.0 / float(self.m))  # type: ignore[arg-type]

    def energy_law(self) -> Callable[..., float] | None:
        if self.energy is not None:
            return self.energy
        return self.constitutive().energy


# ----------------------------------------------------------------------------- dissipation
@dataclass(frozen=True)
class R(Element):
    """Resistor. ``r``: linear, ``e = r f``, either causality.

    Nonlinear: ``effort_law(f, *signals)`` (resistance causality) and/or
    ``flow_law(e, *signals)`` (conductance causality). Give both (inverse of each other)
    and causality is free; give one and it is fixed, e.g. an orifice ``Q = f(dp)``.
    """

    r: float | None = None
    effort_law: LawLike | None = None
    flow_law: LawLike | None = None
    signals: tuple[str, ...] | str = ()
    kind: ClassVar[str] = "R"
    causal_role: ClassVar[str] = "R"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))
        if self.r is not None and (self.effort_law is not None or self.flow_law is not None):
            raise ValueError(f"R {self.name!r}: give r= or laws, not both")
        if self.r is None and self.effort_law is None and self.flow_law is None:
            raise ValueError(f"R {self.name!r}: give r=, effort_law= or flow_law=")

    def laws(self) -> tuple[Law | None, Law | None]:
        """(effort from flow, flow from effort); None where the law is not given."""
        if self.r is not None:
            if float(self.r) == 0.0:  # no conductance form: fixed resistance causality
                return linear(0.0), None
            return linear(float(self.r)), linear(1.0 / float(self.r))
        return (as_law(self.effort_law) if self.effort_law is not None else None,
                as_law(self.flow_law) if self.flow_law is not None else None)


# ----------------------------------------------------------------------------- two-ports
@dataclass(frozen=True)
class TF(Element):
    """Transformer: ``e1 = r e2``, ``f2 = r f1`` (port 1: bond in, port 2: bond out)."""

    r: float = 1.0
    kind: ClassVar[str] = "TF"
    ports: ClassVar[int | None] = 2
    causal_role: ClassVar[str] = "TF"

    def __post_init__(self) -> None:
        if float(self.r) == 0.0:
            raise ValueError(f"TF {self.name!r}: ratio 0 is not invertible")


@dataclass(frozen=True)
class MTF(Element):
    """Modulated transformer: ratio ``r = law(*signals)``; must not reach 0 in the inverse causality."""

    law: LawLike | None = None
    signals: str | tuple[str, ...] = ()
    kind: ClassVar[str] = "MTF"
    ports: ClassVar[int | None] = 2
    causal_role: ClassVar[str] = "TF"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))


@dataclass(frozen=True)
class GY(Element):
    """Gyrator: ``e1 = r f2``, ``e2 = r f1``."""

    r: float = 1.0
    kind: ClassVar[str] = "GY"
    ports: ClassVar[int | None] = 2
    causal_role: ClassVar[str] = "GY"

    def __post_init__(self) -> None:
        if float(self.r) == 0.0:
            raise ValueError(f"GY {self.name!r}: ratio 0 is not invertible")


@dataclass(frozen=True)
class MGY(Element):
    """Modulated gyrator: ratio ``r = law(*signals)``."""

    law: LawLike | None = None
    signals: str | tuple[str, ...] = ()
    kind: ClassVar[str] = "MGY"
    ports: ClassVar[int | None] = 2
    causal_role: ClassVar[str] = "GY"

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", _signals(self.signals))


# ----------------------------------------------------------------------------- junctions
@dataclass(frozen=True)
class Junction0(Element):
    """0-junction: common effort, flows into it sum to zero."""

    kind: ClassVar[str] = "0"
    ports: ClassVar[int | None] = None
    causal_role: ClassVar[str] = "0"


@dataclass(frozen=True)
class Junction1(Element):
    """1-junction: common flow, efforts into it sum to zero."""

    kind: ClassVar[str] = "1"
    ports: ClassVar[int | None] = None
    causal_role: ClassVar[str] = "1"


Zero = Junction0
One = Junction1


# ----------------------------------------------------------------------------- sensors
@dataclass(frozen=True)
class EffortSensor(Element):
    """Effort detector: draws no flow (a zero flow source), reads the effort of its bond.

    Attach it to a 0-junction (on a 1-junction it would force the junction's flow to 0).
    ``output`` defaults to the element name.
    """

    output: str = ""
    gain: float = 1.0
    kind: ClassVar[str] = "De"
    causal_role: ClassVar[str] = "flow"

    def outputs(self) -> tuple[str, ...]:
        return (self.output or self.name,)


@dataclass(frozen=True)
class FlowSensor(Element):
    """Flow detector: takes no effort (a zero effort source), reads the flow of its bond.

    Attach it to a 1-junction. ``integrate=True`` makes it a displacement sensor: the
    output is ``x0 + gain * integral(f)`` and becomes a (non-energetic) state, e.g. a
    piston position that modulates a chamber volume, or the paid-out wire length.
    """

    output: str = ""
    gain: float = 1.0
    integrate: bool = False
    x0: float = 0.0
    atol: float | None = None
    kind: ClassVar[str] = "Df"
    causal_role: ClassVar[str] = "effort"

    def outputs(self) -> tuple[str, ...]:
        return (self.output or self.name,)


ONE_PORT_STORAGE = (C, I)
SOURCES = (Se, Sf, MSe, MSf, EffortPort, FlowPort)
SENSORS = (EffortSensor, FlowSensor)
