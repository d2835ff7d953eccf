"""A run that fails or is interrupted keeps its results and says why in summary.json."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import REPO

FAULTY = [("u", "input", None), ("y", "output", None)]


def _faulty_system(builder, mode: int, fail_time: float = 0.5):
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    builder.add("f", "TestFaulty", 0.01, {"mode": mode, "fail_time": fail_time}, connectors=FAULTY)
    builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    return builder.write(0.01, 2.0)


def _csv_rows_complete(path, columns: int) -> np.ndarray:
    lines = path.read_text().splitlines()
    assert path.read_text().endswith("\n")
    assert all(len(line.split(",")) == columns for line in lines)
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("mode, message", [(1, "doStep returned discard"), (2, "doStep returned discard"),
                                           (3, "not finite"), (4, "not finite")])
def test_a_failing_unit_ends_the_run_with_results_and_reason(system_builder, mode, message):
    ssd = _faulty_system(system_builder, mode)
    out = system_builder.folder / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["error"]["instance"] == "f"
    assert message in summary["error"]["message"]
    assert summary["error"]["time"] == pytest.approx(0.5, abs=0.011)
    if mode in (3, 4):
        assert summary["error"]["variable"] == "y"
    if mode == 2:
        assert "exception on purpose" in summary["error"]["message"]
    data = _csv_rows_complete(out / "results.csv", 1 + 2 + 1 + 1)
    assert data[-1, 0] == pytest.approx(summary["last_recorded_time"])
    assert 0.45 <= data[-1, 0] <= 0.5


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "interrupted")])
def test_an_interrupted_run_keeps_complete_rows_and_says_so(system_builder, sig, status):
    from conftest import oscillator_pair

    ssd = oscillator_pair(system_builder, 0.001, 0.001, 0.001, 1e6)
    out = system_builder.folder / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out),
                             "--quiet"], cwd=REPO, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / "results.csv").exists() or (out / "results.csv").stat().st_size < 20000:
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status
    assert ("SIGINT" if sig == signal.SIGINT else "SIGTERM") in summary["error"]["message"]
    data = _csv_rows_complete(out / "results.csv", 1 + 2 * 3)
    assert data[-1, 0] == pytest.approx(summary["last_recorded_time"])


def test_a_dying_unit_process_ends_the_run_cleanly_when_isolated(system_builder):
    ssd = _faulty_system(system_builder, 5)
    out = system_builder.folder / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--isolate"],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 1, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"]["instance"] == "f"
    assert "process died" in summary["error"]["message"] and "17" in summary["error"]["message"]
    assert summary["error"]["time"] == pytest.approx(0.49, abs=0.011)
    data = _csv_rows_complete(out / "results.csv", 5)
    assert 0.45 <= data[-1, 0] <= 0.5


def test_isolated_units_give_the_same_trajectories_as_in_process(system_builder):
    from conftest import oscillator_pair

    from orchestrator.scenario.simulation import Simulation

    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 0.5)
    local = Simulation.from_ssd(ssd).run(stop_time=0.5)
    remote = Simulation.from_ssd(ssd, isolate=True).run(stop_time=0.5)
    assert remote.ok, remote.summary["error"]
    for name in ("a.x", "b.x", "a.v"):
        np.testing.assert_array_equal(local.arrays[name], remote.arrays[name])


class _BrokenManipulator:
    """A scenario part that fails half-way through the run."""

    def before_step(self, execution, step_index, time):
        if step_index == 50:
            raise RuntimeError("broken on purpose")


def test_an_unexpected_fault_ends_the_run_with_results_and_reason(system_builder):
    from conftest import oscillator_pair

    from orchestrator.scenario.simulation import Simulation

    ssd = oscillator_pair(system_builder, 0.001, 0.001, 0.001, 1.0)
    out = system_builder.folder / "out"
    result = Simulation.from_ssd(ssd).run(stop_time=1.0, out_dir=out, manipulators=[_BrokenManipulator()])
    assert result.status == "failed"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"]["message"] == "RuntimeError: broken on purpose"
    assert summary["error"]["time"] == pytest.approx(0.05)
    data = _csv_rows_complete(out / "results.csv", 1 + 2 * 3)
    assert data[-1, 0] == pytest.approx(0.05)
