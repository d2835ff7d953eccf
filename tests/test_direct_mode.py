"""The in-process fast path gives results identical to FMU mode."""

from __future__ import annotations

import numpy as np
from conftest import oscillator_pair

from orchestrator.scenario.simulation import Simulation


def test_direct_mode_matches_fmu_mode_exactly(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0, model_b="NativeOscillator")
    fmu = Simulation.from_ssd(ssd).run(stop_time=1.0)
    direct = Simulation.from_ssd(ssd, direct=True).run(stop_time=1.0)
    assert direct.ok, direct.summary["error"]
    assert direct.summary["direct_units"]
    for name in fmu.arrays:
        np.testing.assert_array_equal(fmu.arrays[name], direct.arrays[name], err_msg=name)


def test_direct_mode_keeps_direct_feedthrough_units_working(system_builder):
    gain = [("u", "input", None), ("y", "output", None)]
    system_builder.add("g1", "TestGain", 0.01, {"gain": 2.0, "bias": 1.0, "u": 0.5}, connectors=gain)
    system_builder.add("g2", "TestGain", 0.01, {"gain": 3.0}, connectors=gain)
    system_builder.connect("g1.y", "g2.u")
    ssd = system_builder.write(0.01, 0.05)
    fmu = Simulation.from_ssd(ssd).run(stop_time=0.05)
    direct = Simulation.from_ssd(ssd, direct=True).run(stop_time=0.05)
    np.testing.assert_array_equal(fmu.arrays["g2.y"], direct.arrays["g2.y"])
    assert direct.arrays["g2.y"][0] == 6.0


def test_direct_mode_reports_a_unit_failure_like_fmu_mode(system_builder):
    system_builder.add("f", "TestFaulty", 0.01, {"mode": 2, "fail_time": 0.2, "u": 0.0},
                       connectors=[("u", "input", None), ("y", "output", None)])
    ssd = system_builder.write(0.01, 1.0)
    result = Simulation.from_ssd(ssd, direct=True).run(stop_time=1.0)
    assert result.status == "failed" and result.summary["error"]["instance"] == "f"
    assert "exception on purpose" in result.summary["error"]["message"]
