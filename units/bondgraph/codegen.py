"""State equations from the causal graph, generated as Python source and compiled.

Each element contributes the equations its causality implies (see the sign rules in
:mod:`units.bondgraph.elements`). Trivial equations (``e_3 = e_1``, constants, sums of a
single term) are eliminated by substitution, the rest is sorted by dependency, and the
source of four functions is emitted:

* ``f(t, x, u) -> (dxdt, y)``: numpy arrays, the documented interface;
* ``rhs(t, x, u) -> list``: derivatives only, for integrators (no output work, no array);
* ``outputs(t, x, u) -> list``: sensor and port outputs;
* ``aux(t, x, u) -> (efforts, flows, signals)``: every bond variable, for energy bookkeeping.

A dependency cycle among the equations is an algebraic loop: reported by bond and
element name, or (only when asked) solved by Newton iteration on torn variables.
"""

from __future__ import annotations

import keyword
import linecache
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from units.bondgraph.causality import Causality, assign_causality
from units.bondgraph.elements import (
    GY,
    MGY,
    MTF,
    TF,
    C,
    EffortPort,
    EffortSensor,
    Element,
    FlowPort,
    FlowSensor,
    I,
    Junction0,
    Junction1,
    MSe,
    MSf,
    R,
    Se,
    Sf,
)
from units.bondgraph.errors import AlgebraicLoopError, StructureError
from units.bondgraph.laws import Law, as_law
from units.bondgraph.structure import Bond, GraphView

_LITERAL = re.compile(r"^\(?-?(\d+\.?\d*(e[+-]?\d+)?|inf|nan)\)?$")
_GLOBALS_MATH = ("sqrt", "exp", "log", "tanh", "sin", "cos", "fabs", "copysign", "pi")


def _lit(value: float) -> str:
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


def _is_literal(arg: str) -> bool:
    return bool(_LITERAL.match(arg))


@dataclass
class _Eq:
    target: str
    template: str  # "{0} * 2.0"; for sums unused
    args: list[str]
    element: str
    bond: str | None = None
    signs: list[int] | None = None  # set: the equation is sum(signs[i] * args[i])

    def render(self) -> str:
        if self.signs is None:
            return self.template.format(*self.args)
        parts: list[str] = []
        for s, a in zip(self.signs, self.args, strict=True):
            if a == "0.0":
                continue
            if not parts:
                parts.append(a if s > 0 else f"-{a}")
            else:
                parts.append(f"+ {a}" if s > 0 else f"- {a}")
        return " ".join(parts) if parts else "0.0"

    def alias(self) -> str | None:
        """The single name or literal this equation copies, if it is a pure copy."""
        if self.signs is not None:
            terms = [(s, a) for s, a in zip(self.signs, self.args, strict=True) if a != "0.0"]
            if not terms:
                return "0.0"
            if len(terms) == 1 and terms[0][0] > 0:
                return terms[0][1]
            return None
        if self.template == "{0}":
            return self.args[0]
        if not self.args and _is_literal(self.template):
            return self.template
        return None


@dataclass(frozen=True)
class PowerBalance:
    """Instantaneous power bookkeeping (W in SI): ``stored_rate = source - dissipated``.

    ``source``: power delivered by sources and ports into the graph; ``dissipated``: power
    into resistors; ``stored_rate``: power into C and I elements. Modulated storage
    (a C whose law depends on a signal) can break the identity by the modulation power.
    """

    source: float
    dissipated: float
    stored_rate: float

    @property
    def residual(self) -> float:
        return self.stored_rate - (self.source - self.dissipated)


@dataclass(frozen=True)
class EquationSystem:
    """The sorted equations of a graph as Python expressions over plain names.

    ``order``: ``(target, expression, element)`` in dependency order (no algebraic loops);
    ``state_vars``/``input_vars``: the names standing for ``x[i]``/``u[i]``;
    ``dx``/``ys``/``es``/``fs``: the name or literal giving each state derivative, output,
    bond effort and bond flow; ``functions``: called names that are Python callables (laws
    without a template) and the element each belongs to.
    """

    order: tuple[tuple[str, str, str], ...]
    state_vars: tuple[str, ...]
    input_vars: tuple[str, ...]
    dx: tuple[str, ...]
    ys: tuple[str, ...]
    es: tuple[str, ...]
    fs: tuple[str, ...]
    functions: dict[str, str]
    has_loops: bool


@dataclass
class CompiledModel:
    """The generated equations of one bond graph, with their metadata."""

    name: str
    source: str
    f: Callable[..., tuple[np.ndarray, np.ndarray]]
    rhs: Callable[..., list[float]]
    outputs: Callable[..., list[float]]
    aux: Callable[..., tuple[list[float], list[float], list[float]]]
    state_names: tuple[str, ...]
    state_elements: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    bond_names: tuple[str, ...]
    signal_names: tuple[str, ...]
    x0: np.ndarray
    state_atol: np.ndarray  # per-state absolute tolerance declared by the elements, NaN where not
    causality: Causality
    feedthrough: dict[str, tuple[str, ...]]
    loops: tuple[tuple[str, ...], ...] = ()
    equations: EquationSystem | None = field(default=None, repr=False)
    """The ordered scalar equations behind the generated source, for other back ends (C: ``ccode``)."""
    _power_terms: dict[str, list[tuple[int, int]]] = field(default_factory=dict, repr=False)
    _energy_terms: list[tuple[str, int, Callable[..., float] | None, tuple[int, ...]]] = field(
        default_factory=list, repr=False)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def pack_inputs(self, values: dict[str, float] | None = None, **named: float) -> list[float]:
        """Input vector in ``input_names`` order from names (missing ones are 0)."""
        merged = dict(values or {}, **named)
        unknown = set(merged) - set(self.input_names)
        if unknown:
            raise KeyError(f"{self.name}: unknown inputs {sorted(unknown)}; inputs are {list(self.input_names)}")
        return [float(merged.get(n, 0.0)) for n in self.input_names]

    def bond_variables(self, t: float, x: Sequence[float], u: Sequence[float] = ()) -> dict[str, tuple[float, float]]:
        """``{bond: (effort, flow)}``."""
        e, fl, _ = self.aux(t, x, u)
        return {b: (e[i], fl[i]) for i, b in enumerate(self.bond_names)}

    def bond_power(self, t: float, x: Sequence[float], u: Sequence[float] = ()) -> dict[str, float]:
        """``{bond: e * f}``, positive from tail to head."""
        e, fl, _ = self.aux(t, x, u)
        return {b: e[i] * fl[i] for i, b in enumerate(self.bond_names)}

    def power_balance(self, t: float, x: Sequence[float], u: Sequence[float] = ()) -> PowerBalance:
        e, fl, _ = self.aux(t, x, u)
        totals = {k: math.fsum(s * e[i] * fl[i] for s, i in terms) for k, terms in self._power_terms.items()}
        return PowerBalance(totals.get("source", 0.0), totals.get("dissipated", 0.0),
                            totals.get("stored", 0.0))

    def energies(self, t: float, x: Sequence[float], u: Sequence[float] = ()) -> dict[str, float | None]:
        """Stored energy per storage element; None where its law gives no energy function."""
        _, _, sig = self.aux(t, x, u)
        xs = list(np.asarray(x, dtype=float).ravel())
        return {name: (fn(xs[i], *[sig[j] for j in sidx]) if fn is not None else None)
                for name, i, fn, sidx in self._energy_terms}

    def stored_energy(self, t: float, x: Sequence[float], u: Sequence[float] = ()) -> float:
        """Total stored energy; raises if some storage element has no energy function."""
        parts = self.energies(t, x, u)
        missing = [k for k, v in parts.items() if v is None]
        if missing:
            raise ValueError(f"{self.name}: no energy function for {missing}; compile with energy_states=True "
                             "and integrate the power instead")
        return math.fsum(v for v in parts.values() if v is not None)


class _Generator:
    def __init__(self, graph: GraphView, causality: Causality, solve_loops: bool, energy_states: bool) -> None:
        self.g = graph
        self.cz = causality
        self.solve_loops = solve_loops
        self.energy_states = energy_states
        self.elements = graph.elements
        self.bonds = graph.bonds
        self.eqs: list[_Eq] = []
        self.namespace: dict[str, object] = {}
        self.functions: dict[str, str] = {}
        self.used: set[str] = set()
        self.evar: dict[str, str] = {}
        self.fvar: dict[str, str] = {}
        for b in self.bonds:
            base = self._ident(b.name)
            self.evar[b.name] = self._unique("e_" + base)
            self.fvar[b.name] = self._unique("f_" + base)
        self.outputs = graph.outputs
        self.inputs = graph.inputs
        self.yvar = {o: self._unique("y_" + self._ident(o)) for o in self.outputs}
        self.uvar = {i: self._unique("u_" + self._ident(i)) for i in self.inputs}
        self.states: list[tuple[str, str, str, float, float]] = []  # (state name, var, element, x0, atol)
        self.dvar: dict[str, str] = {}  # state var -> derivative var
        self.n_tmp = 0
        self.power_terms: dict[str, list[tuple[int, int]]] = {"source": [], "dissipated": [], "stored": []}
        self.bond_index = {b.name: i for i, b in enumerate(self.bonds)}
        self.signal_order = list(self.inputs) + list(self.outputs)

    # ------------------------------------------------------------------ names
    @staticmethod
    def _ident(name: str) -> str:
        s = re.sub(r"\W+", "_", name)
        return s if s and not s[0].isdigit() else "_" + s

    def _unique(self, name: str) -> str:
        base, n = name, 2
        while name in self.used or keyword.iskeyword(name):
            name = f"{base}_{n}"
            n += 1
        self.used.add(name)
        return name

    def _tmp(self) -> str:
        self.n_tmp += 1
        return self._unique(f"t_{self.n_tmp}")

    def sig(self, name: str) -> str:
        return self.yvar[name] if name in self.yvar else self.uvar[name]

    def _state(self, state_name: str, element: str, x0: float, atol: float | None = None) -> str:
        var = self._unique("x_" + self._ident(state_name))
        self.states.append((state_name, var, element, float(x0), math.nan if atol is None else float(atol)))
        self.dvar[var] = self._unique("dx_" + self._ident(state_name))
        return var

    # ------------------------------------------------------------------ equation helpers
    def eq(self, target: str, template: str, args: list[str], el: Element, bond: Bond | None = None) -> None:
        self.eqs.append(_Eq(target, template, list(args), el.name, bond.name if bond else None))

    def sum_eq(self, target: str, terms: list[tuple[int, str]], el: Element, bond: Bond | None) -> None:
        self.eqs.append(_Eq(target, "", [a for _, a in terms], el.name, bond.name if bond else None,
                            signs=[s for s, _ in terms]))

    def law(self, law: Law, args: list[str], tag: str) -> str:
        """Template applying ``law`` to placeholder args 0..len(args)-1."""
        if law.template is not None:
            return law.template
        fname = self._unique("_fn_" + self._ident(tag))
        self.namespace[fname] = law.fn
        self.functions[fname] = f"{tag} ({law.description or 'a Python callable'})"
        return fname + "(" + ", ".join(f"{{{i}}}" for i in range(len(args))) + ")"

    def signed(self, sign: int, var: str, el: Element) -> str:
        """A name holding ``sign * var`` (a temporary when sign is -1: templates need atoms)."""
        if sign > 0:
            return var
        t = self._tmp()
        self.eq(t, "-{0}", [var], el)
        return t

    def s(self, el: Element, b: Bond) -> int:
        """+1 when the bond points into ``el`` (power into it)."""
        return 1 if b.head == el.name else -1

    # ------------------------------------------------------------------ elements
    def build(self) -> None:
        for el in self.elements.values():
            bonds = self.g.bonds_of(el.name)
            handler = getattr(self, "_el_" + type(el).__name__, None)
            if handler is None:
                raise StructureError(f"no equations for element type {type(el).__name__} ({el.name!r})")
            handler(el, bonds)
        if self.energy_states:
            self._energy_state("energy.source", "source")
            self._energy_state("energy.dissipated", "dissipated")

    def _energy_state(self, name: str, kind: str) -> None:
        x = self._state(name, "", 0.0)
        terms = self.power_terms[kind]
        parts, args = [], []
        for s, i in terms:
            b = self.bonds[i]
            k = len(args)
            args += [self.evar[b.name], self.fvar[b.name]]
            parts.append(("-" if s < 0 else "+") + f" {{{k}}} * {{{k + 1}}}")
        template = " ".join(parts).lstrip("+ ") if parts else "0.0"
        if template.startswith("- "):
            template = "-" + template[2:]
        self.eqs.append(_Eq(self.dvar[x], template, args, name))

    def _el_Se(self, el: Se, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.evar[b.name], _lit(el.effort), [], el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _el_Sf(self, el: Sf, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.fvar[b.name], _lit(-self.s(el, b) * el.flow), [], el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _modulated_value(self, el: MSe | MSf) -> tuple[str, list[str]]:
        args = [self.sig(s) for s in el.signals]
        if el.law is None:
            if len(args) != 1:
                raise StructureError(f"{el.kind} {el.name!r}: without law= it needs exactly one signal, "
                                     f"has {list(el.signals)}")
            return "{0}", args
        return self.law(as_law(el.law), args, el.name), args

    def _el_MSe(self, el: MSe, bonds: list[Bond]) -> None:
        (b,) = bonds
        template, args = self._modulated_value(el)
        self.eq(self.evar[b.name], template, args, el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _el_MSf(self, el: MSf, bonds: list[Bond]) -> None:
        (b,) = bonds
        template, args = self._modulated_value(el)
        if self.s(el, b) > 0:
            template = f"-({template})"
        self.eq(self.fvar[b.name], template, args, el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _el_EffortPort(self, el: EffortPort, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.evar[b.name], "{0}", [self.sig(el.input)], el, b)
        self.eq(self.yvar[el.output], "{0}" if self.s(el, b) < 0 else "-{0}", [self.fvar[b.name]], el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _el_FlowPort(self, el: FlowPort, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.fvar[b.name], "{0}" if self.s(el, b) < 0 else "-{0}", [self.sig(el.input)], el, b)
        self.eq(self.yvar[el.output], "{0}", [self.evar[b.name]], el, b)
        self.power_terms["source"].append((-self.s(el, b), self.bond_index[b.name]))

    def _gain(self, gain: float) -> str:
        return "{0}" if gain == 1.0 else "{0} * " + _lit(gain)

    def _el_EffortSensor(self, el: EffortSensor, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.fvar[b.name], "0.0", [], el, b)
        self.eq(self.yvar[el.outputs()[0]], self._gain(el.gain), [self.evar[b.name]], el, b)

    def _el_FlowSensor(self, el: FlowSensor, bonds: list[Bond]) -> None:
        (b,) = bonds
        self.eq(self.evar[b.name], "0.0", [], el, b)
        out = self.yvar[el.outputs()[0]]
        if el.integrate:
            x = self._state(el.outputs()[0], el.name, el.x0, el.atol)
            self.eq(self.dvar[x], self._gain(el.gain), [self.fvar[b.name]], el, b)
            self.eq(out, "{0}", [x], el, b)
        else:
            self.eq(out, self._gain(el.gain), [self.fvar[b.name]], el, b)

    def _el_C(self, el: C, bonds: list[Bond]) -> None:
        (b,) = bonds
        s = self.s(el, b)
        sigs = [self.sig(n) for n in el.signals]
        law = el.constitutive()
        fin = self.signed(s, self.fvar[b.name], el)
        self.power_terms["stored"].append((s, self.bond_index[b.name]))
        if el.state == "q":
            x = self._state(f"{el.name}.q", el.name, el.x0, el.atol)
            self.eq(self.evar[b.name], self.law(law, [x] + sigs, el.name), [x] + sigs, el, b)
            self.eq(self.dvar[x], "{0}", [fin], el, b)
        else:
            x = self._state(f"{el.name}.e", el.name, el.x0, el.atol)
            self.eq(self.evar[b.name], "{0}", [x], el, b)
            k = self.law(law, [x] + sigs, el.name)
            n = 1 + len(sigs)
            template = f"{{{n}}} / {_lit(float(el.c))}" if el.c is not None else f"({k}) * {{{n}}}"
            self.eq(self.dvar[x], template, [x] + sigs + [fin], el, b)

    def _el_I(self, el: I, bonds: list[Bond]) -> None:
        (b,) = bonds
        s = self.s(el, b)
        sigs = [self.sig(n) for n in el.signals]
        x = self._state(f"{el.name}.p", el.name, el.x0, el.atol)
        self.power_terms["stored"].append((s, self.bond_index[b.name]))
        if el.m is not None:
            template = "{0} / " + _lit(float(el.m))
        else:
            template = self.law(el.constitutive(), [x] + sigs, el.name)
        if s < 0:
            template = f"-({template})"
        self.eq(self.fvar[b.name], template, [x] + sigs, el, b)
        self.eq(self.dvar[x], "{0}", [self.evar[b.name]], el, b)

    def _el_R(self, el: R, bonds: list[Bond]) -> None:
        (b,) = bonds
        s = self.s(el, b)
        sigs = [self.sig(n) for n in el.signals]
        e_law, f_law = el.laws()
        self.power_terms["dissipated"].append((s, self.bond_index[b.name]))
        if self.cz.effort_by[b.name] == el.name:  # resistance causality: e = law(f_in)
            fin = self.signed(s, self.fvar[b.name], el)
            template = "{0} * " + _lit(float(el.r)) if el.r is not None else \
                self.law(e_law, [fin] + sigs, el.name + ".e")  # type: ignore[arg-type]
            self.eq(self.evar[b.name], template, [fin] + sigs, el, b)
        else:  # conductance causality: f_in = law(e)
            template = "{0} / " + _lit(float(el.r)) if el.r is not None else \
                self.law(f_law, [self.evar[b.name]] + sigs, el.name + ".f")  # type: ignore[arg-type]
            if s < 0:
                template = f"-({template})"
            self.eq(self.fvar[b.name], template, [self.evar[b.name]] + sigs, el, b)

    def _ports(self, el: Element, bonds: list[Bond]) -> tuple[Bond, Bond]:
        b1 = next(b for b in bonds if b.head == el.name)
        b2 = next(b for b in bonds if b.tail == el.name)
        return b1, b2

    def _modulus(self, el: Element) -> tuple[str, bool]:
        """(name or literal of the ratio, is_literal)."""
        if isinstance(el, (TF, GY)):
            return _lit(float(el.r)), True
        law = getattr(el, "law", None)
        if law is None:
            raise StructureError(f"{el.kind} {el.name!r} needs law= (its ratio as a function of its signals)")
        sigs = [self.sig(n) for n in el.signals]
        r = self._unique("r_" + self._ident(el.name))
        self.eq(r, self.law(as_law(law), sigs, el.name), sigs, el)
        return r, False

    def _el_TF(self, el: TF | MTF, bonds: list[Bond]) -> None:
        b1, b2 = self._ports(el, bonds)
        r, is_lit = self._modulus(el)
        mul = ("{0} * " + r, []) if is_lit else ("{0} * {1}", [r])
        div = ("{0} / " + r, []) if is_lit else ("{0} / {1}", [r])
        if self.cz.effort_by[b1.name] == el.name:  # e1 = r e2, f2 = r f1
            self.eq(self.evar[b1.name], mul[0], [self.evar[b2.name]] + mul[1], el, b1)
            self.eq(self.fvar[b2.name], mul[0], [self.fvar[b1.name]] + mul[1], el, b2)
        else:  # e2 = e1 / r, f1 = f2 / r
            self.eq(self.evar[b2.name], div[0], [self.evar[b1.name]] + div[1], el, b2)
            self.eq(self.fvar[b1.name], div[0], [self.fvar[b2.name]] + div[1], el, b1)

    _el_MTF = _el_TF

    def _el_GY(self, el: GY | MGY, bonds: list[Bond]) -> None:
        b1, b2 = self._ports(el, bonds)
        r, is_lit = self._modulus(el)
        mul = ("{0} * " + r, []) if is_lit else ("{0} * {1}", [r])
        div = ("{0} / " + r, []) if is_lit else ("{0} / {1}", [r])
        if self.cz.effort_by[b1.name] == el.name:  # e1 = r f2, e2 = r f1
            self.eq(self.evar[b1.name], mul[0], [self.fvar[b2.name]] + mul[1], el, b1)
            self.eq(self.evar[b2.name], mul[0], [self.fvar[b1.name]] + mul[1], el, b2)
        else:  # f2 = e1 / r, f1 = e2 / r
            self.eq(self.fvar[b2.name], div[0], [self.evar[b1.name]] + div[1], el, b2)
            self.eq(self.fvar[b1.name], div[0], [self.evar[b2.name]] + div[1], el, b1)

    _el_MGY = _el_GY

    def _el_Junction0(self, el: Junction0, bonds: list[Bond]) -> None:
        k = next(b for b in bonds if self.cz.effort_by[b.name] != el.name)
        sk = self.s(el, k)
        for b in bonds:
            if b is not k:
                self.eq(self.evar[b.name], "{0}", [self.evar[k.name]], el, b)
        self.sum_eq(self.fvar[k.name], [(-sk * self.s(el, b), self.fvar[b.name]) for b in bonds if b is not k],
                    el, k)

    def _el_Junction1(self, el: Junction1, bonds: list[Bond]) -> None:
        k = next(b for b in bonds if self.cz.effort_by[b.name] == el.name)
        sk = self.s(el, k)
        for b in bonds:
            if b is not k:
                self.eq(self.fvar[b.name], "{0}", [self.fvar[k.name]], el, b)
        self.sum_eq(self.evar[k.name], [(-sk * self.s(el, b), self.evar[b.name]) for b in bonds if b is not k],
                    el, k)

    # ------------------------------------------------------------------ elimination and ordering
    def eliminate(self) -> dict[str, str]:
        aliases: dict[str, str] = {}

        def resolve(v: str) -> str:
            seen = []
            while v in aliases:
                seen.append(v)
                v = aliases[v]
            for s in seen:
                aliases[s] = v
            return v

        changed = True
        while changed:
            changed = False
            for e in self.eqs:
                e.args = [resolve(a) for a in e.args]
            keep: list[_Eq] = []
            for e in self.eqs:
                a = e.alias()
                if a is not None and a != e.target:
                    aliases[e.target] = resolve(a)
                    changed = True
                else:
                    keep.append(e)
            self.eqs = keep
        self.resolve = resolve
        return aliases


def _tarjan(nodes: list[str], deps: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components in dependency order (dependencies first)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        # iterative Tarjan: graphs of a few hundred equations would hit no recursion limit,
        # but generated hydraulic networks can be deep chains
        work = [(v, iter(deps.get(v, ())))]
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        while work:
            node, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(deps.get(w, ()))))
                    advanced = True
                    break
                if w in on:
                    low[node] = min(low[node], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == node:
                        break
                out.append(comp)

    for v in nodes:
        if v not in index:
            visit(v)
    return out


def _newton_loop(fn: Callable[..., tuple[list[float], tuple[float, ...]]], key: int,
                 ext: tuple[float, ...], cache: dict[int, list[float]], n: int, label: str) -> tuple[float, ...]:
    """Solve an algebraic loop ``residual(z) = 0`` by Newton with a finite-difference Jacobian.

    The last solution is the starting guess: between integrator calls the loop variables
    move little, so one or two iterations usually suffice.
    """
    z = list(cache.get(key, [0.0] * n))
    for _ in range(60):
        r, vals = fn(z, *ext)
        scale = 1.0 + max(abs(v) for v in z)
        if max(abs(v) for v in r) <= 1e-12 * scale:
            cache[key] = z
            return vals
        jac = np.empty((n, n))
        for j in range(n):
            h = 1e-7 * max(1.0, abs(z[j]))
            zp = list(z)
            zp[j] += h
            rp, _ = fn(zp, *ext)
            for i in range(n):
                jac[i, j] = (rp[i] - r[i]) / h
        try:
            dz = np.linalg.solve(jac, -np.asarray(r))
        except np.linalg.LinAlgError:
            raise AlgebraicLoopError(f"algebraic loop {label}: singular Jacobian, the loop has no unique solution"
                                     ) from None
        z = [a + float(b) for a, b in zip(z, dz, strict=True)]
    raise AlgebraicLoopError(f"algebraic loop {label}: Newton did not converge in 60 iterations")


def generate(graph: GraphView, *, solve_algebraic_loops: bool = False, energy_states: bool = False) -> CompiledModel:
    """Causality, equations, source, compiled functions: see the module docstring."""
    causality = assign_causality(graph, strict=True)
    gen = _Generator(graph, causality, solve_algebraic_loops, energy_states)
    gen.build()
    gen.eliminate()
    R_ = gen.resolve
    by_target = {e.target: e for e in gen.eqs}
    state_vars = [s[1] for s in gen.states]

    def deps_of(e: _Eq) -> list[str]:
        return [a for a in e.args if a in by_target]

    deps = {t: deps_of(e) for t, e in by_target.items()}
    comps = _tarjan(list(by_target), deps)
    loops = [c for c in comps if len(c) > 1 or c[0] in deps[c[0]]]
    if loops and not solve_algebraic_loops:
        raise _loop_error(graph, gen, loops, by_target)

    # source emission
    loop_funcs: list[str] = []
    comp_of: dict[str, int] = {}
    for ci, comp in enumerate(comps):
        for v in comp:
            comp_of[v] = ci
    elname = {e.target: e.element for e in gen.eqs}

    def emit_eq(e: _Eq) -> str:
        return f"{e.target} = {e.render()}"

    comp_lines: list[list[str]] = []
    loop_labels: list[tuple[str, ...]] = []
    for comp in comps:
        if comp not in loops:
            comp_lines.append([emit_eq(by_target[comp[0]])])
            continue
        key = len(loop_labels)
        fn_name, call, label = _emit_loop(gen, comp, by_target, deps, key)
        loop_funcs.append(fn_name)
        loop_labels.append(tuple(label))
        comp_lines.append(call)

    def needed(targets: list[str]) -> list[int]:
        """Component indices needed for ``targets``, in dependency order."""
        need: set[int] = set()
        todo = [t for t in targets if t in by_target]
        while todo:
            v = todo.pop()
            ci = comp_of[v]
            if ci in need:
                continue
            need.add(ci)
            for w in comps[ci]:
                todo.extend(d for d in deps[w] if comp_of[d] not in need)
        return sorted(need)

    name_comment = {i: elname.get(comps[i][0], "") for i in range(len(comps))}
    dx = [R_(gen.dvar[v]) for v in state_vars]
    ys = [R_(gen.yvar[o]) for o in gen.outputs]
    es = [R_(gen.evar[b.name]) for b in gen.bonds]
    fs = [R_(gen.fvar[b.name]) for b in gen.bonds]
    sigs = [R_(gen.sig(s)) for s in gen.signal_order]

    def header(fname: str, doc: str) -> list[str]:
        out = [f"def {fname}(t, x, u):", f'    """{doc}"""']
        n = len(state_vars)
        if n == 1:
            out.append(f"    {state_vars[0]} = _scalar(x)")
        elif n > 1:
            out.append(f"    {', '.join(state_vars)}, = x.tolist() if x.__class__ is _ndarray else x")
        nu = len(gen.inputs)
        uvars = [gen.uvar[i] for i in gen.inputs]
        if nu == 1:
            out.append(f"    {uvars[0]} = _scalar(u)")
        elif nu > 1:
            out.append(f"    {', '.join(uvars)}, = u.tolist() if u.__class__ is _ndarray else u")
        return out

    def body(targets: list[str]) -> list[str]:
        out: list[str] = []
        last = None
        for ci in needed(targets):
            el = name_comment[ci]
            if el != last and el:
                e = graph.elements.get(el)
                out.append(f"    # {e.kind} {el!r}" if e is not None else f"    # {el}")
                last = el
            out.extend("    " + line for line in comp_lines[ci])
        return out

    def lst(vals: list[str]) -> str:
        return "[" + ", ".join(vals) + "]"

    src: list[str] = [
        f"# Generated by units.bondgraph from bond graph {graph.name!r}. Do not edit: edit the graph.",
        "# states: " + ", ".join(f"{v} = {s[0]}" for s, v in zip(gen.states, state_vars, strict=True)),
        "# inputs: " + ", ".join(f"{gen.uvar[i]} = {i}" for i in gen.inputs),
        "# outputs: " + ", ".join(f"{gen.yvar[o]} = {o}" for o in gen.outputs),
        "",
    ]
    for lf in loop_funcs:
        src.append(gen.namespace.pop("__src_" + lf))  # type: ignore[arg-type]
        src.append("")
    src += header("rhs", "State derivatives only (the integrators' right-hand side).")
    src += body(dx)
    src += [f"    return {lst(dx)}", ""]
    src += header("f", "(dx/dt, y) as numpy arrays.")
    src += body(dx + ys)
    src += [f"    return _array({lst(dx)}), _array({lst(ys)})", ""]
    src += header("outputs", "Sensor and port outputs.")
    src += body(ys)
    src += [f"    return {lst(ys)}", ""]
    src += header("aux", "Every bond's effort and flow, and every signal, for energy bookkeeping.")
    src += body(es + fs + sigs)
    src += [f"    return {lst(es)}, {lst(fs)}, {lst(sigs)}", ""]
    source = "\n".join(src)

    filename = f"<bondgraph {graph.name}>"
    ns: dict[str, object] = {"_array": np.array, "_ndarray": np.ndarray, "_scalar": _scalar,
                             "_newton_loop": _newton_loop, "_loop_cache": {}, "__name__": "bondgraph_generated"}
    for m in _GLOBALS_MATH:
        ns[m] = getattr(math, m)
    ns.update(gen.namespace)
    code = compile(source, filename, "exec")
    # tracebacks into generated code then show the generated lines
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    exec(code, ns)  # noqa: S102 - the source is generated by this module from the graph

    # direct feedthrough: which inputs each output depends on within a step
    uset = set(gen.uvar.values())
    inv_u = {v: k for k, v in gen.uvar.items()}
    feed: dict[str, tuple[str, ...]] = {}
    for o, yv in zip(gen.outputs, ys, strict=True):
        seen: set[str] = set()
        stack = [yv]
        found: set[str] = set()
        while stack:
            v = stack.pop()
            if v in seen:
                continue
            seen.add(v)
            if v in uset:
                found.add(inv_u[v])
            e = by_target.get(v)
            if e is not None:
                stack.extend(a for a in e.args if not _is_literal(a))
        feed[o] = tuple(i for i in gen.inputs if i in found)

    energy_terms = []
    for name, _var, elem, _x0, _atol in gen.states:
        el = graph.elements.get(elem)
        if isinstance(el, (C, I)):
            sidx = tuple(gen.signal_order.index(s) for s in el.signals)
            energy_terms.append((elem, [s[0] for s in gen.states].index(name), el.energy_law(), sidx))

    equations = EquationSystem(
        order=tuple((by_target[c[0]].target, by_target[c[0]].render(), by_target[c[0]].element)
                    for c in comps if c not in loops),
        state_vars=tuple(state_vars), input_vars=tuple(gen.uvar[i] for i in gen.inputs),
        dx=tuple(dx), ys=tuple(ys), es=tuple(es), fs=tuple(fs), functions=dict(gen.functions),
        has_loops=bool(loops))
    return CompiledModel(
        name=graph.name, source=source, equations=equations,
        f=ns["f"], rhs=ns["rhs"], outputs=ns["outputs"], aux=ns["aux"],  # type: ignore[arg-type]
        state_names=tuple(s[0] for s in gen.states), state_elements=tuple(s[2] for s in gen.states),
        input_names=tuple(gen.inputs), output_names=tuple(gen.outputs),
        bond_names=tuple(b.name for b in gen.bonds), signal_names=tuple(gen.signal_order),
        x0=np.array([s[3] for s in gen.states], dtype=float),
        state_atol=np.array([s[4] for s in gen.states], dtype=float), causality=causality, feedthrough=feed,
        loops=tuple(loop_labels), _power_terms=gen.power_terms, _energy_terms=energy_terms)


def _scalar(v: object) -> float:
    """A single state or input given as a float, a 0-d/1-element array or a sequence."""
    if isinstance(v, float | int):
        return float(v)
    return float(np.asarray(v, dtype=float).reshape(-1)[0])


def _loop_members(graph: GraphView, gen: _Generator, comp: list[str], by_target: dict[str, _Eq]
                  ) -> tuple[list[str], list[str]]:
    bonds: dict[str, None] = {}
    elements: dict[str, None] = {}
    inv = {v: b for b, v in gen.evar.items()} | {v: b for b, v in gen.fvar.items()}
    members = set(comp)
    for v in list(inv):
        if gen.resolve(v) in members:
            bonds.setdefault(inv[v], None)
    for v in comp:
        e = by_target[v]
        elements.setdefault(e.element, None)
        if e.bond:
            bonds.setdefault(e.bond, None)
    return list(bonds), list(elements)


def _loop_error(graph: GraphView, gen: _Generator, loops: list[list[str]], by_target: dict[str, _Eq]
                ) -> AlgebraicLoopError:
    parts = []
    all_el: list[str] = []
    all_b: list[str] = []
    for comp in loops:
        bonds, els = _loop_members(graph, gen, comp, by_target)
        desc = ", ".join(f"{graph.elements[e].kind} {e!r}" for e in els if e in graph.elements)
        parts.append(f"through bonds {', '.join(repr(b) for b in bonds)} (elements {desc})")
        all_el += els
        all_b += bonds
    return AlgebraicLoopError(
        f"bond graph {graph.name!r} has {len(loops)} algebraic loop(s): " + "; ".join(parts)
        + ". Add the small storage element the model neglects (e.g. a C between two resistors), "
        "or compile with solve_algebraic_loops=True to solve it numerically at every evaluation.",
        elements=tuple(dict.fromkeys(all_el)), bonds=tuple(dict.fromkeys(all_b)))


def _emit_loop(gen: _Generator, comp: list[str], by_target: dict[str, _Eq], deps: dict[str, list[str]],
               key: int) -> tuple[str, list[str], list[str]]:
    """Tear ``comp`` and emit a residual function; returns (name, call lines, labels)."""
    members = set(comp)
    tears: list[str] = []

    def acyclic_without(tset: set[str]) -> list[str] | None:
        sub = {v: [d for d in deps[v] if d in members and d not in tset] for v in comp}
        order = _tarjan(list(sub), sub)
        if any(len(c) > 1 or c[0] in sub[c[0]] for c in order):
            return None
        return [c[0] for c in order]

    order = None
    while order is None:
        # greedy tearing: the variable most others depend on breaks the most cycles
        cand = max((v for v in comp if v not in tears),
                   key=lambda v: sum(v in deps[w] for w in comp if w not in tears))
        tears.append(cand)
        order = acyclic_without(set(tears))
    fn = gen._unique(f"_loop_{key}")
    ext = sorted({d for v in comp for d in by_target[v].args
                  if d not in members and not _is_literal(d)})
    lines = [f"def {fn}(_z, {', '.join(ext)}):" if ext else f"def {fn}(_z):"]
    for i, tv in enumerate(tears):
        lines.append(f"    {tv} = _z[{i}]")
    res = []
    for v in order:
        e = by_target[v]
        if v in tears:
            res.append(f"({e.render()}) - {v}")
        else:
            lines.append(f"    {v} = {e.render()}")
    lines.append(f"    return [{', '.join(res)}], ({', '.join(comp)},)")
    gen.namespace["__src_" + fn] = "\n".join(lines)
    label = [f"{by_target[v].element}" for v in comp]
    call = [f"{', '.join(comp)}, = _newton_loop({fn}, {key}, ({', '.join(ext)}{',' if ext else ''}), "
            f"_loop_cache, {len(tears)}, {fn!r})"]
    return fn, call, label
