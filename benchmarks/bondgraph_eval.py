"""Cost of generated bond graph code against hand-written Python of the same equations.

Graph: ``units.bondgraph.examples.hydraulic_bench`` (12 states: supply volume with relief
valve, three 4/3 valves with 12 metering orifices, boom and jib cylinders with
position-dependent chamber volumes, slew motor). Hydraulic volumes with a 1 GPa bulk
modulus make it stiff (eigenvalues up to ~1e5 1/s against 1 ms steps).

Measured, side by side in one run:

1. one evaluation of the right-hand side: generated ``rhs`` (laws inlined from their
   templates), generated ``rhs`` with the laws as opaque Python callables (what a user
   lambda costs), generated ``f`` (numpy arrays out), and the hand-written function;
2. one 1 ms co-simulation step (inputs held, integrator kept alive) for every
   integrator on the generated function, and the default integrator on the hand-written one.

Run: ``python benchmarks/bondgraph_eval.py`` (about 10 s; ``--quick`` for ~3 s).

Measured on the shared 2-core machine (load 2.6-3), two full runs:

* one evaluation: hand-written 2.00-2.01 us, generated rhs 2.15-2.31 us (1.08-1.15x),
  generated rhs with the laws as opaque callables 4.43 us (2.2x), generated ``f`` with
  numpy arrays out 2.77-2.93 us (1.39-1.46x);
* one 1 ms step, hydraulic benchmark: vode-bdf 53-67 us against 51-86 us hand-written
  (0.78-1.04x: the same number of RHS calls, the spread is machine noise), lsoda
  101-176 us, trbdf2 160-186 us, rk4 166-223 us, vode-bdf restarted per step 91-150 us;
* one 1 ms step, winch chain (flow driven): vode-bdf 11-17 us, lsoda 17-33 us, trbdf2
  41-85 us, rk4 109-204 us; with the pressure changing every step vode-bdf kept alive is
  3.7e-4 off the exact zero-order-hold solution, restarted 3.7e-5 (26 vs 47 us).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from units.bondgraph.codegen import CompiledModel
from units.bondgraph.examples import HYDRAULIC_DEFAULTS, hydraulic_bench, winch_chain, winch_static
from units.bondgraph.graph import BondGraph
from units.bondgraph.integrate import DEFAULT_METHOD, METHODS, Stepper
from units.bondgraph.laws import Law


def hand_written_rhs() -> Callable[[float, np.ndarray, list[float]], list[float]]:
    """The hydraulic benchmark's equations written by hand, the way one would without the kernel."""
    p = HYDRAULIC_DEFAULTS
    beta, rho, cd = p["beta"], p["rho"], p["cd"]
    kor = cd * math.sqrt(2.0 / rho)
    k10 = cd * math.sqrt(2 * 10e5 / rho)
    d2 = 3.0e4 ** 2
    leak = 1e-3
    k_sup = beta / p["supply_volume"]
    p_rel, g_rel = p["p_relief"], p["relief_gain"]
    vd = p["dead_volume"]

    def cyl(bore: float, rod: float, stroke: float) -> tuple[float, float, float]:
        aa = math.pi * bore ** 2 / 4
        ab = aa - math.pi * rod ** 2 / 4
        return aa, ab, stroke

    a1, b1, st1 = cyl(0.36, 0.25, 3.0)
    a2, b2, st2 = cyl(0.32, 0.22, 2.5)
    k1 = kor * 0.1 * a1 / k10
    k2 = kor * 0.1 * a2 / k10
    d_slew = 0.5e-3 / (2 * math.pi) * 100.0
    k3 = kor * d_slew / k10
    m1, f1, c1 = 20_000.0, 1.2e6, 5e4
    m2, f2, c2 = 10_000.0, 0.8e6, 3e4
    j3, c3 = 2.0e6, 2.0e5
    k_line = beta / 2e-3
    vb1 = vd + b1 * st1
    vb2 = vd + b2 * st2
    sqrt = math.sqrt

    def rhs(t: float, x: np.ndarray, u: list[float]) -> list[float]:
        ps, pa1, pb1, mom1, x1, pa2, pb2, mom2, x2, pa3, pb3, mom3 = x.tolist()
        q_pump, s1, s2, s3 = u
        q_relief = g_rel * (ps - p_rel) if ps > p_rel else 0.0
        # boom valve and cylinder
        op, on = (s1 if s1 > 0.0 else 0.0) + leak, (-s1 if s1 < 0.0 else 0.0) + leak
        dp = ps - pa1
        q_pa1 = k1 * op * dp / sqrt(sqrt(dp * dp + d2))
        dp = ps - pb1
        q_pb1 = k1 * on * dp / sqrt(sqrt(dp * dp + d2))
        q_at1 = k1 * on * pa1 / sqrt(sqrt(pa1 * pa1 + d2))
        q_bt1 = k1 * op * pb1 / sqrt(sqrt(pb1 * pb1 + d2))
        v1 = mom1 / m1
        dpa1 = beta / (vd + a1 * x1) * (q_pa1 - q_at1 - a1 * v1)
        dpb1 = beta / (vb1 - b1 * x1) * (q_pb1 - q_bt1 + b1 * v1)
        dmom1 = pa1 * a1 - pb1 * b1 - c1 * v1 - f1
        # jib
        op, on = (s2 if s2 > 0.0 else 0.0) + leak, (-s2 if s2 < 0.0 else 0.0) + leak
        dp = ps - pa2
        q_pa2 = k2 * op * dp / sqrt(sqrt(dp * dp + d2))
        dp = ps - pb2
        q_pb2 = k2 * on * dp / sqrt(sqrt(dp * dp + d2))
        q_at2 = k2 * on * pa2 / sqrt(sqrt(pa2 * pa2 + d2))
        q_bt2 = k2 * op * pb2 / sqrt(sqrt(pb2 * pb2 + d2))
        v2 = mom2 / m2
        dpa2 = beta / (vd + a2 * x2) * (q_pa2 - q_at2 - a2 * v2)
        dpb2 = beta / (vb2 - b2 * x2) * (q_pb2 - q_bt2 + b2 * v2)
        dmom2 = pa2 * a2 - pb2 * b2 - c2 * v2 - f2
        # slew
        op, on = (s3 if s3 > 0.0 else 0.0) + leak, (-s3 if s3 < 0.0 else 0.0) + leak
        dp = ps - pa3
        q_pa3 = k3 * op * dp / sqrt(sqrt(dp * dp + d2))
        dp = ps - pb3
        q_pb3 = k3 * on * dp / sqrt(sqrt(dp * dp + d2))
        q_at3 = k3 * on * pa3 / sqrt(sqrt(pa3 * pa3 + d2))
        q_bt3 = k3 * op * pb3 / sqrt(sqrt(pb3 * pb3 + d2))
        w3 = mom3 / j3
        dpa3 = k_line * (q_pa3 - q_at3 - d_slew * w3)
        dpb3 = k_line * (q_pb3 - q_bt3 + d_slew * w3)
        dmom3 = (pa3 - pb3) * d_slew - c3 * w3
        dps = k_sup * (q_pump - q_relief - q_pa1 - q_pb1 - q_pa2 - q_pb2 - q_pa3 - q_pb3)
        return [dps, dpa1, dpb1, dmom1, v1, dpa2, dpb2, dmom2, v2, dpa3, dpb3, dmom3]

    return rhs


def opaque_laws(graph: BondGraph) -> BondGraph:
    """The same graph with every law's template dropped: generated code then calls the Python functions."""
    out = BondGraph(graph.name + "_opaque")
    for el in graph.elements.values():
        changes = {}
        for f in dataclasses.fields(el):
            v = getattr(el, f.name)
            if isinstance(v, Law):
                changes[f.name] = Law(v.fn, None, v.energy)
        out.add(dataclasses.replace(el, **changes) if changes else el)
    for b in graph.bonds:
        out.connect(b.tail, b.head, b.name)
    return out


def inputs(t: float) -> list[float]:
    """Smooth operator motion: 600 L/min pump flow, spools sweeping both ways."""
    return [0.01, 0.4 * math.sin(2 * math.pi * 0.25 * t), 0.4 * math.sin(2 * math.pi * 0.2 * t + 1.0),
            0.3 * math.sin(2 * math.pi * 0.15 * t + 2.0)]


def time_evals(fns: dict[str, Callable[..., object]], x: np.ndarray, u: list[float], number: int,
               repeat: int) -> dict[str, float]:
    """Best (minimum) over ``repeat`` rounds of the mean cost of one call (s) for each function.

    Rounds interleave the functions, and the minimum is kept, because other jobs on the
    shared cores only ever add time: the least disturbed round is the best estimate.
    """
    best = dict.fromkeys(fns, math.inf)
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(number):
                fn(0.0, x, u)
            best[name] = min(best[name], (time.perf_counter() - t0) / number)
    return best


class _HandModel:
    """Just enough of CompiledModel for Stepper, around the hand-written rhs."""

    def __init__(self, model: CompiledModel, rhs: Callable[..., list[float]]) -> None:
        self.name = "hand-written"
        self.rhs = rhs
        self.x0 = model.x0
        self.state_atol = model.state_atol
        self.n_states = model.n_states
        self.state_names = model.state_names
        self.input_names = model.input_names
        self.outputs = lambda t, x, u: []

    def pack_inputs(self, values: dict[str, float]) -> list[float]:
        raise NotImplementedError


def time_steps(model: object, method: str, seconds: float, repeat: int, u_of_t: Callable[[float], list[float]],
               rtol: float = 1e-6, restart: bool = False, atol: object = 1e-9) -> tuple[float, np.ndarray, dict]:
    """Median cost of one 1 ms step over ``seconds`` of simulated time; final state for cross-checks."""
    h = 1e-3
    n = int(round(seconds / h))
    runs = []
    us = [u_of_t(i * h) for i in range(n)]
    for _ in range(repeat):
        s = Stepper(model, method, rtol=rtol, restart=restart, atol=atol)  # type: ignore[arg-type]
        t0 = time.perf_counter()
        for u in us:
            s.advance(h, u)
        runs.append((time.perf_counter() - t0) / n)
    return min(runs), s.x, s.stats()  # minimum: interference from other jobs only adds time


def compare_methods(label: str, model: CompiledModel, seconds: float, repeat: int,
                    u_of_t: Callable[[float], list[float]], hand: object | None = None) -> None:
    """Step cost and accuracy of every method; accuracy against a tight-tolerance reference run."""
    # reference: the exact zero-order-hold solution, restarted at every input change, tight tolerances
    declared = np.where(np.isnan(model.state_atol), 1e-9, model.state_atol)
    _, ref, _ = time_steps(model, "lsoda", seconds, 1, u_of_t, rtol=1e-11, restart=True, atol=declared * 1e-4)
    scale = np.abs(ref) + declared * 1e3
    print(f"\none 1 ms step, {label} ({model.n_states} states, rtol 1e-6, {seconds:g} s simulated, "
          "integrator kept alive unless 'restart';\n  error = max |x - x_ref| / (|x_ref| + 1000 atol) at the end, "
          "x_ref restarted at every step with rtol 1e-11):")
    costs = {}
    for method in METHODS:
        try:
            cost, x_end, st = time_steps(model, method, seconds, repeat, u_of_t)
        except Exception as exc:  # noqa: BLE001 - rk4 is explicit: it is expected to blow up on stiff graphs
            print(f"  {'generated, ' + method:26s}   failed: {type(exc).__name__}: {str(exc)[:70]}")
            continue
        costs[method] = cost
        err = float(np.max(np.abs(x_end - ref) / scale))
        print(f"  {'generated, ' + method:26s} {cost * 1e6:8.1f} us   error {err:.1e}   {st}")
    cost, x_end, st = time_steps(model, DEFAULT_METHOD, seconds, repeat, u_of_t, restart=True)
    err = float(np.max(np.abs(x_end - ref) / scale))
    print(f"  {'generated, ' + DEFAULT_METHOD + ' restart':26s} {cost * 1e6:8.1f} us   error {err:.1e}   {st}")
    if hand is not None:
        cost, x_end, st = time_steps(hand, DEFAULT_METHOD, seconds, repeat, u_of_t)
        err = float(np.max(np.abs(x_end - ref) / scale))
        print(f"  {'hand-written, ' + DEFAULT_METHOD:26s} {cost * 1e6:8.1f} us   error {err:.1e}   {st}")
        print(f"  ratio generated / hand-written, {DEFAULT_METHOD} step: {costs[DEFAULT_METHOD] / cost:.2f}x")
    best = min(costs, key=costs.get)  # type: ignore[arg-type]
    print(f"  fastest here: {best}; default method: {DEFAULT_METHOD}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (~5 s)")
    args = ap.parse_args()
    number, repeat, seconds = (2000, 3, 0.5) if args.quick else (20000, 5, 2.0)

    graph = hydraulic_bench()
    t0 = time.perf_counter()
    model = graph.compile()
    t_compile = time.perf_counter() - t0
    opaque = opaque_laws(graph).compile()
    hand = hand_written_rhs()

    # the comparison is only meaningful if the equations are the same
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(200):
        x = model.x0 * (1 + 0.3 * rng.standard_normal(model.n_states)) + 1e-3 * rng.standard_normal(model.n_states)
        u = [0.01 * rng.random(), *(rng.uniform(-1, 1, 3))]
        a, b, c = np.array(model.rhs(0, x, u)), np.array(hand(0, x, u)), np.array(opaque.rhs(0, x, u))
        worst = max(worst, float(np.max(np.abs(a - b) / (np.abs(b) + 1e-6 * np.abs(b).max()))),
                    float(np.max(np.abs(a - c) / (np.abs(b) + 1e-6 * np.abs(b).max()))))
    assert worst < 1e-9, f"generated and hand-written equations differ (max rel {worst:.2e})"

    x = model.x0.copy()
    u = inputs(0.3)
    print(f"graph {graph.name}: {model.n_states} states, {len(graph.elements)} elements, {len(graph.bonds)} bonds; "
          f"compile {t_compile * 1e3:.1f} ms; generated == hand-written to {worst:.1e}")
    print("\none evaluation (x as numpy array, as integrators pass it):")
    fns = {"hand-written rhs": hand, "generated rhs (laws inlined)": model.rhs,
           "generated rhs (laws as callables)": opaque.rhs, "generated f -> (dx, y) arrays": model.f}
    cost = time_evals(fns, x, u, number, repeat)
    for label, t in cost.items():
        print(f"  {label:38s} {t * 1e6:7.2f} us   {t / cost['hand-written rhs']:.2f}x")

    compare_methods("hydraulic benchmark, smooth valve motion", model, seconds, repeat, inputs,
                    hand=_HandModel(model, hand))
    winch = winch_chain(drive="flow").compile()
    compare_methods("winch chain Fig. 8(b), flow driven, valve closed, load released", winch, seconds, repeat,
                    lambda t: [0.0])
    # inputs changing every step: where a multistep history carried across input jumps costs accuracy
    hold = winch_static()["holding_pressure"]
    compare_methods("winch chain, pressure driven, pressure varying every step", winch_chain().compile(), seconds,
                    repeat, lambda t: [hold * (1.0 + 0.3 * math.sin(2 * math.pi * 0.7 * t))])


if __name__ == "__main__":
    main()
