name: hydraulic_lift
description: >
  The paper's Figs. 11(a) and 12 on the crane hydraulics, each joint driven directly as in
  the paper's Fig. 6 model (the joystick signals go to the valves; the controller's outputs
  are overridden). The boom cylinder extends from 5 s and reaches its full stroke at about
  33 s; the demand stays on, so the pressure builds to the 350 bar relief. From 42 s the
  crane slews over board; from 80 s the boom comes down again. No pressure exceeds the limit.
system: systems/hydraulic/SystemStructure.ssd
stop_time: 100
parameters:
  ship.heave.amplitude: 0.0          # calm: the figures are about the hydraulics
  crane.boom.angle0: 0.5
  crane.jib.angle0: -0.8
  winch.wire.length0: 6.0
  # The start pressures that hold the crane and its payload still at this attitude are
  # computed by the scenario runner (orchestrator.crane.holding.apply_holding_efforts).
operator:
  hydraulics.boom_cyl.velocity_ref: [[0, 0], [5, 0], [6, 0.04], [40, 0.04], [41, 0], [80, 0], [81, -0.04], [95, -0.04], [96, 0]]
  hydraulics.slew.rate_ref: [[0, 0], [42, 0], [43, 0.05], [71, 0.05], [72, 0]]
outputs:
  interval: 0.02
kpis:
  window: [0, 100]
assert:
  - peak_pressure_bar > 340            # the relief pressure is reached at the end stop
  - peak_pressure_bar < 357            # and never exceeded by more than 2 %
