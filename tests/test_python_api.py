"""The Python API a user gets: ``import cranesim``, one result type from Scenario.run and
Simulation.run, and a completion line whose times add up (issue 23, items 4-6)."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from orchestrator.observers.recording import read_csv
from orchestrator.scenario.scenario import Scenario
from orchestrator.scenario.simulation import RunResult, Simulation

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


def test_a_scenario_run_from_python_gives_arrays_kpis_assertions_summary_and_a_dataframe(tmp_path):
    result = Scenario.load(REPO / "scenarios" / "demo.yaml").run(tmp_path / "out", stop_time=2.0, plots=False)
    assert isinstance(result, RunResult) and result.ok
    on_disk = read_csv(tmp_path / "out" / "results.csv")
    assert set(result.arrays) == set(on_disk)
    np.testing.assert_array_equal(result.arrays["crane.load.z"], on_disk["crane.load.z"])
    assert result.summary["status"] == "completed" and result.summary["kpis"] == result.kpis
    # the demo's KPI window [26, 36] lies beyond 2 s: its assertions are skipped, none failed
    assert [a["passed"] for a in result.assertions] == [None, None, None]
    assert result.passed
    frame = result.to_pandas()
    assert frame.index.name == "time" and len(frame) == len(on_disk["time"])
    np.testing.assert_array_equal(frame["crane.wire.tension"].to_numpy(), on_disk["crane.wire.tension"])
    # the tuple form scenario runs used to return still unpacks
    same, kpis, assertions = result
    assert same is result and kpis == result.kpis and assertions == result.assertions


def test_a_system_run_kept_out_of_memory_reads_its_arrays_back_from_its_results_folder(tmp_path):
    result = Simulation.from_ssd(IDEAL).run(stop_time=0.3, out_dir=tmp_path, keep_in_memory=False)
    on_disk = read_csv(tmp_path / "results.csv")
    assert len(result.arrays["time"]) == len(on_disk["time"]) > 100
    np.testing.assert_array_equal(result.arrays["crane.load.z"], on_disk["crane.load.z"])


def test_a_system_runs_kpis_cover_the_whole_run():
    result = Simulation.from_ssd(IDEAL, parameters={"crane.load.mass": 12000.0}).run(stop_time=1.0)
    z, tension = result.arrays["crane.load.z"], result.arrays["crane.wire.tension"]
    assert result.kpis["residual_heave_m"] == pytest.approx(0.5 * (z.max() - z.min()), rel=1e-12)
    # the static load is the payload this run was given, not the FMU's default
    assert result.kpis["dynamic_amplification_factor"] == pytest.approx(tension.max() / (12000.0 * 9.81), rel=1e-12)
    assert result.assertions == [] and result.passed


def test_to_pandas_without_pandas_says_how_to_install_it(monkeypatch):
    import builtins

    from orchestrator.errors import InputError

    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("no pandas here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(InputError, match=r"cranesim\[pandas\]"):
        RunResult("completed", {}, None, {"time": np.zeros(2)}).to_pandas()


def test_import_cranesim_gives_the_api_in_a_fresh_process_outside_the_checkout(tmp_path):
    code = ("import cranesim, orchestrator.scenario.simulation as s, orchestrator.scenario.scenario as sc;"
            "import orchestrator.sweeps.sweep as sw;"
            "assert cranesim.Simulation is s.Simulation and cranesim.Scenario is sc.Scenario;"
            "assert cranesim.run_sweep is sw.run_sweep and cranesim.RunResult is s.RunResult;"
            "assert callable(cranesim.load_system) and cranesim.SweepReport.__name__ == 'SweepReport';"
            "assert set(cranesim.__all__) <= set(dir(cranesim));"
            "print(cranesim.__version__)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    from orchestrator import __version__

    assert proc.stdout.strip() == __version__


def test_the_completion_line_names_the_stepping_run_and_command_times_which_add_up(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(IDEAL), "--stop-time", "0.5",
                           "--out", str(tmp_path / "out"), "--quiet"], capture_output=True, text=True, cwd=REPO,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("completed:"))
    m = re.match(r"completed: 0\.5 s simulated; stepping ([\d.]+) s wall \(real-time factor ([\d.]+)\); "
                 r"run ([\d.]+) s wall with start-up; command ([\d.]+) s wall; results in ", line)
    assert m, line
    stepping, rtf, run, command = map(float, m.groups())
    assert stepping <= run + 0.01 and run <= command + 0.05  # rounded to 0.01 s and 0.1 s in the line
    # the factor is the stepping loop's: simulated time over the stepping time
    import json

    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["real_time_factor"] == pytest.approx(0.5 / summary["loop_wall_time_s"], rel=1e-9)
    assert (rtf, stepping, run) == (round(summary["real_time_factor"], 1), round(summary["loop_wall_time_s"], 2),
                                    round(summary["wall_time_s"], 2))
