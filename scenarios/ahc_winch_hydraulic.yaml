name: ahc_winch_hydraulic
description: >
  The paper's Fig. 10(b) on the full hydraulics (CraneHydraulics, WinchHydraulics): heave
  compensation by the winch. Paired with ahc_crane_hydraulic; the suite compares the two (the
  paper found the winch better).
system: systems/hydraulic/SystemStructure.ssd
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
  - heave_compensation_efficiency > 0.95   # measured 0.969
  - residual_heave_m < 0.1   # measured 0.031
