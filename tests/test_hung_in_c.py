"""A unit stuck inside a C call, where no Python signal handler runs, and rows on disk.

Python runs its handlers only in the main thread between bytecodes; a native FMU's doStep that
loops in C, or a PythonFMU unit blocked in a ctypes call, never gets there. The run's watchdog
thread (orchestrator/watchdog.py) reads the signals from the wakeup fd and ends the run itself
after a second SIGINT, or a SIGTERM whose stop has not come: whole rows, ``summary.json``
naming the instance and its call, exit 130. The same thread writes recorded rows within about a
second, so a SIGKILL while a unit hangs loses none of the rows recorded before it."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from conftest import OSC_CONNECTORS, build_native_oscillator
from test_hung_units import FAULTY, HANG_AT, alive, children_of, wait_until_hung
from test_hung_units import start as start_run


@pytest.fixture
def start():
    """start_run, and SIGKILL at teardown for a run a failed test left stuck (no other signal ends it)."""
    started = []

    def run(*args):
        started.append(start_run(*args))
        return started[-1]

    yield run
    for proc in started:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)


@pytest.fixture(scope="module")
def native_hang(tmp_path_factory):
    # the step starting at step 29 (t = 0.29 s) never returns: rows up to 0.29 s, as HANG_AT gives
    return build_native_oscillator(tmp_path_factory.mktemp("native_hang") / "NativeOscillator.fmu",
                                   ("CRANESIM_TEST_HANG_AT_STEP=29",))


def c_hung_system(builder, kind: str, native_fmu=None):
    """src (a PythonFMU oscillator) feeding f, whose step ending at HANG_AT never returns from C."""
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    if kind == "native":
        builder.fmus = dict(builder.fmus, NativeOscillator=native_fmu)
        builder.add("f", "NativeOscillator", 0.01, {"x0": 0.5}, connectors=OSC_CONNECTORS)
        builder.connect("src.x", "f.x_other")
    else:
        mode = {"ctypes": 8, "python": 6}[kind]
        builder.add("f", "TestFaulty", 0.01, {"mode": mode, "fail_time": HANG_AT}, connectors=FAULTY)
        builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    return builder.write(0.01, 10.0)


def whole_rows(out):
    text = (out / "results.csv").read_text()
    assert text.endswith("\n")
    lines = text.splitlines()
    width = len(lines[0].split(","))
    assert all(len(line.split(",")) == width for line in lines)
    return np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)


def assert_ended_in_do_step(proc, out, signal_name):
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    message = f"interrupted by {signal_name} while instance f was in doStep"
    assert message in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["error"]["message"] == message
    assert summary["error"]["instance"] == "f" and summary["error"]["call"] == "doStep"
    data = whole_rows(out)
    # every row up to the step that hangs: none lost, none torn
    assert data[-1, 0] == pytest.approx(HANG_AT - 0.01)
    assert len(data) == round(HANG_AT / 0.01)
    assert summary["results_rows"] == len(data)
    assert summary["last_recorded_time"] == pytest.approx(data[-1, 0])
    assert not (out / "summary.json.partial").exists()


CASES = [("native", []), ("ctypes", []), ("ctypes", ["--direct"]), ("ctypes", ["--isolate"])]
IDS = ["native-in-process", "ctypes-in-process", "ctypes-direct", "ctypes-isolate"]


@pytest.mark.parametrize(("kind", "mode"), CASES, ids=IDS)
def test_a_second_sigint_ends_a_run_whose_unit_is_stuck_in_c(system_builder, native_hang, start, kind, mode):
    ssd = c_hung_system(system_builder, kind, native_hang)
    out = system_builder.folder / "out"
    proc = start(ssd, out, *mode)
    wait_until_hung(proc, out)
    helpers = children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None  # the first one only asks for a stop, which the stuck unit never grants
    assert json.loads((out / "summary.json").read_text())["status"] == "running"
    proc.send_signal(signal.SIGINT)
    assert_ended_in_do_step(proc, out, "SIGINT (Ctrl-C)")
    time.sleep(0.5)
    assert not [p for p in helpers if alive(p)], "a process outlived the master"


@pytest.mark.parametrize(("kind", "mode"), CASES, ids=IDS)
def test_sigterm_ends_a_run_whose_unit_is_stuck_in_c_after_its_grace(system_builder, native_hang, start, kind,
                                                                     mode):
    ssd = c_hung_system(system_builder, kind, native_hang)
    out = system_builder.folder / "out"
    proc = start(ssd, out, *mode)
    wait_until_hung(proc, out)
    helpers = children_of(proc.pid)
    sent = time.time()
    proc.send_signal(signal.SIGTERM)
    assert_ended_in_do_step(proc, out, "SIGTERM")
    # SIGTERM_GRACE_S (1 s), the watchdog's tick and the write-out, on a crowded machine
    assert time.time() - sent < 15
    time.sleep(0.5)
    assert not [p for p in helpers if alive(p)], "a process outlived the master"


@pytest.mark.parametrize(("kind", "mode"), [("python", []), ("python", ["--direct"]), ("python", ["--isolate"]),
                                            ("native", []), ("ctypes", [])],
                         ids=["python-in-process", "python-direct", "python-isolate", "native", "ctypes"])
def test_rows_recorded_before_a_unit_hangs_are_on_disk_within_a_second(system_builder, native_hang, start, kind,
                                                                        mode):
    ssd = c_hung_system(system_builder, kind, native_hang)
    out = system_builder.folder / "out"
    proc = start(ssd, out, *mode)
    # 30 rows come before the hang, far fewer than the 200 of a row-count flush; after the hang
    # no row comes at all, so only the wall-clock bound can bring them to the file
    wait_until_hung(proc, out, 0.2)
    deadline = time.time() + 30
    while len((out / "results.csv").read_text().splitlines()) < 1 + round(HANG_AT / 0.01):
        assert time.time() < deadline, "the rows never reached the file"
        time.sleep(0.05)
    proc.kill()  # SIGKILL: nothing of the process's own runs after this
    proc.communicate(timeout=30)
    data = whole_rows(out)
    assert data[-1, 0] == pytest.approx(HANG_AT - 0.01) and len(data) == round(HANG_AT / 0.01)
