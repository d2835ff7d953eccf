"""Anti-sway's speed limit against what the crane's rate limits allow (the controller slave's warning)."""

from __future__ import annotations

import math

import pytest

from units.control.cranesim_crane_controller import CraneController


def _initialised(vmax: float) -> list[str]:
    slave = CraneController(instance_name="control", resources=".")
    slave.antisway_vmax = vmax
    slave.slew_angle, slave.boom_angle, slave.jib_angle = 0.0, math.pi / 4, -math.pi / 3
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return [m.msg for m in slave.log_queue]


def test_an_antisway_speed_above_what_the_rate_limits_allow_is_warned_with_the_achievable_speeds():
    # At the default attitude the luffing cylinders (0.3 m/s each) cap the radial tip speed
    # at 1.60 m/s; the slew (0.2 rad/s at 23 m reach) the tangential one at 4.6 m/s.
    messages = _initialised(4.0)
    assert any("antisway.vmax = 4 m/s" in m and "1.60 m/s radially" in m for m in messages), messages


@pytest.mark.parametrize("vmax", [0.5, 1.5])
def test_an_antisway_speed_the_crane_can_give_passes_without_a_word(vmax):
    assert not [m for m in _initialised(vmax) if "antisway.vmax" in m]
