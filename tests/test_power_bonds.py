"""Power bonds: declared in the SSD, checked at load, energy residual per bond recorded, and
the ECCO adaptive master keeping the residual small with fewer steps than a fixed step."""

from __future__ import annotations

import pytest

from orchestrator.errors import InputError
from orchestrator.formats.ssp import PowerBond, read_ssd
from orchestrator.scenario.simulation import Simulation

MASS = [("force", "input", "N"), ("velocity", "output", "m/s"), ("position", "output", "m")]
SPRING = [("velocity", "input", "m/s"), ("force", "output", "N"), ("elongation", "output", "m")]


def mass_spring(builder, h: float, stop: float, damping: float = 0.0, bond=("spring", "force", "mass", "velocity")):
    builder.components.clear()
    builder.connections.clear()
    builder.bonds.clear()
    builder.add("mass", "TestMass", h, {"mass": 1.0, "v0": 1.0}, connectors=MASS)
    builder.add("spring", "TestSpring", h, {"stiffness": 4.0, "damping": damping}, connectors=SPRING)
    builder.connect("spring.force", "mass.force")
    builder.connect("mass.velocity", "spring.velocity")
    builder.bonds.append(PowerBond("spring_mass", (bond[0], bond[1]), (bond[2], bond[3])))
    return builder.write(h, stop)


def test_power_bonds_round_trip_through_the_ssd(system_builder):
    ssd = mass_spring(system_builder, 0.01, 1.0)
    (bond,) = read_ssd(ssd).power_bonds
    assert bond.name == "spring_mass" and bond.effort_from == ("spring", "force")
    (resolved,) = Simulation.from_ssd(ssd).system.bonds
    assert (resolved.flow_input, resolved.effort_input) == ("velocity", "force")


def test_bond_with_effort_and_flow_from_the_same_direction_is_refused(system_builder):
    ssd = mass_spring(system_builder, 0.01, 1.0, bond=("spring", "force", "spring", "elongation"))
    with pytest.raises(InputError, match="joins spring to itself"):
        Simulation.from_ssd(ssd)


def test_bond_whose_product_is_not_a_power_is_refused(system_builder):
    ssd = mass_spring(system_builder, 0.01, 1.0, bond=("mass", "position", "spring", "force"))
    with pytest.raises(InputError, match="must feed"):
        Simulation.from_ssd(ssd)


def _residual(builder, h: float, stop: float = 10.0, **kw) -> tuple[float, dict]:
    ssd = mass_spring(builder, h, stop, **kw)
    result = Simulation.from_ssd(ssd).run(stop_time=stop)
    assert result.ok, result.summary["error"]
    return result.summary["worst_bond_energy_residual_J"], result.summary


def test_energy_residual_shrinks_at_first_order_with_the_step(system_builder):
    residuals = [_residual(system_builder, h)[0] for h in (0.01, 0.005, 0.0025)]
    ratios = [residuals[0] / residuals[1], residuals[1] / residuals[2]]
    # Sample-and-hold delays each signal by one step: the residual is O(h) over a fixed time
    # (ratio 2 per halving; the O(h^2) remainder still shows at w*h = 0.02).
    assert all(1.8 < r < 2.3 for r in ratios), (residuals, ratios)
    _, summary = _residual(system_builder, 0.001)
    bond = summary["power_bonds"]["spring_mass"]
    # Half a joule of kinetic energy goes back and forth: at 1 ms the residual is a few percent of it.
    assert bond["max_abs_energy_residual_J"] < 0.05 and abs(bond["energy_transferred_J"]) < 1.0


def test_ecco_meets_the_residual_of_a_fine_fixed_step_with_fewer_steps(system_builder):
    stop = 20.0
    ssd = mass_spring(system_builder, 0.001, stop, damping=0.8)
    ecco = Simulation.from_ssd(ssd, algorithm="ecco",
                               ecco={"initial_step": 0.001, "min_step": 0.001, "max_step": 0.2,
                                     "abs_tolerance": 1e-5, "rel_tolerance": 1e-5}).run(stop_time=stop)
    assert ecco.ok, ecco.summary["error"]
    ecco_steps = ecco.summary["macro_steps"]["count"]
    ecco_residual = ecco.summary["worst_bond_energy_residual_J"]
    fixed = {}
    for h in (0.01, 0.005, 0.004, 0.002, 0.001):
        residual, summary = _residual(system_builder, h, stop, damping=0.8)
        fixed[h] = (residual, summary["units"]["mass"]["steps"])
    needed = min(steps for residual, steps in fixed.values() if residual <= ecco_residual)
    print(f"ECCO: {ecco_steps} steps, residual {ecco_residual:.3g} J; fixed: {fixed}")
    assert ecco_steps < needed, (ecco_steps, ecco_residual, fixed)
    assert ecco.summary["macro_steps"]["max"] > 10 * ecco.summary["macro_steps"]["min"]


@pytest.mark.slow
def test_crane_system_reports_the_worst_bond_and_ecco_keeps_every_step_within_tolerance():
    from orchestrator.crane.shipped import SYSTEMS_DIR

    ssd = SYSTEMS_DIR / "ideal" / "SystemStructure.ssd"
    parameters = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0, "control.mode.ahc": 2}
    stop = 6.0
    fixed = Simulation.from_ssd(ssd, parameters).run(stop_time=stop)
    assert set(fixed.summary["power_bonds"]) == {"slew", "boom_cyl", "jib_cyl", "wire"}
    worst_fixed = fixed.summary["worst_bond_energy_residual_J"]
    assert worst_fixed == max(b["max_abs_energy_residual_J"] for b in fixed.summary["power_bonds"].values())
    limits = {"initial_step": 0.001, "min_step": 0.0002, "max_step": 0.01, "abs_tolerance": 1e-3,
              "rel_tolerance": 1e-3}
    plain = Simulation.from_ssd(ssd, parameters, algorithm="ecco", ecco=limits).run(stop_time=stop)
    rollback = Simulation.from_ssd(ssd, parameters, algorithm="ecco",
                                   ecco={**limits, "rollback": True}).run(stop_time=stop)
    assert plain.ok and rollback.ok, (plain.summary["error"], rollback.summary["error"])
    print(f"crane: fixed 1 ms worst bond {worst_fixed:.3g} J; "
          f"ECCO {plain.summary['worst_bond_energy_residual_J']:.3g} J {plain.summary['macro_steps']}; "
          f"with rollback {rollback.summary['worst_bond_energy_residual_J']:.3g} J {rollback.summary['macro_steps']}")
    # Non-iterative ECCO misses the tolerance on some steps (it only adapts the next one);
    # with rollback every step above the minimum step is retaken until it meets it.
    assert plain.summary["macro_steps"]["over_tolerance_above_min_step"] > 0
    assert rollback.summary["macro_steps"]["over_tolerance_above_min_step"] == 0
    assert rollback.summary["macro_steps"]["rejected"] > 0
    worst_plain = plain.summary["worst_bond_energy_residual_J"]
    assert rollback.summary["worst_bond_energy_residual_J"] < worst_plain < worst_fixed
