"""The master against analytic solutions: multi-rate stepping, convergence order, hold vs
extrapolation, initialization propagation, Gauss-Seidel ordering, native FMUs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import analytic_pair, oscillator_pair

from orchestrator.scenario.simulation import Simulation


def _final_error(builder_factory, h: float, algorithm: str = "jacobi", extrapolate: bool = False,
                 stop: float = 5.0) -> float:
    builder = builder_factory()
    ssd = oscillator_pair(builder, h, h, h, stop)
    result = Simulation.from_ssd(ssd, algorithm=algorithm, extrapolate=extrapolate).run(stop_time=stop)
    assert result.ok, result.summary["error"]
    exact = analytic_pair(result.arrays["time"])
    got = np.column_stack([result.arrays["a.x"], result.arrays["b.x"]])
    return float(np.max(np.abs(got - exact)))


@pytest.fixture
def builders(tmp_path, test_fmus):
    from conftest import SystemBuilder

    counter = iter(range(1000))

    def make():
        folder = tmp_path / f"s{next(counter)}"
        folder.mkdir()
        return SystemBuilder(folder, test_fmus)

    return make


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_coupling_error_halves_when_the_step_halves(builders, algorithm):
    errors = [_final_error(builders, h, algorithm) for h in (0.02, 0.01, 0.005)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    # First order: the ratio tends to 2; 1.8..2.2 leaves room for the second-order remainder at h = 0.02.
    assert all(1.8 < r < 2.2 for r in ratios), (errors, ratios)


def test_gauss_seidel_is_more_accurate_than_jacobi_at_the_same_step(builders):
    assert _final_error(builders, 0.01, "gauss-seidel") < _final_error(builders, 0.01, "jacobi")


def test_linear_extrapolation_beats_zero_order_hold(builders):
    hold = _final_error(builders, 0.01, "jacobi")
    extrapolated = _final_error(builders, 0.01, "jacobi", extrapolate=True)
    # Extrapolating to the step midpoint cancels the first-order coupling term.
    assert extrapolated < 0.2 * hold, (hold, extrapolated)


def test_multi_rate_units_step_at_their_own_rates_and_track_the_analytic_solution(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.004, 0.001, 2.0)
    result = Simulation.from_ssd(ssd).run(stop_time=2.0)
    assert result.ok
    units = result.summary["units"]
    assert units["a"]["steps"] == 2000 and units["b"]["steps"] == 500
    exact = analytic_pair(result.arrays["time"])
    # Coupling error of Jacobi with a 4 ms hold on b: O(h) ~ 1e-2 relative to the unit amplitude.
    assert np.max(np.abs(result.arrays["a.x"] - exact[:, 0])) < 1e-2
    assert np.max(np.abs(result.arrays["b.x"] - exact[:, 1])) < 1e-2


def test_a_slow_unit_holds_its_output_between_its_steps(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.004, 0.001, 0.1)
    result = Simulation.from_ssd(ssd).run(stop_time=0.1, outputs=["a.x_other", "b.x"])
    b_seen_by_a = result.arrays["a.x_other"]
    # a's input changes only when b completes a step (every 4th base step).
    changes = np.nonzero(np.diff(b_seen_by_a))[0] + 1
    assert len(changes) > 5 and np.all(changes % 4 == 0)


def test_native_c_fmu_runs_beside_a_pythonfmu_unit(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.001, 0.001, 2.0, model_b="NativeOscillator")
    result = Simulation.from_ssd(ssd).run(stop_time=2.0)
    assert result.ok, result.summary["error"]
    exact = analytic_pair(result.arrays["time"])
    assert np.max(np.abs(result.arrays["b.x"] - exact[:, 1])) < 2e-3
    assert result.arrays["b.steps"][-1] == 2000


def test_initialization_settles_a_feedthrough_chain(system_builder):
    gain = [("u", "input", None), ("y", "output", None)]
    system_builder.add("g1", "TestGain", 0.01, {"gain": 2.0, "bias": 1.0, "u": 0.0}, connectors=gain)
    system_builder.add("g2", "TestGain", 0.01, {"gain": 3.0}, connectors=gain)
    system_builder.add("g3", "TestGain", 0.01, {"gain": 0.5}, connectors=gain)
    system_builder.connect("g1.y", "g2.u")
    system_builder.connect("g2.y", "g3.u")
    ssd = system_builder.write(0.01, 0.05)
    result = Simulation.from_ssd(ssd).run(stop_time=0.05)
    init = result.summary["initialization"]
    assert init["converged"] and init["iterations"] <= 4
    # At t=0 the chain is consistent: g3.y = 0.5 * 3 * (2 * 0 + 1).
    assert result.arrays["g3.y"][0] == pytest.approx(1.5)


def test_initialization_reports_a_diverging_algebraic_loop(system_builder):
    gain = [("u", "input", None), ("y", "output", None)]
    system_builder.add("g1", "TestGain", 0.01, {"gain": 2.0, "bias": 1.0}, connectors=gain)
    system_builder.add("g2", "TestGain", 0.01, {"gain": 3.0}, connectors=gain)
    system_builder.connect("g1.y", "g2.u")
    system_builder.connect("g2.y", "g1.u")
    ssd = system_builder.write(0.01, 0.02)
    result = Simulation.from_ssd(ssd).run(stop_time=0.02)
    init = result.summary["initialization"]
    assert not init["converged"]
    assert any("did not converge" in w for w in result.summary["warnings"])


def test_gauss_seidel_steps_units_in_dependency_order(system_builder):
    gain = [("u", "input", None), ("y", "output", None)]
    # Declared out of order: g2 depends on g1.
    system_builder.add("g2", "TestGain", 0.01, {"gain": 3.0}, connectors=gain)
    system_builder.add("g1", "TestGain", 0.01, {"gain": 1.0}, connectors=[("u", "input", None),
                                                                            ("y", "output", None)])
    system_builder.connect("g1.y", "g2.u")
    ssd = system_builder.write(0.01, 0.03)
    sim = Simulation.from_ssd(ssd, algorithm="gauss-seidel", parameters={"g1.u": 2.0})
    result = sim.run(stop_time=0.03)
    assert result.ok
    assert result.arrays["g2.y"][-1] == pytest.approx(6.0)
