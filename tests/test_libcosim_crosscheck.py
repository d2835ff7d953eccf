"""The same SSD through libcosim (libcosimpy, from_ssp_file) and through our master in
Jacobi mode gives the same trajectories (1e-9 relative to each signal's range), compared at
every base step: libcosim read by a last-value observer after each one, cranesim's rows
holding each unit's last completed values (a slower unit's between its steps too)."""

from __future__ import annotations

import pytest
from conftest import oscillator_pair

from orchestrator.formats.ssp import Parameter, ParameterSet, write_ssv
from orchestrator.scenario.simulation import Simulation
from orchestrator.verify.libcosim_runner import compare_with_libcosim, run_libcosim


def _agree(ssd, stop):
    sim = Simulation.from_ssd(ssd)
    ours = sim.run(stop_time=stop).arrays
    theirs = run_libcosim(ssd, stop, every_step=True)
    steps = round(stop / sim.system.base_step)
    assert all(len(v) == steps for k, v in theirs.items() if not k.startswith("__") and not k.endswith("__time"))
    worst = compare_with_libcosim(ours, theirs)
    assert worst, "no variable compared"
    return worst


def test_multi_rate_pythonfmu_system_matches_libcosim(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.003, 0.001, 3.0)
    worst = _agree(ssd, 3.0)
    assert max(worst.values()) < 1e-9, worst


def test_native_and_pythonfmu_mix_with_transformation_and_ssv_matches_libcosim(system_builder):
    write_ssv(ParameterSet("b", [Parameter("x0", "Real", 0.3), Parameter("mass", "Real", 0.7),
                                 Parameter("coupling_stiffness", "Real", 0.4)]), system_builder.folder / "b.ssv")
    system_builder.add("a", "TestOscillator", 0.002, {"x0": 1.0, "coupling_stiffness": 0.4})
    system_builder.add("b", "NativeOscillator", 0.001, ssv="b.ssv")
    system_builder.connect("a.x", "b.x_other", factor=0.8, offset=0.05)
    system_builder.connect("b.x", "a.x_other")
    ssd = system_builder.write(0.001, 2.0)
    worst = _agree(ssd, 2.0)
    assert set(worst) >= {"a.x", "b.x", "a.v", "b.v"}
    assert max(worst.values()) < 1e-9, worst


@pytest.mark.parametrize("steps", [(0.002, 0.001), (0.004, 0.006)])
def test_uneven_rates_transfer_at_common_multiples_like_libcosim(system_builder, steps):
    ssd = oscillator_pair(system_builder, steps[0], steps[1], 0.002 if steps[0] == 0.004 else 0.001, 2.4)
    worst = _agree(ssd, 2.4)
    assert max(worst.values()) < 1e-9, worst
