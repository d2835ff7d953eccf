"""The performance benchmarks run on a clean checkout and report what the README says they do
(their figures are measured by running them, never asserted here)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _last_json_line(args: list[str]) -> dict:
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_system_benchmark_reports_the_issue_figures_for_both_shipped_systems():
    report = _last_json_line(["benchmarks/system.py", "--stop-time", "0.05", "--scenario-time", "0.05"])
    for key in ("rtf_full", "rtf_ideal", "ratio_vs_libcosim", "overhead_share", "peak_rss_mb",
                "rtf_recovery", "rtf_recovery_direct"):
        assert isinstance(report[key], float) and math.isfinite(report[key]) and report[key] > 0.0, key
    for system in ("hydraulic", "ideal"):
        entry = report[system]
        assert entry["rtf"] > 0.0 and entry["rtf_libcosim"] > 0.0 and entry["rtf_floor"] > 0.0
        assert 0.0 < entry["overhead_share"] < 1.0
        assert entry["direct_master_us_per_unit_step"] > 0.0
        assert entry["rtf_scenario"] > 0.0 and 0.0 < entry["scenario_overhead_share"] < 1.0
        assert abs(sum(entry["unit_shares"].values()) + entry["overhead_share"] - 1.0) < 0.01
    # without --baseline there is nothing to be faster than
    assert report["speedup_recovery_vs_baseline"] is None and report["speedup_recovery_direct_vs_baseline"] is None


def _git_head() -> str | None:
    proc = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else None


def _worktrees() -> set[str]:
    proc = subprocess.run(["git", "-C", str(REPO), "worktree", "list", "--porcelain"], capture_output=True,
                          text=True, check=True)
    return {line.split(" ", 1)[1] for line in proc.stdout.splitlines() if line.startswith("worktree ")}


def test_system_benchmark_against_a_baseline_commit_reports_each_scenario_speedup_and_removes_its_worktree():
    head = _git_head()
    if head is None:
        pytest.skip("not a git checkout")
    before = _worktrees()
    report = _last_json_line(["benchmarks/system.py", "--systems", "hydraulic", "--stop-time", "0.02",
                              "--scenario-time", "0.05", "--baseline", "HEAD"])
    rows = report["scenario_rows"]
    assert rows["baseline"] == head
    for scenario in ("recovery", "hydraulic_lift"):
        for mode in ("fmu", "direct"):
            row = rows[f"{scenario}_{mode}"]
            assert row["rtf"] > 0.0 and row["rtf_baseline"] > 0.0
            # a ratio of two measured wall times: the same code on both sides, so it is finite and
            # positive, but its value is noise on a 50 ms run
            assert 0.0 < row["speedup"] < math.inf and 0.0 < row["speedup_vs_baseline_fmu"] < math.inf
    assert report["speedup_recovery_vs_baseline"] == rows["recovery_fmu"]["speedup_vs_baseline_fmu"]
    assert report["speedup_recovery_direct_vs_baseline"] == rows["recovery_direct"]["speedup_vs_baseline_fmu"]
    assert report["rtf_recovery"] == rows["recovery_fmu"]["rtf"]
    for unit in ("hydraulics", "winch"):
        figure = rows["compute_off_critical_path"][unit]
        assert figure["floor_us"] > 0.0 and figure["kernel_us"] > 0.0 and figure["ratio"] > 0.0
        assert report["compute_off_critical_path"][unit] == figure["ratio"]
    assert _worktrees() == before


def test_unit_calls_benchmark_reports_each_units_fmi_cost_beside_the_pythonfmu_floor():
    report = _last_json_line(["benchmarks/unit_calls.py", "--systems", "ideal", "--stop-time", "0.05",
                              "--repeat", "1", "--steps", "200"])
    units = report["ideal"]
    assert set(units) == {"ship", "crane", "actuators", "control"}
    for entry in units.values():
        assert entry["fmu_us"] > 0.0 and entry["direct_us"] > 0.0
        assert entry["floor_us"] > 0.0 and entry["pythonfmu_floor_us"] > 0.0
        assert len(entry["floor_split_us"]) == 3 and len(entry["pythonfmu_floor_split_us"]) == 3
    # the counts the floor is built with are the system's connections (the crane moves 24 inputs: the
    # six deck motions with their rates and accelerations, three efforts, the wire and the wave)
    assert units["crane"]["inputs"] == 24


def test_master_overhead_benchmark_reports_cost_per_unit_step_beside_libcosim():
    report = _last_json_line(["benchmarks/master_overhead.py", "--steps", "200", "--units", "1", "2"])
    for key in ("master_per_unit_step_us", "direct_master_cost_per_unit_step_us", "libcosim_per_unit_step_us",
                "fmpy_per_unit_step_us"):
        assert set(report[key]) == {"1", "2"}, key
        assert all(math.isfinite(v) for v in report[key].values()), key
    # a difference of two measured times (may come out at or below zero on a short noisy run)
    assert all(v > 0.0 for key in ("master_per_unit_step_us", "libcosim_per_unit_step_us")
               for v in report[key].values())


def test_native_fmu_benchmark_reports_each_hydraulic_unit_beside_the_pythonfmu_kernels():
    from units.bondgraph.native import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler: a native FMU is compiled at export")
    report = _last_json_line(["benchmarks/native_fmu.py", "--steps", "50", "--repeat", "1", "--scenario-time", "0.05",
                              "--baseline", ""])
    for table in ("fmpy_us", "master_us"):
        for unit in ("CraneHydraulics", "WinchHydraulics"):
            row = report[table][unit]
            assert set(row) == {"native", "pythonfmu-c", "pythonfmu-python"}
            assert all(math.isfinite(v) and v > 0 for v in row.values())
    assert report["rtf_recovery"]["native"] > 0 and report["speedup_native_vs_baseline"] is None


def test_system_load_benchmark_reports_each_phase_for_each_size():
    report = _last_json_line(["benchmarks/system_load.py", "--sizes", "5", "20", "--json"])
    assert set(report) == {"5", "20"}
    for row in report.values():
        assert set(row) == {"load_s", "instantiate_s", "initialize_s", "first_step_s"}
        assert all(v > 0 for v in row.values())


def test_sweep_start_benchmark_reports_time_and_memory_to_the_first_case():
    report = _last_json_line(["benchmarks/sweep_start.py", "--sizes", "4", "16", "--json"])
    assert [row["cases"] for row in report] == [4, 16]
    for row in report:
        assert row["first_case_s"] > 0 and row["peak_rss_mb"] > 10 and row["exit_code"] in (0, 130)
