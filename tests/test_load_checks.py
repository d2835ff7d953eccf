"""Values checked at load against the model description's min/max, every problem of a file
reported, and each blamed where it was written (issue 23, items 3 and 9)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from conftest import REPO

from orchestrator.formats.ssp import Parameter, ParameterBinding, ParameterSet, read_ssd, write_ssv
from orchestrator.model.wiring import write_system

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO, timeout=600)


def _bad_input(proc):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stderr


def test_a_set_value_below_the_declared_minimum_exits_2_naming_the_limit_and_the_command_line(tmp_path):
    err = _bad_input(_cli("run", IDEAL, "--set", "crane.load.mass=-5", "--out", tmp_path / "out"))
    assert "crane.load.mass: -5 kg is below the minimum 1 kg" in err
    assert "command line, --set" in err
    assert not (tmp_path / "out" / "results.csv").exists()


def test_an_integer_beyond_its_declared_range_exits_2_naming_the_limit(tmp_path):
    # sea.kind is 0..3: a 7 used to reach the unit and fail the run at its first step
    err = _bad_input(_cli("run", IDEAL, "--set", "ship.sea.kind=7", "--out", tmp_path / "out"))
    assert "ship.sea.kind" in err and "maximum 3" in err and "command line, --set" in err


def test_a_scenario_parameter_out_of_its_limits_names_the_scenario_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""\
        system: {IDEAL}
        stop_time: 1
        parameters:
          ship.heave.amplitude: 0.0
          crane.load.mass: -5
    """))
    err = _bad_input(_cli("run", path, "--out", tmp_path / "out"))
    assert f"{path}:5: crane.load.mass: -5 kg is below the minimum 1 kg" in err


def test_a_bad_set_on_a_scenario_run_is_blamed_on_the_command_line_not_the_scenario(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(f"system: {IDEAL}\nstop_time: 1\n")
    err = _bad_input(_cli("run", path, "--set", "crane.wire.EA=0", "--out", tmp_path / "out"))
    assert "command line, --set" in err and "below the minimum 1 N" in err
    assert str(path) not in err


def test_a_scenario_value_of_the_wrong_type_names_its_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(f"system: {IDEAL}\nstop_time: 1\nparameters:\n  ship.sea.kind: 1.5\n")
    err = _bad_input(_cli("run", path, "--out", tmp_path / "out"))
    assert f"{path}:4:" in err and "does not fit Integer" in err


def test_every_out_of_limit_binding_in_an_ssd_and_its_ssv_is_reported_with_its_file_and_line(tmp_path):
    folder = tmp_path / "system"
    folder.mkdir()
    write_ssv(ParameterSet("crane", [Parameter("wire.EA", "Real", -1.0)]), folder / "crane.ssv")
    structure = read_ssd(IDEAL)
    crane = next(c for c in structure.components if c.name == "crane")
    crane.bindings.append(ParameterBinding(ParameterSet("inline", [Parameter("load.mass", "Real", 0.5)])))
    crane.bindings.append(ParameterBinding(ParameterSet("crane", [Parameter("wire.EA", "Real", -1.0)],
                                                        source=folder / "crane.ssv"), source="crane.ssv"))
    ssd = write_system(structure, folder)
    err = _bad_input(_cli("validate", ssd))
    assert "2 problems" in err
    lines = err.splitlines()
    mass = next(x for x in lines if "crane.load.mass" in x)
    ea = next(x for x in lines if "crane.wire.EA" in x)
    assert f"{ssd}:" in mass and "below the minimum 1 kg" in mass
    assert "crane.ssv:" in ea and "below the minimum 1 N" in ea


def test_every_mistake_of_a_scenario_file_is_reported_with_its_line(tmp_path):
    # one per section: a section with a mistake is left out and the rest read again
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""\
        system: {IDEAL}
        stop_time: 1
        base_step: -1
        parameters:
          crane.load.mass: [1, 2]
        operator:
          control.cmd.vz: [[0, 0], [2, 1], [1, 0]]
        assert:
          - no_such_kpi > 1
    """))
    err = _bad_input(_cli("run", path, "--out", tmp_path / "out"))
    assert "4 problems" in err
    for line, text in ((3, "base_step is -1"), (5, "crane.load.mass must be a number"),
                       (7, "time 1 comes before 2"), (9, "names no_such_kpi, not KPIs")):
        assert any(f"{path}:{line}:" in x and text in x for x in err.splitlines()), (line, text, err)


def test_every_unknown_input_a_scenario_drives_is_reported_against_the_system(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""\
        system: {IDEAL}
        stop_time: 1
        operator:
          control.cmd.nope: [[0, 0]]
          control.cmd.vz: [[0, 0]]
          crane.load.z: [[0, 1]]
    """))
    err = _bad_input(_cli("run", path, "--out", tmp_path / "out"))
    assert "2 problems" in err
    assert f"{path}:4: control has no variable 'cmd.nope'" in err
    assert f"{path}:6: crane.load.z is a output" in err
