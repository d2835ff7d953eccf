"""The generated per-phase step code gives exactly what the plain Jacobi loop gives."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import oscillator_pair

import orchestrator.simulation as simulation
from orchestrator.master import JacobiAlgorithm
from orchestrator.shipped import SYSTEMS_DIR, available
from orchestrator.simulation import Simulation


def _run(ssd, stop: float, compiled: bool, monkeypatch, **options):
    monkeypatch.setattr(simulation, "JacobiAlgorithm",
                        lambda extrapolate=False: JacobiAlgorithm(extrapolate=extrapolate, compiled=compiled))
    result = Simulation.from_ssd(ssd, **options).run(stop_time=stop)
    assert result.ok, result.summary["error"]
    assert result.summary["algorithm"] == "jacobi"
    return result


@pytest.mark.parametrize("direct", [False, True])
def test_generated_phases_match_the_plain_loop_on_the_shipped_crane(monkeypatch, direct):
    if "ideal" not in available():
        pytest.skip("the ideal system's units are not in this checkout")
    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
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
