"""Every shipped scenario runs from the command line as a user runs it, passes its own
assertions (which encode the paper's findings), and leaves plots and a summary."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from orchestrator.scenario.scenario import Scenario

SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))


@pytest.fixture(scope="session")
def shipped_runs(tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """Each shipped scenario run once from the command line, kept for every test that reads it."""
    runs: dict[str, tuple[subprocess.CompletedProcess, Path]] = {}
    root = tmp_path_factory.mktemp("shipped")

    def run(path: Path) -> tuple[subprocess.CompletedProcess, dict, Path]:
        if path.stem not in runs:
            out = root / path.stem
            proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", str(out),
                                   "--quiet"], capture_output=True, text=True, cwd=REPO, timeout=900)
            runs[path.stem] = (proc, out)
        proc, out = runs[path.stem]
        return proc, json.loads((out / "summary.json").read_text()), out
    return run


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_runs_and_its_assertions_hold(shipped_runs, path):
    proc, summary, out = shipped_runs(path)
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


def test_winch_compensation_beats_crane_compensation_with_hydraulic_actuators(shipped_runs):
    """The paper's finding (section 4.1, Fig. 10(b)), on the full hydraulic model: the shipped
    pair ahc_winch_hydraulic / ahc_crane_hydraulic, same sea, same window.

    With ideal actuators the pair is a tie (ahc_winch / ahc_crane, efficiency 0.992 against
    0.993): both follow their demanded velocities exactly, and what is left is what the two
    share, the MRU's estimate and the 10 ms controller. With the hydraulics only the
    actuators differ between the pair: the crane's boom and jib cylinders (270 t of force,
    0.03 s spool lags, a finite oil column) against the winch's motor paying out line.
    """
    kpis = {}
    for mode in ("winch", "crane"):
        proc, summary, _ = shipped_runs(REPO / "scenarios" / f"ahc_{mode}_hydraulic.yaml")
        assert summary["status"] == "completed", summary.get("error")
        kpis[mode] = summary["kpis"]
    print(f"heave compensation with hydraulics: winch {kpis['winch']['heave_compensation_efficiency']:.4f} "
          f"({kpis['winch']['residual_heave_m']:.4f} m), crane {kpis['crane']['heave_compensation_efficiency']:.4f} "
          f"({kpis['crane']['residual_heave_m']:.4f} m)")
    assert kpis["winch"]["heave_compensation_efficiency"] > kpis["crane"]["heave_compensation_efficiency"] > 0.8
    # the residual heave says it more plainly: measured 0.031 m against 0.035 m
    assert kpis["winch"]["residual_heave_m"] < 0.95 * kpis["crane"]["residual_heave_m"]


def test_start_efforts_hold_the_crane_at_a_scenario_attitude_unless_given(tmp_path):
    import numpy as np

    from orchestrator.observers.recording import read_csv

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
