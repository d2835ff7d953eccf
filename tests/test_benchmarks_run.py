"""The performance benchmarks run on a clean checkout and report what the README says they do
(their figures are measured by running them, never asserted here)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.shipped import available

REPO = Path(__file__).resolve().parent.parent


def _last_json_line(args: list[str]) -> dict:
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_system_benchmark_reports_the_issue_figures_for_both_shipped_systems():
    if not {"ideal", "hydraulic"} <= set(available()):
        pytest.skip("a shipped system's units are not in this checkout")
    report = _last_json_line(["benchmarks/system.py", "--stop-time", "0.05"])
    for key in ("rtf_full", "rtf_ideal", "ratio_vs_libcosim", "overhead_share", "peak_rss_mb"):
        assert isinstance(report[key], float) and math.isfinite(report[key]) and report[key] > 0.0, key
    for system in ("hydraulic", "ideal"):
        entry = report[system]
        assert entry["rtf"] > 0.0 and entry["rtf_libcosim"] > 0.0 and entry["rtf_floor"] > 0.0
        assert 0.0 < entry["overhead_share"] < 1.0
        assert entry["direct_master_us_per_unit_step"] > 0.0
        assert entry["rtf_scenario"] > 0.0 and 0.0 < entry["scenario_overhead_share"] < 1.0
        assert abs(sum(entry["unit_shares"].values()) + entry["overhead_share"] - 1.0) < 0.01


def test_master_overhead_benchmark_reports_cost_per_unit_step_beside_libcosim():
    report = _last_json_line(["benchmarks/master_overhead.py", "--steps", "200", "--units", "1", "2"])
    for key in ("master_per_unit_step_us", "direct_master_cost_per_unit_step_us", "libcosim_per_unit_step_us",
                "fmpy_per_unit_step_us"):
        assert set(report[key]) == {"1", "2"}, key
        assert all(math.isfinite(v) for v in report[key].values()), key
    # a difference of two measured times (may come out at or below zero on a short noisy run)
    assert all(v > 0.0 for key in ("master_per_unit_step_us", "libcosim_per_unit_step_us")
               for v in report[key].values())
