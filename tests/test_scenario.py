"""Scenario files: operator timelines, time and condition events, KPIs, assertions, and
clear errors (file, line, field) for every mistake."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import REPO, gain_chain

from orchestrator.errors import InputError
from orchestrator.scenario.scenario import Scenario


@pytest.fixture
def gain_system(system_builder):
    gain_chain(system_builder, 10.0)
    return system_builder.folder


def _scenario(folder, body: str):
    path = folder / "scenario.yaml"
    path.write_text("system: SystemStructure.ssd\n" + textwrap.dedent(body))
    return path


def _run(path, *extra):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out",
                           str(path.parent / "out"), *extra], capture_output=True, text=True, cwd=REPO)


def _results(folder):
    from orchestrator.observers.recording import read_csv

    return read_csv(folder / "out" / "results.csv"), json.loads((folder / "out" / "summary.json").read_text())


def test_operator_timeline_is_piecewise_linear(gain_system):
    path = _scenario(gain_system, """
        stop_time: 3
        operator:
          g.u: [[0, 0], [1, 0], [2, 1], [3, 1]]
        outputs: {interval: 0.01, variables: ["g.u", "g.y"]}
    """)
    proc = _run(path)
    assert proc.returncode == 0, proc.stderr
    data, _ = _results(gain_system)
    t, u = data["time"], data["g.u"]
    expected = np.interp(t, [0, 1, 2, 3], [0, 0, 1, 1])
    # The input is sampled at the start of each step; the recorder sees it after the step at t + h.
    np.testing.assert_allclose(u[1:], expected[:-1], atol=1e-12)


def test_time_events_override_bias_and_reset_like_libcosim(gain_system):
    path = _scenario(gain_system, """
        stop_time: 4
        events:
          - {time: 1, model: g, variable: u, action: override, value: 3}
          - {time: 2, model: h, variable: u, action: bias, value: 10}
          - {time: 3, model: g, variable: u, action: reset}
        outputs: {variables: ["g.u", "h.u", "h.y"]}
    """)
    proc = _run(path)
    assert proc.returncode == 0, proc.stderr
    data, summary = _results(gain_system)
    t = data["time"]

    def at(name, time):
        return data[name][np.argmin(np.abs(t - time))]

    assert at("g.u", 0.5) == 0 and at("g.u", 1.5) == 3 and at("g.u", 3.5) == 0
    assert at("h.u", 1.5) == pytest.approx(6.0)  # 2 * 3 through the connection
    assert at("h.u", 2.5) == pytest.approx(16.0)  # + bias 10
    assert at("h.u", 3.5) == pytest.approx(10.0)  # g is reset to 0; the bias on h stays
    assert [e["action"] for e in summary["events"]] == ["override", "bias", "reset"]


def test_condition_event_fires_once_when_it_becomes_true(gain_system):
    path = _scenario(gain_system, """
        stop_time: 3
        operator:
          g.u: [[0, 0], [3, 3]]
        events:
          - {when: "h.y > 2.0", model: h, variable: u, action: override, value: -1}
        outputs: {variables: ["h.u", "h.y", "g.y"]}
    """)
    proc = _run(path)
    assert proc.returncode == 0, proc.stderr
    data, summary = _results(gain_system)
    (event,) = summary["events"]
    assert event["kind"] == "condition" and 1.0 <= event["time"] <= 1.05
    assert np.all(data["h.u"][data["time"] > event["time"] + 0.02] == -1)


def test_numbers_with_an_exponent_are_numbers(gain_system):
    # PyYAML (YAML 1.1) alone reads 1e-1 and 2.5e0 as text; a quoted one stays text
    path = _scenario(gain_system, """
        stop_time: 1e0
        parameters: {g.gain: 2.5e0}
        events:
          - {time: 5e-1, model: g, variable: u, action: override, value: 4E-1}
        outputs: {interval: 1e-1, variables: ["g.u", "g.y"]}
    """)
    scenario = Scenario.load(path)
    assert scenario.stop_time == 1.0 and scenario.output_interval == 0.1
    proc = _run(path)
    assert proc.returncode == 0, proc.stderr
    data, _ = _results(gain_system)
    assert data["g.y"][-1] == pytest.approx(2.5 * 0.4)
    quoted = _scenario(gain_system, """
        stop_time: "1e0"
    """)
    with pytest.raises(InputError, match="stop_time"):
        Scenario.load(quoted)


def test_failed_assertion_exits_1_and_says_which(gain_system):
    path = _scenario(gain_system, """
        stop_time: 1
        assert: ["residual_heave_m < 1"]
    """)
    proc = _run(path)
    assert proc.returncode == 1
    _, summary = _results(gain_system)
    (a,) = summary["assertions"]
    assert not a["passed"] and "not available" in a["reason"]
    assert "FAIL" in proc.stdout


BAD = [
    ("stop_time: -1\n", 2, "stop_time is -1"),
    ("stop_time: 1\nbogus: 3\n", 3, "unknown field 'bogus'"),
    ("stop_time: 1\noperator:\n  g.u: [[0, 0], [2]]\n", 4, "is not [time, value]"),
    ("stop_time: 1\noperator:\n  g.u: [[1, 0], [0, 1]]\n", 4, "comes before"),
    # a timeline's mistake is on its own line, below operator: (issue 23)
    ("stop_time: 1\noperator:\n  nowhere.u: [[0, 0]]\n", 4, "instance 'nowhere' is not in the system"),
    ("stop_time: 1\noperator:\n  g.y: [[0, 0]]\n", 4, "is a output; timelines and events act on inputs"),
    ("stop_time: 1\nevents:\n  - {time: 1, model: g, variable: u, action: explode, value: 1}\n", 4,
     "event action 'explode'"),
    ("stop_time: 1\nevents:\n  - {model: g, variable: u, action: override, value: 1}\n", 4,
     "exactly one of time: or when:"),
    ("stop_time: 1\nevents:\n  - {when: 'import os', model: g, variable: u, action: reset}\n", 4,
     "not a valid expression"),
    ("stop_time: 1\nassert: ['__import__(\"os\")']\n", 3, "is not allowed"),
    ("stop_time: 1\nassert: ['speed > 3']\n", 3, "not KPIs"),
    ("stop_time: 1\nparameters:\n  g.gain: [1, 2]\n", 4, "must be a number"),
    ("stop_time: 1\nparameters:\n  g.gainn: 2\n", None, "has no variable 'gainn'"),
    ("stop_time: 1\nparameters: !!python/object/apply:os.system ['true']\n", 3, "tags that construct objects"),
    ("stop_time: 1\nstop_time: 2\n", 3, "appears twice"),
    ("stop_time: [1\n", None, "YAML error"),
    ("stop_time: 1\nkpis: {window: [5, 2]}\n", 3, "kpis.window"),
    ("stop_time: 1\noutputs: {interval: 0.015}\n", None, "not a multiple of the base step"),
]


@pytest.mark.parametrize("body, line, message", BAD, ids=[b[2][:30] for b in BAD])
def test_bad_scenario_names_file_line_and_field_and_exits_2(gain_system, body, line, message):
    path = gain_system / "scenario.yaml"
    path.write_text("system: SystemStructure.ssd\n" + body)
    proc = _run(path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert message in proc.stderr
    assert str(path) in proc.stderr
    if line is not None:
        assert f"{path}:{line}:" in proc.stderr


def test_missing_system_file_is_named(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("system: nowhere.ssd\nstop_time: 1\n")
    with pytest.raises(InputError, match=r"s.yaml:1: system 'nowhere.ssd' not found"):
        Scenario.load(path)
