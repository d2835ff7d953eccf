name: demo
description: >
  A complete lift on a ship in a 1 m / 10 s heave (the paper's test sea). The payload hangs
  from the jib; the operator hoists it 4 m with the winch, moves the crane tip 4 m outboard
  and 3 m sideways with the joystick, switches heave compensation by winch on, and lowers
  the payload 3 m while the compensation keeps it steady against the heave.
system: systems/ideal/SystemStructure.ssd
stop_time: 47
parameters:
  ship.sea.kind: 1
  ship.heave.amplitude: 1.0
  ship.heave.period: 10.0
  ship.ramp_time: 5.0
operator:
  control.cmd.winch_speed: [[0, 0], [2, 0], [3, -0.5], [10, -0.5], [11, 0], [37, 0], [38, 0.4], [44, 0.4], [45, 0]]
  control.cmd.vx: [[0, 0], [12, 0], [13, 0.4], [22, 0.4], [23, 0]]
  control.cmd.vy: [[0, 0], [14, 0], [15, 0.3], [24, 0.3], [25, 0]]
  control.mode.antisway: [[0, 1]]
events:
  - {time: 24, model: control, variable: mode.ahc, action: override, value: 2}
outputs:
  interval: 0.02
kpis:
  window: [26, 36]   # one heave period with the payload held, compensation blended in
assert:
  - heave_compensation_efficiency > 0.9
  - peak_sway_deg < 5
  - dynamic_amplification_factor < 1.3
