"""The operability table on a synthetic sweep.csv (tests/sweep_data/synthetic_sweep.csv), where
every fraction is known by hand: failed, crashed and KPI-less cases are counted, never judged."""

from __future__ import annotations

import math

import pytest
from sweep_data.systems import HERE

from orchestrator.formats.expressions import compile_expression
from orchestrator.sweeps.operability import criteria_met, missing_kpis, operability_table, read_sweep_csv
from orchestrator.sweeps.spec import Criterion, OperabilitySpec

CRITERIA = [Criterion(s, compile_expression(s), i) for i, s in
            enumerate(["residual_heave_m < 0.2", "dynamic_amplification_factor < 1.3"], 1)]
SPEC = OperabilitySpec(x="ship.sea.Tp", y="ship.sea.Hs", compare="control.mode.ahc",
                       labels={0: "without AHC", 1: "with AHC"})
# (ahc, Tp, Hs): (cases, evaluated, operable), worked out from the CSV by hand
EXPECTED = {(0, 6, 1): (2, 2, 1), (0, 6, 2): (2, 1, 0), (0, 8, 1): (2, 1, 0), (0, 8, 2): (2, 0, 0),
            (1, 6, 1): (2, 2, 1), (1, 6, 2): (2, 2, 2), (1, 8, 1): (2, 2, 2), (1, 8, 2): (2, 2, 1)}


@pytest.fixture
def rows():
    return read_sweep_csv(HERE / "synthetic_sweep.csv")


def test_csv_values_come_back_typed(rows):
    assert rows[0]["ship.sea.Hs"] == 1 and rows[0]["residual_heave_m"] == 0.5
    assert rows[5]["residual_heave_m"] is None and rows[5]["status"] == "failed"


def test_each_cell_counts_its_cases_the_judged_ones_and_those_meeting_every_criterion(rows):
    table = operability_table(rows, CRITERIA, SPEC)
    assert table.compare_values == [0, 1] and table.x_values == [6, 8] and table.y_values == [1, 2]
    for (c, x, y), (cases, evaluated, operable) in EXPECTED.items():
        cell = table.cell(x, y, c)
        assert (cell.cases, cell.evaluated, cell.operable) == (cases, evaluated, operable), (c, x, y)
    assert math.isnan(table.cell(8, 2, 0).fraction)  # both crashed: unknown, not 'not operable'
    assert table.cell(6, 2, 1).fraction == 1.0 and table.cell(8, 2, 1).fraction == 0.5


def test_a_case_is_judged_only_when_completed_with_finite_kpis():
    assert criteria_met(CRITERIA, "completed", {"residual_heave_m": 0.1, "dynamic_amplification_factor": 1.0})
    assert criteria_met(CRITERIA, "completed", {"residual_heave_m": 0.2, "dynamic_amplification_factor": 1.0}) \
        is False  # a strict bound
    assert criteria_met(CRITERIA, "completed", {"residual_heave_m": 0.1}) is None
    assert criteria_met(CRITERIA, "completed", {"residual_heave_m": math.nan,
                                                "dynamic_amplification_factor": 1.0}) is None
    assert criteria_met(CRITERIA, "failed", {"residual_heave_m": 0.1, "dynamic_amplification_factor": 1.0}) is None


def test_missing_kpis_are_counted_over_completed_cases(rows):
    assert missing_kpis(CRITERIA, rows) == {"dynamic_amplification_factor": 1}


def test_table_is_written_as_long_csv_text_and_side_by_side_heat_map(rows, tmp_path):
    table = operability_table(rows, CRITERIA, SPEC)
    lines = table.write_csv(tmp_path / "operability.csv").read_text().splitlines()
    assert lines[0] == "control.mode.ahc,ship.sea.Tp,ship.sea.Hs,cases,evaluated,operable,fraction"
    assert "0,8,2,2,0,0," in lines and "1,6,2,2,2,2,1.0" in lines and "0,6,1,2,2,1,0.5" in lines
    assert len(lines) == 9
    text = table.to_text().splitlines()
    assert text[1] == "control.mode.ahc = 0 (without AHC)"
    assert text[3].split() == ["2", "0.00*", "-*"]  # Hs 2 first: the largest sea on top
    assert text[4].split() == ["1", "0.50", "0.00*"]
    assert "some cases of the cell did not complete" in text[-1]
    png = table.heatmap(tmp_path / "operability.png", "synthetic")
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import struct

    width, height = struct.unpack(">II", data[16:24])
    assert width > 1.6 * height  # two panels side by side


def test_without_compare_every_case_of_a_cell_is_pooled(rows, tmp_path):
    table = operability_table(rows, CRITERIA, OperabilitySpec(x="ship.sea.Tp", y="ship.sea.Hs"))
    assert table.compare_values == [None]
    cell = table.cell(6, 1)
    assert (cell.cases, cell.evaluated, cell.operable) == (4, 4, 2)
    assert table.to_text().splitlines()[1] == "all cases"
    assert table.heatmap(tmp_path / "one.png").is_file()
