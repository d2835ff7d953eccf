"""Scale: a system of 10,000 components loads (dict lookups, not scans: linear, not quadratic)
with progress on stderr, and a sweep of 10^6 cases starts its first case without making all of
them. Times are measured in benchmarks/system_load.py and benchmarks/sweep_start.py; the
timeouts here are only generous guards against a hang."""

from __future__ import annotations

import shutil

from conftest import REPO
from test_hostile_corpus import cranesim


def _chain(folder, fmu, n: int):
    from orchestrator.ssp import (
        Component,
        Connection,
        Connector,
        Parameter,
        ParameterBinding,
        ParameterSet,
        SystemStructure,
        write_ssd,
    )

    shutil.copy2(fmu, folder / "TestGain.fmu")
    comps, conns = [], []
    for i in range(n):
        c = Component(f"g{i}", "TestGain.fmu", step_size=0.01)
        c.connectors = [Connector("u", "input", "Real", None), Connector("y", "output", "Real", None)]
        c.bindings = [ParameterBinding(ParameterSet(f"g{i}_p", [Parameter("gain", "Real", 1.0)]))]
        comps.append(c)
        if i:
            conns.append(Connection(f"g{i - 1}", "y", f"g{i}", "u"))
    path = folder / "SystemStructure.ssd"
    write_ssd(SystemStructure("chain", "chain", comps, conns, 0.0, 0.02, 0.01), path)
    return path


def test_a_system_of_ten_thousand_components_loads_with_progress_on_stderr(test_fmus, tmp_path):
    ssd = _chain(tmp_path, test_fmus["TestGain"], 10_000)
    proc = cranesim("validate", ssd, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"{ssd}: valid (10000 units, 9999 connections)" in proc.stdout
    assert f"cranesim: loading {ssd}: 10000 of 10000" in proc.stderr


def test_a_small_system_loads_without_progress_lines(test_fmus, tmp_path):
    ssd = _chain(tmp_path, test_fmus["TestGain"], 20)
    proc = cranesim("run", ssd, "--out", tmp_path / "out", "--quiet", cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert "instantiating units" not in proc.stderr and "loading" not in proc.stderr
