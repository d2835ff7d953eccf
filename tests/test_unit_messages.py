"""The units' FMI log messages reach the user: warnings and errors on stderr and, with their
time, in summary.json (issue 23, items 3 and 10)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REPO

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


@pytest.mark.parametrize("mode", [[], ["--isolate"], ["--direct"]], ids=["fmu", "isolate", "direct"])
def test_a_start_angle_clipped_at_its_end_stop_is_a_warning_on_stderr_and_in_the_summary(tmp_path, mode):
    # 45 given in degrees where radians are expected: the crane clips it to the boom's end stop
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(IDEAL), "--stop-time", "0.05",
                           "--set", "crane.boom.angle0=45", "--out", str(out), "--quiet", *mode],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "crane warning at t=0 s: boom angle 45 rad is outside its end stops" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    clipped = [m for m in summary["unit_messages"] if "outside its end stops" in m["message"]]
    # one message, from the unit that wrote it (fmpy's logger proxy delivers every unit's
    # messages to one callback; the FMU's instance name says whose it is)
    assert [(m["instance"], m["status"], m["time"]) for m in clipped] == [("crane", "warning", 0.0)]
    assert summary["unit_message_counts"]["warning"] >= 1


def test_a_run_without_unit_warnings_has_an_empty_message_list(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(IDEAL), "--stop-time", "0.05",
                           "--out", str(out), "--quiet"], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "summary.json").read_text())["unit_messages"] == []
    assert " warning at t=" not in proc.stderr
