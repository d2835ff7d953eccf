name: ahc_winch
description: >
  The paper's Fig. 10(b), heave compensation by the winch: 1 m / 10 s heave with a 5 s
  ramp, the 10 t payload held 10 m below the jib tip; the winch pays out while the tip
  rises (drum speed 2 v / d, eq. 14) so the payload stays still in the earth frame.
system: systems/ideal/SystemStructure.ssd
stop_time: 40
parameters:
  ship.sea.kind: 1
  ship.heave.amplitude: 1.0
  ship.heave.period: 10.0
  ship.ramp_time: 5.0
operator:
  control.mode.ahc: [[0, 2]]
outputs:
  interval: 0.01
kpis:
  window: [10, 40]   # after the ramp; three full heave periods
assert:
  - heave_compensation_efficiency > 0.95
  - residual_heave_m < 0.1
