"""C back end of the bond graph kernel: one translation unit per circuit (docs/architecture.md).

The Python generator (:mod:`units.bondgraph.codegen`) keeps the sorted scalar equations of a
graph as Python expressions over plain names (:class:`~units.bondgraph.codegen.EquationSystem`).
This module translates them into C and differentiates them (the expression work is
:mod:`units.bondgraph.symbolic`'s):

* every law template is a Python expression; its **C form** is its translation (``a if c else
  b`` becomes ``c ? a : b``, ``min``/``max``/``abs`` become ``fmin``/``fmax``/``fabs``, integer
  literals become doubles). A law without a template (a bare Python callable) has no C form,
  and emitting C for a graph holding one raises :class:`NoCFormError` naming it;
* each template's **derivative** with respect to each of its arguments is derived
  symbolically from the same expression (:func:`derivative`), so the generated Jacobian is
  the exact derivative of the generated right-hand side, branch by branch (at a kink, such
  as a relief valve's cracking point, the branch the value takes);
* the Jacobian is assembled in forward mode: each equation's derivative with respect to the
  states is the chain rule over its arguments, with the sparsity of the graph (only the
  states an equation depends on get a term).

The unit also holds the stiff integrator (:data:`INTEGRATOR_C`, a Rodas3 Rosenbrock method,
docs/physics.md) and the power bookkeeping, so one call advances a whole co-simulation step.
"""

from __future__ import annotations

import ast

from units.bondgraph.codegen import CompiledModel, EquationSystem
from units.bondgraph.errors import NoCFormError
from units.bondgraph.symbolic import _d, _free_names, _parse, derivative, to_c

__all__ = ["ABI_VERSION", "INTEGRATOR_C", "NoCFormError", "c_source", "derivative", "to_c"]
ABI_VERSION = 1
"""Bumped when the exported functions' signatures change (checked when a library is loaded)."""


# ----------------------------------------------------------------------------- translation unit
class _Unit:
    """The equations of one model, parsed once, with dependency slicing."""

    def __init__(self, model: CompiledModel) -> None:
        eqs = model.equations
        if eqs is None:
            raise NoCFormError(f"bond graph {model.name!r}: compiled without an equation system")
        if eqs.has_loops:
            raise NoCFormError(f"bond graph {model.name!r} has algebraic loops, solved by Newton iteration in "
                               "Python; the C kernel needs explicit equations (add the neglected storage element)")
        self.model = model
        self.eqs: EquationSystem = eqs
        self.state_index = {v: i for i, v in enumerate(eqs.state_vars)}
        self.input_index = {v: i for i, v in enumerate(eqs.input_vars)}
        self.order = [t for t, _, _ in eqs.order]
        self.pos = {t: k for k, t in enumerate(self.order)}
        self.expr: dict[str, ast.expr] = {}
        self.where: dict[str, str] = {}
        for target, text, element in eqs.order:
            where = f"bond graph {model.name!r}, element {element!r}" if element else f"bond graph {model.name!r}"
            node = _parse(text, where)
            for nm in _free_names(node) | {n.func.id for n in ast.walk(node)
                                           if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}:
                if nm in eqs.functions:
                    raise NoCFormError(f"bond graph {model.name!r}: the law of {eqs.functions[nm]} has no C form: "
                                       "it is a Python callable; give its Law a template (units.bondgraph.laws)")
                if nm == "t":
                    raise NoCFormError(f"{where}: the equations depend on time t; the C kernel takes autonomous "
                                       "circuits (make the time dependence an input)")
            self.expr[target] = node
            self.where[target] = where
        self.deps = {t: [a for a in _free_names(self.expr[t]) if a in self.pos] for t in self.order}

    def closure(self, names: set[str]) -> list[str]:
        """Equation targets needed to compute ``names``, in dependency order."""
        need: set[str] = set()
        todo = [n for n in names if n in self.pos]
        while todo:
            v = todo.pop()
            if v in need:
                continue
            need.add(v)
            todo.extend(self.deps[v])
        return sorted(need, key=self.pos.__getitem__)

    @staticmethod
    def cname(v: str) -> str:
        return "v_" + v

    def ref(self, v: str) -> str:
        """C text of a name or literal (a dx/y entry may be either)."""
        if v in self.pos or v in self.state_index or v in self.input_index:
            return self.cname(v)
        return to_c(_parse(v, f"bond graph {self.model.name!r}"), self.cname, f"bond graph {self.model.name!r}")

    def names_in(self, texts: list[str]) -> set[str]:
        out: set[str] = set()
        for t in texts:
            if t in self.pos or t in self.state_index or t in self.input_index:
                out.add(t)
            else:
                out |= _free_names(_parse(t, self.model.name))
        return out

    def values(self, targets: list[str], extra_names: set[str] = frozenset()) -> list[str]:  # type: ignore[assignment]
        """Declarations of the states and inputs used, then the equations needed, in order."""
        wanted = self.names_in(targets) | set(extra_names)
        body = self.closure(wanted)
        used = set(wanted)
        for t in body:
            used |= _free_names(self.expr[t])
        lines = [f"    const double {self.cname(v)} = x[{i}];" for v, i in self.state_index.items() if v in used]
        lines += [f"    const double {self.cname(v)} = u[{i}];" for v, i in self.input_index.items() if v in used]
        lines += [f"    const double {self.cname(t)} = {to_c(self.expr[t], self.cname, self.where[t])};"
                  for t in body]
        return lines

    def jacobian(self) -> list[str]:
        """Forward-mode derivative lines ending in ``J[i * NX + j]`` (row-major, i the derivative)."""
        n = len(self.eqs.state_vars)
        # derivative of each variable with respect to each state it depends on: C names
        dvec: dict[str, dict[int, str]] = {v: {i: "1.0"} for v, i in self.state_index.items()}
        lines: list[tuple[str, str, set[str]]] = []  # (C name, C expression, names referenced)
        partial_names: set[str] = set()
        targets = set(self.names_in(list(self.eqs.dx)))
        body = self.closure(targets)
        n_p = 0
        for t in body:
            node = self.expr[t]
            acc: dict[int, list[str]] = {}
            for a in sorted(_free_names(node)):
                da = dvec.get(a)
                if not da:
                    continue
                d = _d(node, a, self.where[t])
                if d is None:
                    continue
                n_p += 1
                pname = f"p_{n_p}"
                lines.append((pname, to_c(d, self.cname, self.where[t]), _free_names(d)))
                partial_names |= _free_names(d)
                for j, dj in da.items():
                    acc.setdefault(j, []).append(pname if dj == "1.0" else f"{pname} * {dj}")
            if acc:
                dvec[t] = {}
                for j, terms in sorted(acc.items()):
                    dn = f"d_{t}_{j}"
                    lines.append((dn, " + ".join(terms), set()))
                    dvec[t][j] = dn
        out_entries: list[str] = []
        for i, dxv in enumerate(self.eqs.dx):
            for j, dj in sorted(dvec.get(dxv, {}).items()):
                out_entries.append(f"    J[{i * n + j}] = {dj};")
        # keep only the derivative lines the entries reach (an argument used only in a condition
        # contributes nothing, and unused locals are errors under -Wall -Werror)
        used = {e.split("= ")[1].rstrip(";") for e in out_entries}
        kept: list[tuple[str, str, set[str]]] = []
        for cn, expr, refs in reversed(lines):
            if cn in used:
                kept.append((cn, expr, refs))
                tokens = expr.replace("*", " ").replace("+", " ").split()
                used |= {tok for tok in tokens if tok.startswith(("p_", "d_"))}
        kept.reverse()
        value_names: set[str] = set()
        for _cn, _expr, refs in kept:
            value_names |= refs
        head = self.values([], value_names) if value_names else []
        return head + [f"    const double {cn} = {expr};" for cn, expr, _ in kept] + out_entries


def c_source(model: CompiledModel) -> str:
    """The translation unit of ``model``: equations, Jacobian, outputs, power, integrator (module docstring)."""
    u = _Unit(model)
    eqs = u.eqs
    nx, nu, ny = len(eqs.state_vars), len(eqs.input_vars), len(eqs.ys)
    pt = model._power_terms
    lines = [
        f"/* Generated by units.bondgraph.ccode from bond graph {model.name!r}. Do not edit: edit the graph. */",
        "/* states: " + ", ".join(f"x[{i}] = {s}" for i, s in enumerate(model.state_names)) + " */",
        "/* inputs: " + ", ".join(f"u[{i}] = {s}" for i, s in enumerate(model.input_names)) + " */",
        "/* outputs: " + ", ".join(f"y[{i}] = {s}" for i, s in enumerate(model.output_names)) + " */",
        "#include <math.h>",
        "#include <string.h>",
        "",
        f"#define NX {nx}",
        f"#define NU {nu}",
        f"#define NY {ny}",
        f"#define CS_ABI {ABI_VERSION}",
        "",
        "static void eval_rhs(const double *x, const double *u, double *dx)",
        "{",
    ]
    lines += u.values(list(eqs.dx))
    lines += [f"    dx[{i}] = {u.ref(v)};" for i, v in enumerate(eqs.dx)]
    if nx == 0:
        lines += ["    (void)x; (void)u; (void)dx;"]
    lines += ["}", "", "static void eval_jac(const double *x, const double *u, double *J)", "{",
              "    memset(J, 0, sizeof(double) * NX * NX);"]
    jac = u.jacobian()
    lines += jac
    if not any("x[" in ln for ln in jac):
        lines.append("    (void)x;")
    if not any("u[" in ln for ln in jac):
        lines.append("    (void)u;")
    lines += ["}", "", "static void eval_outputs(const double *x, const double *u, double *y)", "{"]
    lines += u.values(list(eqs.ys))
    lines += [f"    y[{i}] = {u.ref(v)};" for i, v in enumerate(eqs.ys)]
    if ny == 0:
        lines.append("    (void)y;")
    if not any(ln.strip().startswith("const double") and "= x[" in ln for ln in u.values(list(eqs.ys))):
        lines.append("    (void)x;")
    if not any(ln.strip().startswith("const double") and "= u[" in ln for ln in u.values(list(eqs.ys))):
        lines.append("    (void)u;")
    lines += ["}", "", "/* power into the graph from sources and ports, into resistors, into storage (W) */",
              "static void eval_power(const double *x, const double *u, double *p)", "{"]
    terms: list[str] = []
    for kind in ("source", "dissipated", "stored"):
        for _s, b in pt.get(kind, []):
            terms += [eqs.es[b], eqs.fs[b]]
    pv = u.values(terms)
    lines += pv
    if not any("= x[" in ln for ln in pv):
        lines.append("    (void)x;")
    if not any("= u[" in ln for ln in pv):
        lines.append("    (void)u;")
    for k, kind in enumerate(("source", "dissipated", "stored")):
        parts = [f"{'+' if s > 0 else '-'} {u.ref(eqs.es[b])} * {u.ref(eqs.fs[b])}" for s, b in pt.get(kind, [])]
        lines.append(f"    p[{k}] = 0.0 {' '.join(parts)};")
    lines += ["}", "", INTEGRATOR_C]
    return "\n".join(lines) + "\n"


INTEGRATOR_C = r"""
/* ---------------------------------------------------------------------------------------
 * Rodas3: a stiffly accurate, L-stable linearly implicit Rosenbrock method of order 3 with
 * an embedded order-2 solution (Sandu et al. 1997; Hairer & Wanner, Solving ODEs II, VI.4),
 * four stages, three right-hand sides and one LU of W = I/(h gamma) - J per step, J the
 * generated analytic Jacobian. Inputs are held over the call; the circuits are autonomous,
 * so no time derivative enters. Error control: weighted RMS of the embedded difference,
 * step factor 0.9 err^(-1/3) bounded to [0.2, 5] (no growth right after a rejection). A
 * non-finite stage or a singular W counts as a rejection, which is what carries the method
 * over the kinks of the non-smooth laws (relief valves cracking, the brake saturating,
 * cavitation make-up valves opening): the step shrinks until the kink costs no accuracy.
 * ------------------------------------------------------------------------------------- */
#define RD_GAMMA 0.5

static int lu_factor(double *a, int *piv)
{
    for (int k = 0; k < NX; k++) {
        int p = k;
        double best = fabs(a[k * NX + k]);
        for (int i = k + 1; i < NX; i++) {
            double v = fabs(a[i * NX + k]);
            if (v > best) { best = v; p = i; }
        }
        if (!(best > 0.0) || !isfinite(best)) return -1;
        piv[k] = p;
        if (p != k)
            for (int j = 0; j < NX; j++) { double t = a[k * NX + j]; a[k * NX + j] = a[p * NX + j]; a[p * NX + j] = t; }
        double inv = 1.0 / a[k * NX + k];
        for (int i = k + 1; i < NX; i++) {
            double f = a[i * NX + k] * inv;
            a[i * NX + k] = f;
            if (f != 0.0)
                for (int j = k + 1; j < NX; j++) a[i * NX + j] -= f * a[k * NX + j];
        }
    }
    return 0;
}

static void lu_solve(const double *a, const int *piv, double *b)
{
    for (int k = 0; k < NX; k++) {
        int p = piv[k];
        if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; }
        for (int i = k + 1; i < NX; i++) b[i] -= a[i * NX + k] * b[k];
    }
    for (int k = NX - 1; k >= 0; k--) {
        double s = b[k];
        for (int j = k + 1; j < NX; j++) s -= a[k * NX + j] * b[j];
        b[k] = s / a[k * NX + k];
    }
}

/* stats: [0] accepted steps, [1] rejected steps, [2] right-hand sides, [3] Jacobians (cumulative) */
static int rodas3(double *x, const double *u, double H, double *hio, double rtol, const double *atol,
                  long maxsteps, long *stats)
{
    double J[NX * NX + 1], W[NX * NX + 1], f0[NX + 1], f[NX + 1], k1[NX + 1], k2[NX + 1], k3[NX + 1],
           k4[NX + 1], y[NX + 1], xn[NX + 1];
    int piv[NX + 1];
    double t = 0.0, h = *hio;
    double hprop = h;
    int rejected_last = 0;
    long steps = 0;
    if (!(h > 0.0) || h > H) h = H;
    hprop = h;
    while (H - t > 1e-12 * H) {
        if (++steps > maxsteps) return -2;
        double rest = H - t, hs = hprop;
        int landing = 0;
        if (hs >= rest * (1.0 - 1e-9)) { hs = rest; landing = 1; }
        else if (hs > 0.5 * rest) hs = 0.5 * rest; /* two even steps, not a long one and a sliver */
        eval_rhs(x, u, f0);
        eval_jac(x, u, J);
        stats[2] += 1;
        stats[3] += 1;
        double err = INFINITY;
        const double ghinv = 1.0 / (hs * RD_GAMMA), hinv = 1.0 / hs;
        for (int i = 0; i < NX * NX; i++) W[i] = -J[i];
        for (int i = 0; i < NX; i++) W[i * NX + i] += ghinv;
        if (lu_factor(W, piv) == 0) {
            /* stage 1: W k1 = f(x) */
            for (int i = 0; i < NX; i++) k1[i] = f0[i];
            lu_solve(W, piv, k1);
            /* stage 2: W k2 = f(x) + 4/h k1 (same argument as stage 1) */
            for (int i = 0; i < NX; i++) k2[i] = f0[i] + 4.0 * hinv * k1[i];
            lu_solve(W, piv, k2);
            /* stage 3: W k3 = f(x + 2 k1) + (k1 - k2)/h */
            for (int i = 0; i < NX; i++) y[i] = x[i] + 2.0 * k1[i];
            eval_rhs(y, u, f);
            for (int i = 0; i < NX; i++) k3[i] = f[i] + hinv * (k1[i] - k2[i]);
            lu_solve(W, piv, k3);
            /* stage 4: W k4 = f(x + 2 k1 + k3) + (k1 - k2 - 8/3 k3)/h */
            for (int i = 0; i < NX; i++) y[i] = x[i] + 2.0 * k1[i] + k3[i];
            eval_rhs(y, u, f);
            for (int i = 0; i < NX; i++) k4[i] = f[i] + hinv * (k1[i] - k2[i] - (8.0 / 3.0) * k3[i]);
            lu_solve(W, piv, k4);
            stats[2] += 2;
            double s = 0.0;
            for (int i = 0; i < NX; i++) {
                xn[i] = x[i] + 2.0 * k1[i] + k3[i] + k4[i];
                double sc = atol[i] + rtol * fmax(fabs(x[i]), fabs(xn[i]));
                double e = k4[i] / sc;
                s += e * e;
            }
            err = sqrt(s / (NX > 0 ? NX : 1));
            if (!isfinite(err)) err = INFINITY;
        }
        if (err <= 1.0) {
            double fac = err > 0.0 ? 0.9 * pow(err, -1.0 / 3.0) : 5.0;
            fac = fmin(fmax(fac, 0.2), rejected_last ? 1.0 : 5.0);
            for (int i = 0; i < NX; i++) x[i] = xn[i];
            t = landing ? H : t + hs;
            stats[0] += 1;
            double hn = hs * fac;
            /* a landing step cut short by the step end says nothing against the longer step */
            hprop = (landing && fac >= 1.0) ? fmax(hn, hprop) : hn;
            rejected_last = 0;
        } else {
            double fac = isfinite(err) ? fmax(0.2, 0.9 * pow(err, -1.0 / 3.0)) : 0.25;
            hprop = hs * fmin(fac, 0.9);
            stats[1] += 1;
            rejected_last = 1;
            if (hprop < 1e-14 * (H > 1.0 ? H : 1.0)) return -3;
        }
    }
    *hio = hprop;
    return 0;
}

/* ---------------------------------------------------------------------------------------
 * Exported interface (ctypes, units.bondgraph.native). One call advances a co-simulation
 * step: inputs in, state advanced in place, outputs out. Returns 0, or -1 for a non-finite
 * state, -2 for too many internal steps, -3 for a step size underflow; x is then unchanged.
 * ------------------------------------------------------------------------------------- */
int cs_dims(int *d) { d[0] = NX; d[1] = NU; d[2] = NY; d[3] = CS_ABI; return 0; }

int cs_rhs(const double *x, const double *u, double *dx) { eval_rhs(x, u, dx); return 0; }

int cs_jac(const double *x, const double *u, double *J) { eval_jac(x, u, J); return 0; }

int cs_outputs(const double *x, const double *u, double *y) { eval_outputs(x, u, y); return 0; }

int cs_power(const double *x, const double *u, double *p) { eval_power(x, u, p); return 0; }

int cs_step(double *x, const double *u, double H, double *hio, double rtol, const double *atol, long maxsteps,
            long *stats, double *y)
{
    double x0[NX + 1], h0 = *hio;
    for (int i = 0; i < NX; i++) x0[i] = x[i];
    int rc = NX > 0 ? rodas3(x, u, H, hio, rtol, atol, maxsteps, stats) : 0;
    if (rc == 0)
        for (int i = 0; i < NX; i++)
            if (!isfinite(x[i])) { rc = -1; break; }
    if (rc != 0) {
        for (int i = 0; i < NX; i++) x[i] = x0[i];
        *hio = h0;
        return rc;
    }
    eval_outputs(x, u, y);
    return 0;
}
"""
