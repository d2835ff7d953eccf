"""The capabilities the engine looks for are declared protocols (orchestrator/engine/capabilities.py),
the execution owns the clock, ECCO is handed its bonds, and the direct path needs nothing of
the units (docs/architecture.md#one-base-step)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest
from conftest import REPO, gain_chain

from orchestrator.engine import capabilities
from orchestrator.engine.master import EccoAlgorithm, EccoParameters, Execution, GaussSeidelAlgorithm, JacobiAlgorithm
from orchestrator.errors import InputError
from orchestrator.manipulators.events import EventManipulator, TimelineManipulator
from orchestrator.model.system import load_system
from orchestrator.observers.energy import EnergyMonitor
from orchestrator.slaves.direct import DirectSlave

PROBED = ("combined_step", "inline_step", "inline_set", "inline_get", "variable_step", "batch_cycle",
          "next_action_step", "every", "inline_observe", "step_failed", "recompile", "checks_finite")
ORCHESTRATOR = REPO / "orchestrator"
ENGINE = tuple(sorted(str(p.relative_to(ORCHESTRATOR)) for p in (ORCHESTRATOR / "engine").rglob("*.py"))) \
    + ("scenario/simulation.py", "slaves/direct.py")


def _probes(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("getattr", "hasattr") \
                and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) and node.args[1].value in PROBED:
            found.append((node.lineno, node.args[1].value))
    return found


def test_the_engine_probes_no_capability_by_name():
    probes = {name: _probes(REPO / "orchestrator" / name) for name in ENGINE}
    assert probes == {name: [] for name in ENGINE}


def test_every_declared_capability_says_what_it_is_and_each_probed_one_is_runtime_checkable():
    protocols = [obj for _, obj in inspect.getmembers(capabilities, inspect.isclass)
                 if obj.__module__ == capabilities.__name__]
    assert len(protocols) >= 14
    for protocol in protocols:
        assert (protocol.__doc__ or "").strip(), protocol.__name__
    checkable = {p.__name__ for p in protocols if getattr(p, "_is_runtime_protocol", False)}
    assert checkable >= {"CombinedStep", "InlineStep", "VariableStep", "Batched", "StepFailed", "Recompiles",
                         "ChecksFinite", "Periodic", "InlineObserver", "Scheduled"}
    # each member the engine used to ask for by name is declared by one of them
    declared = {name for p in protocols for name in getattr(p, "__protocol_attrs__", None)
                or [*p.__annotations__, *(k for k in vars(p) if not k.startswith("_"))]}
    assert set(PROBED) <= declared


def test_the_engines_own_parts_offer_the_capabilities_the_engine_relies_on():
    params = EccoParameters(initial_step=0.01, min_step=0.01, max_step=0.1)
    jacobi = JacobiAlgorithm()
    assert isinstance(jacobi, capabilities.Batched) and isinstance(jacobi, capabilities.ChecksFinite)
    assert capabilities.steps_variably(EccoAlgorithm(params)) and not capabilities.steps_variably(JacobiAlgorithm())
    assert not isinstance(GaussSeidelAlgorithm(), capabilities.Batched)
    assert issubclass(DirectSlave, capabilities.InlineStep)
    assert issubclass(EnergyMonitor, capabilities.InlineObserver)
    assert issubclass(EventManipulator, capabilities.Scheduled) and issubclass(TimelineManipulator,
                                                                               capabilities.Scheduled)

    class EveryTrue:
        every = True  # a bool is no step count

    assert not capabilities.periodic(EveryTrue()) and not capabilities.periodic(object())


def test_the_direct_slave_imports_nothing_of_the_units():
    tree = ast.parse((REPO / "orchestrator" / "slaves" / "direct.py").read_text())
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    modules |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m == "units" or m.startswith("units.") for m in modules if m)


class _TwoAtATime(JacobiAlgorithm):
    """Every unit steps over two base steps at once, the transfers after: the steps it took are
    what it returns, and the execution's clock moves by them."""

    def __init__(self) -> None:
        super().__init__(compiled=False)
        self.seen: list[int] = []

    def step(self, execution: Execution) -> int:
        k = execution.step_index
        self.seen.append(k)
        t, end = execution.time_at(k), execution.time_at(k + 2)
        for unit in execution.runtimes:
            assert unit.step(t, end - t) == 0
        for tr in execution.transfers:
            tr.apply(k + 2)
        return 2


def test_the_execution_moves_its_clock_by_the_steps_the_algorithm_says_it_took(system_builder):
    algorithm = _TwoAtATime()
    ex = Execution(load_system(gain_chain(system_builder, stop=1.0)), algorithm)
    try:
        ex.initialize()
        ex.simulate_until(0.1)
        assert algorithm.seen == [0, 2, 4, 6, 8]
        assert ex.step_index == 10 and ex.time == pytest.approx(0.1, abs=1e-15)
        assert ex.runtimes[0].stats.steps == 5
    finally:
        ex.terminate()


def test_ecco_weighs_the_bonds_it_is_handed_and_searches_no_observer_for_them(system_builder):
    system = load_system(gain_chain(system_builder, stop=1.0))
    monitor = EnergyMonitor(system.bonds)  # the gain chain has no bonds: nothing to weigh
    ecco = EccoAlgorithm(EccoParameters(initial_step=0.01, min_step=0.01, max_step=0.1))
    ex = Execution(system, ecco, observers=[monitor])
    try:
        with pytest.raises(InputError, match="needs power bonds"):
            ex.initialize()
    finally:
        ex.terminate()
    ecco.add_power_bonds(monitor)
    assert ecco.monitor is monitor
