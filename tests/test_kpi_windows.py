"""KPI windows a run does not reach: those KPIs are 'not evaluated', their assertions skipped
and said so, and the exit code judges what was evaluated (issue 23, item 1)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
from conftest import REPO

from orchestrator.crane.kpis import evaluate_kpis, judge_assertions
from orchestrator.formats.expressions import compile_expression

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


def _run(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", *map(str, args), "--quiet"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)


def _arrays(stop: float) -> dict[str, np.ndarray]:
    t = np.arange(0.0, stop + 1e-9, 0.01)
    return {"time": t, "crane.load.z": 0.1 * np.sin(t), "crane.base.z": np.sin(t),
            "crane.sway.x": 0.01 * np.cos(t), "crane.sway.y": 0 * t, "crane.wire.tension": 98100.0 + 0 * t}


def test_a_kpi_whose_window_lies_beyond_the_stop_time_is_not_evaluated_with_the_reason():
    kpis, skipped = evaluate_kpis(_arrays(5.0), (26.0, 36.0), {}, 10000.0, 0.0, 5.0, 5.0)
    assert kpis == {}
    assert skipped["heave_compensation_efficiency"] == "window 26-36 s lies beyond the stop time 5 s"
    # the ideal system records no pressures: such a KPI is absent, not "not evaluated"
    assert "peak_pressure_bar" not in skipped and "pump_energy_kJ" not in skipped


def test_a_kpi_with_its_own_reached_window_is_evaluated_while_the_others_are_not():
    kpis, skipped = evaluate_kpis(_arrays(5.0), (26.0, 36.0), {"peak_sway_deg": (0.0, 2.0)}, 10000.0, 0.0, 5.0, 5.0)
    assert set(kpis) == {"peak_sway_deg"}
    # sway.x = 0.01 cos t peaks at t = 0 inside [0, 2]
    assert abs(kpis["peak_sway_deg"] - np.degrees(0.01)) < 1e-9
    assert "heave_compensation_efficiency" in skipped and "peak_sway_deg" not in skipped


def test_a_run_that_ends_early_is_named_as_the_end_of_the_run_not_the_stop_time():
    _, skipped = evaluate_kpis(_arrays(3.0), (4.0, None), {}, 10000.0, 0.0, 3.0, 60.0)
    assert skipped["residual_heave_m"] == "window from 4 s lies beyond the end of the run 3 s"


def test_a_reached_window_gives_the_same_kpis_as_before():
    arrays = _arrays(10.0)
    kpis, skipped = evaluate_kpis(arrays, (2.0, 8.0), {}, 10000.0, 0.0, 10.0, 10.0)
    assert skipped == {}
    mask = (arrays["time"] >= 2.0 - 1e-12) & (arrays["time"] <= 8.0 + 1e-12)
    expected = 1.0 - np.std(arrays["crane.load.z"][mask]) / np.std(arrays["crane.base.z"][mask])
    assert abs(kpis["heave_compensation_efficiency"] - expected) < 1e-12


def test_assertions_on_unevaluated_kpis_are_skipped_and_the_others_judged():
    sources = ["heave_compensation_efficiency > 0.9", "peak_sway_deg < 5", "peak_pressure_bar < 300"]
    judged = judge_assertions([(s, compile_expression(s)) for s in sources], {"peak_sway_deg": 7.0},
                              {"heave_compensation_efficiency": "window 26-36 s lies beyond the stop time 5 s"})
    assert judged[0]["passed"] is None and judged[0]["skipped"]
    assert "window 26-36 s lies beyond the stop time 5 s" in judged[0]["reason"]
    assert judged[1]["passed"] is False and judged[1]["values"] == {"peak_sway_deg": 7.0}
    assert judged[2]["passed"] is False and "no signal" in judged[2]["reason"]


def test_a_short_run_of_the_demo_scenario_skips_its_assertions_and_exits_0(tmp_path):
    proc = _run(REPO / "scenarios" / "demo.yaml", "--stop-time", "2", "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heave_compensation_efficiency" in proc.stdout
    assert "not evaluated (window 26-36 s lies beyond the stop time 2 s)" in proc.stdout
    assert "[skip] heave_compensation_efficiency > 0.9" in proc.stdout
    assert "[FAIL]" not in proc.stdout
    assert "3 assertion(s) skipped" in proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["kpis_not_evaluated"]["heave_compensation_efficiency"] == \
        "window 26-36 s lies beyond the stop time 2 s"
    assert all(a["passed"] is None and a["skipped"] for a in summary["assertions"])


def test_a_failed_evaluated_assertion_fails_a_short_run_beside_skipped_ones(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(textwrap.dedent(f"""
        system: {IDEAL}
        stop_time: 40
        kpis:
          window: [26, 36]
          windows: {{peak_sway_deg: [0, 1]}}
        assert:
          - heave_compensation_efficiency > 0.9
          - peak_sway_deg < -1
    """))
    proc = _run(path, "--stop-time", "1.5", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "[skip] heave_compensation_efficiency > 0.9" in proc.stdout
    assert "[FAIL] peak_sway_deg < -1" in proc.stdout
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [a["passed"] for a in summary["assertions"]] == [None, False]
