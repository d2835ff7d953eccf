"""The master's algorithms on MockSlaves: no FMU is built, so these run in the fast loop.

Each expected trajectory is the exact discrete recurrence the algorithm defines (libcosim's
rules, docs/architecture.md "One base step"), computed here with the same floating-point
operations as the engine and the mock, so most comparisons are exact; where a tolerance
appears, its reason is beside it.
"""

from __future__ import annotations

import importlib
import inspect
import json
import math
import os
import signal
import threading
from typing import Protocol

import numpy as np
import pytest

from orchestrator.engine.master import (
    EccoAlgorithm,
    EccoParameters,
    Execution,
    GaussSeidelAlgorithm,
    JacobiAlgorithm,
)
from orchestrator.errors import InputError, SimulationError
from orchestrator.manipulators.events import Action, EventManipulator, TimeEvent
from orchestrator.model.system import load_system
from orchestrator.observers.recording import MemoryRecorder, read_csv
from orchestrator.scenario.simulation import Simulation
from orchestrator.slaves.fmi import FMI_DISCARD, FMI_ERROR
from orchestrator.slaves.mock import (
    Fault,
    MockModel,
    MockSlave,
    MockSystem,
    MockVariable,
    fail_at,
    first_order_lag,
    hang_at,
    raise_at,
    static_gain,
    value_at,
)
from orchestrator.slaves.mock import signal as signal_model
from orchestrator.slaves.protocol import Slave, SlaveWithState

TAU = 0.1
BASE = 0.01  # 10 000 000 ns: the clock reads k * 10_000_000 / 1e9


def clock(k: int, base_ns: int = 10_000_000) -> float:
    """The master's clock at base step k (integer nanoseconds over 1e9, as libcosim's)."""
    return k * base_ns / 1e9


def lag(y: float, u: float, h: float, tau: float = TAU) -> float:
    """first_order_lag's exact step for an input held over the step, with its operations."""
    target = 1.0 * u
    return target + (y - target) * math.exp(-h / tau)


def lag_loop(tmp_path, step_b: float = BASE) -> MockSystem:
    """a and b, two first-order lags (tau 0.1 s) in a loop: a.u = 1 - b.y, b.u = a.y."""
    system = MockSystem(tmp_path)
    model = first_order_lag("Lag", TAU)
    system.add("a", model, BASE)
    system.add("b", model, step_b)
    system.connect("b.y", "a.u", factor=-1.0, offset=1.0)
    system.connect("a.y", "b.u")
    return system


def run(system: MockSystem, stop: float, algorithm: str = "jacobi", **options):
    ssd = system.write(BASE, stop)
    sim = Simulation.from_ssd(ssd, algorithm=algorithm, slave_factory=system.slave_factory)
    return sim.run(stop_time=stop, **options)


def test_two_lags_in_a_loop_under_jacobi_each_see_the_others_output_of_one_macro_step_before(tmp_path):
    system = lag_loop(tmp_path)
    result = run(system, 2.0, outputs=["a.*", "b.*"])
    assert result.ok, result.summary["error"]
    a = b = 0.0
    expected_a, expected_b = [a], [b]
    for k in range(200):
        h = clock(k + 1) - clock(k)
        a, b = lag(a, b * -1.0 + 1.0, h), lag(b, a, h)  # both from the held values of step k
        expected_a.append(a)
        expected_b.append(b)
    # the same operations in the same order: equal to the last bit
    assert np.array_equal(result.arrays["a.y"], expected_a)
    assert np.array_equal(result.arrays["b.y"], expected_b)
    assert result.arrays["b.y"][1] == 0.0  # b stepped from a's start value, a stepped from 1 - 0
    assert result.arrays["b.u"][1] == result.arrays["a.y"][1]  # held for b's next step
    # the loop's fixed point a = 1 - b, b = a: 0.5; its modes decay as exp(-t / tau), e^-20 by 2 s
    assert abs(result.arrays["a.y"][-1] - 0.5) < 1e-6 and abs(result.arrays["b.y"][-1] - 0.5) < 1e-6


def test_two_lags_in_a_loop_under_gauss_seidel_see_the_newest_output_of_the_unit_before(tmp_path):
    system = lag_loop(tmp_path)
    result = run(system, 0.5, "gauss-seidel", outputs=["a.y", "b.y"])
    assert result.ok, result.summary["error"]
    a = b = 0.0
    expected_a, expected_b = [a], [b]
    for k in range(50):
        h = clock(k + 1) - clock(k)
        a = lag(a, b * -1.0 + 1.0, h)  # the loop is broken in declaration order: a first
        b = lag(b, a, h)  # b takes a's output of this very macro step
        expected_a.append(a)
        expected_b.append(b)
    assert np.array_equal(result.arrays["a.y"], expected_a)
    assert np.array_equal(result.arrays["b.y"], expected_b)
    assert result.arrays["b.y"][1] > 0.0
    sets = [c[2]["u"] for c in system.calls("b", "set")]
    # in the run (after the initialization's sets), b's input at each step is a's output of that step
    assert sets[-50:] == expected_a[1:]


def test_a_unit_three_times_slower_holds_its_inputs_and_outputs_over_its_step(tmp_path):
    system = lag_loop(tmp_path, step_b=3 * BASE)
    result = run(system, 0.6, outputs=["a.y", "b.y", "a.u"])
    assert result.ok, result.summary["error"]
    a = b = 0.0
    ua, ub = 1.0, 0.0  # after initialization: a.u = 1 - b0, b.u = a0
    rows_a, rows_b, rows_ua = [a], [b], [ua]
    shown_b = b
    for k in range(60):
        a = lag(a, ua, clock(k + 1) - clock(k))
        if k % 3 == 0:
            b = lag(b, ub, clock(k + 3) - clock(k))
        if (k + 1) % 3 == 0:  # libcosim: a connection transfers at the lcm of its ends' step sizes
            ua, ub = b * -1.0 + 1.0, a
            shown_b = b  # a row shows b's last step completed at or before the row's time
        rows_a.append(a)
        rows_b.append(shown_b)
        rows_ua.append(ua)
    assert np.array_equal(result.arrays["a.y"], rows_a)
    assert np.array_equal(result.arrays["b.y"], rows_b)
    assert np.array_equal(result.arrays["a.u"], rows_ua)
    assert result.summary["units"]["a"]["steps"] == 60 and result.summary["units"]["b"]["steps"] == 20
    steps_b = system.calls("b", "do_step")
    assert [(t, h) for _, _, t, h in steps_b] == [(clock(k), clock(k + 3) - clock(k)) for k in range(0, 60, 3)]


def lag_loop_exact(n: int, multi_rate: bool):
    """The loop's rows (a, b) under Jacobi, as in the tests above."""
    a = b = 0.0
    ua, ub = 1.0, 0.0
    rows = [(a, b)]
    shown = b
    for k in range(n):
        a = lag(a, ua, clock(k + 1) - clock(k))
        d = 3 if multi_rate else 1
        if k % d == 0:
            b = lag(b, ub, clock(k + d) - clock(k))
        if (k + 1) % d == 0:
            ua, ub, shown = b * -1.0 + 1.0, a, b
        rows.append((a, shown))
    return rows


class _EveryStep:
    """An observer without an interval: the run goes step by step (no batches)."""

    def start(self, execution):
        pass

    def observe(self, execution, step_index, time):
        pass

    def finish(self, execution):
        pass


@pytest.mark.parametrize("mode", ["batched", "phases", "plain loop"])
@pytest.mark.parametrize("multi_rate", [False, True])
def test_batched_generated_and_plain_jacobi_give_the_same_recurrence(tmp_path, mode, multi_rate):
    system = lag_loop(tmp_path, step_b=3 * BASE if multi_rate else BASE)
    loaded = load_system(system.write(BASE, 0.3))
    memory = MemoryRecorder(["a.y", "b.y"])
    observers = [memory] + ([] if mode == "batched" else [_EveryStep()])
    execution = Execution(loaded, JacobiAlgorithm(compiled=mode != "plain loop"), observers,
                          slave_factory=system.slave_factory)
    try:
        execution.simulate_until(0.3)
    finally:
        execution.terminate()
    rows = lag_loop_exact(30, multi_rate)
    assert np.array_equal(memory.arrays()["a.y"], [r[0] for r in rows])
    assert np.array_equal(memory.arrays()["b.y"], [r[1] for r in rows])


def test_each_unit_steps_on_the_nanosecond_clock_and_the_run_ends_on_the_stop_time(tmp_path):
    system = MockSystem(tmp_path)
    model = first_order_lag("Lag", TAU)
    system.add("fast", model, 1e-4)
    system.add("slow", model, 3e-4)
    system.connect("fast.y", "slow.u")
    ssd = system.write(1e-4, 0.0301)
    result = Simulation.from_ssd(ssd, slave_factory=system.slave_factory).run(stop_time=0.0301)
    assert result.ok and result.summary["end_time"] == pytest.approx(0.0301, abs=1e-15)
    ns = 100_000
    fast = [(t, h) for *_, t, h in system.calls("fast", "do_step")]
    slow = [(t, h) for *_, t, h in system.calls("slow", "do_step")]
    # t and h as the clock reads them: k * 100 000 ns / 1e9 and the difference of the readings
    # at the step's ends (k * 1e-4 differs in the last bit at k = 3, 6, ...)
    assert fast == [(k * ns / 1e9, (k + 1) * ns / 1e9 - k * ns / 1e9) for k in range(301)]
    assert slow == [(k * ns / 1e9, (k + 3) * ns / 1e9 - k * ns / 1e9) for k in range(0, 301, 3)]
    assert any(t != k * 1e-4 for k, (t, _) in enumerate(fast))


def test_extrapolated_jacobi_hands_a_ramp_to_its_reader_at_the_midpoint_of_each_step(tmp_path):
    system = MockSystem(tmp_path)
    system.add("ramp", signal_model("Ramp", lambda t: 2.0 * t))
    system.add("b", first_order_lag("Lag", TAU))
    system.connect("ramp.y", "b.u")
    sim = Simulation.from_ssd(system.write(BASE, 0.1), extrapolate=True, slave_factory=system.slave_factory)
    assert sim.run(stop_time=0.1).ok
    seen = [c[2]["u"] for c in system.calls("b", "set")][-10:]
    # the first step has one sample only and holds it; then the line through the last two
    # samples, which for a ramp is the ramp itself, at t + h / 2 (to rounding: 1e-15 of 0.2)
    assert seen[0] == 0.0
    assert seen[1:] == pytest.approx([2.0 * (clock(k) + 0.5 * BASE) for k in range(1, 10)], abs=1e-14)


def test_jacobi_sets_steps_and_gets_each_unit_in_turn_and_transfers_after_all_have_stepped(tmp_path):
    system = MockSystem(tmp_path)
    # declared against the data flow: b reads a
    system.add("b", first_order_lag("Lag", TAU))
    system.add("a", signal_model("Ramp", lambda t: 10.0 * t))
    system.connect("a.y", "b.u")
    result = run(system, 0.03)
    assert result.ok
    run_calls = [c[:2] for c in system.trace[system.trace.index(("a", "exit_initialization_mode")) + 2:]
                 if c[1] in ("set", "do_step", "get")]
    step = [("b", "set"), ("b", "do_step"), ("b", "get"), ("a", "do_step"), ("a", "get")]
    # after initialization, every base step: each unit's set, doStep, get back to back, in declaration order
    assert run_calls == step * 3
    # b steps from what a gave at the step's start: the ramp one step late
    assert [c[2]["u"] for c in system.calls("b", "set")][-3:] == pytest.approx([0.0, 0.1, 0.2], abs=1e-15)


def test_gauss_seidel_steps_units_in_dependency_order_whatever_the_declaration(tmp_path):
    system = MockSystem(tmp_path)
    system.add("b", first_order_lag("Lag", TAU))
    system.add("a", signal_model("Ramp", lambda t: 10.0 * t))
    system.connect("a.y", "b.u")
    result = run(system, 0.03, "gauss-seidel")
    assert result.ok
    steps = [c[0] for c in system.calls(kind="do_step")]
    assert steps == ["a", "b"] * 3
    # b steps from a's output at the end of this same step
    assert [c[2]["u"] for c in system.calls("b", "set")][-3:] == pytest.approx([0.1, 0.2, 0.3], abs=1e-15)


def faulty_chain(tmp_path, fault: Fault) -> MockSystem:
    system = MockSystem(tmp_path / "system")
    system.add("src", signal_model("Ramp", lambda t: t))
    system.add("bad", first_order_lag("FaultyLag", TAU, faults=(fault,)))
    system.connect("src.y", "bad.u")
    return system


# (fault, message, the time of the last row on disk)
FAULTS = [
    (fail_at(0.05), "doStep returned error at t=0.04 s: failing on purpose", 0.04),
    (fail_at(0.05, FMI_DISCARD), "doStep returned discard at t=0.04 s: failing on purpose", 0.04),
    (raise_at(0.05), "doStep returned error at t=0.04 s: RuntimeError: exception on purpose", 0.04),
    (value_at(0.05, "y", math.nan), "output y is not finite at t=0.05 s", 0.04),
    (value_at(0.05, "y", -math.inf), "output y is not finite at t=0.05 s", 0.04),
    # the set before the step from 0.05 s, once a step has ended at 0.05 s
    (Fault(0.05, "set", status=FMI_ERROR), "setting inputs failed at t=0.05 s: failing on purpose", 0.05),
    (Fault(0.05, "get", status=FMI_ERROR), "getting outputs failed at t=0.04 s: failing on purpose", 0.04),
]


@pytest.mark.parametrize(("fault", "message", "last_row"), FAULTS,
                         ids=["error", "discard", "exception", "nan", "inf", "set", "get"])
def test_a_failing_unit_ends_the_run_with_the_rows_so_far_on_disk_and_the_reason(tmp_path, fault, message,
                                                                                   last_row):
    system = faulty_chain(tmp_path, fault)
    out = tmp_path / "out"
    result = run(system, 0.2, out_dir=out)
    assert result.status == "failed"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["error"]["message"] == message and summary["error"]["instance"] == "bad"
    rows = read_csv(out / "results.csv")
    # every row before the failed step, each whole (read_csv refuses a short line); none after it
    assert rows["time"][-1] == pytest.approx(last_row, abs=1e-12)
    assert len(rows["time"]) == round(last_row / BASE) + 1 and np.all(np.isfinite(rows["bad.y"]))


@pytest.mark.parametrize("mode", ["batched", "phases", "plain loop", "gauss-seidel"])
@pytest.mark.parametrize(("fault", "message", "last_row"), [FAULTS[0], FAULTS[3], FAULTS[5], FAULTS[6]],
                         ids=["error", "nan", "set", "get"])
def test_a_fault_is_reported_alike_by_batches_generated_phases_the_plain_loop_and_gauss_seidel(
        tmp_path, mode, fault, message, last_row):
    system = faulty_chain(tmp_path, fault)
    loaded = load_system(system.write(BASE, 0.2))
    observers = [MemoryRecorder()] + ([] if mode == "batched" else [_EveryStep()])
    algorithm = GaussSeidelAlgorithm() if mode == "gauss-seidel" else JacobiAlgorithm(compiled=mode != "plain loop")
    execution = Execution(loaded, algorithm, observers, slave_factory=system.slave_factory)
    try:
        with pytest.raises(SimulationError) as caught:
            execution.simulate_until(0.2)
    finally:
        execution.terminate()
    assert caught.value.message == message and caught.value.instance == "bad"


def test_time_events_override_bias_and_reset_an_input_as_their_recurrence_says(tmp_path):
    system = MockSystem(tmp_path)
    system.add("src", signal_model("One", lambda t: 1.0))
    system.add("b", first_order_lag("Lag", TAU))
    system.connect("src.y", "b.u")
    events = EventManipulator([TimeEvent(0.1, Action("b", "u", "override", 2.0)),
                               TimeEvent(0.2, Action("b", "u", "reset")),
                               TimeEvent(0.3, Action("b", "u", "bias", 0.5))], [])
    result = run(system, 0.4, manipulators=[events], outputs=["b.u", "b.y"])
    assert result.ok, result.summary["error"]
    y, ys, us = 0.0, [0.0], [1.0]
    for k in range(40):
        t = clock(k)
        # an action at time t acts before the step that starts at t
        u = 2.0 if 0.1 <= t < 0.2 else (1.0 * 1.0 + 0.0 + 0.5 if t >= 0.3 else 1.0)
        y = lag(y, u, clock(k + 1) - t)
        ys.append(y)
        us.append(u)  # a row shows the input the step before it took (the next action comes after)
    assert np.array_equal(result.arrays["b.y"], ys)
    assert np.array_equal(result.arrays["b.u"], us)
    assert [e["action"] for e in events.log.fired] == ["override", "reset", "bias"]


def test_values_of_every_fmi_type_reach_the_unit_with_their_type(tmp_path):
    seen = {}

    def step(slave: MockSlave, t: float, h: float) -> None:
        seen.update({n: slave[n] for n in ("count", "flag", "label")})
        slave["twice"] = 2 * slave["count"]
        slave["negated"] = not slave["flag"]

    typed = MockModel("Typed", (MockVariable("count", "input", "Integer", 0),
                                MockVariable("flag", "input", "Boolean", False),
                                MockVariable("label", "parameter", "String", "none"),
                                MockVariable("twice", "output", "Integer", 0),
                                MockVariable("negated", "output", "Boolean", True)), step)
    system = MockSystem(tmp_path)
    system.add("one", typed, parameters={"count": 7, "flag": True, "label": "hello"})
    system.add("two", typed)
    system.connect("one.twice", "two.count")
    system.connect("one.negated", "two.flag")
    result = run(system, 0.02, outputs=["*"])
    assert result.ok, result.summary["error"]
    assert seen == {"count": 14, "flag": False, "label": "none"}  # two's last step, from one's outputs
    assert system.slaves["one"]["label"] == "hello"
    assert result.arrays["two.twice"][-1] == 28 and bool(result.arrays["two.negated"][-1]) is True


def spring_and_mass(tmp_path, k: float = 100.0, m: float = 1.0) -> MockSystem:
    """A spring (effort side: force from the velocity it is given) and a mass (flow side)."""

    def spring(slave: MockSlave, t: float, h: float) -> None:
        slave.state["x"] = slave.state.get("x", 0.1) + h * slave["v"]
        slave["F"] = -k * slave.state["x"]

    def mass(slave: MockSlave, t: float, h: float) -> None:
        slave["v"] += h * slave["F"] / m

    system = MockSystem(tmp_path)
    system.add("spring", MockModel("Spring", (MockVariable("v", "input", unit="m/s"),
                                              MockVariable("F", "output", start=-0.1 * k, unit="N")), spring))
    system.add("mass", MockModel("Mass", (MockVariable("F", "input", unit="N"),
                                          MockVariable("v", "output", unit="m/s")), mass))
    system.connect("spring.F", "mass.F")
    system.connect("mass.v", "spring.v")
    system.bond("spring_mass", effort="spring.F", flow="mass.v")
    return system


def test_ecco_steps_every_unit_by_the_same_macro_step_and_rolls_a_rejected_step_back(tmp_path):
    system = spring_and_mass(tmp_path)
    ssd = system.write(1e-3, 1.0)
    sim = Simulation.from_ssd(ssd, algorithm="ecco", slave_factory=system.slave_factory,
                              ecco={"initial_step": 0.02, "min_step": 1e-3, "max_step": 0.05, "rollback": 1.0,
                                    "abs_tolerance": 1e-5, "rel_tolerance": 1e-5})
    result = sim.run(stop_time=1.0)
    assert result.ok, result.summary["error"]
    macro = result.summary["macro_steps"]
    spring_steps = [(t, h) for *_, t, h in system.calls("spring", "do_step")]
    assert spring_steps == [(t, h) for *_, t, h in system.calls("mass", "do_step")]
    assert macro["rejected"] > 0
    # a rejected step is undone in both units: what survives is one step per macro step
    for name in ("spring", "mass"):
        assert system.slaves[name].steps == macro["count"]
        assert len(system.calls(name, "do_step")) == macro["count"] + macro["rejected"]
        assert len(system.calls(name, "set_state")) == macro["rejected"]
    # the accepted steps tile the run: each starts where the one before ended
    accepted = []
    for t, h in spring_steps:
        while accepted and accepted[-1][0] >= t:
            accepted.pop()  # a retaken step replaces the rejected one at the same start
        accepted.append((t, h))
    assert len(accepted) == macro["count"]
    assert all(abs(t1 - (t0 + h0)) < 1e-12 for (t0, h0), (t1, _) in zip(accepted, accepted[1:], strict=False))
    assert accepted[-1][0] + accepted[-1][1] == pytest.approx(1.0, abs=1e-12)


def test_ecco_macro_steps_follow_its_pi_law_on_the_residual_a_known_bond_gives(tmp_path):
    # effort e(t) = 1 + t N against a constant flow of 1 m/s, each side holding the other's
    # value of the step's start: the coupling's energy error over a step of h is
    # |0.5 (e0 + e1) f0 - e0 0.5 (f0 + f1)| h = 0.5 h^2 J
    def effort(slave: MockSlave, t: float, h: float) -> None:
        slave["F"] = 1.0 + (t + h)

    def flow(slave: MockSlave, t: float, h: float) -> None:
        slave["v"] = 1.0

    system = MockSystem(tmp_path)
    system.add("push", MockModel("Push", (MockVariable("v", "input", unit="m/s"),
                                          MockVariable("F", "output", start=1.0, unit="N")), effort))
    system.add("move", MockModel("Move", (MockVariable("F", "input", unit="N"),
                                          MockVariable("v", "output", start=1.0, unit="m/s")), flow))
    system.connect("push.F", "move.F")
    system.connect("move.v", "push.v")
    system.bond("push_move", effort="push.F", flow="move.v")
    p = EccoParameters(initial_step=0.01, min_step=1e-4, max_step=0.2)
    sim = Simulation.from_ssd(system.write(1e-4, 3.0), algorithm="ecco", slave_factory=system.slave_factory,
                              ecco={"initial_step": p.initial_step, "min_step": p.min_step, "max_step": p.max_step})
    result = sim.run(stop_time=3.0)
    assert result.ok, result.summary["error"]
    expected, t, size, previous = [], 0.0, p.initial_step, 0.0
    while t < 3.0 - 3e-9:
        h = min(size, 3.0 - t)
        residual = 0.5 * h * h
        error = residual / (p.abs_tolerance + p.rel_tolerance * residual)
        expected.append(h)
        t += h
        if previous == 0.0:
            size = min(max(h, p.min_step), p.max_step)  # no history yet: the step is kept
        else:
            gain = p.safety_factor * error ** (-p.i_gain - p.p_gain) * previous ** p.p_gain
            size = min(max(min(max(gain, p.min_change_rate), p.max_change_rate) * h, p.min_step), p.max_step)
        previous = error
    taken = [h for *_, _t, h in system.calls("push", "do_step")]
    assert len(taken) == len(expected) == result.summary["macro_steps"]["count"]
    # the monitor sums the same residual from the bond's values: the two differ by rounding
    # only, which the controller's powers carry on smoothly
    assert taken == pytest.approx(expected, rel=1e-9)
    # the controller's fixed point: safety * error^-i_gain = 1, so error* = safety^(1 / i_gain)
    # and 0.5 h*^2 = error* abs / (1 - error* rel); the last steps (but the one cut at the end) sit there
    settled = p.safety_factor ** (1.0 / p.i_gain)
    h_star = math.sqrt(2.0 * settled * p.abs_tolerance / (1.0 - settled * p.rel_tolerance))
    assert taken[0] == p.initial_step and h_star < 0.7 * p.initial_step
    assert taken[-10:-1] == pytest.approx([h_star] * 9, rel=1e-3)
    assert sum(taken) == pytest.approx(3.0, abs=1e-12)


def test_ecco_without_power_bonds_is_an_input_error_naming_the_file(tmp_path):
    system = lag_loop(tmp_path)
    loaded = load_system(system.write(BASE, 0.1))
    execution = Execution(loaded, EccoAlgorithm(EccoParameters(0.01, 0.01, 0.1)), slave_factory=system.slave_factory)
    with pytest.raises(InputError, match="needs power bonds") as caught:
        execution.initialize()
    assert caught.value.file == str(tmp_path / "SystemStructure.ssd")
    execution.terminate()


def test_initialization_settles_a_feedthrough_chain_and_reports_a_diverging_loop(tmp_path):
    chain = MockSystem(tmp_path / "chain")
    chain.add("g1", static_gain("Double", 2.0, bias=1.0))
    chain.add("g2", static_gain("Triple", 3.0))
    chain.connect("g1.y", "g2.u")
    result = run(chain, 0.02, outputs=["g2.y"])
    init = result.summary["initialization"]
    assert init["converged"] and init["iterations"] <= 3
    assert result.arrays["g2.y"][0] == 3.0 * (2.0 * 0.0 + 1.0)
    loop = MockSystem(tmp_path / "loop")
    loop.add("g1", static_gain("Double", 2.0, bias=1.0))
    loop.add("g2", static_gain("Triple", 3.0))
    loop.connect("g1.y", "g2.u")
    loop.connect("g2.y", "g1.u")
    result = run(loop, 0.02)
    assert not result.summary["initialization"]["converged"]
    assert any("did not converge" in w for w in result.summary["warnings"])


def test_a_stop_request_while_a_unit_hangs_ends_the_run_when_its_step_returns(tmp_path):
    system = MockSystem(tmp_path / "system")
    # hangs until released (30 s at most, so a broken test cannot hang the suite)
    system.add("stuck", first_order_lag("Lag", TAU, faults=(hang_at(0.05, seconds=30.0),)))
    done = threading.Event()

    def interrupt_the_hang() -> None:
        # Ctrl-C only once the step hangs (never before the run's handlers are in place), and
        # the step released only after it
        while not done.is_set():
            slave = system.slaves.get("stuck")
            if slave is not None and slave.hanging.wait(0.01):
                os.kill(os.getpid(), signal.SIGINT)
                done.wait(0.2)
                slave.release.set()
                return

    thread = threading.Thread(target=interrupt_the_hang, daemon=True)
    out = tmp_path / "out"
    thread.start()
    try:
        result = run(system, 10.0, out_dir=out)
    finally:
        done.set()
        thread.join()
    assert system.slaves["stuck"].release.is_set()  # the interrupt came while the step hung
    assert result.status == "interrupted"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"]["message"] == "interrupted by SIGINT (Ctrl-C)"
    # the hung step (from 0.04 s) completes; nothing after it
    assert summary["end_time"] == pytest.approx(0.05, abs=1e-12)
    assert read_csv(out / "results.csv")["time"][-1] == pytest.approx(0.05, abs=1e-12)


def _declared(protocol: type) -> dict[str, list[str]]:
    """The calls a protocol declares, with their parameter names."""
    own = {n for n in vars(protocol) if not n.startswith("_") and callable(vars(protocol)[n])}
    for base in protocol.__mro__[1:]:
        if getattr(base, "_is_protocol", False) and base is not Protocol:
            own |= set(_declared(base))
    return {n: list(inspect.signature(getattr(protocol, n)).parameters) for n in own}


@pytest.mark.parametrize(("kind", "stateful"), [("slaves.fmi.SlaveInstance", True),
                                               ("slaves.direct.DirectSlave", True),
                                               ("slaves.isolation.RemoteSlave", False),
                                               ("slaves.mock.MockSlave", True)])
def test_every_slave_kind_has_the_calls_the_protocol_declares_with_their_parameters(kind, stateful):
    module, _, name = f"orchestrator.{kind}".rpartition(".")
    cls = getattr(importlib.import_module(module), name)
    wanted = _declared(SlaveWithState if stateful else Slave)
    assert len(wanted) >= (16 if stateful else 13)  # the walk over the protocols found them
    got = {n: list(inspect.signature(getattr(cls, n)).parameters) for n in wanted if callable(getattr(cls, n, None))}
    assert got == wanted


def test_a_mock_slave_refuses_calls_out_of_the_fmi_lifecycle_as_an_fmu_does():
    slave = MockSlave(first_order_lag("Lag", TAU), "x")
    from orchestrator.slaves.fmi import FmiCallError

    assert slave.do_step(0.0, 0.01) == FMI_ERROR  # not initialized
    assert "doStep called in state 'new'" in slave.last_error_message()
    slave.instantiate()
    with pytest.raises(FmiCallError):
        slave.set_values("Real", [1], [3.0])  # y is an output
    with pytest.raises(FmiCallError):
        slave.exit_initialization_mode()  # never entered
