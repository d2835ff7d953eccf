"""The controller at the cylinders' end stops, closed loop on the ideal system (calm sea).

``limits.vertical_weight``'s promise: with a joint held at its soft stop, the tip keeps its
height and gives up horizontal speed first. An inward horizontal tip demand at the default
attitude raises the boom until its cylinder reaches the soft stop (stroke 2.95 m, about
17 s in); from there the jib alone is left in the luffing plane.
"""

from __future__ import annotations

import numpy as np

from orchestrator.crane.holding import apply_holding_efforts
from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.manipulators.events import Timeline, TimelineManipulator
from orchestrator.scenario.simulation import Simulation

SOFT_STOP = 3.0 - 0.05  # boom stroke minus KinematicLimits.stroke_margin (m)


def test_the_tip_keeps_its_height_within_a_centimetre_for_4_s_once_the_boom_is_at_its_soft_stop():
    sim = Simulation.from_ssd(SYSTEMS_DIR / "ideal" / "SystemStructure.ssd", parameters={"ship.sea.kind": 0})
    apply_holding_efforts(sim.system, set())
    inward = Timeline("control", "cmd.vx", [0.0, 1.0], [0.0, -0.5])
    result = sim.run(stop_time=26.0, outputs=["crane.tip.z", "crane.tip.x", "crane.boom_cyl.stroke"],
                     output_interval=0.1, manipulators=[TimelineManipulator([inward])])
    assert result.ok, result.summary.get("error")
    t, z, stroke = result.arrays["time"], result.arrays["crane.tip.z"], result.arrays["crane.boom_cyl.stroke"]
    reached = np.flatnonzero(stroke >= SOFT_STOP - 0.005)
    assert reached.size, f"the boom never reached its soft stop (largest stroke {stroke.max():.3f} m)"
    start = reached[0]
    end = np.searchsorted(t, t[start] + 4.0)
    assert end < len(t)
    # 1 cm: what the issue asks; before the vertical-first rule the tip sank 0.13 m here.
    # What is left comes from the boom's last creep onto the stop and the 10 ms sampling.
    assert np.max(np.abs(z[start:end + 1] - z[start])) <= 0.01
    assert stroke[start:end + 1].max() <= SOFT_STOP + 1e-3  # and the boom stayed at its stop
