"""A unit that never returns from doStep, signals, and results folders shared by two runs.

The first SIGINT or SIGTERM asks for a stop (which a hung unit never lets happen); a second
one, or a SIGTERM whose stop has not come a second later, writes the whole rows recorded so far
and a summary naming the instance and the call, and exits 130. ``--step-timeout`` fails an isolated unit
that takes too long. No unit process outlives the master, even one killed by SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, oscillator_pair

FAULTY = [("u", "input", None), ("y", "output", None)]
HANG_AT = 0.3


def hung_system(builder, hang_at: float = HANG_AT):
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    builder.add("f", "TestFaulty", 0.01, {"mode": 6, "fail_time": hang_at}, connectors=FAULTY)
    builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    return builder.write(0.01, 10.0)


_STARTED: list[subprocess.Popen] = []


def start(ssd, out, *extra):
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet",
                             *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _STARTED.append(proc)
    return proc


@pytest.fixture(autouse=True)
def _no_run_outlives_its_test():
    """A test that fails before it ends its hung run would leave the run hanging: SIGKILL it."""
    yield
    while _STARTED:
        proc = _STARTED.pop()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)


def children_of(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_until_hung(proc, out: Path, seconds: float = 2.0) -> None:
    """The run has started (its CSV header is on disk) and had time to reach the hung step."""
    deadline = time.time() + 120
    while not (out / "results.csv").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    time.sleep(seconds)
    assert proc.poll() is None, proc.communicate()


def assert_interrupted_in_do_step(proc, out: Path, signal_name: str, code: int = 130):
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    message = f"interrupted by {signal_name} while instance f was in doStep"
    assert message in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["error"]["message"] == message
    assert summary["error"]["instance"] == "f" and summary["error"]["call"] == "doStep"
    text = (out / "results.csv").read_text()
    assert text.endswith("\n") and all(len(line.split(",")) == 5 for line in text.splitlines())
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    # every row up to the step that hangs (the one ending at HANG_AT): none lost, none torn
    assert data[-1, 0] == pytest.approx(HANG_AT - 0.01)
    assert len(data) == round(HANG_AT / 0.01)
    assert summary["results_rows"] == len(data) and summary["last_recorded_time"] == pytest.approx(data[-1, 0])
    assert not (out / "summary.json.partial").exists()


@pytest.mark.parametrize("mode", [[], ["--direct"], ["--isolate"]], ids=["in-process", "direct", "isolate"])
def test_a_second_sigint_ends_a_run_whose_unit_hangs(system_builder, mode):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    proc = start(ssd, out, *mode)
    wait_until_hung(proc, out)
    helpers = children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None  # the first one only asks for a stop, which the hung unit never grants
    assert json.loads((out / "summary.json").read_text())["status"] == "running"
    proc.send_signal(signal.SIGINT)
    assert_interrupted_in_do_step(proc, out, "SIGINT (Ctrl-C)")
    if mode == ["--isolate"]:
        assert helpers, "an isolated run has unit processes"
    time.sleep(0.5)
    assert not [p for p in helpers if alive(p)], "a process outlived the master"


@pytest.mark.parametrize("mode", [[], ["--direct"], ["--isolate"]], ids=["in-process", "direct", "isolate"])
def test_sigterm_while_a_unit_hangs_ends_the_run_after_its_grace(system_builder, mode):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    proc = start(ssd, out, *mode)
    wait_until_hung(proc, out)
    helpers = children_of(proc.pid)
    sent = time.time()
    proc.send_signal(signal.SIGTERM)
    assert_interrupted_in_do_step(proc, out, "SIGTERM")
    assert time.time() - sent < 15  # SIGTERM_GRACE_S (1 s) and the write-out, on a crowded machine
    time.sleep(0.5)
    assert not [p for p in helpers if alive(p)]


def test_an_isolated_unit_over_its_step_timeout_is_killed_and_named(system_builder):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    started = time.time()
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet",
                           "--isolate", "--step-timeout", "1.5"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert time.time() - started < 60
    assert "Traceback" not in proc.stderr
    assert "doStep did not return in time" in proc.stderr and "step timeout of 1.5 s" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"]["instance"] == "f"
    assert summary["error"]["time"] == pytest.approx(HANG_AT - 0.01)
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    assert data[-1, 0] == pytest.approx(HANG_AT - 0.01)


def test_step_timeout_must_be_a_positive_number(system_builder):
    ssd = hung_system(system_builder)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--isolate",
                           "--step-timeout", "-1"], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "--step-timeout" in proc.stderr


def test_unit_processes_die_with_a_master_killed_by_sigkill(system_builder):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    proc = start(ssd, out, "--isolate")
    wait_until_hung(proc, out)
    helpers = children_of(proc.pid)
    assert len(helpers) >= 2  # the two units' processes (and multiprocessing's resource tracker)
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.time() + 10
    while [p for p in helpers if alive(p)] and time.time() < deadline:
        time.sleep(0.1)
    assert not [p for p in helpers if alive(p)], "a unit process outlived its master"


# ---------------------------------------------------------------------------- one folder, two runs
def test_a_second_run_into_a_busy_folder_exits_2_naming_the_holder(system_builder):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    first = start(ssd, out)
    wait_until_hung(first, out)  # hung, and its rows written within the second that bounds their wait
    before = (out / "results.csv").read_bytes()
    assert len(before.splitlines()) == 1 + round(HANG_AT / 0.01)
    second = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet"],
                            cwd=REPO, capture_output=True, text=True, timeout=60)
    assert second.returncode == 2, second.stderr
    assert "Traceback" not in second.stderr
    assert f"{out}: the results folder is in use by pid {first.pid}" in second.stderr
    assert (out / "results.csv").read_bytes() == before  # nothing of the second run got in
    assert json.loads((out / "summary.json").read_text())["pid"] == first.pid
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=30)


def test_a_killed_rerun_leaves_a_running_summary_not_the_old_completed_one(system_builder):
    ssd = hung_system(system_builder)
    out = system_builder.folder / "out"
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet",
                           "--stop-time", "0.1"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    rerun = start(ssd, out)
    deadline = time.time() + 60
    while json.loads((out / "summary.json").read_text()).get("pid") != rerun.pid:
        # until the rerun has loaded its system, the folder holds the old run, whole and untouched
        assert time.time() < deadline and rerun.poll() is None
        time.sleep(0.05)
    time.sleep(0.5)
    rerun.kill()
    rerun.communicate(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "running" and summary["pid"] == rerun.pid
    # the kernel released the dead run's lock: the folder can be used again
    again = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--out", str(out), "--quiet",
                            "--stop-time", "0.1"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0, again.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_a_folder_cannot_be_claimed_twice_by_two_processes(tmp_path):
    from orchestrator.errors import InputError
    from orchestrator.scenario import outdir

    outdir.claim(tmp_path)
    try:
        code = ("import sys; sys.path.insert(0, sys.argv[2]); from orchestrator.scenario import outdir; "
                "outdir.claim(sys.argv[1])")
        other = subprocess.run([sys.executable, "-c", code, str(tmp_path), str(REPO)], capture_output=True, text=True)
        assert other.returncode != 0 and f"in use by pid {os.getpid()}" in other.stderr
        outdir.claim(tmp_path)  # the same process may nest its claims (a scenario around its run)
        outdir.release(tmp_path)
        assert outdir.holds(tmp_path)
    finally:
        outdir.release(tmp_path)
    assert not outdir.holds(tmp_path)
    with pytest.raises(InputError, match="is a file"):
        (tmp_path / "f").write_text("x")
        outdir.claim(tmp_path / "f")


# ---------------------------------------------------------------------------- a full disk
@pytest.mark.parametrize("kind", ["system", "scenario"])
def test_a_full_disk_fails_the_run_with_whole_lines_and_the_reason(system_builder, tmp_path, kind):
    ssd = oscillator_pair(system_builder, 0.001, 0.001, 0.001, 1000.0)
    mount = tmp_path / "small"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {made.stderr.decode().strip()}")
    try:
        out = mount / "out"
        target = ssd
        if kind == "scenario":
            target = ssd.parent / "s.yaml"
            target.write_text(f"system: {ssd.name}\nstop_time: 1000\n")
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(target), "--out", str(out),
                               "--quiet"], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 1, proc.stderr
        assert "Traceback" not in proc.stderr
        assert "No space left on device" in proc.stderr
        text = (out / "results.csv").read_text()
        assert len(text) > 100_000  # the disk filled up with rows, as meant
        assert text.endswith("\n") and all(len(line.split(",")) == 7 for line in text.splitlines())
        rows = len(text.splitlines()) - 1
        assert not (out / "summary.json.partial").exists()
        # the summary fits where the run's "running" mark reserved room for it
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "failed"
        assert "No space left on device" in summary["error"]["message"]
        assert summary["results_rows"] == rows
        assert summary["last_recorded_time"] == pytest.approx(float(text.splitlines()[-1].split(",")[0]))
    finally:
        subprocess.run(["umount", str(mount)], check=True)


# ---------------------------------------------------------------------------- rows on disk
def test_rows_reach_the_file_at_least_once_a_second_so_sigkill_loses_at_most_a_second(system_builder):
    ssd = oscillator_pair(system_builder, 0.1, 0.1, 0.1, 100.0)
    out = system_builder.folder / "out"
    # paced at the wall clock: 10 rows a second, far fewer than the 200 rows of a batch flush
    proc = start(ssd, out, "--realtime")
    wait_until_hung(proc, out, 3.5)
    proc.kill()
    proc.communicate(timeout=30)
    text = (out / "results.csv").read_text()
    assert text.endswith("\n")
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    # 3.5 s of wall time ran at RTF 1 (less on a crowded machine: it starts late, never early);
    # a flush at least every second leaves at least 1.5 s of simulated time on disk
    assert data[-1, 0] >= 1.5, data[-1, 0]
    assert len(data) < 200


def test_a_package_run_ended_by_signals_leaves_no_temporary_extraction(system_builder, tmp_path):
    import zipfile

    ssd = hung_system(system_builder)
    package = system_builder.folder / "hung.ssp"
    with zipfile.ZipFile(package, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for fmu in ("TestOscillator.fmu", "TestFaulty.fmu"):
            zf.write(system_builder.folder / fmu, fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(package), "--out", str(out),
                             "--quiet"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, TMPDIR=str(tmp)))
    wait_until_hung(proc, out)
    assert list(tmp.iterdir())  # the package is extracted while it runs
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    assert_interrupted_in_do_step(proc, out, "SIGINT (Ctrl-C)")
    assert list(tmp.iterdir()) == []


def test_sigterm_to_a_slow_unit_that_still_advances_stops_gracefully(system_builder):
    system_builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    system_builder.add("f", "TestFaulty", 0.01, {"mode": 7, "fail_time": HANG_AT}, connectors=FAULTY)
    # a unit at 0.1 s makes the batched run's cycle 10 base steps: 3 s of wall time, so the stop
    # at the cycle's end comes after SIGTERM_GRACE_S, while the run still advances
    system_builder.add("slow", "TestOscillator", 0.1, {"x0": 1.0})
    system_builder.connect("src.x", "f.u")
    for comp in (system_builder.components[0], system_builder.components[2]):
        comp.connectors = [c for c in comp.connectors if c.name != "x_other"]
    ssd = system_builder.write(0.01, 10.0)
    out = system_builder.folder / "out"
    proc = start(ssd, out)
    wait_until_hung(proc, out, 1.5)  # each step now takes 0.3 s
    sent = time.time()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert time.time() - sent > 1.0  # it waited out the grace (more than one cycle's part)
    summary = json.loads((out / "summary.json").read_text())
    # the stop came at the end of a cycle: not the hard way, no instance named
    assert summary["status"] == "interrupted" and summary["error"]["message"] == "interrupted by SIGTERM"
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    assert data[-1, 0] == pytest.approx(summary["last_recorded_time"]) and data[-1, 0] >= HANG_AT
    assert summary["end_time"] == pytest.approx(round(summary["end_time"] / 0.1) * 0.1)  # at a cycle's end
