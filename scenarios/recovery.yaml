name: recovery
description: >
  The paper's Figs. 9 and 10(a) on the full hydraulic model: the 10 t payload hangs overboard
  from the slewed crane and swings 45 degrees in the ship's transverse plane. Anti-sway brings
  the swing down; heave compensation by winch keeps the payload steady against the 1 m / 10 s
  heave while the operator moves the tip in over the deck; the winch lifts the payload, the
  compensation is switched off, and the payload is landed on the deck.
system: systems/hydraulic/SystemStructure.ssd
stop_time: 90
parameters:
  ship.sea.kind: 1
  ship.heave.amplitude: 1.0
  ship.heave.period: 10.0
  ship.ramp_time: 5.0
  crane.slew.angle0: -1.0      # boom over the starboard side: the payload hangs outside the hull
  crane.sway.y0: 0.785         # 45 degrees in the transverse (y-z) plane
  control.antisway.vmax: 0.6   # what the 900 L/min pump can follow with boom and jib together
operator:
  control.mode.antisway: [[0, 1]]
  control.cmd.vy: [[0, 0], [20, 0], [21, 0.6], [52, 0.6], [53, 0]]
  control.cmd.winch_speed: [[0, 0], [56, 0], [57, -0.4], [61, -0.4], [62, 0], [66, 0], [67, 0.5], [82, 0.5], [83, 0]]
events:
  - {time: 12, model: control, variable: mode.ahc, action: override, value: 2}
  - {time: 63, model: control, variable: mode.ahc, action: override, value: 0}
outputs:
  interval: 0.02
kpis:
  window: [22, 52]   # compensation on, swing damped, the tip moving in over the deck
  windows:
    sway_settle_time_s: [0, 20]      # from the 45 degree release
    peak_sway_deg: [0, 20]
assert:
  # Below 1 degree within three periods of the 10 m pendulum (6.6 s) at the tip speed the
  # pump allows; with ideal actuators it is two (tests/test_control_closed_loop.py).
  - sway_settle_time_s < 20
  - peak_sway_deg > 40                 # (the run really starts from the 45 degree swing)
  - heave_compensation_efficiency > 0.8
  - peak_pressure_bar < 357
