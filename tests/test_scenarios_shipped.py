"""Every shipped scenario runs from the command line as a user runs it, passes its own
assertions (which encode the paper's findings), and leaves plots and a summary."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from orchestrator.scenario import Scenario
from orchestrator.shipped import available

SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))


def _runnable(path: Path) -> bool:
    return Scenario.load(path).system.parent.name in available()


@pytest.mark.parametrize("path", [p for p in SCENARIOS if _runnable(p)], ids=lambda p: p.stem)
def test_shipped_scenario_runs_and_its_assertions_hold(tmp_path, path):
    out = tmp_path / path.stem
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    summary = json.loads((out / "summary.json").read_text())
    failed = [a for a in summary.get("assertions", []) if not a["passed"]]
    assert proc.returncode == 0, (proc.stdout, proc.stderr, failed)
    assert summary["status"] == "completed" and summary["assertions"] and not failed
    assert {"positions.png", "sway.png", "tension.png", "forces.png"} <= set(summary["plots"])
    for name in summary["plots"]:
        assert (out / name).stat().st_size > 10_000


def test_demo_is_the_readme_main_job_and_runs_in_under_a_minute():
    readme = (REPO / "README.md").read_text()
    assert "cranesim run scenarios/demo.yaml" in readme
    assert Scenario.load(REPO / "scenarios" / "demo.yaml").stop_time <= 60


def test_winch_compensation_beats_crane_compensation_with_hydraulic_actuators(tmp_path):
    """The paper's finding (section 4.1), on the full hydraulic model."""
    from orchestrator.kpis import compute_kpis
    from orchestrator.shipped import SYSTEMS_DIR
    from orchestrator.simulation import Simulation

    efficiency = {}
    for mode in (1, 2):
        parameters = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0,
                      "ship.ramp_time": 5.0, "control.mode.ahc": mode}
        result = Simulation.from_ssd(SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd", parameters).run(
            stop_time=30.0, outputs=["crane.load.z", "crane.base.z"])
        assert result.ok, result.summary["error"]
        efficiency[mode] = compute_kpis(result.arrays, (10.0, 30.0))["heave_compensation_efficiency"]
    print(f"heave compensation efficiency with hydraulics: crane {efficiency[1]:.4f}, winch {efficiency[2]:.4f}")
    assert efficiency[2] > efficiency[1] > 0.8


def test_start_efforts_hold_the_crane_at_a_scenario_attitude_unless_given(tmp_path):
    import numpy as np

    from orchestrator.recording import read_csv

    body = ("system: {system}\nstop_time: 2\nparameters:\n  ship.heave.amplitude: 0.0\n"
            "  crane.boom.angle0: 0.5\n  crane.jib.angle0: -0.8\n  actuators.wire.length0: 6.0\n{extra}")
    drift = {}
    for case, extra in (("computed", ""), ("given", "  actuators.boom_cyl.force0: 0.0\n")):
        path = tmp_path / f"{case}.yaml"
        path.write_text(body.format(system=REPO / "scenarios/systems/ideal/SystemStructure.ssd", extra=extra))
        Scenario.load(path).run(tmp_path / case, plots=False)
        boom = read_csv(tmp_path / case / "results.csv")["crane.boom.angle"]
        drift[case] = float(np.ptp(boom))
    # Computed by virtual work (the payload hanging, 6 m below the tip), the start efforts hold
    # the boom still to 1e-10 rad; a zero start force lets it sag a millirad before the PI
    # loops catch it.
    assert drift["computed"] < 1e-6 and drift["given"] > 1e-4, drift
