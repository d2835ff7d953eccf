"""Sweeps as a newcomer meets them (issue 23, items 1 and 11): the shipped operability sweep,
heat-map axes with units, the operability.x/y message, and KPIs whose window a short sweep
does not reach named as such."""

from __future__ import annotations

import textwrap

import pytest
from conftest import REPO
from sweep_data.systems import HERE

from orchestrator.errors import InputError
from orchestrator.formats.expressions import compile_expression
from orchestrator.scenario.scenario import Scenario
from orchestrator.sweeps.operability import axis_labels, operability_table, read_sweep_csv
from orchestrator.sweeps.spec import Criterion, OperabilitySpec, load_sweep
from orchestrator.sweeps.sweep import run_sweep

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"


def test_heat_map_axes_carry_the_parameters_units_from_the_model_description(tmp_path, monkeypatch):
    system = Scenario.load(REPO / "scenarios" / "sweeps" / "heave_hold.yaml").simulation().system
    labels = axis_labels(system, ["ship.sea.Hs", "ship.sea.Tp", "control.mode.ahc"])
    assert labels == {"ship.sea.Hs": "ship.sea.Hs [m]", "ship.sea.Tp": "ship.sea.Tp [s]",
                      "control.mode.ahc": "control.mode.ahc"}
    from matplotlib.figure import Figure

    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: (drawn.append(fig), real_savefig(fig, *a, **k)))
    criteria = [Criterion(s, compile_expression(s), 1) for s in ["residual_heave_m < 0.2"]]
    table = operability_table(read_sweep_csv(HERE / "synthetic_sweep.csv"), criteria,
                              OperabilitySpec(x="ship.sea.Tp", y="ship.sea.Hs", compare="control.mode.ahc"))
    assert table.heatmap(tmp_path / "o.png", "t", labels).is_file()
    axes = drawn[0].axes
    assert axes[0].get_xlabel() == "ship.sea.Tp [s]" and axes[0].get_ylabel() == "ship.sea.Hs [m]"


@pytest.mark.parametrize("compare, expected", [("", "each of x and y"), ("  compare: ship.sea.Tp\n",
                                                                       "each of x, y and compare")])
def test_operability_on_one_parameter_twice_asks_for_different_ones_without_counting_three(tmp_path, compare,
                                                                                            expected):
    (tmp_path / "s.yaml").write_text(f"system: {IDEAL}\nstop_time: 1\n")
    path = tmp_path / "sweep.yaml"
    path.write_text("scenario: s.yaml\naxes:\n  ship.sea.Hs: [1, 2]\n  ship.sea.Tp: [6, 8]\n"
                    "criteria: ['residual_heave_m < 1']\noperability:\n  x: ship.sea.Hs\n  y: ship.sea.Hs\n" + compare)
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.line == 8 and f"a different swept parameter for {expected}" in str(err.value)
    assert "three" not in str(err.value)


def test_a_sweep_too_short_for_its_kpi_window_says_so_instead_of_blaming_the_signals(tmp_path):
    (tmp_path / "s.yaml").write_text(textwrap.dedent(f"""\
        system: {IDEAL}
        stop_time: 40
        kpis: {{window: [26, 36]}}
    """))
    path = tmp_path / "sweep.yaml"
    path.write_text("scenario: s.yaml\nstop_time: 0.05\naxes:\n  crane.load.mass: [9000, 11000]\n"
                    "criteria: ['residual_heave_m < 1']\n")
    messages: list[str] = []
    report = run_sweep(path, out_dir=tmp_path / "out", workers=1, log=messages.append)
    assert report.count("completed") == 2
    text = "\n".join(messages)
    assert "KPI residual_heave_m was not evaluated in 2 completed case(s) (window 26-36 s lies beyond the stop " \
           "time 0.05 s)" in text
    assert "no signal" not in text
