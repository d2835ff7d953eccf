"""Batched runs (whole cycles of generated phases, observers included, in one generated
function) give exactly what the same run gives on the plain interpreted path, one base step
at a time (``codegen=False``)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import gain_chain, oscillator_pair

from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.engine.master import Execution
from orchestrator.observers.energy import EnergyMonitor
from orchestrator.scenario.simulation import Simulation

PARAMETERS = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0}


def _run(ssd, monkeypatch, batched: bool, stop: float, parameters=None, **run_options):
    """Run, noting where each batch starts and ends; with ``batched`` False the run takes the
    plain interpreted path (``codegen=False``: no batches, no generated phases)."""
    batches = []
    original = Execution._run_batch

    def noting(self, end):
        batches.append((self.step_index, end))
        return original(self, end)

    with monkeypatch.context() as patch:
        patch.setattr(Execution, "_run_batch", noting)  # it only looks: the batch runs as it would
        result = Simulation.from_ssd(ssd, parameters, direct=run_options.pop("direct", False),
                                     codegen=batched).run(stop_time=stop, **run_options)
    assert result.summary["generated_code"]["batches"] == len(batches)
    return result, batches


def _assert_same(a, b, failed: bool = False):
    """``failed``: the runs end in a failed step, which the plain path (``a``) counts as its
    units' step and generated code (``b``) leaves uncounted (it returns at the failure)."""
    assert a.arrays.keys() == b.arrays.keys()
    for name, values in a.arrays.items():
        assert np.array_equal(values, b.arrays[name]), name
    for unit, stats in a.summary["units"].items():
        assert stats["steps"] - b.summary["units"][unit]["steps"] in ((0, 1) if failed else (0,)), unit
    for key in ("status", "end_time", "power_bonds", "worst_bond_energy_residual_J"):
        assert a.summary.get(key) == b.summary.get(key), key


@pytest.mark.slow
@pytest.mark.parametrize(("system", "direct"), [("ideal", False), ("ideal", True), ("hydraulic", False)])
def test_a_batched_run_of_the_shipped_crane_equals_the_run_step_by_step(monkeypatch, system, direct):
    # 0.3037 s: 30 whole cycles of 10 base steps, then 7 steps one by one; rows every 3 steps
    # fall at different places in each cycle; the energy sums must agree to the last bit.
    ssd = SYSTEMS_DIR / system / "SystemStructure.ssd"
    options = dict(direct=direct, output_interval=0.003)
    stepped, none = _run(ssd, monkeypatch, False, 0.3037, PARAMETERS, **options)
    batched, batches = _run(ssd, monkeypatch, True, 0.3037, PARAMETERS, **options)
    assert stepped.ok and batched.ok
    assert none == [] and batches == [(0, 300)]
    assert batched.summary["power_bonds"] and batched.summary["worst_bond_energy_residual_J"] > 0
    _assert_same(stepped, batched)


@pytest.mark.slow
def test_the_energy_ring_evaluated_many_times_gives_the_same_sums(monkeypatch):
    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
    monkeypatch.setattr(EnergyMonitor, "ring_rows", 7)  # 200 steps: 28 full rings and a part
    stepped, _ = _run(ssd, monkeypatch, False, 0.2, PARAMETERS)
    batched, batches = _run(ssd, monkeypatch, True, 0.2, PARAMETERS)
    assert batches
    _assert_same(stepped, batched)


class _StopAt:
    """Asks the execution to stop once it has reached a given step (as a signal handler would)."""

    every = 1

    def __init__(self, step: int) -> None:
        self.step = step

    def start(self, execution) -> None:
        pass

    def observe(self, execution, step_index, time) -> None:
        if step_index == self.step:
            execution.request_stop("a test")

    def finish(self, execution) -> None:
        pass


def test_a_stop_request_ends_a_batched_run_at_the_end_of_its_cycle(system_builder, monkeypatch):
    ssd = oscillator_pair(system_builder, 0.002, 0.006, 0.001, 1.0)  # a cycle of 6 base steps
    result, batches = _run(ssd, monkeypatch, True, 1.0, observers=[_StopAt(25)])
    assert batches == [(0, 996)]
    assert result.status == "interrupted"
    assert result.summary["end_time"] == pytest.approx(0.030)
    assert result.arrays["time"][-1] == pytest.approx(0.030)
    assert result.summary["units"]["a"]["steps"] == 15 and result.summary["units"]["b"]["steps"] == 5


class _Sparse(_StopAt):
    """Looks every 4 base steps (not a divisor of the cycle) and records what it saw; like the
    recorders, it ignores the other steps it may be called at."""

    every = 4

    def __init__(self) -> None:
        self.seen: list[tuple[int, float, float]] = []
        self.calls = 0

    def observe(self, execution, step_index, time) -> None:
        self.calls += 1
        if step_index % self.every == 0:
            self.seen.append((step_index, execution.time, time, execution.value("a", "x")))


def test_an_observer_with_its_own_interval_is_called_at_the_same_steps_batched(system_builder, monkeypatch):
    ssd = oscillator_pair(system_builder, 0.002, 0.006, 0.001, 0.1)
    stepped_observer, batched_observer = _Sparse(), _Sparse()
    _run(ssd, monkeypatch, False, 0.1, observers=[stepped_observer])
    _run(ssd, monkeypatch, True, 0.1, observers=[batched_observer])
    assert [s for s, *_ in batched_observer.seen] == list(range(0, 101, 4))
    assert batched_observer.seen == stepped_observer.seen
    # called only at its steps while batched: at the start, 24 times in the 96 batched steps,
    # then at each of the 4 steps after the last whole cycle
    assert stepped_observer.calls == 101 and batched_observer.calls == 1 + 24 + 4


def _faulty_system(builder, mode: int):
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    builder.add("f", "TestFaulty", 0.01, {"mode": mode, "fail_time": 0.5},
                connectors=[("u", "input", None), ("y", "output", None)])
    builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    return builder.write(0.01, 2.0)


@pytest.mark.parametrize("mode", [1, 3])  # doStep discards; the output turns NaN
def test_a_unit_failing_inside_a_batch_is_reported_as_step_by_step(system_builder, monkeypatch, mode):
    ssd = _faulty_system(system_builder, mode)
    stepped, _ = _run(ssd, monkeypatch, False, 2.0)
    batched, batches = _run(ssd, monkeypatch, True, 2.0)
    assert batches and batched.status == "failed"
    assert batched.summary["error"] == stepped.summary["error"]
    _assert_same(stepped, batched, failed=True)


class _BreaksAt(_StopAt):
    def observe(self, execution, step_index, time) -> None:
        if step_index == self.step:
            raise RuntimeError("broken on purpose")


def test_an_observer_raising_inside_a_batch_ends_the_run_with_the_statistics_so_far(system_builder, monkeypatch):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0)
    result, batches = _run(ssd, monkeypatch, True, 1.0, observers=[_BreaksAt(41)])
    assert batches and result.status == "failed"
    assert result.summary["error"]["message"] == "RuntimeError: broken on purpose"
    # the statistics kept in the batch's locals reach the summary: 41 steps of a, 21 of b
    assert result.summary["units"]["a"]["steps"] == 41 and result.summary["units"]["b"]["steps"] == 21


class _Nudge:
    def before_step(self, execution, step_index, time) -> None:
        pass


class _EveryStepNoInterval:
    def start(self, execution) -> None:
        pass

    def observe(self, execution, step_index, time) -> None:
        pass

    def finish(self, execution) -> None:
        pass


@pytest.mark.parametrize("extra", [dict(manipulators=[_Nudge()]), dict(observers=[_EveryStepNoInterval()])])
def test_a_run_with_a_manipulator_or_an_observer_without_interval_goes_step_by_step(system_builder, monkeypatch,
                                                                                     extra):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 0.1)
    result, batches = _run(ssd, monkeypatch, True, 0.1, **extra)
    assert result.ok and batches == []
    assert result.summary["units"]["a"]["steps"] == 100


@pytest.mark.parametrize("direct", [False, True])
def test_an_unconnected_input_set_between_batched_runs_reaches_the_unit(system_builder, direct):
    # g1.u has no connection; with the slower oscillator the cycle is 3 base steps, and a
    # batch sends such held inputs only in each cycle's first phase: set once mid-cycle
    # (step 4, stepped alone up to the next cycle) and once on a cycle boundary (step 6).
    from orchestrator.model.system import load_system

    gain = [("u", "input", None), ("y", "output", None)]
    system_builder.add("g1", "TestGain", 0.01, {"gain": 3.0, "u": 0.0}, connectors=gain)
    system_builder.add("slow", "TestOscillator", 0.03, {"x0": 1.0})
    system_builder.components[-1].connectors = [c for c in system_builder.components[-1].connectors
                                                if c.name != "x_other"]
    ssd = system_builder.write(0.01, 0.1)
    execution = Execution(load_system(ssd), direct=direct)
    execution.initialize()
    execution.expose("g1", "y")
    seen = []
    execution.simulate_until(0.04)
    seen.append(execution.value("g1", "y"))
    execution.set_input("g1", "u", 1.0)
    execution.simulate_until(0.06)
    seen.append(execution.value("g1", "y"))
    execution.set_input("g1", "u", -2.0)
    execution.simulate_until(0.12)
    seen.append(execution.value("g1", "y"))
    assert execution._batch is not None  # the last call ran batched
    execution.terminate()
    assert seen == [0.0, 3.0, -6.0]


class _ActsAt:
    """Overrides a.x_other once, at step 37, and says so in advance."""

    def __init__(self) -> None:
        self.calls: list[int] = []
        self.done = False

    def next_action_step(self, execution) -> int | None:
        return None if self.done else max(execution.step_index, 37)

    def before_step(self, execution, step_index, time) -> None:
        self.calls.append(step_index)
        if step_index == 37:
            execution.override_input("a", "x_other", 0.25)
            self.done = True


def test_a_manipulator_that_says_when_it_acts_is_called_from_then_on_and_batches_around_it(system_builder,
                                                                                         monkeypatch):
    ssd = oscillator_pair(system_builder, 0.002, 0.006, 0.001, 0.2)  # a cycle of 6 base steps
    stepped_manipulator, batched_manipulator = _ActsAt(), _ActsAt()
    options = dict(outputs=["a.*", "b.*"])
    stepped, _ = _run(ssd, monkeypatch, False, 0.2, manipulators=[stepped_manipulator], **options)
    batched, batches = _run(ssd, monkeypatch, True, 0.2, manipulators=[batched_manipulator], **options)
    assert batches == [(0, 36), (42, 198)]
    assert batched_manipulator.calls == [36, 37, 38, 39, 40, 41, 198, 199]
    assert stepped_manipulator.calls == list(range(200))
    _assert_same(stepped, batched)
    assert batched.arrays["a.x_other"][37] != 0.25 and set(batched.arrays["a.x_other"][38:]) == {0.25}


def test_timeline_steady_until_is_where_its_value_may_first_change():
    from orchestrator.manipulators.events import Timeline

    ramp = Timeline("g", "u", [1.0, 2.0, 3.0, 5.0], [0.0, 0.0, 1.0, 1.0])
    assert ramp.steady_until(0.0) == 2.0 and ramp.steady_until(1.5) == 2.0
    assert ramp.steady_until(2.0) == 2.0 and ramp.steady_until(2.5) == 2.0  # on the ramp: now
    assert ramp.steady_until(3.0) == float("inf") and ramp.steady_until(9.0) == float("inf")
    steps = Timeline("g", "mode", [0.0, 4.0, 6.0], [0.0, 0.0, 2.0], stepwise=True)
    assert steps.steady_until(1.0) == 6.0 and steps.steady_until(6.0) == float("inf")
    for timeline in (ramp, steps):
        for t in np.linspace(0.0, 7.0, 701):
            until = timeline.steady_until(t)
            later = np.linspace(t, min(until, 8.0), 50, endpoint=False) if until > t else []
            assert all(timeline.value_at(s) == timeline.value_at(t) for s in later), (t, until)


def _scenario_run(path, out, batched: bool, monkeypatch, **options):
    """(results.csv bytes, summary, batch ends) of a scenario run, batched or on the plain
    interpreted path (``codegen=False``)."""
    from orchestrator.scenario.scenario import Scenario

    batches = []
    original = Execution._run_batch

    def noting(self, end):
        batches.append(end)
        return original(self, end)

    with monkeypatch.context() as patch:
        patch.setattr(Execution, "_run_batch", noting)  # it only looks: the batch runs as it would
        summary = Scenario.load(path).run(out, plots=False, codegen=batched, **options)[0].summary
    assert summary["generated_code"] == {"enabled": batched, "batches": len(batches), "dumped": None}
    return (out / "results.csv").read_bytes(), summary, batches


SCENARIO = """
system: SystemStructure.ssd
stop_time: 3.3
operator:
  g.u: [[0, 0], [0.5, 0], [0.8, 1.5], [1.7, 1.5], [1.95, -1], [3.0, -1]]
events:
  - {time: 1.234, model: h, variable: u, action: bias, value: 10}
  - {time: 2.5, model: h, variable: u, action: reset}
  - {when: "h.y > 12.0", model: g, variable: u, action: override, value: 2}
outputs: {interval: 0.03}
"""


def test_a_scenario_run_batched_between_its_actions_writes_the_same_results(system_builder, monkeypatch):
    # ramps and holds, time events off the cycle, a condition watched every step until it
    # fires, an override made and released: results.csv must not change by a byte
    gain_chain(system_builder, 10.0, step_h=0.03)
    path = system_builder.folder / "scenario.yaml"
    path.write_text(SCENARIO)
    stepped_csv, stepped, none = _scenario_run(path, system_builder.folder / "stepped", False, monkeypatch)
    batched_csv, batched, batches = _scenario_run(path, system_builder.folder / "batched", True, monkeypatch)
    assert none == [] and len(batches) >= 3
    assert [e["kind"] for e in batched["events"]] == ["time", "condition", "time"]
    assert batched_csv == stepped_csv
    assert batched["events"] == stepped["events"] and batched["end_time"] == stepped["end_time"]


@pytest.mark.slow
def test_the_demo_scenario_batched_between_its_actions_writes_the_same_results(tmp_path, monkeypatch):
    # the README's main job up to just after its compensation event at 24 s
    from conftest import REPO

    demo = REPO / "scenarios" / "demo.yaml"
    runs = {batched: _scenario_run(demo, tmp_path / str(batched), batched, monkeypatch, stop_time=25.0)
            for batched in (False, True)}
    assert runs[False][2] == [] and len(runs[True][2]) >= 5
    assert runs[True][0] == runs[False][0]
    for key in ("events", "kpis", "power_bonds"):
        assert runs[True][1][key] == runs[False][1][key], key


@pytest.mark.slow
def test_two_energy_monitors_in_one_batched_run_keep_their_own_sums(monkeypatch):
    # the run's own monitor and a user's, each with its ring and locals in the same batch
    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
    system = Simulation.from_ssd(ssd, PARAMETERS).system
    mine = EnergyMonitor(system.bonds)
    batched, batches = _run(ssd, monkeypatch, True, 0.2, PARAMETERS, observers=[mine])
    stepped, _ = _run(ssd, monkeypatch, False, 0.2, PARAMETERS)
    assert batches
    assert mine.summary()["power_bonds"] == batched.summary["power_bonds"] == stepped.summary["power_bonds"]


@pytest.mark.parametrize("batched", [False, True])
def test_an_energy_monitor_without_bonds_runs_and_reports_none(system_builder, monkeypatch, batched):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 0.1)
    monitor = EnergyMonitor([])
    result, _ = _run(ssd, monkeypatch, batched, 0.1, observers=[monitor])
    assert result.ok
    assert monitor.summary() == {"power_bonds": {}, "worst_bond_energy_residual_J": None}
