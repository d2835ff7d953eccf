"""Sweep files: axes (lists, ranges, random, Latin hypercube), combinations, seeds, case names,
and one clear line (file:line, exit 2) for every mistake."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO
from sweep_data.systems import gain_system, heave_system, write

from orchestrator.cli.main import main
from orchestrator.sweeps.spec import case_id, load_sweep


@pytest.fixture
def gain_folder(system_builder):
    gain_system(system_builder)
    write(system_builder.folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 1\n")
    return system_builder.folder


def _sweep(folder, body: str):
    return write(folder, "sweep.yaml", "scenario: scenario.yaml\n" + body.strip("\n") + "\n")


def _values(spec, name):
    return [case.parameters[name] for case in spec.cases()]


def test_ranges_include_stop_on_the_step_and_keep_integers_whole(gain_folder):
    spec = load_sweep(_sweep(gain_folder, """
axes:
  g.gain: {start: 0.1, stop: 0.5, step: 0.1}
"""))
    assert _values(spec, "g.gain") == [0.1, 0.2, 0.3, 0.4, 0.5]  # no 0.30000000000000004
    spec = load_sweep(_sweep(gain_folder, "axes:\n  g.gain: {start: 10, stop: 0, step: -4}\n"))
    values = _values(spec, "g.gain")
    assert values == [10, 6, 2] and all(isinstance(v, int) for v in values)
    spec = load_sweep(_sweep(gain_folder, "axes:\n  g.gain: {start: 1, stop: 2, num: 5}\n"))
    assert _values(spec, "g.gain") == [1, 1.25, 1.5, 1.75, 2]
    spec = load_sweep(_sweep(gain_folder, "axes:\n  g.gain: [1e6, 2.5E-3, text]\n"))  # YAML 1.1: 1e6 is text
    assert _values(spec, "g.gain") == [1e6, 2.5e-3, "text"]


def test_random_axis_is_drawn_again_identically_from_its_seed(gain_folder):
    body = "axes:\n  g.gain: {random: uniform, low: 2, high: 3, n: 50, seed: %d}\n"
    first = _values(load_sweep(_sweep(gain_folder, body % 4)), "g.gain")
    again = _values(load_sweep(_sweep(gain_folder, body % 4)), "g.gain")
    other = _values(load_sweep(_sweep(gain_folder, body % 5)), "g.gain")
    assert first == again and first != other
    assert len(set(first)) == 50 and all(2 <= v < 3 for v in first)
    normal = _values(load_sweep(_sweep(gain_folder, "axes:\n  g.gain: {random: normal, mean: 5, std: 0.1, "
                                                    "n: 200, seed: 1}\n")), "g.gain")
    assert abs(np.mean(normal) - 5) < 0.05 and 0.07 < np.std(normal) < 0.13


def test_latin_hypercube_puts_one_sample_in_each_stratum_of_every_parameter(gain_folder):
    spec = load_sweep(_sweep(gain_folder, """
axes:
  latin_hypercube:
    n: 10
    seed: 3
    parameters: {g.gain: [0, 1], g.bias: [-5, 5]}
"""))
    gains, biases = np.array(_values(spec, "g.gain")), np.array(_values(spec, "g.bias"))
    assert sorted(np.floor(gains * 10).astype(int)) == list(range(10))
    assert sorted(np.floor(biases + 5).astype(int)) == list(range(10))
    assert spec.cases()[0].parameters == load_sweep(spec.path).cases()[0].parameters


def test_grid_is_cartesian_with_seeds_innermost_and_zip_pairs_the_axes(system_builder):
    heave_system(system_builder)
    write(system_builder.folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 1\n")
    spec = load_sweep(_sweep(system_builder.folder, """
axes:
  ship.sea.Hs: [1, 2]
  ship.sea.Tp: [6, 8, 10]
seeds: 2
"""))
    cases = spec.cases()
    assert len(cases) == spec.case_count() == 12
    assert [tuple(c.parameters.values()) for c in cases[:4]] == [(1, 6, 1), (1, 6, 2), (1, 8, 1), (1, 8, 2)]
    assert all(c.parameters["ship.sea.seed"] in (1, 2) for c in cases)  # the default seed parameter
    assert [c.index for c in cases] == list(range(12))
    spec = load_sweep(_sweep(system_builder.folder, """
combination: zip
axes:
  ship.sea.Hs: [1, 2, 3]
  ship.sea.Tp: [6, 8, 10]
seeds: {n: 2, parameter: ship.sea.seed, first: 7}
"""))
    assert [tuple(c.parameters.values()) for c in spec.cases()] == [
        (1, 6, 7), (1, 6, 8), (2, 8, 7), (2, 8, 8), (3, 10, 7), (3, 10, 8)]


def test_case_names_come_from_the_values_alone():
    a = case_id({"ship.sea.Hs": 2.5, "ship.sea.Tp": 8})
    assert a == case_id({"ship.sea.Tp": 8, "ship.sea.Hs": 2.5})  # order does not matter
    assert a.startswith("Hs=2.5_Tp=8-")
    assert a != case_id({"ship.sea.Hs": 2.5, "ship.sea.Tp": 9})
    # Same short names on two instances: the hash keeps them apart.
    assert case_id({"a.x0": 1, "b.x0": 2}) != case_id({"a.x0": 2, "b.x0": 1})
    assert "/" not in case_id({"g.name": "a/b c"})


BAD = [
    ("axes:\n  g.gain: {start: 1, stop: 3}\n", 3, "has start, stop"),
    ("axes:\n  g.gain: [1, 2]\nbogus: 1\n", 4, "unknown field 'bogus'"),
    ("seeds: 0\n", 2, "seeds is 0"),
    ("axes:\n  g.gain: {random: uniform, low: 0, high: 1, n: 3}\n", 3, "has no seed"),
    ("axes:\n  g.gain: {start: 0, stop: 1, step: -0.5}\n", 3, "does not lead from"),
    ("axes:\n  g.gain: [1, 2, 1]\n", 3, "appears twice"),
    ("axes:\n  gain: [1, 2]\n", 3, "is not instance.variable"),
    ("axes:\n  g.gainn: [1, 2]\n", 3, "has no variable 'gainn'"),
    ("axes:\n  h.gain: [1, 2]\n", 3, "names instance 'h', which is not in the system"),
    ("axes:\n  g.y: [1, 2]\n", 3, "is an output and cannot be set"),
    ("axes:\n  g.gain: [1, 2]\nseeds: 2\n", 4, "seeds: 'ship.sea.seed' names instance 'ship'"),
    ("axes:\n  g.gain: [1, 2]\nseeds: {n: 2, parameter: g.bias}\n", 4, "g.bias is a Real variable"),
    ("combination: zip\naxes:\n  g.gain: [1, 2]\n  g.bias: [1, 2, 3]\n", 2, "needs axes of one length"),
    ("axes:\n  latin_hypercube: {n: 4, seed: 1, parameters: {g.gain: [1, 0]}}\n", 3, "with low < high"),
    ("axes:\n  g.gain: [1, 2]\ncriteria: ['speed < 3']\n", 4, "not KPIs"),
    ("axes:\n  g.gain: [1, 2]\ncriteria: ['__import__(\"os\")']\n", 4, "is not allowed"),
    ("axes:\n  g.gain: [1, 2]\n  g.bias: [0]\noperability: {x: g.gain, y: g.bias}\n", 5, "needs criteria"),
    ("axes:\n  g.gain: [1, 2]\ncriteria: ['residual_heave_m < 1']\noperability: {x: g.gain, y: g.bias}\n", 5,
     "operability.y 'g.bias' is not a swept parameter"),
    ("axes:\n  g.gain: [1, 2]\n  g.bias: {random: uniform, low: 0, high: 1, n: 2, seed: 1}\n"
     "criteria: ['residual_heave_m < 1']\noperability: {x: g.gain, y: g.bias}\n", 6, "without cells"),
    ("axes: [1, 2]\n", 2, "axes must be a mapping"),
    ("axes:\n  g.gain: [1, 2\n", None, "YAML error"),
    ("stop_time: -1\n", 2, "stop_time is -1"),
    ("parameters: {g.gain: heavy}\naxes:\n  g.bias: [1, 2]\n", 2, "value 'heavy' does not fit Real variable"),
    ("parameters: {g.gain: 2}\naxes:\n  g.gain: [1, 2]\n", 2, "g.gain is fixed and swept at once"),
    ("axes:\n  g.gain: [1, 2]\n  latin_hypercube: {n: 3, seed: 1, parameters: {g.gain: [0, 1]}}\n", 4,
     "g.gain is swept twice"),
    ("axes:\n  g.gain: [1, 2]\nseeds: {n: 2, parameter: g.gain}\n", 4, "is also an axis"),
]


@pytest.mark.parametrize("body, line, message", BAD, ids=[b[2][:32] for b in BAD])
def test_bad_sweep_file_names_file_line_and_exits_2(gain_folder, capsys, body, line, message):
    path = _sweep(gain_folder, body)
    code = main(["sweep", str(path), "--out", str(gain_folder / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert f"{path}:{line}:" in err if line is not None else str(path) in err
    assert len(err.strip().splitlines()) == 1
    assert not (gain_folder / "out").exists()


def test_missing_scenario_is_named_with_its_line(gain_folder, capsys):
    path = write(gain_folder, "sweep.yaml", "name: s\nscenario: nowhere.yaml\n")
    assert main(["sweep", str(path)]) == 2
    assert f"{path}:2: scenario 'nowhere.yaml' not found" in capsys.readouterr().err


def test_a_scenario_that_fails_its_own_checks_is_reported_before_any_case_runs(gain_folder, capsys):
    scenario = write(gain_folder, "scenario.yaml", "system: SystemStructure.ssd\nstop_time: 1\n"
                                                   "operator:\n  g.y: [[0, 0]]\n")
    path = _sweep(gain_folder, "axes:\n  g.gain: [1, 2]\n")
    assert main(["sweep", str(path), "--out", str(gain_folder / "out")]) == 2
    assert f"{scenario}:4: g.y is a output" in capsys.readouterr().err  # the timeline's own line
    assert not (gain_folder / "out").exists()


def test_bad_sweep_file_exits_2_without_traceback_from_the_command(gain_folder):
    path = _sweep(gain_folder, "axes:\n  g.gain: {start: 1, stop: 3}\n")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", str(path)], capture_output=True,
                          text=True, cwd=REPO)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and f"{path}:3:" in proc.stderr


def test_dask_options_without_dask_installed_say_how_to_get_it(gain_folder, capsys, monkeypatch):
    path = _sweep(gain_folder, "axes:\n  g.gain: [1, 2]\n")
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    assert main(["sweep", str(path), "--dask-local", "--out", str(gain_folder / "out")]) == 2
    err = capsys.readouterr().err
    assert "Dask distributed is not installed" in err and "pip install 'cranesim[dask]'" in err


@pytest.mark.parametrize("args, message", [(["--workers", "0"], "--workers 0"),
                                           (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
                                            "--workers does not apply with --scheduler")])
def test_bad_command_line_options_exit_2(gain_folder, capsys, args, message):
    path = _sweep(gain_folder, "axes:\n  g.gain: [1, 2]\n")
    assert main(["sweep", str(path), "--out", str(gain_folder / "out"), *args]) == 2
    assert message in capsys.readouterr().err


def test_dry_run_lists_the_cases_without_running_them(gain_folder, capsys):
    path = _sweep(gain_folder, "axes:\n  g.gain: [1, 2]\n  g.bias: {start: 0, stop: 1, num: 3}\n")
    assert main(["sweep", str(path), "--dry-run", "--out", str(gain_folder / "out")]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith("6 cases") and "g.gain=2, g.bias=0.5" in out
    assert not (gain_folder / "out").exists()
