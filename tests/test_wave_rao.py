"""RAOs: the parametric second-order RAO and tabulated RAOs read from CSV."""

import math

import numpy as np
import pytest

from units.wave.model import MOTION_ROWS, SEA_REGULAR, SeaParameters, ShipMotionModel, ShipMotionParameters
from units.wave.rao import (
    CSV_COLUMNS,
    DATA_DIR,
    EXAMPLE_TABLE_COMMENT,
    ParametricRaos,
    SecondOrderRao,
    TabulatedRaos,
    example_table,
    tabulate,
    wave_number,
)

ROW = {name: i for i, name in enumerate(MOTION_ROWS)}


@pytest.mark.parametrize("period, zeta, gain", [(8.0, 0.35, 1.0), (12.0, 0.1, 0.8), (5.0, 0.05, 1.3)])
def test_second_order_rao_gain_and_phase_at_natural_frequency_and_long_periods(period, zeta, gain):
    rao = SecondOrderRao(period, zeta, gain)
    wn = 2.0 * math.pi / period
    at_resonance = complex(rao.transfer(wn))
    assert abs(at_resonance) == pytest.approx(gain / (2.0 * zeta), rel=1e-12)
    assert np.angle(at_resonance) == pytest.approx(-math.pi / 2, abs=1e-12)  # lags a quarter period
    long_wave = complex(rao.transfer(1e-4 * wn))  # period 10^4 times the natural one
    assert abs(long_wave) == pytest.approx(gain, rel=1e-7)
    assert np.angle(long_wave) == pytest.approx(0.0, abs=1e-3)
    short_wave = complex(rao.transfer(100.0 * wn))
    assert abs(short_wave) == pytest.approx(gain / 1e4, rel=1e-3)  # falls as (wn / w)^2
    assert abs(np.angle(short_wave)) == pytest.approx(math.pi, abs=1e-2)


def test_parametric_rotations_follow_the_wave_slope_of_long_waves():
    raos = ParametricRaos()
    heading = 2.0  # waves travelling to forward-port: both slopes present
    w = np.array([1e-5])  # periods of days: the second-order lag 2 zeta w / wn is below 1e-4
    k = float(wave_number(w)[0])
    heave, roll, pitch = raos.evaluate(w, heading)[:3, 0]
    assert heave == pytest.approx(1.0, abs=1e-4)
    # Surface a cos(wt - k(x cos b + y sin b)); the deck follows it: roll = d eta/dy, pitch = -d eta/dx,
    # a quarter period behind the elevation.
    assert roll == pytest.approx(-1j * k * math.sin(heading), rel=1e-4)
    assert pitch == pytest.approx(1j * k * math.cos(heading), rel=1e-4)


def test_parametric_roll_at_its_natural_frequency_in_beam_seas():
    raos = ParametricRaos()
    wn = raos.roll.natural_frequency
    roll = complex(raos.evaluate([wn], math.pi / 2)[1, 0])
    k = wn * wn / 9.80665
    assert abs(roll) == pytest.approx(k / (2 * raos.roll.damping_ratio), rel=1e-12)
    assert abs(np.angle(roll)) == pytest.approx(math.pi, abs=1e-12)  # half a period behind the elevation
    assert raos.evaluate([wn], 0.0)[1, 0] == 0  # following seas do not roll the ship


def test_regular_wave_at_the_heave_natural_period_gives_the_resonant_response_a_quarter_period_late():
    raos = ParametricRaos(heave=SecondOrderRao(9.0, 0.2, 1.0))
    sea = SeaParameters(kind=SEA_REGULAR, hs=2.0, tp=9.0)
    params = ShipMotionParameters(sea=sea, ramp_time=0.0, raos=raos)
    model = ShipMotionModel(params)
    omega = 2 * math.pi / 9.0
    crest = 9.0 * 4  # elevation crest (phase 0) at multiples of the period
    assert model.motion(crest)[ROW["wave_elevation"]] == pytest.approx(1.0, abs=1e-12)
    # Response a |H| cos(w t - pi/2): its crest comes a quarter period after the wave's.
    assert model.motion(crest + 9.0 / 4)[ROW["heave"]] == pytest.approx(1.0 / (2 * 0.2), abs=1e-12)
    assert model.motion(crest)[ROW["heave"]] == pytest.approx(0.0, abs=1e-12)
    assert model.motion(crest)[ROW["heave_rate"]] == pytest.approx(omega * 2.5, rel=1e-12)


def test_table_sampled_from_parametric_raos_interpolates_back_to_them():
    raos = ParametricRaos()
    freqs = np.linspace(0.05, 3.0, 120)
    heads = np.linspace(0.0, math.pi, 25)
    table = tabulate(raos, freqs, heads)
    w = np.linspace(0.1, 2.9, 57) + 0.003  # between grid points
    for heading in (0.3, 1.234, 2.6):
        got = table.evaluate(w, heading)
        want = raos.evaluate(w, heading)
        # Linear interpolation on a 0.025 rad/s x 7.5 degree grid: error of order the
        # second derivative times spacing^2 / 8, below 2 % of the peak response per DOF.
        for d in range(3):
            err = np.max(np.abs(got[d] - want[d])) / np.max(np.abs(want[d]))
            assert err < 0.02, (heading, d, err)


def test_table_exact_at_its_grid_points():
    table = example_table()
    for h in (0, 5, 12):
        values = table.evaluate(table.frequency, float(table.heading[h]))
        np.testing.assert_allclose(np.abs(values), table.amplitude[:, h, :], rtol=1e-12, atol=1e-15)


def test_table_over_half_the_circle_is_mirrored_with_roll_reversed():
    table = example_table()
    w = np.array([0.4, 0.7, 1.1])
    starboard = table.evaluate(w, 1.0)
    port = table.evaluate(w, 2.0 * math.pi - 1.0)
    np.testing.assert_allclose(port[0], starboard[0], rtol=1e-12)
    np.testing.assert_allclose(port[2], starboard[2], rtol=1e-12)
    np.testing.assert_allclose(port[1], -starboard[1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(port[3], starboard[3], rtol=1e-12)  # surge as heave and pitch
    np.testing.assert_allclose(port[4:], -starboard[4:], rtol=1e-12, atol=1e-15)  # sway and yaw as roll
    # And the parametric RAOs agree that this is the physics.
    raos = ParametricRaos()
    mirrored = raos.evaluate(w, 2.0 * math.pi - 1.0)
    np.testing.assert_allclose(mirrored[[1, 4, 5]], -raos.evaluate(w, 1.0)[[1, 4, 5]], rtol=1e-12)
    np.testing.assert_allclose(mirrored[[0, 2, 3]], raos.evaluate(w, 1.0)[[0, 2, 3]], rtol=1e-12)


def test_a_heave_roll_pitch_table_is_read_with_no_horizontal_motion(tmp_path):
    path = tmp_path / "three.csv"
    path.write_text(",".join(CSV_COLUMNS[:8]) + "\n0.1,0,1,0,0,0,0,0\n0.2,0,1,0,0,0,0,0\n")
    rao = TabulatedRaos.from_csv(path).evaluate([0.15], 0.0)
    assert rao[0, 0] == pytest.approx(1.0) and np.all(rao[3:] == 0.0)


def test_table_all_round_is_periodic_in_heading():
    raos = ParametricRaos()
    heads = np.deg2rad(np.arange(0.0, 360.0, 15.0))
    table = tabulate(raos, np.linspace(0.1, 2.0, 20), heads)
    w = np.array([0.5, 1.0])
    np.testing.assert_allclose(table.evaluate(w, math.radians(352.5)),
                               table.evaluate(w, math.radians(352.5 - 360.0)), rtol=1e-12)
    between = table.evaluate(w, math.radians(352.5))
    assert np.all(np.abs(between[0]) > 0)


def test_table_phase_interpolates_the_short_way_round():
    freqs = np.array([0.5, 1.0])
    amp = np.ones((6, 1, 2))
    phase = np.zeros((6, 1, 2))
    phase[:, 0, 0], phase[:, 0, 1] = math.radians(170.0), math.radians(-170.0)
    table = TabulatedRaos(freqs, np.array([0.0]), amp, phase)
    mid = table.evaluate([0.75], 0.0)[0, 0]
    assert abs(np.angle(mid)) == pytest.approx(math.pi, abs=1e-12)  # 180 degrees, not 0


def test_table_frequency_range_clamps_below_and_is_zero_above():
    table = example_table()
    values = table.evaluate([0.01, 5.0], 1.0)
    np.testing.assert_allclose(values[:, 0], table.evaluate([table.frequency[0]], 1.0)[:, 0], rtol=1e-12)
    assert np.all(values[:, 1] == 0)


def test_csv_round_trip(tmp_path):
    table = example_table()
    path = tmp_path / "rao.csv"
    table.write_csv(path, "a comment\nover two lines")
    back = TabulatedRaos.from_csv(path)
    np.testing.assert_array_equal(back.frequency, table.frequency)
    np.testing.assert_array_equal(back.heading, table.heading)
    np.testing.assert_array_equal(back.amplitude, table.amplitude)
    np.testing.assert_array_equal(back.phase, table.phase)


def test_shipped_example_csv_is_the_example_table(tmp_path):
    """The shipped table holds the example table's values, compared by value, not by text.

    The values come from numpy's vectorised math functions, whose SIMD paths differ by
    machine in the last bit or two (observed: ...086408586 against ...086408589, 2e-16
    relative), so the digits repr() writes are not stable across machines. rtol 1e-12 is
    four orders of magnitude above that spread and far below anything physical (an RAO is
    not known to better than 1e-3). Phases are compared on the unit circle, so a phase at
    +pi on one machine and -pi on another still agrees.
    """
    shipped_path = DATA_DIR / "rao_example.csv"
    shipped = TabulatedRaos.from_csv(shipped_path)
    fresh_path = tmp_path / "fresh.csv"
    example_table().write_csv(fresh_path, EXAMPLE_TABLE_COMMENT)
    fresh = TabulatedRaos.from_csv(fresh_path)
    regenerate = "regenerate with: python -m units.wave.rao units/wave/data/rao_example.csv"

    def header(path):
        """The comment lines and the column headings: everything but the numbers."""
        lines = path.read_text(encoding="utf-8").splitlines()
        comments = [line for line in lines if line.startswith("#")]
        return comments, lines[len(comments)]

    assert header(shipped_path) == header(fresh_path), regenerate  # the comment and the column headings
    assert header(shipped_path)[1] == ",".join(CSV_COLUMNS)
    assert shipped.amplitude.shape == (6, 13, 30)
    _assert_same_table(shipped, fresh, regenerate)


def _assert_same_table(a: TabulatedRaos, b: TabulatedRaos, message: str = "") -> None:
    assert a.amplitude.shape == b.amplitude.shape and a.phase.shape == b.phase.shape, message
    np.testing.assert_allclose(a.frequency, b.frequency, rtol=1e-12, atol=0.0, err_msg=message)
    np.testing.assert_allclose(a.heading, b.heading, rtol=1e-12, atol=1e-15, err_msg=message)
    np.testing.assert_allclose(a.amplitude, b.amplitude, rtol=1e-12, atol=1e-15, err_msg=message)
    np.testing.assert_allclose(np.exp(1j * a.phase), np.exp(1j * b.phase), rtol=0.0, atol=1e-12, err_msg=message)


@pytest.mark.parametrize("field, index", [("amplitude", (0, 3, 7)), ("phase", (2, 5, 11))])
def test_example_table_comparison_catches_a_value_changed_by_one_part_in_a_billion(field, index):
    shipped = TabulatedRaos.from_csv(DATA_DIR / "rao_example.csv")
    changed = TabulatedRaos.from_csv(DATA_DIR / "rao_example.csv")
    getattr(changed, field)[index] *= 1.0 + 1e-9
    with pytest.raises(AssertionError):
        _assert_same_table(shipped, changed)


def test_example_table_comparison_takes_a_phase_of_pi_and_minus_pi_as_equal():
    shipped = TabulatedRaos.from_csv(DATA_DIR / "rao_example.csv")
    wrapped = TabulatedRaos.from_csv(DATA_DIR / "rao_example.csv")
    shipped.phase[1, 0, 0], wrapped.phase[1, 0, 0] = math.pi, -math.pi
    _assert_same_table(shipped, wrapped)


@pytest.mark.parametrize("content, message", [
    ("frequency,heading,heave_amp\n0.1,0,1\n", "lacks columns"),
    (",".join(CSV_COLUMNS[:8]) + "\n0.1,0,1,0,0,0,0,0\n0.2,0,1,0,0,0,0,0\n0.1,1,1,0,0,0,0,0\n", "grid"),
    (",".join(CSV_COLUMNS[:8]) + "\n0.1,0,1,0,0,0,0,0\n0.2,0,x,0,0,0,0,0\n", "non-numeric"),
    (",".join(CSV_COLUMNS[:10]) + "\n0.1,0,1,0,0,0,0,0,1,0\n0.2,0,1,0,0,0,0,0,1,0\n", "lacks columns"),
])
def test_bad_csv_is_rejected_with_a_reason(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        TabulatedRaos.from_csv(path)


def test_heading_outside_a_partial_table_is_an_error():
    table = tabulate(ParametricRaos(), np.linspace(0.1, 2.0, 5), np.array([0.0, 0.5, 1.0]))
    with pytest.raises(ValueError, match="outside"):
        table.evaluate([1.0], 3.0)
