"""Running sweeps: a folder and a sweep.csv row per case, the same KPIs on the process pool and on
Dask, failing and dying cases recorded while the rest go on, resume, interrupts, the operability
table from real KPIs.

The KPIs come from TestHeave (tests/sweep_data), a test unit whose signals carry the names the
KPIs look for (ship.base.z, ship.load.z, ship.wire.tension, ship.load.mass).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO, SystemBuilder
from sweep_data.systems import faulty_system, heave_system, write

from orchestrator.sweeps.operability import criteria_met, read_sweep_csv
from orchestrator.sweeps.spec import load_sweep
from orchestrator.sweeps.sweep import make_backend, run_sweep

HEAVE_SWEEP = """
name: window
scenario: scenario.yaml
axes:
  ship.sea.Hs: [1, 3]
  ship.sea.Tp: [5, 11]
  ship.ahc: [0, 1]
seeds: 2
criteria: ["residual_heave_m < 0.25", "dynamic_amplification_factor < 1.3"]
operability: {x: ship.sea.Tp, y: ship.sea.Hs, compare: ship.ahc, labels: {0: without AHC, 1: with AHC}}
"""


def _quiet(_: str) -> None:
    pass


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def heave_sweep(tmp_path_factory, test_fmus):
    """The 16-case heave sweep, run once on the local process pool (2 workers)."""
    folder = tmp_path_factory.mktemp("heave")
    heave_system(SystemBuilder(folder, dict(test_fmus)))
    write(folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 30\n")
    path = write(folder, "sweep.yaml", HEAVE_SWEEP)
    report = run_sweep(path, out_dir=folder / "pool", workers=2, log=_quiet)
    return path, report


def test_each_case_gets_a_folder_and_a_row_with_parameters_kpis_status_and_wall_time(heave_sweep):
    path, report = heave_sweep
    assert report.exit_code == 0 and report.count("completed") == 16 and report.ran == 16
    rows = _csv(report.csv)
    header = list(rows[0])
    assert header[:6] == ["case", "index", "ship.sea.Hs", "ship.sea.Tp", "ship.ahc", "ship.sea.seed"]
    assert header[-4:] == ["criteria_met", "status", "error", "wall_time_s"]
    assert {"residual_heave_m", "dynamic_amplification_factor", "min_tension_ratio"} <= set(header)
    assert [int(r["index"]) for r in rows] == list(range(16))
    for row, case in zip(rows, load_sweep(path).cases(), strict=True):
        assert row["case"] == case.id and row["status"] == "completed" and float(row["wall_time_s"]) > 0
        summary = json.loads((report.out_dir / "cases" / case.id / "summary.json").read_text())
        assert summary["status"] == "completed"
        assert summary["parameters"]["ship.sea.Hs"] == case.parameters["ship.sea.Hs"]
        assert summary["parameters"]["ship.sea.seed"] == case.parameters["ship.sea.seed"]
        assert repr(summary["kpis"]["residual_heave_m"]) == row["residual_heave_m"]
        assert (report.out_dir / "cases" / case.id / "results.csv").is_file()
    # Seeds change the sea; compensation changes the response: the KPIs say so.
    by = {(r["ship.sea.Hs"], r["ship.sea.Tp"], r["ship.ahc"], r["ship.sea.seed"]): float(r["residual_heave_m"])
          for r in rows}
    assert by[("1", "5", "0", "1")] != by[("1", "5", "0", "2")]
    assert by[("1", "5", "1", "1")] == pytest.approx(0.1 * by[("1", "5", "0", "1")])


def test_process_pool_and_dask_local_cluster_give_identical_kpis(heave_sweep):
    pytest.importorskip("distributed")
    path, pool = heave_sweep
    backend = make_backend(workers=2, dask_local=True)
    try:
        dask = run_sweep(path, out_dir=path.parent / "dask", backend=backend, log=_quiet)
    finally:
        backend.close()
    assert dask.count("completed") == 16 and dask.ran == 16
    a, b = _csv(pool.csv), _csv(dask.csv)
    assert list(a[0]) == list(b[0])
    strip = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in a]
    assert strip == [{k: v for k, v in row.items() if k != "wall_time_s"} for row in b]
    assert (pool.out_dir / "operability.csv").read_text() == (dask.out_dir / "operability.csv").read_text()


def test_operability_table_is_the_share_of_seeds_meeting_every_criterion(heave_sweep):
    path, report = heave_sweep
    spec = load_sweep(path)
    rows = read_sweep_csv(report.csv)
    table = report.table
    assert table.compare_values == [0, 1] and table.x_values == [5, 11] and table.y_values == [1, 3]
    for c in (0, 1):
        for x in (5, 11):
            for y in (1, 3):
                cell = table.cell(x, y, c)
                mine = [r for r in rows if (r["ship.ahc"], r["ship.sea.Tp"], r["ship.sea.Hs"]) == (c, x, y)]
                met = [criteria_met(spec.criteria, r["status"], r) for r in mine]
                assert cell.cases == cell.evaluated == 2
                assert cell.operable == sum(met) == sum(r["criteria_met"] for r in mine)
    # The toy crane: compensation makes small seas operable, never the uncompensated one.
    assert all(table.cell(x, y, 0).fraction == 0 for x in (5, 11) for y in (1, 3))
    assert table.cell(5, 1, 1).fraction == 1 and table.cell(11, 1, 1).fraction == 1
    assert table.cell(5, 3, 1).fraction == 0
    lines = (report.out_dir / "operability.csv").read_text().splitlines()
    assert lines[0] == "ship.ahc,ship.sea.Tp,ship.sea.Hs,cases,evaluated,operable,fraction"
    assert "1,5,1,2,2,2,1.0" in lines and len(lines) == 9
    png = (report.out_dir / "operability.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    text = table.to_text()
    assert "ship.ahc = 1 (with AHC)" in text and "ship.ahc = 0 (without AHC)" in text


def test_rerun_runs_only_the_cases_missing_or_changed(heave_sweep, tmp_path):
    path, report = heave_sweep
    out = tmp_path / "copy"
    shutil.copytree(report.out_dir, out)
    cases = load_sweep(path).cases()
    deleted, changed = out / "cases" / cases[3].id, out / "cases" / cases[5].id
    shutil.rmtree(deleted)
    summary = json.loads((changed / "summary.json").read_text())
    summary["sweep_case"]["fingerprint"]["stop_time"] = 12.0  # as if run with another stop time
    (changed / "summary.json").write_text(json.dumps(summary))
    kept = {c.id: (out / "cases" / c.id / "summary.json").stat().st_mtime_ns for c in cases if c.index not in (3, 5)}
    again = run_sweep(path, out_dir=out, workers=2, log=_quiet)
    assert again.ran == 2 and again.skipped == 14 and again.count("completed") == 16
    assert sorted(o.index for o in again.outcomes.values() if o.ran) == [3, 5]
    assert all((out / "cases" / k / "summary.json").stat().st_mtime_ns == t for k, t in kept.items())
    assert _csv(again.csv) and [r["status"] for r in _csv(again.csv)] == ["completed"] * 16


FAULT_SWEEP = """
name: faults
scenario: scenario.yaml
combination: zip
axes:
  f.mode: [0, 1, 5, 0, 0]
  f.fail_time: [0.5, 0.5, 0.5, soon, 1.0]
"""


def _cranesim(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=300, **kw)


def test_failing_raising_and_dying_cases_are_recorded_and_the_rest_run_then_resume_runs_only_those(system_builder):
    faulty_system(system_builder)
    folder = system_builder.folder
    write(folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 1\n")
    path = write(folder, "sweep.yaml", FAULT_SWEEP)
    out = folder / "out"
    proc = _cranesim("sweep", str(path), "--out", str(out), "--workers", "2")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    rows = _csv(out / "sweep.csv")
    status = {r["index"]: (r["status"], r["error"]) for r in rows}
    assert status["0"] == ("completed", "") and status["4"] == ("completed", "")
    assert status["1"][0] == "failed" and "doStep returned" in status["1"][1] and "instance=f" in status["1"][1]
    assert status["2"][0] == "crashed" and "process died (exit code 17)" in status["2"][1]
    assert status["3"][0] == "error" and "'soon' does not fit Real variable 'fail_time'" in status["3"][1]
    assert "2 completed, 1 failed, 1 error, 1 crashed" in proc.stdout
    for r in rows:  # every case's folder says what happened to it
        summary = json.loads((out / "cases" / r["case"] / "summary.json").read_text())
        assert summary["status"] == r["status"]
        assert not (out / "cases" / r["case"] / ".started").exists()
    done = {r["case"]: (out / "cases" / r["case"] / "summary.json").stat().st_mtime_ns
            for r in rows if r["status"] == "completed"}

    again = _cranesim("sweep", str(path), "--out", str(out), "--workers", "2")
    assert again.returncode == 1, again.stderr
    assert "5 cases, 2 finished earlier; running 3" in again.stdout
    assert all((out / "cases" / k / "summary.json").stat().st_mtime_ns == t for k, t in done.items())
    assert [r["status"] for r in _csv(out / "sweep.csv")] == ["completed", "failed", "crashed", "error",
                                                              "completed"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupting_a_sweep_stops_its_cases_keeps_its_table_and_exits_130(system_builder, sig):
    from conftest import oscillator_pair

    ssd = oscillator_pair(system_builder, 0.0005, 0.0005, 0.0005, 1e6)
    folder = system_builder.folder
    write(folder, "scenario.yaml", f"system: {ssd.name}\nstop_time: 1000\n")
    path = write(folder, "sweep.yaml", "scenario: scenario.yaml\naxes:\n  a.x0: [1, 2, 3]\n")
    out = folder / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out),
                             "--workers", "2"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while len(list((out / "cases").glob("*/results.csv"))) < 2:  # both workers are inside a run
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.1)
    time.sleep(0.3)
    proc.send_signal(sig)  # to the parent only, as a supervisor would
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "run the same command again to resume" in stderr
    assert ("SIGINT" if sig == signal.SIGINT else "SIGTERM") in stderr
    rows = _csv(out / "sweep.csv")
    assert sorted(r["status"] for r in rows) == ["interrupted", "interrupted", "pending"]
    for r in rows:
        if r["status"] == "interrupted":
            data = json.loads((out / "cases" / r["case"] / "summary.json").read_text())
            assert data["status"] == "interrupted" and data["end_time"] > 0
    assert not list((out / "cases").glob("*/.started"))


def test_progress_bar_counts_cases_and_failures():
    import io

    from orchestrator.sweeps.run import CaseOutcome, Progress

    stream = io.StringIO()
    bar = Progress(4, stream)
    bar.update(CaseOutcome("a", 0, "completed"))
    bar.update(CaseOutcome("b", 1, "crashed", "died"))
    bar.finish()
    text = stream.getvalue()
    assert "1/4 cases  0 not completed" in text and "2/4 cases  1 not completed" in text
    assert text.endswith("\n") and "#" * 15 in text


def test_a_sweep_without_seeds_or_criteria_runs_the_scenario_once_per_value(system_builder):
    heave_system(system_builder)
    folder = system_builder.folder
    write(folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 5\n")
    path = write(folder, "sweep.yaml", "scenario: scenario.yaml\nstop_time: 2\nparameters: {ship.ahc: 1}\n"
                                       "axes:\n  ship.sea.Hs: [0.5, 1.5]\n")
    report = run_sweep(path, out_dir=folder / "out", workers=1, log=_quiet)
    assert report.exit_code == 0 and report.table is None
    rows = _csv(report.csv)
    assert "criteria_met" not in rows[0] and [r["ship.sea.Hs"] for r in rows] == ["0.5", "1.5"]
    for r in rows:
        summary = json.loads((folder / "out" / "cases" / r["case"] / "summary.json").read_text())
        assert summary["end_time"] == pytest.approx(2.0) and summary["parameters"]["ship.ahc"] == 1
        assert math.isfinite(float(r["residual_heave_m"]))


def test_new_criteria_give_a_new_table_without_running_any_case(heave_sweep, tmp_path):
    path, report = heave_sweep
    out = tmp_path / "copy"
    shutil.copytree(report.out_dir, out)
    looser = write(path.parent, "looser.yaml", HEAVE_SWEEP.replace("residual_heave_m < 0.25", "residual_heave_m < 10"))
    again = run_sweep(looser, out_dir=out, workers=1, log=_quiet)
    assert again.ran == 0 and again.skipped == 16
    assert again.table.cell(5, 3, 1).fraction == 1 and report.table.cell(5, 3, 1).fraction == 0
    assert [r["criteria_met"] for r in _csv(again.csv)] != [r["criteria_met"] for r in _csv(report.csv)]


def test_scheduler_option_runs_the_cases_on_that_dask_cluster(system_builder, capsys):
    distributed = pytest.importorskip("distributed")
    from orchestrator.cli.main import main

    heave_system(system_builder)
    folder = system_builder.folder
    write(folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 5\n")
    path = write(folder, "sweep.yaml", "scenario: scenario.yaml\naxes:\n  ship.sea.Hs: [1, 2]\n")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=50) as cluster:
        code = main(["sweep", str(path), "--out", str(folder / "out"), "--scheduler", cluster.scheduler_address,
                     "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"on the Dask cluster at {cluster.scheduler_address}" in out and "2 completed" in out
    assert [r["status"] for r in _csv(folder / "out" / "sweep.csv")] == ["completed", "completed"]
