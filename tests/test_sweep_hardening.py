"""Sweeps after a kill: pool workers die with the sweep, each case folder is run by one process
at a time, one sweep per folder, and the interrupted sweep's "pending" count is sweep.csv's."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import REPO, oscillator_pair
from test_hung_units import alive, children_of


def _long_sweep(builder, values=(1, 2, 3, 4)):
    ssd = oscillator_pair(builder, 0.0005, 0.0005, 0.0005, 1e6)
    folder = builder.folder
    (folder / "scenario.yaml").write_text(f"system: {ssd.name}\nstop_time: 1000\n")
    path = folder / "sweep.yaml"
    path.write_text("scenario: scenario.yaml\naxes:\n  a.x0: [" + ", ".join(map(str, values)) + "]\n")
    return path


def _start(path, out, workers=2):
    return subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out),
                             "--workers", str(workers)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for_running_cases(proc, out, n=2):
    deadline = time.time() + 90
    while len(list((out / "cases").glob("*/results.csv"))) < n:
        assert time.time() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    time.sleep(0.3)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_pool_workers_die_with_a_sweep_killed_by_sigkill(system_builder):
    path = _long_sweep(system_builder)
    out = system_builder.folder / "out"
    proc = _start(path, out)
    _wait_for_running_cases(proc, out)
    workers = children_of(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.time() + 15
    while [p for p in workers if alive(p)] and time.time() < deadline:
        time.sleep(0.1)
    assert not [p for p in workers if alive(p)], "a sweep worker outlived the sweep"
    # the killed cases say they were running, not completed: a resume runs them again
    for summary in (out / "cases").glob("*/summary.json"):
        assert json.loads(summary.read_text())["status"] == "running"


def test_a_case_folder_held_by_another_process_is_left_alone(system_builder, tmp_path):
    from orchestrator.sweeps.run import CaseTask, run_case

    folder = tmp_path / "case"
    folder.mkdir()
    (folder / "summary.json").write_text('{"status": "running", "pid": 1}')
    code = ("import sys, time; sys.path.insert(0, sys.argv[2]); from orchestrator.scenario import outdir; "
            "outdir.claim(sys.argv[1]); print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(folder), str(REPO)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        task = CaseTask("c0", 0, str(tmp_path / "none.yaml"), str(folder), {}, None, False, {})
        outcome = run_case(task)
        assert outcome.status == "error" and f"in use by pid {holder.pid}" in outcome.error
        assert (folder / "summary.json").read_text() == '{"status": "running", "pid": 1}'  # untouched
    finally:
        holder.kill()
        holder.wait()


def test_a_second_sweep_into_a_busy_folder_exits_2(system_builder):
    path = _long_sweep(system_builder, (1, 2))
    out = system_builder.folder / "out"
    first = _start(path, out)
    try:
        _wait_for_running_cases(first, out)
        second = subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out)],
                                cwd=REPO, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        assert "Traceback" not in second.stderr and f"in use by pid {first.pid}" in second.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)


def test_the_pending_count_of_an_interrupted_sweep_is_the_one_in_sweep_csv(system_builder):
    path = _long_sweep(system_builder, (1, 2, 3, 4, 5))
    out = system_builder.folder / "out"
    proc = _start(path, out)
    _wait_for_running_cases(proc, out)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    rows = _rows(out / "sweep.csv")
    pending = sum(r["status"] == "pending" for r in rows)
    interrupted = sum(r["status"] == "interrupted" for r in rows)
    assert pending >= 1 and interrupted >= 1
    assert f"with {pending} case(s) pending and {interrupted} interrupted (as in sweep.csv)" in stderr
    assert f"{pending} pending" in stdout and f"{interrupted} interrupted" in stdout
    assert os.path.exists(out / "sweep.csv")


def test_dask_local_workers_die_with_a_sweep_killed_by_sigkill(system_builder):
    pytest.importorskip("distributed")
    path = _long_sweep(system_builder)
    out = system_builder.folder / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out),
                             "--workers", "2", "--dask-local"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_running_cases(proc, out)
        workers = children_of(proc.pid)
        assert len(workers) >= 2  # the two Dask workers (and multiprocessing's resource tracker)
        proc.kill()
        proc.communicate(timeout=30)
        deadline = time.time() + 15
        while [p for p in workers if alive(p)] and time.time() < deadline:
            time.sleep(0.1)
        assert not [p for p in workers if alive(p)], "a Dask worker outlived the sweep"
        for summary in (out / "cases").glob("*/summary.json"):
            assert json.loads(summary.read_text())["status"] == "running"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
        for p in children_of(proc.pid):
            if alive(p):
                os.kill(p, signal.SIGKILL)


def test_dask_local_workers_ask_the_kernel_to_kill_them_with_the_sweep():
    pytest.importorskip("distributed")
    from orchestrator.sweeps.run import DaskBackend

    def death_signal():
        import ctypes

        value = ctypes.c_int(0)
        ctypes.CDLL(None).prctl(2, ctypes.byref(value), 0, 0, 0)  # PR_GET_PDEATHSIG
        return value.value, os.getppid()

    backend = DaskBackend(local_workers=2)
    try:
        answers = backend.client.run(death_signal)
    finally:
        backend.close()
    assert len(answers) == 2
    # not only distributed's watching thread, which a case holding the GIL would starve
    assert all(answer == (signal.SIGKILL, os.getpid()) for answer in answers.values()), answers
