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
  # Anti-sway on the full hydraulics settles the 45 degree swing within 1.5 periods of the
  # 10.75 m pendulum (6.58 s): the tip may ask 1.2 m/s (the pump-limited cylinders give what
  # they can; no line goes above 350 bar) and the winch modulates the wire at up to 1.5 m/s,
  # paying out near the bottom of each swing and in near its ends (docs/physics.md#anti-sway).
  # Measured over the first 20 s: 0.6 m/s and the default modulation (gain 0.5, 0.5 m/s):
  # 14.7 s; the modulation off: 17.3 s; this: 8.4 s.
  control.antisway.vmax: 1.2
  control.antisway.wire_gain: 2.0
  control.antisway.wire_vmax: 1.5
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
    peak_pressure_bar: [0, 90]       # the whole operation
assert:
  - sway_settle_time_s < 9.87         # 1.5 periods of the 6.58 s pendulum
  - peak_sway_deg > 40                 # (the run really starts from the 45 degree swing)
  - heave_compensation_efficiency > 0.8
  - peak_pressure_bar < 350           # the relief setting: no line above it
