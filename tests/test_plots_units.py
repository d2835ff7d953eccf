"""Units and names a reader of a results folder sees (issue 23, item 13): one unit for forces
on plots and pages (kN), friendly legends, the sway plot's settled band explained, each
column's unit in summary.json, and the replay page titled after the scenario."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from conftest import REPO

from orchestrator.reports.plots import make_plots


def _figures(monkeypatch):
    from matplotlib.figure import Figure

    drawn = {}
    real = Figure.savefig

    def record(fig, path, *args, **kwargs):
        drawn[str(path).rsplit("/", 1)[-1]] = fig
        return real(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    return drawn


def test_plots_give_forces_and_tension_in_kn_with_friendly_legends(tmp_path, monkeypatch):
    drawn = _figures(monkeypatch)
    t = np.linspace(0, 1, 11)
    arrays = {"time": t, "crane.wire.tension": 98100.0 + 0 * t, "crane.sway.x": 0.01 + 0 * t,
              "crane.sway.y": 0 * t, "hydraulics.boom_cyl.force": 2.5e6 + 0 * t,
              "hydraulics.jib_cyl.force": 1e6 + 0 * t,
              "hydraulics.slew.torque": 0 * t, "winch.motor.torque": 5e3 + 0 * t,
              "hydraulics.pump.pressure": 2e7 + 0 * t, "winch.pump.pressure": 1e7 + 0 * t}
    make_plots(arrays, tmp_path, "case")
    tension = drawn["tension.png"].axes[0]
    assert tension.get_ylabel() == "wire tension [kN]"
    assert np.allclose(tension.lines[0].get_ydata(), 98.1)
    forces = drawn["forces.png"].axes
    assert forces[0].get_ylabel() == "cylinder force [kN]" and np.allclose(forces[0].lines[0].get_ydata(), 2500.0)
    assert [x.get_text() for x in forces[0].get_legend().get_texts()] == ["boom cylinder", "jib cylinder"]
    assert [x.get_text() for x in forces[1].get_legend().get_texts()] == ["slew drive", "winch motor"]
    pressures = [x.get_text() for x in drawn["pressures.png"].axes[0].get_legend().get_texts()]
    assert "pump (hydraulics)" in pressures and "pump (winch)" in pressures  # two pumps: the instance says which
    sway = [x.get_text() for x in drawn["sway.png"].axes[0].get_legend().get_texts()]
    assert "\u00b11\u00b0: settled (sway_settle_time_s)" in sway and "sway in the ship's x-z plane" in sway


def test_the_pressures_plot_shows_each_motor_s_pressure_difference_as_the_paper_s_fig_11b(tmp_path, monkeypatch):
    drawn = _figures(monkeypatch)
    t = np.linspace(0, 1, 11)
    arrays = {"time": t, "winch.motor.p_a": 1.5e7 + 1e6 * t, "winch.motor.p_b": 2e6 + 0 * t,
              "winch.pump.pressure": 1.6e7 + 0 * t, "hydraulics.boom_cyl.p_a": 1e7 + 0 * t}
    make_plots(arrays, tmp_path, "case")
    absolute, difference = drawn["pressures.png"].axes
    assert len(absolute.lines) == 5  # four line pressures and the 350 bar limit
    assert difference.get_ylabel() == "pressure difference [bar]"
    (line,) = difference.lines
    assert np.allclose(line.get_ydata(), 130.0 + 10.0 * t)  # (p_a - p_b) / 1e5
    assert difference.get_legend().get_texts()[0].get_text() == "winch motor: p_a - p_b"


def test_without_a_motor_the_pressures_plot_has_the_line_pressures_alone(tmp_path, monkeypatch):
    drawn = _figures(monkeypatch)
    t = np.linspace(0, 1, 11)
    make_plots({"time": t, "hydraulics.boom_cyl.p_a": 1e7 + 0 * t, "hydraulics.boom_cyl.p_b": 5e6 + 0 * t},
               tmp_path, "case")
    assert len(drawn["pressures.png"].axes) == 1


def test_a_scenario_runs_folder_records_each_columns_unit_and_titles_its_replay_after_the_scenario(tmp_path):
    out = tmp_path / "some-folder"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(REPO / "scenarios" / "ahc_winch.yaml"),
                           "--stop-time", "0.2", "--out", str(out), "--quiet"], capture_output=True, text=True,
                          cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    units = summary["column_units"]
    assert list(units) == header  # every column, in the file's order
    assert units["time"] == "s" and units["crane.wire.tension"] == "N" and units["crane.load.z"] == "m"
    assert units["crane.load.contact"] is None  # a Boolean: the FMU gives it no unit
    assert "<title>cranesim replay: ahc_winch</title>" in (out / "replay.html").read_text()
