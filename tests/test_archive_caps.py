"""The archive caps on the command line (``--max-unpacked-mb``, ``--max-compression-ratio``)
on every command that unpacks, and no temporary extraction left after any end of a run: a
refusal, a unit's failure, a graceful stop, a stop while a unit hangs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile

import pytest
from conftest import REPO
from test_hostile_corpus import _package, assert_refused, cranesim
from test_hung_units import FAULTY, wait_until_hung


def _zero_bomb(path, megabytes: int):
    """An .ssp whose one member is ``megabytes`` MiB of zeros (a ratio of about 1000)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", b"<x/>")
        with zf.open("resources/zeros.bin", "w") as member:
            for _ in range(megabytes):
                member.write(b"\0" * (1 << 20))
    return path


@pytest.mark.parametrize("command", ["run", "validate", "inspect"])
def test_a_package_over_the_size_given_by_flag_is_refused_naming_the_archive_and_the_limit(system_builder, tmp_path,
                                                                                           command):
    package = _package(system_builder)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    extra = ["--out", tmp_path / "out"] if command == "run" else []
    proc = cranesim(command, package, *extra, "--max-unpacked-mb", "0.01", env={"TMPDIR": str(tmp)})
    assert_refused(proc, f"{package}", "archive expands to", "at most 10485 bytes (0.01 MB; --max-unpacked-mb")
    assert list(tmp.iterdir()) == []
    assert not (tmp_path / "out" / "results.csv").exists()


def test_an_fmu_over_the_size_given_by_flag_is_refused_by_inspect(test_fmus, tmp_path):
    fmu = test_fmus["TestGain"]
    proc = cranesim("inspect", fmu, "--max-unpacked-mb", "0.001",
                    env={"CRANESIM_CACHE": str(tmp_path / "cache" / "fmu")})
    assert_refused(proc, str(fmu), "archive expands to", "--max-unpacked-mb")


def test_a_flag_wins_over_the_environment_and_can_raise_a_cap(system_builder, tmp_path):
    package = _package(system_builder)
    proc = cranesim("run", package, "--out", tmp_path / "out", "--quiet", "--max-unpacked-mb", "100",
                    env={"CRANESIM_MAX_UNPACKED_MB": "0.001"})
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "completed"
    # a ratio of about 1000: refused by default, let through (to the next check) by the flag
    bomb = _zero_bomb(tmp_path / "bomb.ssp", 4)
    proc = cranesim("validate", bomb)
    assert_refused(proc, str(bomb), "expands", "a compression ratio of at most 100 (--max-compression-ratio")
    proc = cranesim("validate", bomb, "--max-compression-ratio", "5000")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "expands" not in proc.stderr, proc.stderr  # past the caps: the SSD itself is refused now


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "lots"])
def test_a_cap_flag_that_is_not_a_positive_number_is_refused(system_builder, value):
    package = _package(system_builder)
    proc = cranesim("run", package, "--max-compression-ratio", value)
    assert_refused(proc, "--max-compression-ratio", "is not a positive finite number")


def test_a_sweep_applies_the_cap_given_by_flag_to_its_cases(system_builder, tmp_path):
    package = _package(system_builder)
    (system_builder.folder / "s.yaml").write_text(f"system: {package.name}\nstop_time: 0.1\n")
    sweep = system_builder.folder / "sweep.yaml"
    sweep.write_text("scenario: s.yaml\naxes:\n  a.x0: [0.5, 1.0]\n")
    proc = cranesim("sweep", sweep, "--out", tmp_path / "sw", "--workers", "1", "--max-unpacked-mb", "0.01",
                    timeout=300)
    assert proc.returncode in (1, 2), proc.stderr
    assert "Traceback" not in proc.stderr
    assert "archive expands to" in proc.stderr and "--max-unpacked-mb" in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------- temporary extractions
def _hung_package(builder, mode: int):
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    builder.add("f", "TestFaulty", 0.01, {"mode": mode, "fail_time": 0.3}, connectors=FAULTY)
    builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    ssd = builder.write(0.01, 1000.0)
    package = builder.folder / "p.ssp"
    with zipfile.ZipFile(package, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for fmu in ("TestOscillator.fmu", "TestFaulty.fmu"):
            zf.write(builder.folder / fmu, fmu)
    return package


@pytest.mark.parametrize(("end", "mode", "code"), [("failure", 1, 1), ("sigint", 0, 130), ("sigterm", 0, 130),
                                                  ("sigterm-hung", 8, 130)],
                         ids=["unit-failure", "one-sigint", "one-sigterm", "sigterm-while-stuck-in-c"])
def test_no_temporary_extraction_outlives_a_package_run_however_it_ends(system_builder, tmp_path, end, mode, code):
    package = _hung_package(system_builder, mode)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(package), "--out", str(out),
                             "--quiet"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, TMPDIR=str(tmp)))
    try:
        if end != "failure":
            wait_until_hung(proc, out, 1.0)
            assert list(tmp.iterdir())  # the package is extracted while it runs
            proc.send_signal(signal.SIGINT if end == "sigint" else signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == ("failed" if code == 1 else "interrupted")
    time.sleep(0.2)
    assert list(tmp.iterdir()) == []
