"""Scale: a system of 10,000 components loads (dict lookups, not scans: linear, not quadratic)
with progress on stderr, and a sweep of 10^6 cases starts its first case without making all of
them. Times are measured in benchmarks/system_load.py and benchmarks/sweep_start.py; the
timeouts here are only generous guards against a hang."""

from __future__ import annotations

import shutil
import sys

from conftest import REPO
from test_hostile_corpus import cranesim


def _chain(folder, fmu, n: int):
    # the system the load benchmark measures (benchmarks/system_load.py), with the session's FMU
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from system_load import write_chain
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return write_chain(folder, n, fmu)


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


# ---------------------------------------------------------------------------- a sweep of 10^6 cases
def _million(folder, fmus):
    shutil.copy2(fmus["TestGain"], folder / "TestGain.fmu")
    from orchestrator.formats.ssp import Component, Connector, SystemStructure, write_ssd

    c = Component("g", "TestGain.fmu", step_size=0.01)
    c.connectors = [Connector("u", "input", "Real", None), Connector("y", "output", "Real", None)]
    write_ssd(SystemStructure("one", "one", [c], [], 0.0, 0.02, 0.01), folder / "SystemStructure.ssd")
    (folder / "scenario.yaml").write_text("system: SystemStructure.ssd\nstop_time: 0.02\n")
    path = folder / "sweep.yaml"
    path.write_text("scenario: scenario.yaml\naxes:\n  g.gain: {start: 0, stop: 1, num: 1000}\n"
                    "  g.u: {start: 0, stop: 1, num: 1000}\n")
    return path


def _peak_rss_mb(pid: int) -> float:
    from pathlib import Path

    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


def test_a_sweep_of_a_million_cases_starts_its_first_case_without_making_them_all(test_fmus, tmp_path):
    import json
    import subprocess
    import sys
    import time

    from test_hung_units import alive, children_of

    path = _million(tmp_path, test_fmus)
    out = tmp_path / "sw"
    started = time.time()
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out),
                             "--workers", "1", "--quiet"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        first = None
        while first is None:
            assert proc.poll() is None, proc.communicate()
            # made as they run: ~1.5 s measured (benchmarks/sweep_start.py), minutes when all were made first
            assert time.time() - started < 120, "no case finished"
            for summary in (out / "cases").glob("*/summary.json") if (out / "cases").exists() else ():
                try:
                    if json.loads(summary.read_text()).get("status") == "completed":
                        first = summary
                except ValueError:  # being written
                    pass
            time.sleep(0.1)
        # about 50 MB measured; making every case, task and future first took about a gigabyte
        assert _peak_rss_mb(proc.pid) < 300
        assert len(list((out / "cases").iterdir())) < 1000  # folders only for the cases sent out
        workers = children_of(proc.pid)
    finally:
        proc.kill()  # a Ctrl-C would write sweep.csv's million rows (37 s measured): not this test's subject
        proc.communicate(timeout=60)
    deadline = time.time() + 15
    while [p for p in workers if alive(p)] and time.time() < deadline:
        time.sleep(0.1)
    assert not [p for p in workers if alive(p)]


LAZY = ("import sys; sys.path.insert(0, sys.argv[1]); import orchestrator.sweeps.run as r; r.LAZY_FROM = 0; "
        "from orchestrator.cli.main import main; sys.exit(main(sys.argv[2:]))")


def test_a_sweep_made_as_it_runs_resumes_and_counts_pending_as_sweep_csv_does(system_builder):
    """The big sweeps' path, on a small sweep (LAZY_FROM lowered): interrupted, then resumed."""
    import csv
    import signal
    import subprocess
    import sys

    from test_sweep_hardening import _long_sweep, _wait_for_running_cases

    path = _long_sweep(system_builder, (1, 2, 3, 4, 5))
    out = system_builder.folder / "out"
    command = [sys.executable, "-c", LAZY, str(REPO), "sweep", str(path), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_running_cases(proc, out)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "made as they run" in stdout
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and [int(r["index"]) for r in rows] == list(range(5))
    pending = sum(r["status"] == "pending" for r in rows)
    interrupted = sum(r["status"] == "interrupted" for r in rows)
    assert pending >= 1 and interrupted >= 1 and pending + interrupted == 5
    assert f"with {pending} case(s) pending and {interrupted} interrupted (as in sweep.csv)" in stderr
    # a short sweep over the same folder completes; run again, every case is found finished
    (system_builder.folder / "scenario.yaml").write_text("system: SystemStructure.ssd\nstop_time: 0.01\n")
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    again = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "done: 5 completed (5 finished earlier)" in again.stdout
    with open(out / "sweep.csv", newline="") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["completed"] * 5


def test_a_lazy_case_list_gives_each_case_by_index_as_iteration_makes_it(tmp_path):
    import itertools

    import pytest

    from orchestrator.sweeps.spec import load_sweep

    (tmp_path / "s.yaml").write_text("system: x.ssd\nstop_time: 1\n")
    for combination, axes in (("grid", "  a.x: [1, 2, 3]\n  b.y: {start: 0, stop: 1, num: 4}\n  c.z: [true, false]\n"),
                              ("zip", "  a.x: [1, 2, 3]\n  b.y: [4, 5, 6]\n")):
        path = tmp_path / f"{combination}.yaml"
        path.write_text(f"scenario: s.yaml\ncombination: {combination}\naxes:\n{axes}"
                        "seeds: {parameter: ship.sea.seed, n: 2, first: 7}\n")
        spec = load_sweep(path)
        lazy = spec.lazy_cases()
        made = list(lazy)
        assert len(lazy) == len(made) == spec.case_count()
        assert [lazy[i] for i in range(len(lazy))] == made == spec.cases()
        assert lazy[-1] == made[-1] and lazy[1:4] == made[1:4]
        assert [c.index for c in made] == list(range(len(made)))
        with pytest.raises(IndexError):
            lazy[len(lazy)]
        # seeds innermost, the last axis fastest: the order of itertools.product
        points = [a.points for a in spec.axes]
        combos = list(itertools.product(*points)) if combination == "grid" else list(zip(*points, strict=True))
        assert [tuple(c.parameters[p] for a in spec.axes for p in a.parameters) for c in made[::2]] == \
            [tuple(v for point in combo for v in point) for combo in combos]
