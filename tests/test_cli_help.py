"""The command line a newcomer reads: --version, --start-time, help with unit and default on
every flag, and ``inspect`` with descriptions and limits (issue 23, item 9)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from conftest import REPO

from orchestrator import __version__
from orchestrator.cli.main import build_parser

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO, timeout=600)


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_version_prints_the_package_version():
    proc = _cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"cranesim {__version__}"


def test_every_run_and_export_flag_has_help_with_its_default():
    for name in ("run", "export"):
        for action in _subparser(name)._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.dest} has no help"
            if action.option_strings:
                assert "default" in action.help, f"{name} {action.option_strings[0]}: {action.help}"


def test_time_flags_name_their_unit():
    run = {a.dest: a for a in _subparser("run")._actions}
    for dest in ("start_time", "stop_time", "base_step", "output_interval"):
        assert " in s" in run[dest].help, run[dest].help
    assert run["target"].help and "scenario" in run["target"].help


def test_device_help_names_the_devices_the_flag_accepts():
    device = next(a for a in _subparser("run")._actions if a.dest == "device")
    for kind in ("keyboard", "terminal", "joystick[:N]", "script:FILE"):
        assert kind in device.metavar and kind in device.help
    for text in ("keyboard", "terminal", "joystick:1", "script:x.yaml"):
        assert device.type(text) == text


def test_inspect_by_unit_name_prints_descriptions_and_limits():
    proc = _cli("inspect", "ShipMotion")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    kind = next(i for i, x in enumerate(lines) if " sea.kind " in x)
    assert "3 JONSWAP sea" in lines[kind + 1]
    assert "range [0, 1]" in next(x for x in lines if " sea.jitter " in x)


def test_start_time_starts_the_run_and_its_results_there(tmp_path):
    out = tmp_path / "out"
    proc = _cli("run", IDEAL, "--start-time", "2", "--stop-time", "2.2", "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "completed: 0.2 s simulated" in proc.stdout
    rows = (out / "results.csv").read_text().splitlines()
    assert float(rows[1].split(",")[0]) == 2.0 and float(rows[-1].split(",")[0]) == 2.2
    assert json.loads((out / "summary.json").read_text())["start_time"] == 2.0


def test_a_stop_time_before_the_start_time_is_bad_input(tmp_path):
    proc = _cli("run", IDEAL, "--start-time", "3", "--stop-time", "2", "--out", tmp_path / "out")
    assert proc.returncode == 2 and "stop time 2.0 is not after the start time 3.0" in proc.stderr


def test_system_only_flags_on_a_scenario_run_are_said_to_be_ignored(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(f"system: {IDEAL}\nstop_time: 0.05\n")
    proc = _cli("run", path, "--base-step", "0.002", "--output", "crane.*", "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "--base-step, --output do(es) not apply to a scenario run" in proc.stderr
