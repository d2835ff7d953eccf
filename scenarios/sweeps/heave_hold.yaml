name: heave_hold
description: >
  The case the operability sweep (operability.yaml) repeats: the 10 t payload held 10 m below
  the jib tip in an irregular JONSWAP sea through the ship's RAOs (head seas), with heave
  compensation by winch on or off as the sweep sets control.mode.ahc (0 off, 2 by winch), on
  the true heave of the point under the jib tip (ship.mru.kind 0: the sweep is about the sea,
  not the MRU filter). The KPIs are measured from 20 s, after the sea's 10 s ramp.
system: ../systems/ideal/SystemStructure.ssd
stop_time: 60
parameters:
  ship.sea.kind: 3
  ship.sea.Hs: 2.0
  ship.sea.Tp: 8.0
  ship.sea.seed: 1
  ship.sea.heading: 3.141592653589793   # head seas: heave and pitch, little roll
  ship.ramp_time: 10.0
  ship.rao.pitch.gain: 0.3              # see irregular_sea.yaml
  ship.rao.roll.gain: 0.3
  ship.mru.kind: 0
  ship.mru.x: 32.9                      # the MRU point under the jib tip in this attitude
  ship.mru.y: -8.0
  ship.mru.z: 18.2
  control.mode.ahc: 2
  control.mode.antisway: true
outputs:
  interval: 0.02
kpis:
  window: [20, 60]
