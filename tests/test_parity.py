"""A restructuring changes no result: ``results.csv`` of two shipped scenarios is byte-identical
with the code of the merge-base with ``main`` and with the working tree (benchmarks/parity_vs_rev.py;
docs/architecture.md, "Layers")."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import REPO

# Short runs keep the test lean; the figures (demo's first 10 s, recovery's first 5 s)
# come from running the script by hand: python benchmarks/parity_vs_rev.py REV
SCENARIOS = ("demo.yaml:2", "recovery.yaml:1")


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)


def _merge_base() -> str:
    if _git("rev-parse", "--is-inside-work-tree").returncode != 0:
        pytest.skip("no git history here (an unpacked source tree)")
    base = _git("merge-base", "HEAD", "main")
    if base.returncode != 0:
        pytest.skip("no branch main to compare with in this clone")
    return base.stdout.strip()


def test_results_are_byte_identical_with_the_merge_base_with_main():
    if os.environ.get("CRANESIM_RESULTS_CHANGE"):
        # a branch that changes the physics on purpose says so; its results are checked elsewhere
        pytest.skip(f"CRANESIM_RESULTS_CHANGE={os.environ['CRANESIM_RESULTS_CHANGE']}: results change by design")
    base = _merge_base()
    args = [sys.executable, str(REPO / "benchmarks" / "parity_vs_rev.py"), base]
    for scenario in SCENARIOS:
        args += ["--scenario", scenario]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=REPO, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(report["scenarios"]) == set(SCENARIOS)
    assert all(row["identical"] and row["rows"] > 0 for row in report["scenarios"].values())


def test_the_parity_script_names_the_first_line_that_differs():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from parity_vs_rev import first_difference
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    assert first_difference(b"t,x\n0,1\n", b"t,x\n0,1\n") is None
    assert first_difference(b"t,x\n0,1\n1,2\n", b"t,x\n0,1\n1,2.0000001\n") == \
        {"line": 3, "rev": "1,2", "tree": "1,2.0000001"}
    assert first_difference(b"t,x\n0,1\n", b"t,x\n0,1\n1,2\n")["line"] == 3
