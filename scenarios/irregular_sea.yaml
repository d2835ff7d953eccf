name: irregular_sea
description: >
  An irregular JONSWAP sea (Hs 2.5 m, Tp 8 s) through the ship's RAOs, heave compensation
  by winch on the realistic MRU heave estimate (band-limited double integration of the
  measured acceleration) instead of the true heave.
system: systems/ideal/SystemStructure.ssd
stop_time: 120
parameters:
  ship.sea.kind: 3
  ship.sea.Hs: 2.5
  ship.sea.Tp: 8.0
  ship.sea.seed: 7
  ship.sea.heading: 3.141592653589793   # head seas: heave and pitch, little roll
  # A 100 m vessel in 100 m waves: the parametric RAOs do not average over the hull length,
  # so their gains stand in for it (unit gains would pitch the ship like a raft).
  ship.rao.pitch.gain: 0.3
  ship.rao.roll.gain: 0.3
  ship.mru.kind: 1
  # The MRU measures at the ship's reference point; the controller adds the lever arm from
  # there to the jib tip through the MRU's roll and pitch (control.ahc.lever_arm, on by default).
operator:
  control.mode.ahc: [[0, 2]]
  control.mode.antisway: [[0, 1]]
outputs:
  interval: 0.02
kpis:
  window: [60, 120]   # the MRU filter settles in about a minute (100 s filter period)
assert:
  - heave_compensation_efficiency > 0.8
  - min_tension_ratio > 0.1
