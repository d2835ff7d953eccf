name: ahc_crane
description: >
  The paper's Fig. 10(b), heave compensation by the crane cylinders (eq. 5): 1 m / 10 s heave with a 5 s
  ramp, the 10 t payload held 10 m below the jib tip; the crane moves its tip against the
  measured heave with boom and jib. The paper found the winch compensates better.
system: systems/ideal/SystemStructure.ssd
stop_time: 40
parameters:
  ship.sea.kind: 1
  ship.heave.amplitude: 1.0
  ship.heave.period: 10.0
  ship.ramp_time: 5.0
operator:
  control.mode.ahc: [[0, 1]]
outputs:
  interval: 0.01
kpis:
  window: [10, 40]   # after the ramp; three full heave periods
assert:
  - heave_compensation_efficiency > 0.8
  - residual_heave_m < 0.3
