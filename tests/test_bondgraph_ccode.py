"""The C back end of the bond graph kernel: the generated C compiles with warnings as errors,
computes what the generated Python computes, its Jacobian is the analytic derivative, and a
law without a C form is a build error naming it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from units.bondgraph import BondGraph
from units.bondgraph.ccode import NoCFormError, c_source
from units.bondgraph.elements import MSf, R
from units.bondgraph.laws import Law, coulomb_viscous_friction, orifice, relief_valve, wire_damper, wire_spring
from units.bondgraph.native import CFLAGS, NativeKernel, compile_library, find_compiler, load_kernel
from units.catalog import GRAPHS
from units.hydraulics.components import Fluid, PortValveParams, port_valve_law
from units.hydraulics.crane_circuit import CraneHydraulicsParams, compile_crane_hydraulics
from units.hydraulics.winch_circuit import WinchHydraulicsParams, compile_winch_hydraulics

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _circuits() -> dict[str, object]:
    return {"CraneHydraulics": compile_crane_hydraulics(CraneHydraulicsParams()),
            "WinchHydraulics": compile_winch_hydraulics(WinchHydraulicsParams())}


def _random_point(model, rng: np.random.Generator) -> tuple[list[float], list[float]]:
    """A state and inputs anywhere in the circuits' working range (pressures 2..340 bar absolute)."""
    x = []
    for name in model.state_names:
        if name.endswith(".e"):
            x.append(rng.uniform(2.0e5, 340.0e5))
        elif name == "drum.p":
            x.append(rng.uniform(-500.0, 500.0))  # drum momentum, kg.m2/s: +-1 rad/s with 500 kg.m2
        else:
            x.append(rng.uniform(1.0, 100.0))  # wire length, m
    u = []
    for name in model.input_names:
        if "spool" in name:
            u.append(rng.uniform(-1.0, 1.0))
        elif name == "brake":
            u.append(rng.uniform(0.0, 1.0))
        elif name == "wire.tension":
            u.append(rng.uniform(0.0, 5.0e5))
        elif "stroke" in name:
            u.append(rng.uniform(0.0, 2.4))
        else:
            u.append(rng.uniform(-0.3, 0.3))
    return x, u


@needs_cc
@pytest.mark.parametrize("name", sorted(GRAPHS))
def test_generated_c_of_every_simulated_graph_compiles_with_warnings_as_errors(tmp_path, name):
    assert "-Wall" in CFLAGS and "-Werror" in CFLAGS and "-O2" in CFLAGS
    model = GRAPHS[name]().compile()
    lib = compile_library(c_source(model), tmp_path / f"{name}.so")  # raises with the compiler's message
    kernel = NativeKernel(model, lib)
    assert (kernel.nx, kernel.nu, kernel.ny) == (model.n_states, len(model.input_names), len(model.output_names))


@needs_cc
@pytest.mark.parametrize("name", ["CraneHydraulics", "WinchHydraulics"])
def test_c_right_hand_side_outputs_and_power_equal_the_generated_python_at_random_states(name):
    model = _circuits()[name]
    kernel = load_kernel(model)
    rng = np.random.default_rng(7)
    for _ in range(50):
        x, u = _random_point(model, rng)
        # the same expressions in the same order of operations: equal to the last bits
        # (1e-13 allows libm's tanh/sqrt to differ in the last place between C and Python)
        np.testing.assert_allclose(kernel.rhs(x, u), model.rhs(0.0, x, u), rtol=1e-13, atol=0.0)
        np.testing.assert_allclose(kernel.outputs(x, u), model.outputs(0.0, x, u), rtol=1e-13, atol=0.0)
        pc, pp = kernel.power_balance(x, u), model.power_balance(0.0, x, u)
        scale = abs(pp.source) + abs(pp.dissipated) + abs(pp.stored_rate)
        for a, b in ((pc.source, pp.source), (pc.dissipated, pp.dissipated), (pc.stored_rate, pp.stored_rate)):
            assert abs(a - b) <= 1e-12 * scale


def _central(model, x: list[float], u: list[float], j: int, h: float) -> np.ndarray:
    """Central difference of the generated Python right-hand side, Richardson-extrapolated (O(h^4))."""
    def d(step: float) -> np.ndarray:
        xp, xm = list(x), list(x)
        xp[j] += step
        xm[j] -= step
        return (np.array(model.rhs(0.0, xp, u)) - np.array(model.rhs(0.0, xm, u))) / (2.0 * step)
    return (4.0 * d(h / 2.0) - d(h)) / 3.0


@needs_cc
@pytest.mark.parametrize("name", ["CraneHydraulics", "WinchHydraulics"])
def test_analytic_jacobian_matches_central_finite_differences_to_1e_6_at_random_states(name):
    """1e-6 relative, each entry against its row's scale.

    Entries are scaled by the state's size (``J_ij |x_j|``: the change of dx_i for a relative
    change of x_j, so pressures, a drum momentum and a wire length compare) and measured
    against the larger of their row's largest entry and the derivative ``|dx_i/dt|`` itself:
    the finite differences' rounding is ``eps |dx_i/dt| / h``, so a row's small entries, or a
    whole row that is small next to its derivative (the pump line's), sit below it otherwise.
    Each entry is compared at two
    difference steps (1e-3 and 1e-4 of the state) and the better one counts: the finite
    difference has truncation error at the larger and rounding at the smaller, and a step
    straddling one of the laws' kinks (a relief valve cracking) is wrong at one step size
    only, while a wrong analytic derivative is wrong at both.
    """
    model = _circuits()[name]
    kernel = load_kernel(model)
    rng = np.random.default_rng(2026)
    worst = 0.0
    for _ in range(40):
        x, u = _random_point(model, rng)
        jac = kernel.jacobian(x, u)
        xs = np.maximum(np.abs(x), 1.0)
        row_scale = np.maximum((np.abs(jac) * xs).max(axis=1), np.abs(kernel.rhs(x, u)))
        errors = []
        for rel in (1e-3, 1e-4):
            fd = np.column_stack([_central(model, x, u, j, rel * xs[j]) for j in range(model.n_states)])
            errors.append(np.abs(jac - fd) * xs / np.maximum(row_scale, 1e-300)[:, None])
        worst = max(worst, float(np.minimum(*errors).max()))
    assert worst <= 1e-6, worst


@pytest.mark.parametrize("law, args", [
    (orifice(0.62, 3.0e-4, 870.0), [(-5.0e6,), (1.0e3,), (2.0e7,)]),
    (relief_valve(3.0e7, 2.0e-9), [(2.5e7,), (3.2e7,)]),
    (coulomb_viscous_friction(1.0e3, 1.2e4, 5.0e-3), [(-0.02,), (1e-3,), (0.3,)]),
    (wire_spring(2.0e8), [(0.01, 10.0), (-0.01, 10.0)]),
    (wire_damper(2.0e8, 0.05, 1.0e4), [(0.2, 12.0)]),
    (port_valve_law(Fluid(), PortValveParams(350.0e5, 0.03, 0.03)), [(-0.5e5,), (100.0e5,), (349.5e5,)]),
])
def test_each_law_template_carries_its_derivative(law: Law, args: list[tuple[float, ...]]):
    for point in args:
        for i in range(len(point)):
            template = law.derivative(i)
            names = [f"_a{k}" for k in range(len(point))]
            value = eval(template.format(*names), vars(math) | {"abs": abs, "min": min, "max": max},  # noqa: S307
                         dict(zip(names, point, strict=True)))
            h = 1e-6 * max(abs(point[i]), 1e-3)
            up, down = list(point), list(point)
            up[i] += h
            down[i] -= h
            fd = (law(*up) - law(*down)) / (2.0 * h)
            assert value == pytest.approx(fd, rel=1e-5, abs=1e-9 * abs(law(*point)) + 1e-30), (template, point)


def _graph_with_law(law: Law) -> BondGraph:
    g = BondGraph("lawtest")
    g.add(MSf("push", signals=("v",)), R("damper", effort_law=law))
    g.connect("push", "damper")
    return g


def test_a_law_without_a_template_is_a_build_error_naming_its_element():
    g = _graph_with_law(Law(lambda v, *_: 3.0 * v * abs(v), description="quadratic damper"))
    model = g.compile()  # the Python kernel calls it as it is
    with pytest.raises(NoCFormError) as err:
        c_source(model)
    text = str(err.value)
    assert "damper" in text and "quadratic damper" in text and "no C form" in text


def test_a_template_with_no_c_form_is_a_build_error_naming_its_element():
    g = _graph_with_law(Law(lambda v, *_: v % 2.0, template="{0} % 2.0", description="modulo"))
    with pytest.raises(NoCFormError) as err:
        c_source(g.compile())
    assert "'damper'" in str(err.value) and "no C form" in str(err.value)


def test_cranesim_bondgraph_c_prints_the_translation_unit(capsys):
    from orchestrator.cli.main import main

    assert main(["bondgraph", "WinchHydraulics", "--c"]) == 0
    out = capsys.readouterr().out
    assert out == c_source(GRAPHS["WinchHydraulics"]().compile())
    for fn in ("static void eval_rhs", "static void eval_jac", "static void eval_outputs", "static void eval_power",
               "int cs_step"):
        assert fn in out


def test_the_bond_graph_package_has_no_import_circle():
    """Not even through lazy or typing-only imports (issue 24): the graph imports its passes
    (causality, codegen, dot), which type their argument with structure.GraphView; the laws
    differentiate through symbolic, which the C back end shares."""
    import ast

    folder = Path(__file__).resolve().parent.parent / "units" / "bondgraph"
    modules = {p.stem: p for p in folder.glob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("units.bondgraph"):
                parts = node.module.split(".")
                target = parts[2] if len(parts) > 2 else "__init__"
                if target in modules and target != name:
                    graph[name].add(target)

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m == goal:
                return True
            if m not in seen:
                seen.add(m)
                todo.extend(graph[m])
        return False

    assert [m for m in modules if reaches(m, m)] == []
    assert "graph" not in graph["codegen"] | graph["dot"] | graph["causality"]
