"""Real-time pacing (issue 14): a run paced to the wall clock, lag and overrun bookkeeping,
the plug-in function and command-line options the CLI wires in.

Only the first test measures time: it is the issue's acceptance figure for real-time mode
(median lag below 5 ms, a 10 s run ends within 1 % of 10 s of wall time). The others
drive the pacer with a fake clock.
"""

from __future__ import annotations

import argparse
import json
from types import SimpleNamespace

import pytest
from conftest import oscillator_pair

from orchestrator.cli.realtime_args import add_realtime_arguments, realtime_from_args
from orchestrator.engine.master import UnitStats
from orchestrator.errors import InputError
from orchestrator.realtime.realtime import RealTimePacer, realtime_plugins
from orchestrator.scenario.simulation import Simulation


def test_paced_run_at_rtf_1_over_10_s_has_median_lag_under_5_ms_and_ends_within_1_percent(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 10.0)
    pacer = RealTimePacer(rtf=1.0)
    result = Simulation.from_ssd(ssd).run(stop_time=10.0, observers=[pacer], keep_in_memory=False)
    assert result.ok
    s = pacer.summary()
    assert s["paced_steps"] == 10_000 and s["simulated_s"] == pytest.approx(10.0)
    assert s["lag_s"]["median"] < 0.005, s["lag_s"]
    assert abs(s["end_time_error_s"]) < 0.1, s
    assert abs(result.summary["loop_wall_time_s"] - 10.0) < 0.1, result.summary["loop_wall_time_s"]
    assert s["resyncs"] == 0
    assert set(s["units"]) == {"a", "b"}
    assert s["units"]["a"]["steps"] == 10_000 and s["units"]["b"]["steps"] == 5_000
    assert s["units"]["b"]["budget_s"] == pytest.approx(0.002)
    json.dumps(s)  # goes into summary.json as it is


class FakeClock:
    """Wall clock for the pacer: advanced by the fake units' steps and by the pacer's sleeps."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        self.now += 1e-7  # every reading takes a little time, so the spin loop ends
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def fake_execution(base_step: float = 0.001, decimations: tuple[int, ...] = (1, 10)) -> SimpleNamespace:
    runtimes = [SimpleNamespace(name=f"u{i}", decimation=d, stats=UnitStats()) for i, d in enumerate(decimations)]
    return SimpleNamespace(base_step=base_step, runtimes=runtimes, time=0.0)


def run_steps(pacer: RealTimePacer, clock: FakeClock, execution: SimpleNamespace, n: int,
              cost: dict[tuple[int, str], float], default_cost: float = 1e-4) -> None:
    """n base steps; unit step cost from ``cost[(step, unit)]`` or ``default_cost``."""
    pacer.start(execution)
    pacer.observe(execution, 0, 0.0)
    for k in range(n):
        for rt in execution.runtimes:
            if k % rt.decimation == 0:
                spent = cost.get((k, rt.name), default_cost)
                clock.now += spent
                rt.stats.steps += 1
                rt.stats.seconds += spent
        execution.time = (k + 1) * execution.base_step
        pacer.observe(execution, k + 1, execution.time)
    pacer.finish(execution)


def test_an_overrun_is_caught_up_against_the_same_reference_and_blamed_on_its_unit():
    clock = FakeClock()
    pacer = RealTimePacer(1.0, clock=clock, sleep=clock.sleep)
    execution = fake_execution()
    n_sleeps_before = []
    # Step 500: unit u0 takes 20 ms, twenty times its 1 ms budget.
    run_steps(pacer, clock, execution, 2000, {(500, "u0"): 0.020})
    n_sleeps_before.append(len(clock.sleeps))
    s = pacer.summary()
    # About 20 ms late, then ~0.9 ms regained per step: the lag is gone within ~22 steps,
    # not by moving the reference (no resync), so the run still ends on time.
    assert 15 <= s["deadline_misses"] <= 30, s["deadline_misses"]
    assert s["late_episodes"] == 1 and s["resyncs"] == 0
    episode = s["worst_late_episodes"][0]
    assert episode["costliest_unit"] == "u0" and episode["start_time"] == pytest.approx(0.500)
    assert episode["peak_lag_s"] == pytest.approx(0.0191, abs=5e-4)
    assert abs(s["end_time_error_s"]) < 1e-3
    u0 = s["units"]["u0"]
    assert u0["over_budget_steps"] == 1 and u0["worst_step_s"] == pytest.approx(0.020)
    assert u0["worst_at_time"] == pytest.approx(0.501) and u0["worst_over_budget"] == pytest.approx(20.0)
    assert s["units"]["u1"]["budget_s"] == pytest.approx(0.010) and s["units"]["u1"]["over_budget_steps"] == 0
    assert s["lag_s"]["max"] == pytest.approx(0.0191, abs=5e-4)
    assert s["lag_s"]["median"] < 1e-5


def test_a_lag_beyond_the_bound_moves_the_reference_and_is_reported(caplog):
    clock = FakeClock()
    pacer = RealTimePacer(1.0, max_lag=0.5, clock=clock, sleep=clock.sleep)
    execution = fake_execution()
    with caplog.at_level("WARNING", logger="orchestrator.realtime.realtime"):
        run_steps(pacer, clock, execution, 3000, {(1000, "u1"): 2.0})
    s = pacer.summary()
    assert s["resyncs"] == 1 and s["resync_events"][0]["time"] == pytest.approx(1.001)
    assert s["resync_dropped_s"] == pytest.approx(2.0 - 0.001, abs=1e-3)
    # What was given up is counted apart: end-time error excluding it is tiny, including it ~2 s.
    assert abs(s["end_time_error_s"]) < 1e-3
    assert s["end_time_error_with_resyncs_s"] == pytest.approx(2.0, abs=0.01)
    assert s["units"]["u1"]["worst_step_s"] == pytest.approx(2.0)
    assert any("wall clock reference was moved" in r.message for r in caplog.records)


def test_half_real_time_waits_twice_the_simulated_time():
    clock = FakeClock()
    pacer = RealTimePacer(0.5, clock=clock, sleep=clock.sleep)
    execution = fake_execution()
    start = clock.now
    run_steps(pacer, clock, execution, 1000, {})
    assert clock.now - start == pytest.approx(2.0, abs=1e-3)
    assert pacer.summary()["units"]["u0"]["budget_s"] == pytest.approx(0.002)


@pytest.mark.parametrize("rtf", [0.0, -1.0, float("nan"), float("inf")])
def test_a_real_time_factor_that_is_not_positive_is_an_input_error(rtf):
    with pytest.raises(InputError, match="real-time factor"):
        RealTimePacer(rtf)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_realtime_arguments(parser)
    return parser


def test_command_line_options_give_the_plugins_the_cli_passes_to_run(tmp_path):
    assert realtime_from_args(_parser().parse_args([])) is None
    plugins = realtime_from_args(_parser().parse_args(["--realtime", "--rtf", "2"]))
    observers, manipulators, summary = plugins
    assert [type(o).__name__ for o in observers] == ["RealTimePacer"] and manipulators == []
    assert observers[0].rtf == 2.0
    script = tmp_path / "stick.yaml"
    script.write_text("- {time: 0, axes: {1: -1.0}}\n- {time: 1, press: 0}\n")
    plugins = realtime_from_args(_parser().parse_args(["--device", f"script:{script}"]), announce=lambda m: None)
    names = [type(o).__name__ for o in plugins.observers]
    assert names == ["OperatorManipulator", "RealTimePacer"]  # a device implies pacing, the pacer last
    assert [type(m).__name__ for m in plugins.manipulators] == ["OperatorManipulator"]
    out = plugins.summary()
    assert out["realtime"]["paced"] is True and out["realtime"]["operator"]["device"] == "script"
    json.dumps(out)
    plugins = realtime_plugins(None, live=True, port=0, announce=lambda m: None)
    assert [type(o).__name__ for o in plugins.observers] == ["LiveServer"]  # --live alone does not pace
    assert plugins.summary()["realtime"]["paced"] is False


@pytest.mark.parametrize("argv", [["--rtf", "0"], ["--rtf", "fast"], ["--device", "mouse"], ["--port", "70000"],
                                  ["--device", "script:"]])
def test_bad_real_time_options_are_rejected_by_the_parser(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(argv)
    assert exc.value.code == 2


def test_a_mapping_without_a_device_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="--mapping needs --device"):
        realtime_plugins(1.0, mapping=tmp_path / "m.yaml")
