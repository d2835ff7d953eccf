name: operability
description: >
  When can the 10 t payload be held still under the jib tip, with and without heave
  compensation by winch? The heave_hold case over significant wave height and peak period of a
  JONSWAP sea (head seas), compensation off (0) and by winch (2), two sea realisations (seeds)
  per sea state: 3 x 3 x 2 x 2 = 36 runs of 60 s. The operability table gives, per sea state,
  the share of runs that keep the payload within 0.25 m of its height and the wire tension
  below 1.2 times the static load (KPIs from 20 s on).
scenario: heave_hold.yaml
axes:
  ship.sea.Hs: [1.0, 2.0, 3.0]
  ship.sea.Tp: [6.0, 8.0, 10.0]
  control.mode.ahc: [0, 2]
seeds: 2                                  # ship.sea.seed = 1, 2
criteria:
  - residual_heave_m < 0.25
  - dynamic_amplification_factor < 1.2
operability:
  x: ship.sea.Tp
  y: ship.sea.Hs
  compare: control.mode.ahc
  labels: {0: without AHC, 2: AHC by winch}
