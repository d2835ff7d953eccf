"""The generated per-phase step code gives exactly what the plain Jacobi loop gives."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import oscillator_pair

from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.engine.master import JacobiAlgorithm
from orchestrator.scenario.simulation import Simulation


def _run(ssd, stop: float, compiled: bool, monkeypatch, **options):
    """A run on the generated code (``compiled``) or on the plain interpreted path."""
    result = Simulation.from_ssd(ssd, codegen=compiled, **options).run(stop_time=stop)
    assert result.ok, result.summary["error"]
    assert result.summary["algorithm"] == "jacobi"
    return result


@pytest.mark.slow
@pytest.mark.parametrize(("system", "direct"), [("ideal", False), ("ideal", True), ("hydraulic", False)])
def test_generated_phases_match_the_plain_loop_on_the_shipped_crane(monkeypatch, system, direct):
    # The generated code leaves unsent the inputs that hold still: a unit that wrote to one of
    # its own inputs would make the two differ.
    ssd = SYSTEMS_DIR / system / "SystemStructure.ssd"
    plain = _run(ssd, 0.3, False, monkeypatch, direct=direct)
    generated = _run(ssd, 0.3, True, monkeypatch, direct=direct)
    assert plain.arrays.keys() == generated.arrays.keys()
    for name, values in plain.arrays.items():
        assert np.array_equal(values, generated.arrays[name]), name
    for unit, stats in plain.summary["units"].items():
        assert generated.summary["units"][unit]["steps"] == stats["steps"], unit


def test_generated_phases_match_the_plain_loop_with_three_rates(system_builder, monkeypatch):
    ssd = oscillator_pair(system_builder, 0.002, 0.006, 0.001, 0.5)
    plain = _run(ssd, 0.5, False, monkeypatch)
    generated = _run(ssd, 0.5, True, monkeypatch)
    for name in ("a.x", "b.x", "a.v", "b.v"):
        assert np.array_equal(plain.arrays[name], generated.arrays[name]), name
    assert generated.summary["units"]["a"]["steps"] == 250 and generated.summary["units"]["b"]["steps"] == 84


def test_a_cycle_too_long_to_generate_runs_the_plain_loop(system_builder, monkeypatch):
    monkeypatch.setattr(JacobiAlgorithm, "max_cycle", 2)
    ssd = oscillator_pair(system_builder, 0.001, 0.003, 0.001, 0.1)
    result = _run(ssd, 0.1, True, monkeypatch)
    assert result.summary["units"]["b"]["steps"] == 34


class _OverrideAt:
    """Holds g1.u at 2.0 from step 3 and releases it at step 6 (a scenario's override)."""

    def before_step(self, execution, step_index, time):
        if step_index == 3:
            execution.override_input("g1", "u", 2.0)
        if step_index == 6:
            execution.override_input("g1", "u", None)
            execution.set_input("g1", "u", -1.0)


def test_an_unconnected_input_changed_by_a_scenario_reaches_the_unit(system_builder):
    # g1.u has no connection: its buffer is sent only when its bytes change.
    gain = [("u", "input", None), ("y", "output", None)]
    system_builder.add("g1", "TestGain", 0.01, {"gain": 3.0, "u": 0.0}, connectors=gain)
    ssd = system_builder.write(0.01, 0.1)
    result = Simulation.from_ssd(ssd).run(stop_time=0.1, outputs=["g1.y"], manipulators=[_OverrideAt()])
    assert result.ok, result.summary["error"]
    assert result.arrays["g1.y"].tolist() == [0.0, 0.0, 0.0, 0.0, 6.0, 6.0, 6.0, -3.0, -3.0, -3.0, -3.0]


@pytest.mark.slow
def test_recorded_columns_keep_the_model_description_order(tmp_path):
    # The master reorders its buffers by how often it moves them; results.csv must not change.
    sim = Simulation.from_ssd(SYSTEMS_DIR / "ideal" / "SystemStructure.ssd")
    result = sim.run(stop_time=0.01, out_dir=tmp_path)
    assert result.ok, result.summary["error"]
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    crane = sim.system.units["crane"]
    expected = [f"crane.{v.name}" for v in crane.variables.values() if v.causality == "output"
                and v.type_name == "Real"]
    got = [c for c in header if c.startswith("crane.") and c in expected]
    assert got == expected


@pytest.mark.slow
@pytest.mark.parametrize("interval", [0.003, 0.02])
def test_outputs_recorded_at_an_interval_are_those_recorded_every_step(interval):
    # Recorded outputs nothing else reads are fetched only before the rows that show them.
    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
    every = Simulation.from_ssd(ssd).run(stop_time=0.2)
    sparse = Simulation.from_ssd(ssd).run(stop_time=0.2, output_interval=interval)
    assert every.ok and sparse.ok
    stride = round(interval / 0.001)
    assert len(sparse.arrays["time"]) == len(every.arrays["time"][::stride])
    for name, values in sparse.arrays.items():
        assert np.array_equal(values, every.arrays[name][::stride]), name
