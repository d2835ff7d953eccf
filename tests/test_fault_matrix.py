"""Every injected fault ends the run the same way in every mode (in-process, ``--direct``,
``--isolate``) and with every algorithm: exit 1, the unit and the reason in ``summary.json``,
no traceback, and ``results.csv`` holding whole rows up to the fault."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from orchestrator.formats.ssp import PowerBond

MASS = [("force", "input", "N"), ("velocity", "output", "m/s"), ("position", "output", "m")]
SPRING = [("velocity", "input", "m/s"), ("force", "output", "N"), ("elongation", "output", "m")]
FAULTY = [("u", "input", None), ("y", "output", None)]
FAIL_TIME = 0.5


def faulty_bonded_system(builder, mode: int, fail_time: float = FAIL_TIME):
    """A mass on a spring (one power bond, so that ECCO can run it) and a faulty unit fed by the
    mass position."""
    builder.add("mass", "TestMass", 0.01, {"mass": 1.0, "v0": 1.0}, connectors=MASS)
    builder.add("spring", "TestSpring", 0.01, {"stiffness": 4.0, "damping": 0.0}, connectors=SPRING)
    builder.add("f", "TestFaulty", 0.01, {"mode": mode, "fail_time": fail_time}, connectors=FAULTY)
    builder.connect("spring.force", "mass.force")
    builder.connect("mass.velocity", "spring.velocity")
    builder.connect("mass.position", "f.u")
    builder.bonds.append(PowerBond("spring_mass", ("spring", "force"), ("mass", "velocity")))
    return builder.write(0.01, 2.0)


def whole_rows(path, columns: int) -> np.ndarray:
    text = path.read_text()
    assert text.endswith("\n"), "the last line of results.csv is torn"
    assert all(len(line.split(",")) == columns for line in text.splitlines())
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


FAULTS = [(1, "doStep returned discard", None), (2, "exception on purpose", None),
          (3, "not finite", "y"), (4, "not finite", "y")]
MODES = {"in-process": [], "direct": ["--direct"], "isolate": ["--isolate"]}
ALGORITHMS = ["jacobi", "gauss-seidel", "ecco"]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("fault, message, variable", FAULTS, ids=["error", "exception", "nan", "inf"])
def test_an_injected_fault_fails_the_run_in_every_mode_and_algorithm(system_builder, fault, message, variable,
                                                                      mode, algorithm):
    ssd = faulty_bonded_system(system_builder, fault)
    out = system_builder.folder / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet",
                           "--algorithm", algorithm, *MODES[mode]],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert message in proc.stderr and "instance=f" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["error"]["instance"] == "f"
    assert message in summary["error"]["message"]
    if variable:
        assert summary["error"]["variable"] == variable
    # a fixed-step run meets the fault at the step that ends at fail_time; ECCO's macro step
    # may have grown, so its step ends at most one largest step (100 base steps) later
    late = 1.0 if algorithm == "ecco" else 0.011
    assert FAIL_TIME - 0.011 <= summary["error"]["time"] <= FAIL_TIME + late
    data = whole_rows(out / "results.csv", 1 + 5)
    assert data[-1, 0] == pytest.approx(summary["last_recorded_time"])
    assert data[-1, 0] < summary["error"]["time"] + 1e-9
    # no NaN or Inf reached the file: the faulty row is never recorded
    assert np.isfinite(data).all()
