"""The cranesim command line: run, inspect, validate, build; clear errors with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REPO, oscillator_pair


def cranesim(*args: str, cwd=REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=cwd)


def test_run_writes_results_and_summary_with_overrides(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0)
    out = system_builder.folder / "out"
    proc = cranesim("run", str(ssd), "--out", str(out), "--stop-time", "0.5", "--set", "a.mass=2.0",
                    "--set", "b.x0=0.25", "--output", "a.*", "--output", "b.x", "--output-interval", "0.01")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["end_time"] == pytest.approx(0.5)
    assert summary["parameters"]["a.mass"] == 2.0 and summary["parameters"]["b.x0"] == 0.25
    assert summary["units"]["b"]["steps"] == 250 and summary["units"]["b"]["step_size"] == 0.002
    assert summary["real_time_factor"] > 0 and summary["wall_time_s"] > 0
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header == ["time", "a.x", "a.v", "a.steps", "a.x_other", "b.x"]
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 51 and rows[0].split(",")[-1] == "0.25"


def test_run_ssp_package(system_builder, tmp_path):
    import zipfile

    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.3)
    package = tmp_path / "pair.ssp"
    with zipfile.ZipFile(package, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        zf.write(ssd.parent / "TestOscillator.fmu", "TestOscillator.fmu")
    proc = cranesim("run", str(package), "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["end_time"] == pytest.approx(0.3)


def test_inspect_lists_variables_with_causality_unit_and_start(test_fmus):
    proc = cranesim("inspect", str(test_fmus["TestOscillator"]))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if " stiffness " in x)
    assert "parameter" in line and "[N/m]" in line and line.endswith("start=1")


def test_inspect_and_validate_a_system(system_builder):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0)
    proc = cranesim("inspect", str(ssd))
    assert proc.returncode == 0 and "a.x -> b.x_other" in proc.stdout
    proc = cranesim("validate", str(ssd))
    assert proc.returncode == 0 and "valid" in proc.stdout


def test_validate_an_fmu(test_fmus):
    proc = cranesim("validate", str(test_fmus["TestGain"]))
    assert proc.returncode == 0 and proc.stdout.strip().endswith("valid")


def test_validate_refuses_a_broken_fmu(tmp_path, test_fmus):
    import zipfile

    bad = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(test_fmus["TestGain"]) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"<InitialUnknowns>", b"<InitialUnknowns><Unknown index=\"99\"/>")
            dst.writestr(item, data)
    proc = cranesim("validate", str(bad))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and proc.stderr


@pytest.mark.parametrize("args, message", [
    (["run", "missing.ssd"], "system file not found"),
    (["run", "README.md"], "is not a system or scenario file"),
    (["run", "SYSTEM", "--set", "a.mass"], "is not instance.variable=value"),
    (["run", "SYSTEM", "--set", "nobody.mass=1"], "does not name instance.variable"),
    (["run", "SYSTEM", "--set", "a.x=1"], "is a output and cannot be set"),
    (["run", "SYSTEM", "--set", "a.mass=heavy"], "does not fit Real variable"),
    (["run", "SYSTEM", "--stop-time", "-1"], "is not after the start time"),
    (["run", "SYSTEM", "--base-step", "0.0007"], "not an integer multiple of the base step"),
    (["run", "SYSTEM", "--stop-time", "abc"], "invalid float value"),
    (["inspect", "NoSuchUnit"], "no project unit named"),
    (["bondgraph", "NoSuchGraph"], "NoSuchGraph"),
])
def test_bad_command_lines_exit_2_with_one_clear_line(system_builder, args, message):
    ssd = oscillator_pair(system_builder, 0.001, 0.002, 0.001, 1.0)
    args = [str(ssd) if a == "SYSTEM" else a for a in args]
    proc = cranesim(*args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert message in proc.stderr
